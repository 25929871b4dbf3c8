// test_skinning.cpp: rest frames, weights, bone transforms against a plain 4x4 implementation
// (Eigen: M Rot M^-1 with a general inverse, multiplied root to leaf), Euler angles against the
// autodiff op, LBS identities (zero angles, a connected posed skeleton, the rigid pose), the angle
// constraints, and the hand-written backward against forward-mode dual numbers (ceres::Jet).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <ceres/jet.h>
#include <cmath>
#include <numbers>

#include "autodiff/ops.h"
#include "geometry_test_util.h"
#include "render/skeleton.h"
#include "render/skeleton_angles.h"
#include "render/skinning.h"
#include "render/skinning_kernels.h"

using namespace pony;

namespace {

struct Fixture {
  test::TestMesh mesh;
  Skeleton skeleton;
  RestPose rest;
  Tensor weights;
  Fixture() : mesh(test::extract_quadruped(64)) {
    skeleton = estimate_skeletons(mesh.vertices)[0];
    rest = rest_pose(std::span<const Skeleton>(&skeleton, 1));
    weights = skinning_weights(mesh.vertices.data(), mesh.vertices.numel() / 3, skeleton);
  }
  int64_t V() const { return mesh.vertices.numel() / 3; }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

Tensor random_angles(uint64_t seed, int64_t B, double scale) {
  Rng rng(seed);
  return Tensor::uniform(Shape{B, kNumBones, 3}, rng, real(-scale), real(scale));
}

Eigen::Matrix3d euler_eigen(double a, double b, double c) {
  return (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(b, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(c, Eigen::Vector3d::UnitZ()))
      .toRotationMatrix();
}

}  // namespace

TEST(Skinning, RestFramesAreOrthonormalAlongTheBone) {
  const Fixture& f = fixture();
  for (int j = 0; j < kNumBones; ++j) {
    const real* fr = f.rest.frames.data() + 12 * j;
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = fr[3 * r + c];
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-12) << j;
    EXPECT_NEAR(R.determinant(), 1, 1e-12);
    Eigen::Vector3d dir(f.skeleton.end(j)[0] - f.skeleton.start(j)[0], f.skeleton.end(j)[1] - f.skeleton.start(j)[1],
                        f.skeleton.end(j)[2] - f.skeleton.start(j)[2]);
    EXPECT_LT((R.col(2) - dir.normalized()).norm(), 1e-12);  // local z along the bone
    EXPECT_NEAR(R.col(1).x(), 0, 1e-12);                      // up = fwd x ex has no x
    for (int k = 0; k < 3; ++k) EXPECT_EQ(fr[9 + k], f.skeleton.start(j)[k]);
  }
}

TEST(Skinning, WeightsAreASoftmaxOfSegmentDistances) {
  const Fixture& f = fixture();
  const real* v = f.mesh.vertices.data();
  for (int64_t i = 0; i < f.V(); i += 97) {
    double sum = 0, logits[kNumBones], mx = -1e9;
    for (int j = 0; j < kNumBones; ++j) {
      Eigen::Vector3d a(f.skeleton.start(j)[0], f.skeleton.start(j)[1], f.skeleton.start(j)[2]);
      Eigen::Vector3d b(f.skeleton.end(j)[0], f.skeleton.end(j)[1], f.skeleton.end(j)[2]);
      Eigen::Vector3d p(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
      const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      logits[j] = -std::sqrt((p - (a + t * (b - a))).squaredNorm() + 1e-6) / 0.05;
      mx = std::max(mx, logits[j]);
    }
    for (double& l : logits) sum += std::exp(l - mx);
    for (int j = 0; j < kNumBones; ++j)
      EXPECT_NEAR(f.weights[i * kNumBones + j], std::exp(logits[j] - mx) / sum, 1e-12);
  }
}

TEST(Skinning, EulerMatchesAutodiffOpAndEigen) {
  const Tensor ang = random_angles(3, 1, 2.5);
  Tape t;
  Var R = euler_xyz_to_matrix(t.constant(ang));
  for (int j = 0; j < kNumBones; ++j) {
    real K[9];
    skin::euler_xyz_matrix(ang.data() + 3 * j, K);
    const Eigen::Matrix3d E = euler_eigen(ang[3 * j], ang[3 * j + 1], ang[3 * j + 2]);
    for (int i = 0; i < 9; ++i) {
      EXPECT_NEAR(K[i], R.data()[9 * j + i], 1e-15);
      EXPECT_NEAR(K[i], E(i / 3, i % 3), 1e-15);
    }
  }
}

TEST(Skinning, BoneTransformsMatchPlain4x4Chain) {
  const Fixture& f = fixture();
  const Tensor ang = random_angles(5, 1, 1.0);
  Tape t;
  Var T = bone_transforms(t.constant(ang), f.rest);
  ASSERT_EQ(T.shape(), Shape({1, kNumBones, 3, 4}));
  for (int j = 0; j < kNumBones; ++j) {
    Eigen::Matrix4d W = Eigen::Matrix4d::Identity();
    for (int i : bone_chain(f.skeleton, j)) {
      const real* fr = f.rest.frames.data() + 12 * i;
      Eigen::Matrix4d M = Eigen::Matrix4d::Identity(), Rot = Eigen::Matrix4d::Identity();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) M(r, c) = fr[3 * r + c];
        M(r, 3) = fr[9 + r];
      }
      Rot.topLeftCorner<3, 3>() = euler_eigen(ang[3 * i], ang[3 * i + 1], ang[3 * i + 2]);
      W = W * (M * Rot * M.inverse());
    }
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) EXPECT_NEAR(T.data()[12 * j + 4 * r + c], W(r, c), 1e-12) << j;
  }
}

TEST(Skinning, ZeroAnglesGiveTheRestMesh) {
  const Fixture& f = fixture();
  Tape t;
  Var ang = t.constant(Tensor(Shape{1, kNumBones, 3}));
  Var posed = linear_blend_skinning(ang, t.constant(f.mesh.vertices), f.weights, f.rest);
  ASSERT_EQ(posed.shape(), Shape({1, f.V(), 3}));
  for (int64_t i = 0; i < f.V() * 3; ++i) EXPECT_NEAR(posed.data()[i], f.mesh.vertices[i], 1e-12);
}

TEST(Skinning, PosedSkeletonStaysConnectedAndBatchIsIndependent) {
  const Fixture& f = fixture();
  const Skeleton two[2] = {f.skeleton, f.skeleton};
  const RestPose rest2 = rest_pose(two);
  const Tensor ang = random_angles(9, 2, 0.8);
  Tape t;
  Var a = t.constant(ang);
  Var bones = pose_bones(bone_transforms(a, rest2), rest2);
  ASSERT_EQ(bones.shape(), Shape({2, kNumBones, 2, 3}));
  const real* pb = bones.data();
  for (int b = 0; b < 2; ++b)
    for (int j = 0; j < kNumBones; ++j) {
      const int p = f.skeleton.parent[size_t(j)];
      if (p < 0) continue;
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(pb[((b * kNumBones + j) * 2 + 0) * 3 + c], pb[((b * kNumBones + p) * 2 + 1) * 3 + c], 1e-12);
    }
  // Batch element 1 with shared rest vertices equals a batch of one with its angles.
  Var posed2 = linear_blend_skinning(a, t.constant(f.mesh.vertices), f.weights, rest2);
  Tensor ang1(Shape{1, kNumBones, 3}, std::span<const real>(ang.data() + kNumBones * 3, kNumBones * 3));
  Var posed1 = linear_blend_skinning(t.constant(ang1), t.constant(f.mesh.vertices), f.weights, f.rest);
  for (int64_t i = 0; i < f.V() * 3; ++i) EXPECT_EQ(posed2.data()[f.V() * 3 + i], posed1.data()[i]);
  // Rigid pose afterwards: a rotation about y and a translation.
  const double th = 0.7;
  Tensor R(Shape{2, 3, 3}), tr(Shape{2, 3});
  for (int b = 0; b < 2; ++b) {
    const real m[9] = {real(std::cos(th)), 0, real(std::sin(th)), 0, 1, 0, real(-std::sin(th)), 0, real(std::cos(th))};
    for (int i = 0; i < 9; ++i) R[9 * b + i] = m[i];
    tr[3 * b] = 1, tr[3 * b + 1] = 2, tr[3 * b + 2] = real(-0.5 * b);
  }
  Var rigid = apply_rigid_pose(posed2, t.constant(R), t.constant(tr));
  for (int64_t i = 0; i < f.V(); i += 101) {
    const real* p = posed2.data() + f.V() * 3 + 3 * i;
    const real* q = rigid.data() + f.V() * 3 + 3 * i;
    EXPECT_NEAR(q[0], std::cos(th) * p[0] + std::sin(th) * p[2] + 1, 1e-12);
    EXPECT_NEAR(q[1], p[1] + 2, 1e-12);
    EXPECT_NEAR(q[2], -std::sin(th) * p[0] + std::cos(th) * p[2] - 0.5, 1e-12);
  }
}

TEST(Skinning, AngleConstraints) {
  const Tensor s = angle_constraint_scale({});
  const double deg = std::numbers::pi / 180;
  EXPECT_NEAR(s[0], 60 * deg, 1e-15);
  EXPECT_NEAR(s[1], 60 * deg, 1e-15);
  EXPECT_NEAR(s[8 * 3 + 0], 60 * deg, 1e-15);
  EXPECT_NEAR(s[8 * 3 + 1], 0.27 * deg, 1e-12);  // foot bones: 60 * 0.3 * 0.3 * 0.05 degrees
  EXPECT_EQ(s[9 * 3 + 2], 0);
  EXPECT_EQ(s[19 * 3 + 1], 0);
  const Tensor train = angle_constraint_scale({true, false});
  EXPECT_NEAR(train[11 * 3 + 2], 18 * deg, 1e-12);
  EXPECT_NEAR(train[10 * 3 + 1], 18 * deg, 1e-12);
  EXPECT_NEAR(train[5 * 3 + 1], 60 * deg, 1e-15);
  Tape t;
  Tensor raw(Shape{2, kNumBones, 3});
  raw.fill(real(7));
  Var c = constrain_bone_angles(t.constant(raw), {});
  EXPECT_NEAR(c.data()[3 * 2], std::tanh(0.7) * 60 * deg, 1e-15);
}

// The hand-written backward against exact forward-mode derivatives of the same kernels.
TEST(Skinning, BackwardMatchesCeresJets) {
  const Fixture& f = fixture();
  using Jet = ceres::Jet<double, 3>;
  const Tensor ang = random_angles(11, 1, 0.9);
  const int64_t V = f.V();
  const int64_t picks[3] = {0, V / 2, V - 1};
  // Reverse mode: the gradient of posed[i][r] for a few (i, r).
  for (int64_t i : picks)
    for (int r = 0; r < 3; ++r) {
      Tape t;
      Var a = t.input(ang);
      Var v = t.input(f.mesh.vertices);
      Var posed = linear_blend_skinning(a, v, f.weights, f.rest);
      std::vector<real> seed(size_t(V * 3), 0);
      seed[size_t(3 * i + r)] = 1;
      t.backward(posed, seed.data());
      const Tensor ga = a.grad_tensor(), gv = v.grad_tensor();
      // Forward mode: one joint's three angles at a time.
      for (int j = 0; j < kNumBones; ++j) {
        std::vector<Jet> ja(kNumBones * 3), T(kNumBones * 12);
        for (int k = 0; k < kNumBones * 3; ++k) ja[size_t(k)] = Jet(ang[k]);
        for (int k = 0; k < 3; ++k) ja[size_t(3 * j + k)].v[k] = 1;
        skin::bone_world_transforms(ja.data(), f.rest.frames.data(), f.rest.parent.data(), f.rest.order.data(), kNumBones,
                                    T.data());
        Jet vi[3] = {Jet(f.mesh.vertices[3 * i]), Jet(f.mesh.vertices[3 * i + 1]), Jet(f.mesh.vertices[3 * i + 2])};
        Jet out[3];
        skin::skin_vertex(T.data(), f.weights.data() + i * kNumBones, kNumBones, vi, out);
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(ga[3 * j + k], out[r].v[k], 1e-12) << i << " " << r << " " << j;
        EXPECT_NEAR(posed.data()[3 * i + r], out[r].a, 1e-12);  // the op's forward (GEMM) vs the kernel
      }
      // The rest vertex: only vertex i's own row can be nonzero.
      std::vector<Jet> T(kNumBones * 12);
      std::vector<Jet> ja(kNumBones * 3);
      for (int k = 0; k < kNumBones * 3; ++k) ja[size_t(k)] = Jet(ang[k]);
      skin::bone_world_transforms(ja.data(), f.rest.frames.data(), f.rest.parent.data(), f.rest.order.data(), kNumBones,
                                  T.data());
      Jet vi[3];
      for (int k = 0; k < 3; ++k) {
        vi[k] = Jet(f.mesh.vertices[3 * i + k]);
        vi[k].v[k] = 1;
      }
      Jet out[3];
      skin::skin_vertex(T.data(), f.weights.data() + i * kNumBones, kNumBones, vi, out);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(gv[3 * i + k], out[r].v[k], 1e-12);
      double others = 0;
      for (int64_t q = 0; q < V * 3; ++q)
        if (q / 3 != i) others += std::abs(gv[q]);
      EXPECT_EQ(others, 0);
    }
}

TEST(Skinning, TopKWeights) {
  const Fixture& f = fixture();
  const TopWeights top = top_k_weights(f.weights, 4);
  ASSERT_EQ(top.joints.size(), size_t(f.V() * 4));
  for (int64_t i = 0; i < f.V(); ++i) {
    double s = 0;
    for (int q = 0; q < 4; ++q) {
      s += top.weights[size_t(4 * i + q)];
      if (q) {
        EXPECT_GE(top.weights[size_t(4 * i + q - 1)], top.weights[size_t(4 * i + q)]);
      }
    }
    EXPECT_NEAR(s, 1, 1e-12);
    int jmax = 0;
    for (int j = 1; j < kNumBones; ++j)
      if (f.weights[i * kNumBones + j] > f.weights[i * kNumBones + jmax]) jmax = j;
    EXPECT_EQ(top.joints[size_t(4 * i)], jmax);
  }
  const Tensor d = dense_weights(top, kNumBones);
  EXPECT_EQ(d.shape(), Shape({f.V(), kNumBones}));
}

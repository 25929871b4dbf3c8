// test_skeleton.cpp: the bone heuristic on the analytic quadruped extracted by DMTet: feet at the
// lowest vertex of each quadrant (and near the analytic feet), the body chain between the
// farthest-z upper vertices through the lifted centre, the kinematic tree, the attachment rules.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "geometry_test_util.h"
#include "render/skeleton.h"

using namespace pony;

namespace {

const test::TestMesh& quadruped() {
  static const test::TestMesh m = test::extract_quadruped(128);
  return m;
}

double dist(const real* a, const double* b) {
  double s = 0;
  for (int k = 0; k < 3; ++k) s += (double(a[k]) - b[k]) * (double(a[k]) - b[k]);
  return std::sqrt(s);
}

}  // namespace

TEST(Skeleton, QuantileMarginMatchesTorchQuantile) {
  // x = 0..10: q05 = 0.5, q95 = 9.5 (linear interpolation), margin 0.2 * 9 = 1.8.
  std::vector<real> v;
  for (int i = 10; i >= 0; --i) v.insert(v.end(), {real(i), 0, 0});
  EXPECT_NEAR(leg_x_margin(v.data(), 11), 1.8, 1e-6);
}

TEST(Skeleton, QuadrupedFeetAndBodyChain) {
  const test::TestMesh& m = quadruped();
  const int64_t V = m.vertices.numel() / 3;
  ASSERT_GT(V, 1000);
  const real* v = m.vertices.data();
  const std::vector<Skeleton> sk = estimate_skeletons(m.vertices);
  ASSERT_EQ(sk.size(), 1u);
  const Skeleton& s = sk[0];
  const double margin = leg_x_margin(v, V);
  const QuadrupedShape shape;

  // Feet: the lowest vertex of each quadrant, found by brute force here.
  for (int q = 0; q < 4; ++q) {
    const double sx = q < 2 ? 1 : -1, sz = (q == 0 || q == 3) ? 1 : -1;
    int64_t best = -1;
    for (int64_t i = 0; i < V; ++i) {
      const bool in = sx * v[3 * i] > margin && sz * v[3 * i + 2] > 0;
      if (in && (best < 0 || v[3 * i + 1] < v[3 * best + 1])) best = i;
    }
    ASSERT_GE(best, 0);
    EXPECT_EQ(s.foot_vertex[size_t(q)], best) << "quadrant " << q;
    const real* foot_joint = s.end(leg_bone(q, 0));  // the foot bone ends at the foot
    for (int k = 0; k < 3; ++k) EXPECT_EQ(foot_joint[k], v[3 * best + k]);
    const double analytic[3] = {sx * shape.foot_x, shape.foot_y - shape.leg_radius, sz * shape.foot_z};
    EXPECT_LT(dist(foot_joint, analytic), 0.2) << "quadrant " << q;
  }

  // Body end points: the farthest z among the upper vertices, x set to 0.
  double mean[3] = {0, 0, 0};
  for (int64_t i = 0; i < V; ++i)
    for (int k = 0; k < 3; ++k) mean[k] += v[3 * i + k] / double(V);
  double zmax = -1e9, zmin = 1e9;
  for (int64_t i = 0; i < V; ++i)
    if (v[3 * i + 1] > mean[1] - 0.5) {
      zmax = std::max(zmax, double(v[3 * i + 2]));
      zmin = std::min(zmin, double(v[3 * i + 2]));
    }
  const real* A = s.end(0);  // J0
  const real* B = s.end(4);  // J8
  EXPECT_EQ(A[0], 0);
  EXPECT_EQ(B[0], 0);
  EXPECT_NEAR(A[2], zmax, 1e-12);
  EXPECT_NEAR(B[2], zmin, 1e-12);
  EXPECT_NEAR(A[2], shape.head_center[2] + shape.head_axes[2], 0.1);  // the head's tip
  EXPECT_NEAR(B[2], shape.tail_end[2] - shape.tail_radius, 0.1);      // the tail's tip
  const double C[3] = {0, mean[1] + 0.5, mean[2]};
  EXPECT_LT(dist(s.start(3), C), 1e-9);  // b3 and b7 start at C
  EXPECT_LT(dist(s.start(7), C), 1e-9);
  // J0..J4 evenly from A to C, J4..J8 from C to B'.
  for (int k = 0; k <= 4; ++k) {
    const real* J = k == 0 ? s.end(0) : s.start(k - 1);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(J[c], A[c] * (1 - k / 4.0) + C[c] * (k / 4.0), 1e-9);
  }
  for (int k = 5; k <= 8; ++k) {
    const real* J = s.end(12 - k);  // b7 ends at J5, b6 at J6, b5 at J7, b4 at J8
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(J[c], C[c] * (1 - (k - 4) / 4.0) + B[c] * ((k - 4) / 4.0), 1e-9);
  }
  // Connected chains: every bone starts where its parent ends.
  for (int b = 0; b < kNumBones; ++b) {
    const int p = s.parent[size_t(b)];
    if (p < 0) continue;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(s.start(b)[c], s.end(p)[c], 1e-9) << "bone " << b;
  }
}

TEST(Skeleton, KinematicTreeAndAttachment) {
  const test::TestMesh& m = quadruped();
  const Skeleton s = estimate_skeletons(m.vertices)[0];
  const std::array<int, kNumBones> expected = {1, 2, 3, -1, 5, 6, 7, -1, 9, 10, 2, 12, 13, 7, 15, 16, 7, 18, 19, 2};
  EXPECT_EQ(s.parent, expected);
  EXPECT_EQ(bone_chain(s, 8), (std::vector<int>{3, 2, 10, 9, 8}));
  EXPECT_EQ(bone_chain(s, 13), (std::vector<int>{7, 13}));
  // Leg joints evenly spaced from the foot to the attachment joint.
  for (int q = 0; q < 4; ++q) {
    const real* foot = s.end(leg_bone(q, 0));
    const real* top = s.start(leg_bone(q, 2));
    const real* att = s.end(q == 0 || q == 3 ? 2 : 7);
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(top[c], att[c]);
      EXPECT_NEAR(s.start(leg_bone(q, 0))[c], foot[c] * 2 / 3.0 + att[c] / 3.0, 1e-9);
    }
  }
  SkeletonOptions detached;
  detached.attach_legs = false;
  const Skeleton d = estimate_skeletons(m.vertices, detached)[0];
  for (int q = 0; q < 4; ++q) EXPECT_EQ(d.parent[size_t(leg_bone(q, 2))], -1);

  SkeletonOptions automatic;
  automatic.auto_leg_attachment = true;
  const Skeleton a = estimate_skeletons(m.vertices, automatic)[0];
  EXPECT_EQ(a.leg_attachment[2], a.leg_attachment[1]);
  EXPECT_EQ(a.leg_attachment[3], a.leg_attachment[0]);
  for (int q : {0, 1}) {
    const double fz = a.end(leg_bone(q, 0))[2];
    const double chosen = std::abs(a.end(a.leg_attachment[size_t(q)])[2] - fz);
    for (int b = 0; b < kNumBodyBones; ++b) EXPECT_LE(chosen, std::abs(a.end(b)[2] - fz));
  }
  SkeletonOptions bad;
  bad.legs_to_body = {2, 7, 9, 2};
  EXPECT_THROW(estimate_skeletons(m.vertices, bad), Error);
}

TEST(Skeleton, BatchSharesTheMargin) {
  const test::TestMesh& m = quadruped();
  const int64_t V = m.vertices.numel() / 3;
  Tensor two(Shape{2, V, 3});
  for (int64_t i = 0; i < V * 3; ++i) {
    two[i] = m.vertices[i];
    two[V * 3 + i] = m.vertices[i] * real(i % 3 == 0 ? 1.5 : 1.0);  // wider in x
  }
  const std::vector<Skeleton> sk = estimate_skeletons(two);
  ASSERT_EQ(sk.size(), 2u);
  const real m2 = leg_x_margin(two.data(), 2 * V);
  const Skeleton s0 = estimate_skeleton(two.data(), V, m2);
  EXPECT_EQ(s0.foot_vertex, sk[0].foot_vertex);
}

// leg_swap_test.cpp: the leg-swap hypotheses (core/model/leg_swap.h): the swap is the body's
// mirror image for a mirror-symmetric animal, it touches only the chosen pairs, and the chooser
// finds the assignment a mask was rendered with.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "core/model/leg_swap.h"
#include "core/model/losses.h"
#include "tests/common/repeat_frames.h"
#include "render/silhouette.h"
#include "render/skinning.h"

using namespace pony;
using pony::test::repeat_frames;

namespace {

// A mirror-symmetric (x -> -x) quadruped mesh: a body tube along z (square rings of 4 vertices
// at 9 z values, y in [0, 0.6], x in +-0.4) and four leg tubes (rings of 4 at 6 heights, closed by
// a single tip vertex, the quadrant's unique lowest vertex) at (+-0.5, z = +-1.5), Q0..Q3 in the
// order of render/skeleton.h. mirror[i] is the vertex at vertex i's mirror position.
struct SymmetricQuadruped {
  Tensor vertices;
  std::vector<int32_t> faces;
  std::vector<int64_t> mirror;
};

SymmetricQuadruped symmetric_quadruped() {
  std::vector<real> v;
  std::vector<int32_t> f;
  auto add = [&](double x, double y, double z) {
    v.insert(v.end(), {real(x), real(y), real(z)});
    return int32_t(v.size() / 3 - 1);
  };
  // Ring corners in the order (+a, +b), (-a, +b), (-a, -b), (+a, -b): corner k mirrors to 1 - k
  // mod 4 (0 <-> 1, 2 <-> 3) when x is the first coordinate.
  auto tube = [&](int rings, auto corner) {  // corner(r, k) adds ring r's vertex k
    std::vector<int32_t> idx;
    for (int r = 0; r < rings; ++r)
      for (int k = 0; k < 4; ++k) idx.push_back(corner(r, k));
    for (int r = 0; r + 1 < rings; ++r)
      for (int k = 0; k < 4; ++k) {
        const int32_t a = idx[size_t(4 * r + k)], b = idx[size_t(4 * r + (k + 1) % 4)];
        const int32_t c = idx[size_t(4 * (r + 1) + (k + 1) % 4)], d = idx[size_t(4 * (r + 1) + k)];
        f.insert(f.end(), {a, b, c, a, c, d});
      }
    return idx;
  };
  const double sx[4] = {1, -1, -1, 1}, sy[4] = {1, 1, -1, -1};
  const auto body = tube(9, [&](int r, int k) {
    return add(0.4 * sx[k], 0.3 + 0.3 * sy[k], -2.0 + 0.5 * r);
  });
  f.insert(f.end(), {body[0], body[1], body[2], body[0], body[2], body[3]});
  f.insert(f.end(), {body[32], body[34], body[33], body[32], body[35], body[34]});
  const double legs[4][2] = {{0.5, 1.5}, {0.5, -1.5}, {-0.5, -1.5}, {-0.5, 1.5}};
  for (int q = 0; q < 4; ++q) {
    // Q2 and Q3 list their corners mirrored, so that corner k of a leg mirrors corner k of its
    // partner.
    const double mx = q >= 2 ? -1 : 1;
    const auto leg = tube(6, [&](int r, int k) {
      return add(legs[q][0] + mx * 0.08 * sx[k], 0.05 - 0.25 * r, legs[q][1] + 0.08 * sy[k]);
    });
    const int32_t tip = add(legs[q][0], -1.5, legs[q][1]);
    for (int k = 0; k < 4; ++k) f.insert(f.end(), {leg[size_t(20 + k)], tip, leg[size_t(20 + (k + 1) % 4)]});
  }
  SymmetricQuadruped m;
  const int64_t V = int64_t(v.size() / 3);
  m.vertices = Tensor(Shape{V, 3});
  std::copy(v.begin(), v.end(), m.vertices.data());
  m.faces = f;
  // Mirrors found by position (the mesh is small).
  for (int64_t i = 0; i < V; ++i) {
    int64_t best = -1;
    for (int64_t j = 0; j < V; ++j)
      if (std::abs(v[size_t(3 * j)] + v[size_t(3 * i)]) < 1e-6 && v[size_t(3 * j + 1)] == v[size_t(3 * i + 1)] &&
          v[size_t(3 * j + 2)] == v[size_t(3 * i + 2)])
        best = j;
    m.mirror.push_back(best);
  }
  return m;
}

// Random leg angles (all three axes) and body angles about x only: the pose a mirror maps to the
// swapped pose (a mirror negates a body bone's y and z angles, which the swap leaves alone).
Tensor random_angles(int64_t N, uint64_t seed) {
  Rng rng(seed);
  Tensor a(Shape{N, kNumBones, 3});
  for (int64_t n = 0; n < N; ++n)
    for (int b = 0; b < kNumBones; ++b)
      for (int k = 0; k < 3; ++k)
        if (b >= kNumBodyBones || k == 0) a[(n * kNumBones + b) * 3 + k] = real(rng.uniform(-0.5, 0.5));
  return a;
}

Tensor choice_of(int64_t N, real front, real hind) {
  Tensor c(Shape{N, 2});
  for (int64_t n = 0; n < N; ++n) c[2 * n] = front, c[2 * n + 1] = hind;
  return c;
}

}  // namespace

TEST(LegSwap, TheMeshIsItsOwnMirror) {
  const SymmetricQuadruped m = symmetric_quadruped();
  for (size_t i = 0; i < m.mirror.size(); ++i) ASSERT_GE(m.mirror[i], 0) << "vertex " << i << " has no mirror";
}

// Posing a symmetric animal with both pairs swapped gives the mirror image of posing it with the
// network's angles: vertex i of the one is vertex mirror(i) of the other with x negated. This is
// what makes (x, y, z) -> (x, -y, -z) the right map for the rest frames of render/skinning.h.
TEST(LegSwap, SwappingBothPairsMirrorsThePosedAnimal) {
  const SymmetricQuadruped m = symmetric_quadruped();
  const int64_t N = 3, V = m.vertices.shape()[0];
  const Tensor inst = repeat_frames(m.vertices, N);
  for (bool attach : {false, true}) {
    SkeletonOptions so;
    so.attach_legs = attach;
    const PosingState st = estimate_posing(inst, 1, int(N), so);
    Tape tape;
    const Var angles = tape.constant(random_angles(N, 11));
    const Var rest = tape.constant(inst);
    const Tensor posed = linear_blend_skinning(angles, rest, st.weights, st.rest).value();
    const Tensor swapped =
        linear_blend_skinning(swap_leg_pairs(angles, choice_of(N, 1, 1)), rest, st.weights, st.rest).value();
    double moved = 0, worst = 0;
    for (int64_t n = 0; n < N; ++n)
      for (int64_t i = 0; i < V; ++i) {
        const real* p = posed.data() + (n * V + m.mirror[size_t(i)]) * 3;
        const real* s = swapped.data() + (n * V + i) * 3;
        worst = std::max({worst, std::abs(double(s[0]) + double(p[0])), std::abs(double(s[1]) - double(p[1])),
                          std::abs(double(s[2]) - double(p[2]))});
        moved = std::max(moved, std::abs(double(p[1]) - double(inst[(n * V + m.mirror[size_t(i)]) * 3 + 1])));
      }
    EXPECT_GT(moved, 0.1) << "attach_legs " << attach;  // the pose is not trivial
    EXPECT_LT(worst, 1e-5) << "attach_legs " << attach;
  }
}

TEST(LegSwap, OnlyTheChosenPairsChange) {
  const int64_t N = 4;
  Tape tape;
  const Tensor a = random_angles(N, 5);
  Tensor c(Shape{N, 2});
  const real rows[4][2] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
  for (int n = 0; n < 4; ++n) c[2 * n] = rows[n][0], c[2 * n + 1] = rows[n][1];
  const Tensor s = swap_leg_pairs(tape.constant(a), c).value();
  auto at = [&](const Tensor& t, int64_t n, int b, int k) { return t[(n * kNumBones + b) * 3 + k]; };
  for (int64_t n = 0; n < N; ++n) {
    for (int b = 0; b < kNumBodyBones; ++b)
      for (int k = 0; k < 3; ++k) EXPECT_EQ(at(s, n, b, k), at(a, n, b, k));
    for (int q = 0; q < 4; ++q) {
      const bool front = q == 0 || q == 3;
      const bool swapped = (front ? rows[n][0] : rows[n][1]) != 0;
      for (int j = 0; j < 3; ++j) {
        const int b = leg_bone(q, j), from = swapped ? leg_bone(3 - q, j) : b;
        EXPECT_EQ(at(s, n, b, 0), at(a, n, from, 0)) << n << " " << b;
        for (int k = 1; k < 3; ++k) EXPECT_EQ(at(s, n, b, k), (swapped ? -1 : 1) * at(a, n, from, k)) << n << " " << b;
      }
    }
  }
  // No swap at all is the same node; a bad choice is an error naming the op.
  const Var v = tape.constant(a);
  EXPECT_EQ(swap_leg_pairs(v, choice_of(N, 0, 0)).id, v.id);
  EXPECT_THROW(swap_leg_pairs(v, choice_of(N, real(0.5), 0)), Error);
  EXPECT_THROW(swap_leg_pairs(v, Tensor(Shape{N, 3})), Error);
}

// Each frame's mask is rendered with one of the four assignments; the chooser, given the
// network's angles, finds it (and keeps the network's own on frame 0).
TEST(LegSwap, TheChooserFindsTheAssignmentTheMaskShows) {
  const SymmetricQuadruped m = symmetric_quadruped();
  const int64_t N = 4;
  const int S = 64;
  const Tensor inst = repeat_frames(m.vertices, N);
  const PosingState st = estimate_posing(inst, 1, int(N));
  // Each pair: one leg swung forward by 0.7 rad, the other still, so a swap moves the foot from one
  // side of the body to the other in this three-quarter view.
  Tensor angles(Shape{N, kNumBones, 3});
  for (int64_t n = 0; n < N; ++n) {
    angles[(n * kNumBones + leg_bone(0, 2)) * 3] = real(0.7);
    angles[(n * kNumBones + leg_bone(1, 2)) * 3] = real(-0.7);
  }
  Tensor w2c(Shape{N, 4, 4});  // rotated 35 degrees about y, 10 units from the origin
  const double c = std::cos(0.61), s = std::sin(0.61);
  for (int64_t n = 0; n < N; ++n) {
    real* w = w2c.data() + 16 * n;
    w[0] = real(c), w[2] = real(s), w[5] = 1, w[8] = real(-s), w[10] = real(c), w[11] = -10, w[15] = 1;
  }
  Tensor truth(Shape{N, 2});
  const real rows[4][2] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
  for (int n = 0; n < 4; ++n) truth[2 * n] = rows[n][0], truth[2 * n + 1] = rows[n][1];
  Perspective persp;
  FrameBatch batch;
  batch.B = 1, batch.T = int(N), batch.H = batch.W = S;
  {
    Tape tape;
    const Var posed = linear_blend_skinning(swap_leg_pairs(tape.constant(angles), truth), tape.constant(inst),
                                            st.weights, st.rest);
    const Var clip = project_vertices(posed, camera_mvp(tape.constant(w2c), persp));
    batch.mask = soft_silhouette(clip, m.faces, SilhouetteOptions{S, S, 1e-4, 1e-3, RasterBackend::kAuto}).value();
  }
  batch.valid = Tensor(Shape{N, S, S});
  for (int64_t i = 0; i < batch.valid.numel(); ++i) batch.valid[i] = 1;
  config::RenderConfig rc;
  rc.image_size = S;
  // The target differs between the hypotheses (else the test could not fail).
  const Tensor gt = binary_mask(batch.mask);
  int64_t differ = 0;
  for (int64_t i = 0; i < S * S; ++i) differ += gt[i] != gt[S * S + i];
  EXPECT_GT(differ, 10);
  const Tensor chosen = choose_leg_swaps(angles, inst, st, m.faces, w2c, persp, batch, rc);
  ASSERT_EQ(chosen.shape(), Shape({N, 2}));
  for (int64_t i = 0; i < truth.numel(); ++i) EXPECT_EQ(chosen[i], truth[i]) << "frame " << i / 2;
  // A batch whose mask is not at the render size is an error.
  rc.image_size = 32;
  EXPECT_THROW(choose_leg_swaps(angles, inst, st, m.faces, w2c, persp, batch, rc), Error);
}

// shape_test.cpp: the model's shape side (core/model/base_shape.h, deformation.h, articulation.h,
// posing.h, shape_model.h): the initial ellipsoid, grid jitter, the sparse-gradient extraction,
// the Eikonal term, per-sequence deformation averaging, articulation shapes and angle ranges,
// posing identities, leg locality of LBS, parameter names and counts, and input errors.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <utility>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "core/config/run_config.h"
#include "core/model/shape_model.h"
#include "tests/common/repeat_frames.h"

using namespace pony;
using pony::test::repeat_frames;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A quadruped-like point cloud: a body box (x in +-0.4, y in [0, 0.6], z in +-2) and four
// vertical legs below it at (+-0.5, z = +-1.5). Returns the points and each point's part
// (-1 body, 0..3 the leg of that quadrant).
std::pair<Tensor, std::vector<int>> quadruped(int body = 300, int per_leg = 12) {
  Tensor v(Shape{body + 4 * per_leg, 3});
  std::vector<int> part;
  Rng rng(3);
  int i = 0;
  for (; i < body; ++i) {
    v[3 * i + 0] = real(rng.uniform(-0.4, 0.4));
    v[3 * i + 1] = real(rng.uniform(0.0, 0.6));
    v[3 * i + 2] = real(rng.uniform(-2.0, 2.0));
    part.push_back(-1);
  }
  const double legs[4][2] = {{0.5, 1.5}, {0.5, -1.5}, {-0.5, -1.5}, {-0.5, 1.5}};  // Q0..Q3 (x, z)
  for (int q = 0; q < 4; ++q)
    for (int k = 0; k < per_leg; ++k, ++i) {
      v[3 * i + 0] = real(legs[q][0]);
      v[3 * i + 1] = real(-0.1 - 1.4 * k / (per_leg - 1));
      v[3 * i + 2] = real(legs[q][1]);
      part.push_back(q);
    }
  return {v, part};
}

// Every undirected edge of the faces is used exactly twice, in opposite directions.
bool closed_and_oriented(const std::vector<int32_t>& faces) {
  std::map<std::pair<int32_t, int32_t>, int> directed;
  for (size_t f = 0; f < faces.size(); f += 3)
    for (int k = 0; k < 3; ++k) ++directed[{faces[f + k], faces[f + (k + 1) % 3]}];
  for (const auto& [e, c] : directed) {
    if (c != 1) return false;
    auto it = directed.find({e.second, e.first});
    if (it == directed.end() || it->second != 1) return false;
  }
  return !faces.empty();
}

config::RunConfig preset(const char* name) { return config::preset_config(name); }

Tensor identity_w2c(int64_t N) {
  Tensor w(Shape{N, 4, 4});
  for (int64_t n = 0; n < N; ++n) {
    for (int k = 0; k < 4; ++k) w[16 * n + 5 * k] = 1;
    w[16 * n + 11] = -10;
  }
  return w;
}

}  // namespace

TEST(BaseShape, InitialSdfIsTheEllipsoidPlusSmallNoise) {
  ParamStore store;
  Rng rng(1);
  const BaseShape shape(store.scope("sdf"), base_shape_options(preset("cpu").sdf), rng);
  store.finalize();
  Tape tape;
  NoGradGuard g;
  // The MLP's contribution at the grid vertices is small next to the prior.
  const TetGrid& grid = shape.grid(32);
  Var s = shape.sdf(tape, tape.constant(grid.vertices));
  double max_noise = 0;
  for (int64_t i = 0; i < grid.num_vertices(); ++i) {
    const real* p = grid.vertices.data() + 3 * i;
    const double prior = 1.05 - std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] / 4.0);
    max_noise = std::max(max_noise, std::abs(double(s.data()[i]) - prior));
  }
  EXPECT_LT(max_noise, 0.2);
  const BaseMesh mesh = shape.extract(tape, 32, 0);
  ASSERT_GT(mesh.num_vertices(), 100);
  EXPECT_TRUE(closed_and_oriented(mesh.faces));
  const Tensor v = mesh.vertices.value();
  double ext[3] = {0, 0, 0};
  for (int64_t i = 0; i < mesh.num_vertices(); ++i)
    for (int k = 0; k < 3; ++k) ext[k] = std::max(ext[k], std::abs(double(v[3 * i + k])));
  // Semi-axes 1.05, 1.05, 2.1; the grid spacing at 32 is 7/16 and the noise below 0.2.
  EXPECT_NEAR(ext[0], 1.05, 0.25);
  EXPECT_NEAR(ext[1], 1.05, 0.25);
  EXPECT_NEAR(ext[2], 2.1, 0.35);
  EXPECT_GT(ext[2], 1.6 * ext[0]);
}

TEST(BaseShape, JitterMovesTheSamplesNotTheSurface) {
  ParamStore store;
  Rng rng(2);
  const BaseShape shape(store.scope("sdf"), base_shape_options(preset("cpu").sdf), rng);
  store.finalize();
  Tape tape;
  NoGradGuard g;
  const BaseMesh a = shape.extract(tape, 32, 0);
  const BaseMesh b = shape.extract(tape, 32, 0.3);
  const Tensor va = a.vertices.value(), vb = b.vertices.value();
  // Different sample points: the vertex sets differ...
  bool differ = va.numel() != vb.numel();
  for (int64_t i = 0; !differ && i < va.numel(); ++i) differ = va[i] != vb[i];
  EXPECT_TRUE(differ);
  EXPECT_TRUE(closed_and_oriented(b.faces));
  // ...and the jittered mesh's vertices still lie near the zero level set (linear interpolation
  // on an edge of length <= sqrt(3) * 7/16 of a field with unit-ish gradient).
  Var s = shape.sdf(tape, b.vertices);
  double worst = 0;
  for (int64_t i = 0; i < s.numel(); ++i) worst = std::max(worst, std::abs(double(s.data()[i])));
  EXPECT_LT(worst, 0.15);
  // The jitter draw is bounded by jitter * scale = 0.35.
  Rng draw(5);
  for (int k = 0; k < 100; ++k) EXPECT_LE(std::abs(shape.sample_jitter(draw)), 0.35 + 1e-6);
}

TEST(BaseShape, SparseGradientMatchesTheDensePath) {
  const BaseShapeOptions o = base_shape_options(preset("tiny").sdf);
  // Each path builds the same parameters from the same seed.
  struct Run {
    Tensor vertices;
    std::vector<int32_t> faces;
    std::vector<real> grads;
  };
  auto run = [&](bool use_sparse) {
    ParamStore s2;
    Rng r2(3);
    BaseShapeOptions o2 = o;
    o2.sparse_gradient = use_sparse;
    BaseShape b(s2.scope("sdf"), o2, r2);
    s2.finalize();
    Tape tape;
    const BaseMesh m = b.extract(tape, 32, 0.1);
    Rng weights(9);
    Tensor r(m.vertices.shape());
    for (int64_t i = 0; i < r.numel(); ++i) r[i] = real(weights.uniform(-1, 1));
    tape.backward(sum(mul(m.vertices, tape.constant(r))));
    Run out{m.vertices.value(), m.faces, {}};
    for (real x : s2.grads()) out.grads.push_back(x);
    return out;
  };
  const Run a = run(true), b = run(false);
  ASSERT_EQ(a.faces, b.faces);
  ASSERT_EQ(a.vertices.numel(), b.vertices.numel());
  for (int64_t i = 0; i < a.vertices.numel(); ++i) EXPECT_EQ(a.vertices[i], b.vertices[i]) << i;
  ASSERT_EQ(a.grads.size(), b.grads.size());
  double gmax = 0;
  for (real x : b.grads) gmax = std::max(gmax, std::abs(double(x)));
  ASSERT_GT(gmax, 0);
  for (size_t i = 0; i < a.grads.size(); ++i) EXPECT_NEAR(a.grads[i], b.grads[i], 1e-4 * gmax) << i;
}

TEST(BaseShape, EikonalOfThePureEllipsoidIsItsAnalyticValue) {
  ParamStore store;
  Rng rng(4);
  const BaseShape shape(store.scope("sdf"), base_shape_options(preset("tiny").sdf), rng);
  store.finalize();
  for (Param& p : store) p.assign(Tensor(p.shape()));  // MLP == 0: the SDF is the prior alone
  Tape tape;
  BaseMesh mesh;
  mesh.vertices = tape.constant(quadruped().first);
  Rng a(17), b(17);
  const double value = shape.eikonal(tape, mesh, a, 200, 50).item();
  EikonalSampling sampling;
  sampling.random_points = 200;
  sampling.surface_points = 50;
  const Tensor pts = eikonal_points(b, mesh.vertices.value(), sampling);
  double expect = 0;
  for (int64_t i = 0; i < pts.shape()[0]; ++i) {
    const double x = pts[3 * i], y = pts[3 * i + 1], z = pts[3 * i + 2];
    const double n = std::sqrt(x * x + y * y + z * z / 16) / std::sqrt(x * x + y * y + z * z / 4);
    expect += (n - 1) * (n - 1);
  }
  expect /= double(pts.shape()[0]);
  EXPECT_GT(expect, 0.01);
  EXPECT_NEAR(value, expect, 1e-5 * (1 + expect));
}

TEST(BaseShape, NoSurfaceIsAClearError) {
  BaseShapeOptions o = base_shape_options(preset("tiny").sdf);
  o.ellipsoid_prior = false;
  for (bool sparse : {true, false}) {
    o.sparse_gradient = sparse;
    ParamStore store;
    Rng rng(5);
    const BaseShape shape(store.scope("sdf"), o, rng);
    store.finalize();
    for (Param& p : store) p.assign(Tensor(p.shape()));  // SDF == 0: nothing is inside
    Tape tape;
    try {
      shape.extract(tape, 16, 0);
      FAIL() << "expected an error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("no zero crossing"), std::string::npos) << e.what();
    }
  }
}

TEST(Deformation, EveryFrameOfASequenceGetsTheSequenceMean) {
  const config::RunConfig c = preset("tiny");
  for (DeformAveraging avg : {DeformAveraging::kOutput, DeformAveraging::kFeature}) {
    DeformationOptions o = deformation_options(c.deform, c.encoder, c.sdf);
    o.averaging = avg;
    ParamStore store;
    Rng rng(6);
    const Deformation def(store.scope("deform"), o, rng);
    store.finalize();
    Tape tape;
    const int B = 2, T = 3;
    const int64_t F = o.feat_dim, V = 40;
    Tensor base(Shape{V, 3}), feat(Shape{B * T, F});
    Rng data(8);
    for (int64_t i = 0; i < base.numel(); ++i) base[i] = real(data.uniform(-2, 2));
    for (int64_t i = 0; i < feat.numel(); ++i) feat[i] = real(data.uniform(-1, 2));
    Var bv = tape.constant(base);
    const Tensor d = def.deform(tape, bv, tape.constant(feat), B, T).value();
    ASSERT_EQ(d.shape(), Shape({B * T, V, 3}));
    // Reference: per-frame dV averaged (output), or dV of the averaged feature.
    for (int b = 0; b < B; ++b) {
      Tensor expect(Shape{V, 3});
      Tensor fmean(Shape{1, F});
      for (int t = 0; t < T; ++t)
        for (int64_t k = 0; k < F; ++k) fmean[k] += feat[(b * T + t) * F + k] / real(T);
      if (avg == DeformAveraging::kFeature) {
        expect = def.deform(tape, bv, tape.constant(fmean), 1, 1).value();
      } else {
        for (int t = 0; t < T; ++t) {
          Tensor f1(Shape{1, F}, std::span<const real>(feat.data() + (b * T + t) * F, size_t(F)));
          const Tensor d1 = def.deform(tape, bv, tape.constant(f1), 1, 1).value();
          for (int64_t i = 0; i < d1.numel(); ++i) expect[i] += d1[i] / real(T);
        }
      }
      double scale = 0;
      for (int64_t i = 0; i < expect.numel(); ++i) scale = std::max(scale, std::abs(double(expect[i])));
      ASSERT_GT(scale, 0);
      for (int t = 0; t < T; ++t)
        for (int64_t i = 0; i < V * 3; ++i) {
          EXPECT_NEAR(d[(b * T + t) * V * 3 + i], expect[i], 1e-5 * scale);
          EXPECT_EQ(d[(b * T + t) * V * 3 + i], d[b * T * V * 3 + i]);  // frames identical
        }
    }
    // Two sequences with different features get different deformations.
    bool differ = false;
    for (int64_t i = 0; i < V * 3; ++i) differ |= d[i] != d[T * V * 3 + i];
    EXPECT_TRUE(differ);
  }
}

TEST(Articulation, OutputShapeAndConstraintRanges) {
  config::RunConfig c = preset("tiny");
  const auto [pts, part] = quadruped();
  const int64_t N = 3;
  const PosingState st = estimate_posing(repeat_frames(pts, N), 1, int(N));
  for (bool extra : {false, true}) {
    c.skeleton.extra_constraints = extra;
    ParamStore store;
    Rng rng(7);
    const ArticulationNetwork net(store.scope("articulation"), articulation_options(c), rng);
    store.finalize();
    // Large weights saturate the tanh so the bounds are reached.
    for (Param& p : store) {
      Tensor v = p.value_tensor();
      for (int64_t i = 0; i < v.numel(); ++i) v[i] *= 40;
      if (p.name().find("out_layer") != std::string::npos) p.assign(v);
    }
    Tape tape;
    Tensor feat(Shape{N, c.encoder.feature_dim});
    Tensor tok(Shape{N, c.encoder.token_grid, c.encoder.token_grid, c.encoder.token_dim});
    Rng data(9);
    for (int64_t i = 0; i < feat.numel(); ++i) feat[i] = real(data.normal());
    for (int64_t i = 0; i < tok.numel(); ++i) tok[i] = real(data.normal());
    const Tensor a =
        net.forward(tape, tape.constant(feat), tape.constant(tok), st.rest_bones, identity_w2c(N), Perspective{}).value();
    ASSERT_EQ(a.shape(), Shape({N, 20, 3}));
    const double deg = kPi / 180;
    double body_max = 0;
    for (int64_t n = 0; n < N; ++n)
      for (int j = 0; j < 20; ++j)
        for (int k = 0; k < 3; ++k) {
          const double v = std::abs(double(a[(n * 20 + j) * 3 + k]));
          double bound = 60 * deg;
          if (j >= 8 && k > 0) {
            const bool foot = (j - 8) % 3 == 0;
            bound = !extra ? 18 * deg : (foot ? 60 * deg * 0.3 * 0.3 * 0.05 : 0.0);
          }
          EXPECT_LE(v, bound * (1 + 1e-6)) << "bone " << j << " axis " << k;
          if (j < 8) body_max = std::max(body_max, v);
        }
    EXPECT_GT(body_max, 30 * deg);  // saturated: the bound is meaningful
  }
}

TEST(Articulation, ImageTokenCentresAverageTheCellsTheyCover) {
  const Tensor uv = image_token_centres(2);
  ASSERT_EQ(uv.shape(), Shape({1, 1, 4, 2}));
  const real want[8] = {-0.5, -0.5, 0.5, -0.5, -0.5, 0.5, 0.5, 0.5};  // row-major, x = column
  for (int i = 0; i < 8; ++i) EXPECT_FLOAT_EQ(uv[i], want[i]) << i;
  // Sampled from a 4 x 4 map, each centre is the mean of the 2 x 2 cells it covers.
  Tensor map(Shape{1, 1, 4, 4});
  for (int64_t i = 0; i < 16; ++i) map[i] = real(i * i % 7);
  Tape tape;
  const Tensor s = grid_sample(tape.constant(map), tape.constant(uv)).value();  // [1,1,1,4]
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c) {
      double mean = 0;
      for (int dr = 0; dr < 2; ++dr)
        for (int dc = 0; dc < 2; ++dc) mean += map[(2 * r + dr) * 4 + 2 * c + dc] / 4.0;
      EXPECT_NEAR(s[r * 2 + c], mean, 1e-5) << r << "," << c;
    }
  EXPECT_THROW(image_token_centres(0), Error);
}

// With image tokens, a bone sees the whole token map; without, only the cells its rest bone
// projects onto. A token cell far from every projected bone tells the two apart.
TEST(Articulation, ImageTokensLetEveryCellReachTheAngles) {
  config::RunConfig c = preset("tiny");
  const auto [pts, part] = quadruped();
  const int64_t N = 2, G = 8;
  const PosingState st = estimate_posing(repeat_frames(pts, N), 1, int(N));
  const Tensor w2c = identity_w2c(N);
  const BoneCodes codes = bone_codes(st.rest_bones, w2c, Perspective{});
  // The cell whose centre lies farthest (in NDC) from every projected bone midpoint.
  int far_r = 0, far_c = 0;
  double far = -1;
  for (int r = 0; r < G; ++r)
    for (int col = 0; col < G; ++col) {
      const double x = (2.0 * col + 1) / G - 1, y = (2.0 * r + 1) / G - 1;
      double nearest = 1e9;
      for (int64_t i = 0; i < codes.uv.numel() / 2; ++i)
        nearest = std::min(nearest, std::max(std::abs(x - codes.uv[2 * i]), std::abs(y - codes.uv[2 * i + 1])));
      if (nearest > far) far = nearest, far_r = r, far_c = col;
    }
  ASSERT_GT(far, 2.0 / G);  // outside the bilinear support of every bone sample
  c.encoder.token_grid = int(G);
  for (int tokens : {0, 4}) {
    c.articulation.image_tokens = tokens;
    ParamStore store;
    Rng rng(5);
    const ArticulationNetwork net(store.scope("articulation"), articulation_options(c), rng);
    store.finalize();
    EXPECT_EQ(store.contains("articulation.image_in.0.weight"), tokens > 0);
    EXPECT_EQ(store.contains("articulation.image_in.2.weight"), tokens > 0);
    Tensor feat(Shape{N, c.encoder.feature_dim});
    Tensor tok(Shape{N, G, G, c.encoder.token_dim});
    Rng data(3);
    for (int64_t i = 0; i < feat.numel(); ++i) feat[i] = real(data.normal());
    for (int64_t i = 0; i < tok.numel(); ++i) tok[i] = real(data.normal());
    auto angles = [&](const Tensor& t) {
      Tape tape;
      return net.raw(tape, tape.constant(feat), tape.constant(t), st.rest_bones, w2c, Perspective{}).value();
    };
    const Tensor before = angles(tok);
    ASSERT_EQ(before.shape(), Shape({N, 20, 3}));
    Tensor changed = tok;
    for (int64_t k = 0; k < c.encoder.token_dim; ++k)
      changed[((0 * G + far_r) * G + far_c) * c.encoder.token_dim + k] += 3;  // frame 0 only
    const Tensor after = angles(changed);
    double first = 0, second = 0;  // frame 0 was changed, frame 1 was not
    for (int64_t i = 0; i < 60; ++i) first = std::max(first, double(std::abs(after[i] - before[i])));
    for (int64_t i = 60; i < 120; ++i) second = std::max(second, double(std::abs(after[i] - before[i])));
    EXPECT_EQ(second, 0.0) << tokens;  // frames do not attend to each other
    if (tokens > 0)
      EXPECT_GT(first, 1e-4);
    else
      EXPECT_EQ(first, 0.0);
  }
}

TEST(Posing, ZeroAnglesLeaveTheInstanceMesh) {
  const auto [pts, part] = quadruped();
  const int64_t N = 2;
  Tape tape;
  const Tensor inst = repeat_frames(pts, N);
  const PosingState st = estimate_posing(inst, 1, int(N));
  Var instance = tape.constant(inst);
  const PosedMeshes m = pose_meshes(Var{}, instance, tape.constant(Tensor(Shape{N, 20, 3})), st);
  const Tensor posed = m.posed.value();
  for (int64_t i = 0; i < posed.numel(); ++i) EXPECT_NEAR(posed[i], inst[i], 1e-5);
  const Tensor bones = m.bones.value();
  for (int64_t i = 0; i < bones.numel(); ++i) EXPECT_NEAR(bones[i], st.rest_bones[i], 1e-5);
  // Articulation off: the same mesh node, no angles.
  const PosedMeshes off = pose_meshes(Var{}, instance, Var{}, st);
  EXPECT_EQ(off.posed.id, instance.id);
  EXPECT_FALSE(off.angles.valid());
}

// The weights are a softmax over distances (temperature 0.05), so a vertex moves with a bone in
// proportion to exp(-(d - d_nearest) / 0.05): the top leg bone starts at the body joint J2, inside
// the body, and pulls the body and the other legs' upper ends near J2 along. Vertices at least
// about 1 unit farther from that leg than from their own bone (the other legs' lower halves, the
// body behind z = -0.5) have weights below e^-20 and must not move.
TEST(Posing, RotatingOneLegMovesOnlyThatLeg) {
  const auto [pts, part] = quadruped();
  Tape tape;
  const Tensor inst = repeat_frames(pts, 1);
  SkeletonOptions so;
  so.attach_legs = true;
  const PosingState st = estimate_posing(inst, 1, 1, so);
  Tensor angles(Shape{1, 20, 3});
  const int top = leg_bone(0, 2);  // Q0's top bone: its whole leg follows
  angles[top * 3 + 0] = real(0.6);
  const Tensor posed = pose_meshes(Var{}, tape.constant(inst), tape.constant(angles), st).posed.value();
  const int64_t V = pts.shape()[0];
  double leg_move = 0, other_legs = 0, far_body = 0;
  for (int64_t i = 0; i < V; ++i) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) d2 += std::pow(double(posed[3 * i + k]) - double(inst[3 * i + k]), 2);
    const double d = std::sqrt(d2);
    const real* p = inst.data() + 3 * i;
    if (part[size_t(i)] == 0) {
      if (p[1] < -1.0) leg_move = std::max(leg_move, d);  // the lower leg swings
    } else if (part[size_t(i)] > 0) {
      if (p[1] < -0.7) other_legs = std::max(other_legs, d);
    } else if (p[2] < -0.5) {
      far_body = std::max(far_body, d);
    }
  }
  EXPECT_GT(leg_move, 0.2);
  EXPECT_LT(other_legs, 1e-5);
  EXPECT_LT(far_body, 1e-5);
}

TEST(ShapeForward, GatesFollowTheSchedule) {
  const config::RunConfig c = preset("tiny");
  ShapeModelOptions o = shape_model_options(c);
  ParamStore store;
  Rng rng(10);
  const ShapeModel model(store, o, rng);
  store.finalize();
  const auto [pts, part] = quadruped();
  const int B = 1, T = 3;
  const int64_t N = B * T;
  Rng data(11);
  Tensor feat(Shape{N, c.encoder.feature_dim});
  Tensor tok(Shape{N, c.encoder.token_grid, c.encoder.token_grid, c.encoder.token_dim});
  for (int64_t i = 0; i < feat.numel(); ++i) feat[i] = real(data.normal());
  for (int64_t i = 0; i < tok.numel(); ++i) tok[i] = real(data.normal());
  const Tensor w2c = identity_w2c(N);
  const int64_t gates[] = {0, o.schedule.articulation_iter, o.schedule.deform_iter};
  for (int64_t iter : gates) {
    Tape tape;
    BaseMesh base;
    base.vertices = tape.constant(pts);
    EncoderOutput enc;
    enc.feat_key = tape.constant(feat);
    enc.tokens = tape.constant(tok);
    PosingState st;
    const PosedMeshes m = shape_forward(tape, model, base, enc, tape.constant(w2c), Perspective{}, B, T, iter, &st);
    ASSERT_EQ(m.instance.shape(), Shape({N, pts.shape()[0], 3}));
    ASSERT_EQ(m.bones.shape(), Shape({N, 20, 2, 3}));
    const Tensor dv = m.deformation.value();
    double dmax = 0;
    for (int64_t i = 0; i < dv.numel(); ++i) dmax = std::max(dmax, std::abs(double(dv[i])));
    EXPECT_EQ(dmax > 0, iter >= o.schedule.deform_iter) << iter;
    EXPECT_EQ(m.angles.valid(), iter >= o.schedule.articulation_iter) << iter;
    if (!m.angles.valid()) {
      EXPECT_EQ(m.posed.id, m.instance.id);
    }
    // Legs hang from the body only from attach_legs_iter on.
    EXPECT_EQ(st.skeletons.at(0).parent[leg_bone(0, 2)] >= 0, iter >= o.schedule.attach_legs_iter) << iter;
  }
  EXPECT_EQ(model.grid_resolution(0), c.schedule.fine_grid_iter > 0 ? c.sdf.grid_res_coarse : c.sdf.grid_res);
}

TEST(ShapeModel, ParameterNamesAndCounts) {
  for (const char* name : {"paper", "cpu", "tiny"}) {
    const config::RunConfig c = preset(name);
    ParamStore store;
    Rng rng(12);
    const ShapeModel model(store, shape_model_options(c), rng);
    store.finalize();
    auto count = [&](const char* prefix) {
      int64_t n = 0;
      for (Param* p : store.under(prefix)) n += p->numel();
      return n;
    };
    const int64_t W = c.sdf.width, E = 3 + 6 * c.sdf.frequencies;
    EXPECT_EQ(count("sdf"), E * W + W + c.sdf.hidden_layers * W * W + W) << name;
    const int64_t dw = c.deform.width, de = 3 + 6 * c.deform.frequencies, F = c.encoder.feature_dim;
    EXPECT_EQ(count("deform"), de * dw + dw + (dw + F) * dw + (c.deform.layers - 2) * dw * dw + dw * 3) << name;
    const int64_t D = c.articulation.dim, M = c.articulation.mlp_dim;
    const int64_t in = F + c.encoder.token_dim + 9 * (1 + 2 * c.articulation.position_frequencies);
    const int64_t block = 4 * D + 3 * D * D + D * D + D + D * M + M + M * D + D;
    const int64_t image = c.articulation.image_tokens > 0
                              ? (c.encoder.token_dim + 2 * (1 + 2 * c.articulation.position_frequencies)) * D + 3 * D
                              : 0;
    EXPECT_EQ(count("articulation"), in * D + D + 2 * D + image + c.articulation.blocks * block + 3 * D + 3)
        << name;
    EXPECT_EQ(store.numel(), count("sdf") + count("deform") + count("articulation"));
    EXPECT_TRUE(store.contains("sdf.in_layer.bias"));
    EXPECT_TRUE(store.contains("sdf.mlp.network.0.weight"));
    EXPECT_FALSE(store.contains("sdf.mlp.network.0.bias"));
    EXPECT_TRUE(store.contains("deform.in_layer.weight"));
    EXPECT_TRUE(store.contains("articulation.in_layer.2.weight"));
    EXPECT_TRUE(store.contains("articulation.blocks.0.attn.qkv.weight"));
    EXPECT_FALSE(store.contains("articulation.blocks.0.attn.qkv.bias"));
    EXPECT_TRUE(store.contains("articulation.out_layer.bias"));
    std::printf("%s: sdf %lld, deform %lld, articulation %lld parameters\n", name, (long long)count("sdf"),
                (long long)count("deform"), (long long)count("articulation"));
  }
}

TEST(ShapeModel, BadShapesThrow) {
  const config::RunConfig c = preset("tiny");
  ParamStore store;
  Rng rng(13);
  const ShapeModel model(store, shape_model_options(c), rng);
  store.finalize();
  Tape tape;
  const auto [pts, part] = quadruped();
  Var base = tape.constant(pts);
  const int64_t F = c.encoder.feature_dim, C = c.encoder.token_dim, G = c.encoder.token_grid;
  // Deformation: feature width, frame count, vertex layout.
  EXPECT_THROW(model.deformation.deform(tape, base, tape.constant(Tensor(Shape{2, F + 1})), 1, 2), Error);
  EXPECT_THROW(model.deformation.deform(tape, base, tape.constant(Tensor(Shape{3, F})), 1, 2), Error);
  EXPECT_THROW(model.deformation.deform(tape, tape.constant(Tensor(Shape{4, 2})), tape.constant(Tensor(Shape{2, F})), 1, 2),
               Error);
  // Articulation: token channels, batch, bone layout.
  const PosingState st = estimate_posing(repeat_frames(pts, 2), 1, 2);
  Var feat = tape.constant(Tensor(Shape{2, F}));
  EXPECT_THROW(model.articulation.forward(tape, feat, tape.constant(Tensor(Shape{2, G, G, C + 1})), st.rest_bones,
                                          identity_w2c(2), Perspective{}),
               Error);
  EXPECT_THROW(model.articulation.forward(tape, feat, tape.constant(Tensor(Shape{1, G, G, C})), st.rest_bones,
                                          identity_w2c(2), Perspective{}),
               Error);
  EXPECT_THROW(model.articulation.forward(tape, feat, tape.constant(Tensor(Shape{2, G, G, C})),
                                          Tensor(Shape{2, 19, 2, 3}), identity_w2c(2), Perspective{}),
               Error);
  // Posing: a mesh of another size than the state was estimated on.
  EXPECT_THROW(pose_meshes(Var{}, tape.constant(Tensor(Shape{2, 5, 3})), Var{}, st), Error);
  // shape_forward: w2c for the wrong number of frames.
  BaseMesh mesh;
  mesh.vertices = base;
  EncoderOutput enc;
  enc.feat_key = feat;
  enc.tokens = tape.constant(Tensor(Shape{2, G, G, C}));
  EXPECT_THROW(shape_forward(tape, model, mesh, enc, tape.constant(identity_w2c(3)), Perspective{}, 1, 2, 1000000), Error);
}

// Not a test: timing of shape_forward at the cpu preset (grid 64, N = 6), run with
// --gtest_also_run_disabled_tests --gtest_filter=*Timing*.
TEST(ShapeModel, DISABLED_TimingCpuPreset) {
  const config::RunConfig c = preset("cpu");
  ParamStore store;
  Rng rng(14);
  const ShapeModel model(store, shape_model_options(c), rng);
  store.finalize();
  const int B = 1, T = 6;
  const int64_t N = B * T;
  Rng data(15);
  Tensor feat(Shape{N, c.encoder.feature_dim});
  Tensor tok(Shape{N, c.encoder.token_grid, c.encoder.token_grid, c.encoder.token_dim});
  for (int64_t i = 0; i < feat.numel(); ++i) feat[i] = real(data.normal());
  for (int64_t i = 0; i < tok.numel(); ++i) tok[i] = real(data.normal());
  const Tensor w2c = identity_w2c(N);
  Tape tape;
  for (int rep = 0; rep < 3; ++rep) {
    tape.clear();
    store.zero_grad();
    using clk = std::chrono::steady_clock;
    const auto t0 = clk::now();
    const BaseMesh base = model.base.extract(tape, 64, model.base.sample_jitter(data));
    const auto t1 = clk::now();
    EncoderOutput enc;
    enc.feat_key = tape.input(feat);
    enc.tokens = tape.input(tok);
    const PosedMeshes m = shape_forward(tape, model, base, enc, tape.constant(w2c), Perspective{}, B, T, 1000000);
    Var loss = add(mean(square(m.posed)), mean(square(m.deformation)));
    const auto t2 = clk::now();
    Var eik = model.base.eikonal(tape, base, data);
    const auto t3 = clk::now();
    tape.backward(add(loss, mul(eik, real(0.01))));
    const auto t4 = clk::now();
    auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
    std::printf("V %lld F %lld: extract %.1f ms, deform+skeleton+articulation+LBS %.1f ms, eikonal fwd %.1f ms, "
                "backward %.1f ms, tape %.1f MB\n",
                (long long)base.num_vertices(), (long long)(base.faces.size() / 3), ms(t0, t1), ms(t1, t2), ms(t2, t3),
                ms(t3, t4), double(tape.arena().bytes_reserved()) / 1e6);
  }
  // The SDF extraction alone, forward + backward of a linear function of the vertices, on both paths.
  for (bool sparse : {true, false}) {
    ParamStore s2;
    Rng r2(14);
    BaseShapeOptions o = base_shape_options(c.sdf);
    o.sparse_gradient = sparse;
    const BaseShape shape(s2.scope("sdf"), o, r2);
    s2.finalize();
    for (int rep = 0; rep < 2; ++rep) {
      Tape t2;
      const auto t0 = std::chrono::steady_clock::now();
      const BaseMesh m = shape.extract(t2, 64, 0.1);
      t2.backward(sum(m.vertices));
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      std::printf("extract+backward, %s path: %.1f ms, tape %.1f MB\n", sparse ? "sparse" : "dense", ms,
                  double(t2.arena().bytes_reserved()) / 1e6);
    }
  }
}

// image_test.cpp: behaviour of the encoder, the appearance fields and the renderer (their
// gradients are checked by `pony gradcheck`, cases image/*).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "autodiff/ops.h"
#include "core/config/run_config.h"
#include "core/model/appearance.h"
#include "core/model/encoder.h"
#include "core/model/renderer.h"
#include "core/model/viewpoint.h"
#include "nn/conv.h"
#include "render/test_meshes.h"
#include "tests/common/mirror_width.h"

using namespace pony;
using pony::test::mirror_width;

namespace {

constexpr double kPi = 3.14159265358979323846;

FrameBatch random_batch(int B, int T, int S, bool feat, Rng& rng) {
  FrameBatch b;
  b.B = B, b.T = T, b.H = S, b.W = S;
  const int64_t N = int64_t(B) * T;
  b.rgb = Tensor::uniform(Shape{N, S, S, 3}, rng, 0, 1);
  b.mask = Tensor::uniform(Shape{N, S, S}, rng, 0, 1);
  if (feat) b.feat = Tensor::uniform(Shape{N, S, S, 16}, rng, 0, 1);
  return b;
}

config::EncoderConfig tiny_encoder() {
  config::EncoderConfig c;
  c.kind = "auto";
  c.feature_dim = 32, c.token_dim = 16, c.token_grid = 8, c.conv_width = 8;
  return c;
}

// w2c [N,4,4] of a camera at distance d looking at the origin, the object turned by yaw (radians).
Tensor look_w2c(int N, double d, double yaw = 0) {
  Tensor w(Shape{N, 4, 4});
  const double c = std::cos(yaw), s = std::sin(yaw);
  for (int n = 0; n < N; ++n) {
    real* m = w.data() + n * 16;
    const double R[9] = {c, 0, s, 0, 1, 0, -s, 0, c};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) m[i * 4 + j] = real(R[i * 3 + j]);
    m[11] = real(-d);
    m[15] = 1;
  }
  return w;
}

AppearanceOptions small_appearance(int64_t F) {
  AppearanceOptions o;
  o.texture = {32, 3, 6, true};
  o.feature_field = {32, 3, 6, false};
  o.light_layers = 2;
  o.feature_dim = F;
  return o;
}

config::RenderConfig render_config(int S) {
  config::RenderConfig c;
  c.image_size = S;
  return c;
}

// Posed = base for every view ([N,V,3]).
Tensor repeat_views(const Tensor& v, int N) {
  const int64_t V = v.shape()[0];
  Tensor out(Shape{N, V, 3});
  for (int n = 0; n < N; ++n) std::copy(v.data(), v.data() + V * 3, out.data() + n * V * 3);
  return out;
}

struct Rendered {
  Tensor mask, rgb, feat;
};

Rendered run_render(const Appearance& app, const Tensor& posed, const Tensor& base, const std::vector<int32_t>& faces,
                    const Tensor& w2c, const Tensor& feat_out, const config::RenderConfig& cfg,
                    const Tensor* light = nullptr) {
  Tape t;
  RenderExtras extras;
  if (light) extras.light = t.constant(*light);
  const BaseMesh mesh{t.constant(base), faces};
  const RenderOutput r = render(t, app, t.constant(posed), mesh, t.constant(w2c), t.constant(feat_out), cfg, {}, extras);
  return {r.mask.value(), r.rgb.value(), r.feat.value()};
}

int64_t count_under(ParamStore& s, const std::string& prefix) {
  int64_t n = 0;
  for (Param* p : s.under(prefix)) n += p->numel();
  return n;
}

}  // namespace

// ---- encoder ----

TEST(Encoder, ConvKindShapes) {
  Rng rng(1);
  ParamStore store;
  Encoder enc(store, tiny_encoder(), 32, /*dino_tokens=*/false, rng);
  store.finalize();
  EXPECT_EQ(enc.kind(), "conv");
  const FrameBatch b = random_batch(1, 3, 32, true, rng);
  Tape t;
  const EncoderOutput o = encode(t, enc, b);
  EXPECT_EQ(o.tokens.shape(), Shape({3, 8, 8, 16}));
  EXPECT_EQ(o.feat_out.shape(), Shape({3, 32}));
  EXPECT_EQ(o.feat_key.shape(), Shape({3, 32}));
  EXPECT_EQ(o.pose_raw.shape(), Shape({3, 19}));
  // The frames differ, so do their features; every value is finite.
  const Tensor f = o.feat_out.value();
  double diff = 0;
  for (int i = 0; i < 32; ++i) diff += std::abs(double(f[i]) - double(f[32 + i]));
  EXPECT_GT(diff, 1e-4);
  for (int64_t i = 0; i < f.numel(); ++i) EXPECT_TRUE(std::isfinite(double(f[i])));
  // The feat16 maps are an input: changing them changes the output.
  FrameBatch b2 = b;
  for (int64_t i = 0; i < b2.feat.numel(); ++i) b2.feat[i] = 1 - b2.feat[i];
  Tape t2;
  const Tensor f2 = encode(t2, enc, b2).feat_out.value();
  double d2 = 0;
  for (int64_t i = 0; i < f.numel(); ++i) d2 += std::abs(double(f[i]) - double(f2[i]));
  EXPECT_GT(d2, 1e-4);
}

TEST(Encoder, ConvKindAtTheCpuPreset) {
  const config::RunConfig c = config::preset_config("cpu");
  Rng rng(2);
  ParamStore store;
  Encoder enc(store, c.encoder, c.render.image_size, false, rng);
  store.finalize();
  const FrameBatch b = random_batch(1, 1, c.render.image_size, true, rng);
  Tape t;
  const EncoderOutput o = encode(t, enc, b);
  EXPECT_EQ(o.tokens.shape(), Shape({1, 16, 16, 64}));
  EXPECT_EQ(o.feat_key.shape(), Shape({1, 128}));
  EXPECT_EQ(o.pose_raw.shape(), Shape({1, 19}));
}

TEST(Encoder, DinoKindShapesAndTokenLayout) {
  config::EncoderConfig c = tiny_encoder();
  Rng rng(3);
  ParamStore store;
  Encoder enc(store, c, 32, /*dino_tokens=*/true, rng);
  store.finalize();
  EXPECT_EQ(enc.kind(), "dino");
  FrameBatch b = random_batch(2, 1, 32, false, rng);
  b.tokens = Tensor::randn(Shape{2, 8, 8, 32}, rng);
  Tape t;
  const EncoderOutput o = encode(t, enc, b);
  EXPECT_EQ(o.feat_out.shape(), Shape({2, 32}));
  EXPECT_EQ(o.feat_key.shape(), Shape({2, 32}));
  EXPECT_EQ(o.pose_raw.shape(), Shape({2, 19}));
  ASSERT_EQ(o.tokens.shape(), Shape({2, 8, 8, 16}));
  // The token map is the patch_key half (channels 16..31).
  const Tensor k = o.tokens.value();
  for (int64_t p = 0; p < 2 * 64; ++p)
    for (int ch = 0; ch < 16; ++ch) ASSERT_EQ(k[p * 16 + ch], b.tokens[p * 32 + 16 + ch]);
  // feat_out reads only patch_out, feat_key only patch_key.
  FrameBatch b2 = b;
  for (int64_t p = 0; p < 2 * 64; ++p)
    for (int ch = 16; ch < 32; ++ch) b2.tokens[p * 32 + ch] += 1;
  Tape t2;
  const EncoderOutput o2 = encode(t2, enc, b2);
  const Tensor fo = o.feat_out.value(), fo2 = o2.feat_out.value(), fk = o.feat_key.value(), fk2 = o2.feat_key.value();
  double dout = 0, dkey = 0;
  for (int64_t i = 0; i < fo.numel(); ++i) dout += std::abs(fo[i] - fo2[i]), dkey += std::abs(fk[i] - fk2[i]);
  EXPECT_EQ(dout, 0);
  EXPECT_GT(dkey, 1e-4);
}

TEST(Encoder, MirrorWidthReversesColumns) {
  // [1,2,3] (no channel axis) and [1,1,3,2]: column w takes column W-1-w, channels kept together.
  const Tensor a(Shape{1, 2, 3}, {1, 2, 3, 4, 5, 6});
  const Tensor ma = mirror_width(a);
  const real ea[6] = {3, 2, 1, 6, 5, 4};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(ma[i], ea[i]) << i;
  const Tensor b(Shape{1, 1, 3, 2}, {1, 2, 3, 4, 5, 6});
  const Tensor mb = mirror_width(b);
  const real eb[6] = {5, 6, 3, 4, 1, 2};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(mb[i], eb[i]) << i;
  EXPECT_THROW(mirror_width(Tensor(Shape{4, 4})), pony::Error);
}

TEST(Encoder, MirrorEquivariantPoseGivesTheMirroredImageTheMirroredPose) {
  for (const bool dino : {false, true}) {
    SCOPED_TRACE(dino ? "dino" : "conv");
    Rng rng(5);
    ParamStore store;
    Encoder enc(store, tiny_encoder(), 32, dino, rng, /*mirror_pose=*/true);
    store.finalize();
    FrameBatch b = random_batch(1, 2, 32, !dino, rng);
    if (dino) b.tokens = Tensor::randn(Shape{2, 8, 8, 32}, rng);
    FrameBatch f = b;
    f.rgb = mirror_width(b.rgb);
    if (!dino) f.feat = mirror_width(b.feat);
    if (dino) f.tokens = mirror_width(b.tokens);
    Tape t;
    const Tensor p = encode(t, enc, b).pose_raw.value();
    const Tensor q = mirror_pose_raw(encode(t, enc, f).pose_raw).value();
    // Exact: the two halves are the same sums taken in the other order.
    for (int64_t i = 0; i < p.numel(); ++i) ASSERT_EQ(p[i], q[i]) << i;
    // Not trivially so: the image and its mirror get different poses.
    const Tensor pf = encode(t, enc, f).pose_raw.value();
    double d = 0;
    for (int64_t i = 0; i < p.numel(); ++i) d += std::abs(double(p[i]) - double(pf[i]));
    EXPECT_GT(d, 1e-4);
  }
}

TEST(Encoder, HeadAtGrid32IsEncoder32) {
  // Same seed, same registration order: the generalised head must be nn's Encoder32 exactly.
  Rng r1(7), r2(7);
  ParamStore s1, s2;
  TokenHead head(s1.scope("h"), 12, 5, 8, 32, r1);
  Encoder32 ref(s2.scope("h"), 12, 5, 8, r2);
  s1.finalize(), s2.finalize();
  ASSERT_EQ(s1.size(), s2.size());
  auto it2 = s2.begin();
  for (auto it1 = s1.begin(); it1 != s1.end(); ++it1, ++it2) EXPECT_EQ(it1->name(), it2->name());
  Rng rx(8);
  const Tensor x = Tensor::randn(Shape{2, 12, 32, 32}, rx);
  Tape t;
  const Tensor a = head.forward(t, t.constant(x)).value(), b = ref.forward(t, t.constant(x)).value();
  ASSERT_EQ(a.shape(), b.shape());
  for (int64_t i = 0; i < a.numel(); ++i) EXPECT_EQ(a[i], b[i]);
}

TEST(Encoder, BadKindsAndInputsThrow) {
  Rng rng(4);
  EXPECT_THROW(resolve_encoder_kind("vit", false), Error);
  EXPECT_EQ(resolve_encoder_kind("auto", true), "dino");
  EXPECT_EQ(resolve_encoder_kind("auto", false), "conv");
  EXPECT_EQ(resolve_encoder_kind("conv", true), "conv");
  {
    ParamStore s;
    config::EncoderConfig c = tiny_encoder();
    c.kind = "resnet";
    EXPECT_THROW(Encoder(s, c, 32, false, rng), Error);
  }
  {
    ParamStore s;  // 48 / 8 = 6 is not a power of two
    EXPECT_THROW(Encoder(s, tiny_encoder(), 48, false, rng), Error);
  }
  {
    ParamStore s;
    config::EncoderConfig c = tiny_encoder();
    c.token_grid = 12;
    EXPECT_THROW(Encoder(s, c, 32, true, rng), Error);
  }
  ParamStore s;
  config::EncoderConfig c = tiny_encoder();
  c.kind = "dino";
  Encoder dino(s, c, 32, false, rng);
  s.finalize();
  Tape t;
  const FrameBatch b = random_batch(1, 1, 32, true, rng);
  EXPECT_THROW(encode(t, dino, b), Error);  // no tokens
  ParamStore s2;
  Encoder conv(s2, tiny_encoder(), 32, false, rng);
  s2.finalize();
  EXPECT_THROW(encode(t, conv, random_batch(1, 1, 32, false, rng)), Error);  // no feat16
  EXPECT_THROW(encode(t, conv, random_batch(1, 1, 16, true, rng)), Error);   // wrong size
}

// ---- appearance ----

TEST(Appearance, LightLayout) {
  Rng rng(5);
  ParamStore store;
  Appearance app(store, small_appearance(8), rng);
  store.finalize();
  Tape t;
  // Large features saturate the sigmoids: the ranges must still hold.
  const Tensor feat = Tensor::randn(Shape{64, 8}, rng, 30);
  const Tensor L = app.light(t, t.constant(feat)).value();
  ASSERT_EQ(L.shape(), Shape({64, 5}));
  for (int n = 0; n < 64; ++n) {
    const real* l = L.data() + n * 5;
    EXPECT_NEAR(l[0] * l[0] + l[1] * l[1] + l[2] * l[2], 1, 1e-5);
    ASSERT_GT(l[1], 0);
    // Before normalising y was 0.5, x and z in [-1, 1].
    const double scale = 0.5 / l[1];
    EXPECT_LE(std::abs(l[0] * scale), 1 + 1e-5);
    EXPECT_LE(std::abs(l[2] * scale), 1 + 1e-5);
    EXPECT_GE(l[3], 0);
    EXPECT_LE(l[3], 1);
    EXPECT_GE(l[4], 0.5);
    EXPECT_LE(l[4], 1);
  }
  // Zero weights: o = 0.5 everywhere -> direction (0, 1, 0), ka 0.5, kd 0.75.
  for (Param* p : store.under("light")) p->assign(Tensor(p->shape()));
  Tape t2;
  const Tensor L0 = app.light(t2, t2.constant(feat)).value();
  const double expect[5] = {0, 1, 0, 0.5, 0.75};
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(L0[k], expect[k], 1e-6) << k;
}

TEST(Appearance, FieldsAreSigmoidAndTextureIsSymmetric) {
  Rng rng(6);
  ParamStore store;
  Appearance app(store, small_appearance(8), rng);
  store.finalize();
  Tape t;
  Tensor pts = Tensor::randn(Shape{10, 3}, rng);
  Tensor mirrored = pts;
  for (int i = 0; i < 10; ++i) mirrored[i * 3] = -mirrored[i * 3];
  const Tensor f = Tensor::randn(Shape{10, 8}, rng);
  const Tensor a = app.albedo(t, t.constant(pts), t.constant(f)).value();
  const Tensor am = app.albedo(t, t.constant(mirrored), t.constant(f)).value();
  const Tensor psi = app.features(t, t.constant(pts)).value(), psim = app.features(t, t.constant(mirrored)).value();
  ASSERT_EQ(a.shape(), Shape({10, 3}));
  ASSERT_EQ(psi.shape(), Shape({10, 16}));
  double asym = 0;
  for (int64_t i = 0; i < a.numel(); ++i) {
    EXPECT_GT(a[i], 0);
    EXPECT_LT(a[i], 1);
    EXPECT_EQ(a[i], am[i]);  // symmetric texture
  }
  for (int64_t i = 0; i < psi.numel(); ++i) {
    EXPECT_GT(psi[i], 0);
    EXPECT_LT(psi[i], 1);
    asym += std::abs(psi[i] - psim[i]);
  }
  EXPECT_GT(asym, 1e-3);  // the feature field is not symmetric (it must tell left from right)
  // Shape mismatches are errors.
  EXPECT_THROW(app.albedo(t, t.constant(pts), t.constant(Tensor(Shape{9, 8}))), Error);
  EXPECT_THROW(app.light(t, t.constant(Tensor(Shape{2, 7}))), Error);
}

// ---- renderer ----

class RendererTest : public ::testing::Test {
 protected:
  void SetUp() override {
    sphere = make_icosphere(3, 1.0);
    Rng rng(11);
    app = std::make_unique<Appearance>(store, small_appearance(8), rng);
    store.finalize();
    feat_out = Tensor::randn(Shape{2, 8}, rng);
  }
  TriMesh sphere;
  ParamStore store;
  std::unique_ptr<Appearance> app;
  Tensor feat_out;
};

TEST_F(RendererTest, SphereCoversTheExpectedDisc) {
  const int S = 64;
  const double d = 10;
  const Rendered r = run_render(*app, repeat_views(sphere.vertices, 2), sphere.vertices, sphere.faces, look_w2c(2, d),
                                feat_out, render_config(S));
  ASSERT_EQ(r.mask.shape(), Shape({2, S, S}));
  ASSERT_EQ(r.rgb.shape(), Shape({2, S, S, 3}));
  ASSERT_EQ(r.feat.shape(), Shape({2, S, S, 16}));
  // A unit sphere at distance d subtends tan(asin(1/d)); NDC radius f * that, f = 1 / tan(12.5 deg).
  const double f = 1 / std::tan(12.5 * kPi / 180);
  const double radius_px = f * std::tan(std::asin(1 / d)) * S / 2;
  int inside = 0, outside = 0;
  double inside_sum = 0;
  for (int n = 0; n < 2; ++n)
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        const double rr = std::hypot(x + 0.5 - S / 2.0, y + 0.5 - S / 2.0);
        const int64_t p = (int64_t(n) * S + y) * S + x;
        if (rr < radius_px - 1.5) {
          ++inside;
          // SoftRas alpha inside: 1 - prod(1 - sigmoid(d^2 / sigma)); a pixel centre on an inner
          // edge gets 0.5 from each of its two faces, so 0.75 is the lower bound.
          EXPECT_GT(r.mask[p], 0.75) << n << " " << x << "," << y;
          inside_sum += r.mask[p];
          double sum = 0;
          for (int c = 0; c < 3; ++c) sum += r.rgb[p * 3 + c];
          EXPECT_GT(sum, 0);
        } else if (rr > radius_px + 1.5) {
          ++outside;
          EXPECT_LT(r.mask[p], 0.01) << n << " " << x << "," << y;
          for (int c = 0; c < 3; ++c) ASSERT_EQ(r.rgb[p * 3 + c], 0);
          for (int c = 0; c < 16; ++c) ASSERT_EQ(r.feat[p * 16 + c], 0);
        }
      }
  EXPECT_GT(inside, 2 * 500);
  EXPECT_GT(inside_sum / inside, 0.97);
  EXPECT_GT(outside, 2 * 2500);
}

TEST_F(RendererTest, ConstantAlbedoAndAmbientLightGiveAFlatImage) {
  // Zeroing the texture's output layer makes every albedo sigmoid(0) = 0.5.
  const int L = static_cast<int>(store.under("texture.mlp").size());
  Param& last = *store.under("texture.mlp")[size_t(L - 1)];
  last.assign(Tensor(last.shape()));
  Tensor light(Shape{2, 5});
  for (int n = 0; n < 2; ++n) {
    const real l[5] = {0.6f, 0.8f, 0, 0.7f, 0};  // ka 0.7, kd 0
    std::copy(l, l + 5, light.data() + n * 5);
  }
  const int S = 32;
  const Rendered r = run_render(*app, repeat_views(sphere.vertices, 2), sphere.vertices, sphere.faces, look_w2c(2, 5),
                                feat_out, render_config(S), &light);
  int covered = 0;
  for (int64_t p = 0; p < 2 * S * S; ++p) {
    const bool any = r.rgb[p * 3] != 0 || r.rgb[p * 3 + 1] != 0 || r.rgb[p * 3 + 2] != 0;
    if (!any) continue;
    ++covered;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(r.rgb[p * 3 + c], 0.35, 1e-6);
  }
  EXPECT_GT(covered, 2 * 300);
}

TEST_F(RendererTest, FeaturesFollowTheCanonicalPosition) {
  // Move the posed mesh rigidly (turn 40 deg about y, shift) and the camera with it: every pixel
  // sees the same base point, so the features (and, camera-relative, the shading) are unchanged.
  const int S = 48;
  const TriMesh m = make_torus(24, 12, 1.0, 0.4, 0.2);
  const int64_t V = m.vertices.shape()[0];
  const double a = 40 * kPi / 180, ca = std::cos(a), sa = std::sin(a), shift[3] = {0.5, -0.3, 0.2};
  Tensor moved(Shape{1, V, 3});
  for (int64_t v = 0; v < V; ++v) {
    const real* p = m.vertices.data() + v * 3;
    moved[v * 3 + 0] = real(ca * p[0] + sa * p[2] + shift[0]);
    moved[v * 3 + 1] = real(p[1] + shift[1]);
    moved[v * 3 + 2] = real(-sa * p[0] + ca * p[2] + shift[2]);
  }
  // w2c_moved = w2c * inverse(rigid): rigid^-1 = [R^T, -R^T shift].
  const Tensor w = look_w2c(1, 6, 0.3);
  double inv[4][4] = {{ca, 0, -sa, 0}, {0, 1, 0, 0}, {sa, 0, ca, 0}, {0, 0, 0, 1}};
  for (int i = 0; i < 3; ++i) inv[i][3] = -(inv[i][0] * shift[0] + inv[i][1] * shift[1] + inv[i][2] * shift[2]);
  Tensor w_moved(Shape{1, 4, 4});
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += double(w[i * 4 + k]) * inv[k][j];
      w_moved[i * 4 + j] = real(s);
    }
  const Tensor fo = feat_out.reshaped(Shape{2, 8});
  Tensor fo1(Shape{1, 8}, std::span<const real>(fo.data(), 8));
  const config::RenderConfig cfg = render_config(S);
  const Rendered r0 = run_render(*app, repeat_views(m.vertices, 1), m.vertices, m.faces, w, fo1, cfg);
  const Rendered r1 = run_render(*app, moved, m.vertices, m.faces, w_moved, fo1, cfg);
  // Control: the same scene but the fields queried at the moved (posed) positions.
  const Rendered r2 = run_render(*app, moved, moved.reshaped(Shape{V, 3}), m.faces, w_moved, fo1, cfg);
  double max_diff = 0, control_diff = 0, max_rgb_diff = 0;
  int covered = 0;
  for (int64_t p = 0; p < int64_t(S) * S; ++p) {
    const bool c0 = r0.feat[p * 16] != 0, c1 = r1.feat[p * 16] != 0;
    if (c0 != c1) continue;  // rounding may flip a pixel on an edge
    if (!c0) continue;
    ++covered;
    for (int c = 0; c < 16; ++c) {
      max_diff = std::max(max_diff, double(std::abs(r0.feat[p * 16 + c] - r1.feat[p * 16 + c])));
      control_diff = std::max(control_diff, double(std::abs(r0.feat[p * 16 + c] - r2.feat[p * 16 + c])));
    }
    for (int c = 0; c < 3; ++c)
      max_rgb_diff = std::max(max_rgb_diff, double(std::abs(r0.rgb[p * 3 + c] - r1.rgb[p * 3 + c])));
  }
  EXPECT_GT(covered, 300);
  EXPECT_LT(max_diff, 1e-4);
  EXPECT_LT(max_rgb_diff, 1e-4);
  EXPECT_GT(control_diff, 1e-2);
}

TEST_F(RendererTest, SupersamplingAgreesInsideAndStaysBlackOutside) {
  const int S = 32;
  config::RenderConfig c1 = render_config(S), c2 = render_config(S);
  c2.spp = 2;
  const Tensor posed = repeat_views(sphere.vertices, 2);
  const Rendered a = run_render(*app, posed, sphere.vertices, sphere.faces, look_w2c(2, 5), feat_out, c1);
  const Rendered b = run_render(*app, posed, sphere.vertices, sphere.faces, look_w2c(2, 5), feat_out, c2);
  ASSERT_EQ(b.rgb.shape(), a.rgb.shape());
  ASSERT_EQ(b.feat.shape(), a.feat.shape());
  const double f = 1 / std::tan(12.5 * kPi / 180), radius_px = f * std::tan(std::asin(1 / 5.0)) * S / 2;
  double edge_partial = 0;
  for (int n = 0; n < 2; ++n)
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        const double rr = std::hypot(x + 0.5 - S / 2.0, y + 0.5 - S / 2.0);
        const int64_t p = (int64_t(n) * S + y) * S + x;
        if (rr < radius_px - 2)
          for (int c = 0; c < 16; ++c) EXPECT_NEAR(a.feat[p * 16 + c], b.feat[p * 16 + c], 0.03);
        if (rr > radius_px + 1.5)
          for (int c = 0; c < 3; ++c) EXPECT_EQ(b.rgb[p * 3 + c], 0);
        // On the rim some pixels are partly covered: a fraction of the inside value.
        if (std::abs(rr - radius_px) < 0.5 && b.feat[p * 16] > 0 && a.feat[p * 16] > 0)
          edge_partial = std::max(edge_partial, double(std::abs(a.feat[p * 16] - b.feat[p * 16])));
      }
  EXPECT_GT(edge_partial, 0.05);
}

TEST_F(RendererTest, EmptyViewAndBadConfigs) {
  const int S = 16;
  // The camera looks away from the mesh: all black, no error.
  const Rendered r = run_render(*app, repeat_views(sphere.vertices, 2), sphere.vertices, sphere.faces,
                                look_w2c(2, -10), feat_out, render_config(S));
  for (int64_t i = 0; i < r.rgb.numel(); ++i) ASSERT_EQ(r.rgb[i], 0);
  for (int64_t i = 0; i < r.mask.numel(); ++i) ASSERT_EQ(r.mask[i], 0);
  config::RenderConfig bad = render_config(S);
  bad.mask = "antialias";
  try {
    run_render(*app, repeat_views(sphere.vertices, 2), sphere.vertices, sphere.faces, look_w2c(2, 5), feat_out, bad);
    ADD_FAILURE() << "antialias did not throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("antialias"), std::string::npos);
  }
  bad.mask = "blurry";
  EXPECT_THROW(
      run_render(*app, repeat_views(sphere.vertices, 2), sphere.vertices, sphere.faces, look_w2c(2, 5), feat_out, bad),
      Error);
  // Shape errors: base mesh with another vertex count, w2c of the wrong batch, bad face index.
  Tensor small(Shape{5, 3});
  EXPECT_THROW(run_render(*app, repeat_views(sphere.vertices, 2), small, sphere.faces, look_w2c(2, 5), feat_out,
                          render_config(S)),
               Error);
  EXPECT_THROW(run_render(*app, repeat_views(sphere.vertices, 2), sphere.vertices, sphere.faces, look_w2c(3, 5),
                          feat_out, render_config(S)),
               Error);
  std::vector<int32_t> faces = sphere.faces;
  faces[4] = 100000;
  EXPECT_THROW(run_render(*app, repeat_views(sphere.vertices, 2), sphere.vertices, faces, look_w2c(2, 5), feat_out,
                          render_config(S)),
               Error);
}

TEST_F(RendererTest, VisImages) {
  const int S = 32;
  const RenderVis v = render_vis(*app, repeat_views(sphere.vertices, 2), sphere.vertices, sphere.faces,
                                 look_w2c(2, 5), feat_out, render_config(S));
  EXPECT_EQ(v.frames, 2);
  EXPECT_EQ(v.size, S);
  for (const auto* img : {&v.rgb, &v.mask, &v.feat, &v.side}) ASSERT_EQ(img->size(), size_t(2 * S * S * 3));
  // The centre is covered in every image; a corner is background.
  const size_t centre = size_t((S / 2 * S + S / 2) * 3), corner = 0;
  for (const auto* img : {&v.rgb, &v.mask, &v.feat, &v.side}) {
    EXPECT_GT(int((*img)[centre]) + (*img)[centre + 1] + (*img)[centre + 2], 0);
    EXPECT_EQ(int((*img)[corner]), 0);
  }
  EXPECT_GT(int(v.mask[centre]), 190);  // soft alpha, >= 0.75 inside
  // The side view of a sphere is a disc of the same size.
  int side = 0, front = 0;
  for (int64_t p = 0; p < S * S; ++p) side += v.side[size_t(p * 3)] > 0, front += v.mask[size_t(p * 3)] > 127;
  EXPECT_NEAR(side, front, 0.1 * front);
}

TEST_F(RendererTest, SideViewTurnsAboutTheCentroid) {
  // A point on the +x side of an object centred at c, seen from the side, lands at the object's centre line.
  Tensor posed(Shape{1, 2, 3}, {1, 0, 0, -1, 0, 0});
  const Tensor w = look_w2c(1, 10);
  const Tensor s = side_view_w2c(posed, w, 90);
  // Camera-space x of vertex 0 is 0 after a 90-degree turn (it moved onto the view axis).
  const double cx = s[0] * 1 + s[1] * 0 + s[2] * 0 + s[3];
  const double cz = s[8] * 1 + s[9] * 0 + s[10] * 0 + s[11];
  EXPECT_NEAR(cx, 0, 1e-6);
  EXPECT_NEAR(std::abs(cz + 10), 1, 1e-6);
}

// ---- sizes ----

TEST(ImageParameterCounts, PaperAndCpuPresets) {
  for (const std::string preset : {"paper", "cpu"}) {
    const config::RunConfig c = config::preset_config(preset);
    Rng rng(0);
    ParamStore store;
    Appearance app(store, appearance_options(c), rng);
    const bool dino = preset == "paper";
    Encoder enc(store, c.encoder, c.render.image_size, dino, rng);
    store.finalize();
    const int64_t tex = count_under(store, "texture"), psi = count_under(store, "feature_field"),
                  light = count_under(store, "light"), fo = count_under(store, "encoder.feat_out"),
                  fk = count_under(store, "encoder.feat_key"), pose = count_under(store, "encoder.pose"),
                  stem = count_under(store, "encoder.stem");
    std::printf("[%s] texture %lld, feature_field %lld, light %lld, encoder feat_out %lld feat_key %lld pose %lld "
                "stem %lld, total %lld\n",
                preset.c_str(), (long long)tex, (long long)psi, (long long)light, (long long)fo, (long long)fk,
                (long long)pose, (long long)stem, (long long)store.numel());
    if (preset == "paper") {  // REFERENCE.md section 14
      EXPECT_NEAR(double(tex), 0.54e6, 0.02e6);
      EXPECT_NEAR(double(psi), 0.28e6, 0.02e6);
      EXPECT_NEAR(double(light), 0.26e6, 0.02e6);
      EXPECT_NEAR(double(fo), 4.7e6, 0.1e6);
      EXPECT_NEAR(double(fk), 4.7e6, 0.1e6);
      EXPECT_NEAR(double(pose), 3.7e6, 0.1e6);
      EXPECT_EQ(stem, 0);
    } else {
      EXPECT_GT(stem, 0);
      EXPECT_LT(store.numel(), 3e6);
    }
  }
}

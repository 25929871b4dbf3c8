// vit_test.cpp: nn/vit.h and nn/vit_weights.h. The bicubic resampling against PyTorch's
// F.interpolate examples and exact properties (rows sum to 1 so constants are kept, a ramp follows
// Keys' first moment for A = -0.75, mirror symmetry, grid samples hit, scale 1 is the identity),
// the 2-block ViT-S/8-shaped forward against timm (tests/fixtures/make_vit_fixtures.py; the weights
// come from the generator in vit_fixture_weights.h, checked bit for bit against the script's),
// DINO ViT-S/8's names and parameter count, the floor-to-patch cropping, and the weight loader's
// errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "autodiff/ops_shape.h"
#include "nn/vit_weights.h"
#include "../nn/error_of.h"
#include "tests/common/temp_dir.h"
#include "vit_fixture_weights.h"

namespace pony {
namespace {

using test::error_of;
using test::TempDir;

// The generated fixture weights, written once per test process (about 16 MB, removed at exit).
const std::string& weights_file() {
  static const TempDir dir;
  static const std::string path = [] {
    const std::string p = dir.file("vit_s8_2block.safetensors");
    test::write_vit_fixture_weights(p);
    return p;
  }();
  return path;
}
const std::string kExpected = std::string(PONY_VIT_FIXTURES) + "/vit_s8_2block_expected.safetensors";

// max |a - b| / max |b|: relative to the reference's scale, so near-zero entries do not dominate.
double rel_error(std::span<const real> a, std::span<const real> b) {
  EXPECT_EQ(a.size(), b.size());
  double num = 0, den = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    num = std::max(num, std::abs(double(a[i]) - double(b[i])));
    den = std::max(den, std::abs(double(b[i])));
  }
  return den > 0 ? num / den : num;
}

// [1, C, H, W] (PyTorch) -> [H, W, C].
Tensor to_channel_last(const Tensor& t) {
  const int64_t C = t.shape()[1], H = t.shape()[2], W = t.shape()[3];
  Tensor out(Shape{H, W, C});
  for (int64_t c = 0; c < C; ++c)
    for (int64_t y = 0; y < H; ++y)
      for (int64_t x = 0; x < W; ++x) out[(y * W + x) * C + c] = t[(c * H + y) * W + x];
  return out;
}

// ---- bicubic ----

TEST(Bicubic, MatchesPyTorchScaleFactorSizeAndDinoExamples) {
  const SafeTensors ref = SafeTensors::load(kExpected);
  struct Case {
    const char* name;
    int64_t oh, ow;
    double sh, sw;
  };
  const double dino = 32.1 / 28, dino8 = 8.1 / 28;
  const Case cases[] = {{"scale", 6, 4, 1.37, 0.61},
                        {"size", 9, 4, 0, 0},
                        {"dino", 32, 32, dino, dino},
                        {"dino8", 8, 8, dino8, dino8}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const Tensor in = to_channel_last(ref.tensor(std::string("bicubic.") + c.name + ".input"));
    const Tensor want = to_channel_last(ref.tensor(std::string("bicubic.") + c.name + ".output"));
    ASSERT_EQ(want.shape()[0], c.oh);
    ASSERT_EQ(want.shape()[1], c.ow);
    if (c.sh > 0) {
      EXPECT_EQ(bicubic_output_size(in.shape()[0], c.sh), c.oh);
      EXPECT_EQ(bicubic_output_size(in.shape()[1], c.sw), c.ow);
    }
    const Tensor got = resize_bicubic(in, c.oh, c.ow, c.sh, c.sw);
    ASSERT_EQ(got.shape(), want.shape());
    EXPECT_LE(rel_error(got.values(), want.values()), 1e-6);
    // The tape version (two matmuls) gives the same values.
    Tape tape;
    const Var v = resize_bicubic(tape.constant(in), c.oh, c.ow, c.sh, c.sw);
    EXPECT_LE(rel_error(v.value().values(), want.values()), 1e-6);
  }
}

TEST(Bicubic, DinoScaleFactorIsNotTheSizeMapping) {
  // The quirk matters: 28 -> 32 with scale 32.1/28 differs from size=32.
  const std::vector<double> q = bicubic_weights(28, 32, 32.1 / 28), s = bicubic_weights(28, 32);
  double diff = 0;
  for (size_t i = 0; i < q.size(); ++i) diff = std::max(diff, std::abs(q[i] - s[i]));
  EXPECT_GT(diff, 1e-3);
}

TEST(Bicubic, RowsSumToOneSoConstantsAreKept) {
  const int64_t sizes[][2] = {{28, 32}, {28, 8}, {5, 9}, {7, 4}, {1, 3}, {3, 1}};
  for (const auto& s : sizes)
    for (double scale : {0.0, double(s[1]) / double(s[0]) * 1.01}) {
      const std::vector<double> m = bicubic_weights(s[0], s[1], scale);
      for (int64_t o = 0; o < s[1]; ++o) {
        double sum = 0;
        for (int64_t i = 0; i < s[0]; ++i) sum += m[size_t(o * s[0] + i)];
        EXPECT_NEAR(sum, 1.0, 1e-12) << s[0] << " -> " << s[1] << " scale " << scale << " row " << o;
      }
    }
  Tensor c = Tensor::full(Shape{28, 28, 3}, real(0.37));
  const Tensor r = resize_bicubic(c, 32, 32, 32.1 / 28, 32.1 / 28);
  for (int64_t i = 0; i < r.numel(); ++i) ASSERT_NEAR(r[i], 0.37, 1e-6);
}

// Where no tap is clamped, a ramp f(i) = i comes out as src + m1(t), t = src - floor(src), with
// Keys' first moment m1(t) = -(2A + 1) t (1 - t) (1 - 2t): zero only for A = -0.5, so this pins
// PyTorch's A = -0.75 (and the source mapping).
double ramp_value(double src) {
  const double t = src - std::floor(src), a = -0.75;
  return src - (2 * a + 1) * t * (1 - t) * (1 - 2 * t);
}

TEST(Bicubic, LinearRampAwayFromTheBorderFollowsKeysFirstMoment) {
  const int64_t H = 28, W = 20, oh = 32, ow = 13;
  const double sh = 32.1 / 28, sw = 0.0;
  Tensor x(Shape{H, W, 2});
  for (int64_t y = 0; y < H; ++y)
    for (int64_t xx = 0; xx < W; ++xx) {
      x[(y * W + xx) * 2] = real(0.5 * double(y) - 3);
      x[(y * W + xx) * 2 + 1] = real(0.25 * double(xx) + 0.1 * double(y));
    }
  const Tensor r = resize_bicubic(x, oh, ow, sh, sw);
  int checked = 0;
  for (int64_t o = 0; o < oh; ++o)
    for (int64_t q = 0; q < ow; ++q) {
      const double sy = (double(o) + 0.5) / sh - 0.5, sx = (double(q) + 0.5) * double(W) / double(ow) - 0.5;
      if (std::floor(sy) - 1 < 0 || std::floor(sy) + 2 > H - 1 || std::floor(sx) - 1 < 0 || std::floor(sx) + 2 > W - 1)
        continue;
      EXPECT_NEAR(r[(o * ow + q) * 2], 0.5 * ramp_value(sy) - 3, 2e-5);
      EXPECT_NEAR(r[(o * ow + q) * 2 + 1], 0.25 * ramp_value(sx) + 0.1 * ramp_value(sy), 2e-5);
      ++checked;
    }
  EXPECT_GT(checked, 200);
}

TEST(Bicubic, SizeModeIsMirrorSymmetricAndHitsSamplesOnTheGrid) {
  // size= maps o and out-1-o to mirrored sources and the kernel is symmetric (border clamp too),
  // so a ramp 0..n-1 gives out(o) + out(n_out-1-o) = n-1 everywhere.
  for (const int64_t n : {5, 8, 28}) {
    for (const int64_t m : {3, 7, 32}) {
      Tensor ramp(Shape{n, 1, 1});
      for (int64_t i = 0; i < n; ++i) ramp[i] = real(i);
      const Tensor r = resize_bicubic(ramp, m, 1);
      for (int64_t o = 0; o < m; ++o) EXPECT_NEAR(r[o] + r[m - 1 - o], double(n - 1), 1e-5) << n << " -> " << m;
    }
  }
  // 3n -> n maps output o onto source sample 3o + 1 exactly: the kernel interpolates.
  Rng rng(4);
  const Tensor x = Tensor::randn(Shape{12, 9, 2}, rng);
  const Tensor r = resize_bicubic(x, 4, 3);
  for (int64_t o = 0; o < 4; ++o)
    for (int64_t q = 0; q < 3; ++q)
      for (int64_t c = 0; c < 2; ++c) EXPECT_NEAR(r[(o * 3 + q) * 2 + c], x[((3 * o + 1) * 9 + 3 * q + 1) * 2 + c], 1e-6);
}

TEST(Bicubic, SameSizeIsTheIdentity) {
  Rng rng(3);
  const Tensor x = Tensor::randn(Shape{6, 5, 4}, rng);
  const Tensor r = resize_bicubic(x, 6, 5);
  for (int64_t i = 0; i < x.numel(); ++i) ASSERT_EQ(r[i], x[i]);
}

TEST(Bicubic, BadArgumentsAreErrors) {
  EXPECT_NE(error_of([] { bicubic_weights(0, 3); }).find("positive"), std::string::npos);
  EXPECT_NE(error_of([] { bicubic_weights(3, 3, -1.0); }).find("scale factor"), std::string::npos);
  EXPECT_NE(error_of([] { resize_bicubic(Tensor(Shape{3, 3}), 2, 2); }).find("[H, W, C]"), std::string::npos);
}

// ---- the model ----

TEST(ViT, GeneratedWeightsMatchThePythonScriptBitForBit) {
  const SafeTensors ref = SafeTensors::load(kExpected);
  EXPECT_EQ(ref.metadata("weights"), "fnv1a64-splitmix64-v1");
  const SafeTensors st = SafeTensors::load(weights_file());
  // The reference samples are whole tensors except row0, the first row of the [384, 1536] fc2.
  const struct {
    const char* ref;
    const char* name;
  } cases[] = {{"generated.cls_token", "cls_token"},
               {"generated.norm.weight", "norm.weight"},
               {"generated.blocks.1.mlp.fc2.weight.row0", "blocks.1.mlp.fc2.weight"}};
  for (const auto& c : cases) {
    const Tensor want = ref.tensor(c.ref), got = st.tensor(c.name);
    ASSERT_LE(want.numel(), got.numel()) << c.ref;
    for (int64_t i = 0; i < want.numel(); ++i) ASSERT_EQ(got[i], want[i]) << c.ref << " [" << i << "]";
  }
  // The scales keep activations sane: LayerNorm weights in [0.8, 1.2), linears ~ 1/sqrt(fan_in).
  const Tensor nw = st.tensor("blocks.0.norm1.weight"), qkv = st.tensor("blocks.0.attn.qkv.weight");
  for (int64_t i = 0; i < nw.numel(); ++i) ASSERT_TRUE(nw[i] >= 0.8f && nw[i] < 1.2f) << nw[i];
  double s2 = 0;
  for (int64_t i = 0; i < qkv.numel(); ++i) s2 += double(qkv[i]) * qkv[i];
  EXPECT_NEAR(std::sqrt(s2 / double(qkv.numel())) * std::sqrt(384.0), 1.0, 0.01);
}

TEST(ViT, OptionsAreReadFromTheFixture) {
  const ViTOptions o = vit_options_from(SafeTensors::load(weights_file()));
  EXPECT_EQ(o.depth, 2);
  EXPECT_EQ(o.dim, 384);
  EXPECT_EQ(o.heads, 6);
  EXPECT_EQ(o.mlp_hidden, 1536);
  EXPECT_EQ(o.patch, 8);
  EXPECT_EQ(o.in_channels, 3);
  EXPECT_EQ(o.pos_grid, 28);
}

TEST(ViT, ForwardMatchesPyTorch) {
  const auto m = load_pretrained_vit(weights_file());
  const SafeTensors ref = SafeTensors::load(kExpected);
  Tape tape;
  NoGradGuard ng;
  const ViTOutputs out = m->vit.forward(tape, tape.constant(ref.tensor("input")));
  const Tensor tokens = ref.tensor("tokens"), keys = ref.tensor("keys"), cls = ref.tensor("cls");
  ASSERT_EQ(out.tokens.shape(), tokens.shape());
  ASSERT_EQ(out.keys.shape(), keys.shape());
  ASSERT_EQ(out.cls.shape(), cls.shape());
  const double et = rel_error(out.tokens.value().values(), tokens.values());
  const double ek = rel_error(out.keys.value().values(), keys.values());
  const double ec = rel_error(out.cls.value().values(), cls.values());
  EXPECT_LE(et, 1e-5);
  EXPECT_LE(ek, 1e-5);
  EXPECT_LE(ec, 1e-5);
  std::printf("fixture max rel error: tokens %.3g, keys %.3g, cls %.3g\n", et, ek, ec);
}

TEST(ViT, PositionEmbeddingIsResampledWithDinosScaleFactor) {
  // 28x28 -> 8x8 with scale 8.1/28 (the bicubic "dino8" case checks that resampling against
  // PyTorch); the CLS entry is kept.
  const auto m = load_pretrained_vit(weights_file());
  Tape tape;
  const Var pos = m->vit.position_embedding(tape, 8, 8);
  ASSERT_EQ(pos.shape(), (Shape{1, 65, 384}));
  const Tensor full = m->store.get("pos_embed").value_tensor();
  Tensor grid(Shape{28, 28, 384});
  for (int64_t i = 0; i < grid.numel(); ++i) grid[i] = full[384 + i];
  const Tensor want = resize_bicubic(grid, 8, 8, 8.1 / 28, 8.1 / 28);
  for (int64_t c = 0; c < 384; ++c) ASSERT_EQ(pos.data()[c], full[c]);
  EXPECT_LE(rel_error(std::span<const real>(pos.data() + 384, size_t(want.numel())), want.values()), 1e-6);
}

TEST(ViT, FullGridUsesThePositionEmbeddingUnchanged) {
  const auto m = load_pretrained_vit(weights_file());
  Tape tape;
  const Var pos = m->vit.position_embedding(tape, 28, 28);
  const Tensor want = m->store.get("pos_embed").value_tensor();
  ASSERT_EQ(pos.shape(), want.shape());
  for (int64_t i = 0; i < want.numel(); ++i) ASSERT_EQ(pos.data()[i], want[i]);
}

TEST(ViT, ImagesAreCutToWholePatches) {
  // A 70x67 image gives the 8x8 tokens of its top-left 64x64 part, as the stride-8 conv does.
  const auto m = load_pretrained_vit(weights_file());
  Rng rng(5);
  const Tensor big = Tensor::uniform(Shape{1, 3, 70, 67}, rng, 0, 1);
  Tape tape;
  NoGradGuard ng;
  const Var b = tape.constant(big);
  const ViTOutputs o1 = m->vit.forward(tape, b);
  const ViTOutputs o2 = m->vit.forward(tape, slice(slice(b, 2, 0, 64), 3, 0, 64));
  ASSERT_EQ(o1.tokens.shape(), (Shape{1, 8, 8, 384}));
  EXPECT_EQ(rel_error(o1.tokens.value().values(), o2.tokens.value().values()), 0.0);
  EXPECT_EQ(rel_error(o1.keys.value().values(), o2.keys.value().values()), 0.0);
}

TEST(ViT, DefaultIsDinoViTS8WithTimmNames) {
  ParamStore store;
  Rng rng(1);
  const ViT vit(store.scope("encoder"), ViTOptions{}, rng);
  EXPECT_EQ(store.numel(), 21670272);  // dino_vits8
  for (const char* n : {"encoder.cls_token", "encoder.pos_embed", "encoder.patch_embed.proj.weight",
                        "encoder.blocks.11.attn.qkv.bias", "encoder.blocks.0.mlp.fc2.weight", "encoder.norm.bias"})
    EXPECT_TRUE(store.contains(n)) << n;
  EXPECT_EQ(store.get("encoder.pos_embed").shape(), (Shape{1, 785, 384}));
  EXPECT_EQ(store.get("encoder.patch_embed.proj.weight").shape(), (Shape{384, 3, 8, 8}));
  EXPECT_FALSE(store.contains("encoder.blocks.12.norm1.weight"));
}

TEST(ViT, KeysOfAnEarlierBlockDiffer) {
  const SafeTensors st = SafeTensors::load(weights_file());
  ViTOptions o = vit_options_from(st);
  o.key_block = 0;
  ParamStore store;
  Rng rng(0);
  const ViT vit(store.scope(""), o, rng);
  store.finalize();
  load_vit_weights(st, vit, store);
  const auto last = load_pretrained_vit(weights_file());
  Rng r2(9);
  const Tensor img = Tensor::uniform(Shape{1, 3, 16, 24}, r2, 0, 1);
  Tape tape;
  NoGradGuard ng;
  const ViTOutputs a = vit.forward(tape, tape.constant(img)), b = last->vit.forward(tape, tape.constant(img));
  ASSERT_EQ(a.keys.shape(), (Shape{1, 2, 3, 384}));
  EXPECT_EQ(rel_error(a.tokens.value().values(), b.tokens.value().values()), 0.0);
  EXPECT_GT(rel_error(a.keys.value().values(), b.keys.value().values()), 0.1);
}

TEST(ViT, BadInputIsAnError) {
  const auto m = load_pretrained_vit(weights_file());
  Tape tape;
  EXPECT_NE(error_of([&] { m->vit.forward(tape, tape.constant(Tensor(Shape{1, 1, 16, 16}))); }).find("expected [N, 3"),
            std::string::npos);
  EXPECT_NE(error_of([&] { m->vit.forward(tape, tape.constant(Tensor(Shape{1, 3, 7, 16}))); }).find("patch"),
            std::string::npos);
}

// ---- the weight loader ----

// The fixture's tensors (decoded), to be edited and written back.
struct Edit {
  std::vector<std::string> names;
  std::vector<Tensor> tensors;
  explicit Edit(const SafeTensors& st) {
    for (const auto& e : st.entries()) {
      names.push_back(e.name);
      tensors.push_back(st.tensor(e.name));
    }
  }
  std::string write(const TempDir& dir, const std::string& file) const {
    SafeTensorsWriter w;
    for (size_t i = 0; i < names.size(); ++i) w.add(names[i], tensors[i]);
    w.set_metadata("num_heads", "6");
    const std::string path = dir.file(file);
    w.write(path);
    return path;
  }
  size_t index(const std::string& n) const {
    return size_t(std::find(names.begin(), names.end(), n) - names.begin());
  }
};

std::string load_error(const std::string& path, PretrainedViT& m) {
  return error_of([&] { load_vit_weights(SafeTensors::load(path), m.vit, m.store); });
}

TEST(ViTWeights, WrongShapeMissingAndUnknownTensorsNameTheTensorAndFile) {
  TempDir dir;
  const SafeTensors st = SafeTensors::load(weights_file());
  auto m = load_pretrained_vit(weights_file());
  const Tensor before = m->store.get("norm.bias").value_tensor();
  {
    Edit e(st);
    e.tensors[e.index("norm.bias")] = Tensor(Shape{383});
    const std::string path = e.write(dir, "shape.safetensors");
    const std::string msg = load_error(path, *m);
    EXPECT_NE(msg.find("'norm.bias'"), std::string::npos) << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find("[383]"), std::string::npos) << msg;
    EXPECT_NE(msg.find("expected [384]"), std::string::npos) << msg;
  }
  {
    Edit e(st);
    const size_t i = e.index("blocks.1.mlp.fc2.weight");
    e.names.erase(e.names.begin() + long(i));
    e.tensors.erase(e.tensors.begin() + long(i));
    const std::string path = e.write(dir, "missing.safetensors");
    const std::string msg = load_error(path, *m);
    EXPECT_NE(msg.find("missing tensor 'blocks.1.mlp.fc2.weight'"), std::string::npos) << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
  }
  {
    Edit e(st);
    e.names.push_back("head.weight");
    e.tensors.push_back(Tensor(Shape{10, 384}));
    // A wrong tensor that comes first in the file must not change anything either.
    e.tensors[e.index("norm.bias")] = Tensor::full(Shape{384}, real(5));
    const std::string path = e.write(dir, "unknown.safetensors");
    const std::string msg = load_error(path, *m);
    EXPECT_NE(msg.find("unknown tensor 'head.weight'"), std::string::npos) << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
  }
  const Tensor after = m->store.get("norm.bias").value_tensor();
  for (int64_t i = 0; i < before.numel(); ++i) ASSERT_EQ(before[i], after[i]) << "a failed load changed the model";
  {
    // An extra block is an unknown tensor too (the model was built with 2 blocks).
    Edit e(st);
    e.names.push_back("blocks.2.norm1.weight");
    e.tensors.push_back(Tensor(Shape{384}));
    const std::string msg = load_error(e.write(dir, "extra_block.safetensors"), *m);
    EXPECT_NE(msg.find("unknown tensor 'blocks.2.norm1.weight'"), std::string::npos) << msg;
  }
}

TEST(ViTWeights, TruncatedFileIsAnErrorNamingTheFileAndTensor) {
  TempDir dir;
  std::ifstream in(weights_file(), std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), {});
  // Cut into the last tensor in file order, so that it alone runs past the end.
  const SafeTensorEntry last_entry = SafeTensors::load(weights_file()).entries().back();
  const std::string last = last_entry.name;
  const size_t cut = size_t(last_entry.end - last_entry.begin) / 2;
  ASSERT_GT(cut, 100u);
  bytes.resize(bytes.size() - cut);
  const std::string path = dir.file("truncated.safetensors");
  std::ofstream(path, std::ios::binary).write(bytes.data(), long(bytes.size()));
  const std::string msg = error_of([&] { load_pretrained_vit(path); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("tensor '" + last + "'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("data_offsets"), std::string::npos) << msg;
}

TEST(ViTWeights, ShapeInferenceErrorsNameTheTensor) {
  TempDir dir;
  const SafeTensors st = SafeTensors::load(weights_file());
  {
    Edit e(st);
    e.tensors[e.index("pos_embed")] = Tensor(Shape{1, 100, 384});  // 99 is not a square grid
    const std::string path = e.write(dir, "pos.safetensors");
    const std::string msg = error_of([&] { load_pretrained_vit(path); });
    EXPECT_NE(msg.find("'pos_embed'"), std::string::npos) << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
  }
  {
    Edit e(st);
    const size_t i = e.index("patch_embed.proj.weight");
    e.names.erase(e.names.begin() + long(i));
    e.tensors.erase(e.tensors.begin() + long(i));
    const std::string msg = error_of([&] { load_pretrained_vit(e.write(dir, "nopatch.safetensors")); });
    EXPECT_NE(msg.find("missing tensor 'patch_embed.proj.weight'"), std::string::npos) << msg;
  }
}

}  // namespace
}  // namespace pony

// layers_test.cpp: behaviour of the nn layers in the float build: output shapes, PyTorch
// state_dict names, the harmonic layout and the sinusoidal encoding against hand-computed
// values, padding masks (a padded key changes nothing), seeded dropout, and argument errors.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "autodiff/ops.h"
#include "nn/attention.h"
#include "nn/conv.h"
#include "nn/embedding.h"
#include "nn/mlp.h"
#include "nn/transformer.h"

namespace pony {
namespace {

std::vector<std::string> names(const ParamStore& s) {
  std::vector<std::string> v;
  for (const Param& p : s) v.push_back(p.name());
  return v;
}

TEST(Names, TransformerLayersMatchPyTorchStateDict) {
  ParamStore s;
  Rng rng(1);
  TransformerLayerOptions o;
  o.d_model = 8, o.heads = 2, o.dim_feedforward = 16;
  TransformerEncoderLayer enc(s.scope("layers.0"), o, rng);
  TransformerDecoderLayer dec(s.scope("dec"), o, rng);
  const std::vector<std::string> want = {
      "layers.0.self_attn.in_proj_weight", "layers.0.self_attn.in_proj_bias", "layers.0.self_attn.out_proj.weight",
      "layers.0.self_attn.out_proj.bias",  "layers.0.linear1.weight",          "layers.0.linear1.bias",
      "layers.0.linear2.weight",           "layers.0.linear2.bias",            "layers.0.norm1.weight",
      "layers.0.norm1.bias",               "layers.0.norm2.weight",            "layers.0.norm2.bias",
      "dec.self_attn.in_proj_weight",      "dec.self_attn.in_proj_bias",       "dec.self_attn.out_proj.weight",
      "dec.self_attn.out_proj.bias",       "dec.multihead_attn.in_proj_weight", "dec.multihead_attn.in_proj_bias",
      "dec.multihead_attn.out_proj.weight", "dec.multihead_attn.out_proj.bias", "dec.linear1.weight",
      "dec.linear1.bias",                  "dec.linear2.weight",               "dec.linear2.bias",
      "dec.norm1.weight",                  "dec.norm1.bias",                   "dec.norm2.weight",
      "dec.norm2.bias",                    "dec.norm3.weight",                 "dec.norm3.bias"};
  EXPECT_EQ(names(s), want);
  s.finalize();
  EXPECT_EQ(s.get("layers.0.self_attn.in_proj_weight").shape(), (Shape{24, 8}));
  EXPECT_EQ(s.get("layers.0.linear1.weight").shape(), (Shape{16, 8}));
  // PyTorch's init: zero attention biases, unit norms.
  for (real v : s.get("dec.self_attn.in_proj_bias").values()) EXPECT_EQ(v, 0);
  for (real v : s.get("dec.norm3.weight").values()) EXPECT_EQ(v, 1);
}

TEST(Names, MlpCoordMlpEncoder32ViT) {
  ParamStore s;
  Rng rng(2);
  CoordMLPOptions o;
  o.in = 3, o.out = 1, o.num_layers = 5, o.hidden = 16, o.harmonics = 8, o.base_freq = real(0.8078), o.symmetrize = true;
  CoordMLP sdf(s.scope("sdf"), o, rng);
  MLP drop(s.scope("drop"), {4, 2, 4, 8, real(0.1), Activation::kNone}, rng);
  Encoder32 enc(s.scope("enc"), 6, 5, 8, rng);
  ViTBlockOptions v;
  v.dim = 8, v.heads = 2, v.qkv_bias = false;
  ViTBlock blk(s.scope("blocks.3"), v, rng);
  const std::vector<std::string> want = {
      "sdf.in_layer.weight", "sdf.in_layer.bias", "sdf.mlp.network.0.weight", "sdf.mlp.network.2.weight",
      "sdf.mlp.network.4.weight", "sdf.mlp.network.6.weight", "sdf.mlp.network.8.weight",
      // With dropout each middle Linear is followed by a Dropout in the Sequential.
      "drop.network.0.weight", "drop.network.2.weight", "drop.network.5.weight", "drop.network.8.weight",
      "enc.network.0.weight", "enc.network.1.weight", "enc.network.1.bias", "enc.network.3.weight",
      "enc.network.4.weight", "enc.network.4.bias", "enc.network.6.weight", "enc.network.7.weight",
      "enc.network.7.bias", "enc.network.9.weight",
      "blocks.3.norm1.weight", "blocks.3.norm1.bias", "blocks.3.attn.qkv.weight", "blocks.3.attn.proj.weight",
      "blocks.3.attn.proj.bias", "blocks.3.norm2.weight", "blocks.3.norm2.bias", "blocks.3.mlp.fc1.weight",
      "blocks.3.mlp.fc1.bias", "blocks.3.mlp.fc2.weight", "blocks.3.mlp.fc2.bias"};
  EXPECT_EQ(names(s), want);
  s.finalize();
  EXPECT_EQ(s.get("sdf.in_layer.weight").shape(), (Shape{16, 51}));  // 3 + 3*2*8
  EXPECT_EQ(s.get("enc.network.0.weight").shape(), (Shape{8, 6, 4, 4}));
  EXPECT_EQ(s.get("enc.network.9.weight").shape(), (Shape{5, 8, 4, 4}));
  EXPECT_EQ(s.get("blocks.3.mlp.fc1.weight").shape(), (Shape{32, 8}));
}

// Fixtures load a PyTorch state_dict as is: a module on the root scope has its bare names, and
// values assigned by name after finalize() are what the forward reads.
TEST(Names, RootScopeAndAssignedWeights) {
  ParamStore s;
  Rng rng(3);
  MultiheadAttention mha(s.scope(""), {4, 2, true, true, 0}, rng);
  s.finalize();
  EXPECT_EQ(names(s), (std::vector<std::string>{"in_proj_weight", "in_proj_bias", "out_proj.weight", "out_proj.bias"}));
  // Identity value projection, zero out_proj except identity: output = attention-weighted values.
  Tensor w(Shape{12, 4});
  for (int i = 0; i < 4; ++i) w[(8 + i) * 4 + i] = 1;  // v = x; q = k = 0 -> uniform attention
  s.get("in_proj_weight").assign(w);
  Tensor o(Shape{4, 4});
  for (int i = 0; i < 4; ++i) o[i * 4 + i] = 1;
  s.get("out_proj.weight").assign(o);
  Tape t;
  const Tensor x = Tensor::randn(Shape{1, 3, 4}, rng);
  const Tensor y = mha.forward(t, t.constant(x), t.constant(x), t.constant(x)).value();
  for (int j = 0; j < 4; ++j) {
    const double mean = (double(x[j]) + x[4 + j] + x[8 + j]) / 3;
    for (int l = 0; l < 3; ++l) EXPECT_NEAR(y[l * 4 + j], mean, 1e-6);
  }
}

TEST(Init, LinearIsPyTorchUniformAndSeeded) {
  ParamStore a, b;
  Rng ra(5), rb(5);
  Linear la(a.scope("l"), 64, 32, true, ra);
  Linear lb(b.scope("l"), 64, 32, true, rb);
  a.finalize();
  b.finalize();
  const real bound = real(1) / std::sqrt(real(64));
  real lo = 1, hi = -1;
  for (real v : a.get("l.weight").values()) lo = std::min(lo, v), hi = std::max(hi, v);
  EXPECT_GE(lo, -bound);
  EXPECT_LE(hi, bound);
  EXPECT_LT(lo, -0.9 * bound);
  EXPECT_GT(hi, 0.9 * bound);
  EXPECT_EQ(a.get("l.weight").value_tensor().values()[17], b.get("l.weight").value_tensor().values()[17]);
  EXPECT_EQ(a.get("l.bias").value_tensor().values()[3], b.get("l.bias").value_tensor().values()[3]);
}

TEST(Shapes, Modules) {
  ParamStore s;
  Rng rng(3);
  CoordMLPOptions co;
  co.in = 3, co.out = 9, co.num_layers = 3, co.hidden = 16, co.harmonics = 4, co.feat_dim = 5;
  CoordMLP tex(s.scope("tex"), co, rng);
  Encoder32 enc(s.scope("enc"), 6, 7, 8, rng);
  MultiheadAttention mha(s.scope("mha"), {8, 2, true, false, 0}, rng);
  TransformerLayerOptions to;
  to.d_model = 8, to.heads = 2, to.dim_feedforward = 16, to.activation = Activation::kGelu, to.dropout = 0;
  TransformerDecoderLayer dec(s.scope("dec"), to, rng);
  ViTBlockOptions vo;
  vo.dim = 8, vo.heads = 2;
  ViTBlock vit(s.scope("vit"), vo, rng);
  s.finalize();
  Tape t;
  // Features [B, F] broadcast over the points of each batch element [B, N, 3].
  EXPECT_EQ(tex.forward(t, t.constant(Tensor::randn(Shape{2, 7, 3}, rng)), t.constant(Tensor::randn(Shape{2, 5}, rng)))
                .shape(),
            (Shape{2, 7, 9}));
  EXPECT_EQ(enc.forward(t, t.constant(Tensor::randn(Shape{3, 6, 32, 32}, rng))).shape(), (Shape{3, 7}));
  const Var q = t.constant(Tensor::randn(Shape{4, 2, 8}, rng));
  const Var m = t.constant(Tensor::randn(Shape{6, 2, 8}, rng));
  EXPECT_EQ(mha.forward(t, q, m, m).shape(), (Shape{4, 2, 8}));
  EXPECT_EQ(dec.forward(t, q, m).shape(), (Shape{4, 2, 8}));
  EXPECT_EQ(vit.forward(t, t.constant(Tensor::randn(Shape{2, 5, 8}, rng))).shape(), (Shape{2, 5, 8}));
}

TEST(Harmonic, LayoutMatchesHandComputedValues) {
  Tape t;
  const real x[3] = {0.1f, -0.2f, 0.3f};
  const Var e = harmonic_embedding(t.constant(Shape{1, 3}, x), 2, real(0.5), true);
  ASSERT_EQ(e.shape(), (Shape{1, 15}));
  const real* y = e.data();
  const real w[2] = {0.5f, 1.0f};
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(y[c], x[c]);
    for (int k = 0; k < 2; ++k) {
      EXPECT_NEAR(y[3 + c * 2 + k], std::sin(double(x[c]) * w[k]), 1e-7) << "sin c=" << c << " k=" << k;
      EXPECT_NEAR(y[9 + c * 2 + k], std::cos(double(x[c]) * w[k]), 1e-7) << "cos c=" << c << " k=" << k;
    }
  }
  // Explicit positions: [x, y, z, sin(w0 x), sin(w1 x), sin(w0 y), ..., cos(w1 z)].
  EXPECT_NEAR(y[3], std::sin(0.05), 1e-7);
  EXPECT_NEAR(y[5], std::sin(-0.1), 1e-7);
  EXPECT_NEAR(y[6], std::sin(-0.2), 1e-7);
  EXPECT_NEAR(y[8], std::sin(0.3), 1e-7);
  EXPECT_NEAR(y[14], std::cos(0.3), 1e-7);
  // Without the raw input, and the reference's SDF width 3 + 3*2*8 = 51.
  EXPECT_EQ(harmonic_embedding(t.constant(Shape{1, 3}, x), 2, real(0.5), false).shape(), (Shape{1, 12}));
  EXPECT_EQ(harmonic_embedding(t.constant(Shape{1, 3}, x), 8, real(0.8078), true).shape(), (Shape{1, 51}));
  const Var no = harmonic_embedding(t.constant(Shape{1, 3}, x), 2, real(0.5), false);
  EXPECT_NEAR(no.data()[0], std::sin(0.05), 1e-7);
}

TEST(Mirror, AbsOfOneCoordinate) {
  Tape t;
  const real p[6] = {-1.5f, -2, 3, 0.5f, 4, -6};
  const Var m = mirror(t.constant(Shape{2, 3}, p), 0);
  const real want[6] = {1.5f, -2, 3, 0.5f, 4, -6};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(m.data()[i], want[i]);
}

TEST(Sinusoidal, InterleavedSinCos) {
  const Tensor pe = sinusoidal_encoding(12, 8);
  ASSERT_EQ(pe.shape(), (Shape{12, 8}));
  for (int pos : {0, 1, 5, 11})
    for (int i = 0; i < 4; ++i) {
      const double rate = 1.0 / std::pow(10000.0, 2.0 * i / 8.0);
      EXPECT_NEAR(pe[pos * 8 + 2 * i], std::sin(pos * rate), 1e-7);
      EXPECT_NEAR(pe[pos * 8 + 2 * i + 1], std::cos(pos * rate), 1e-7);
    }
  EXPECT_EQ(pe[0], 0);
  EXPECT_EQ(pe[1], 1);
  EXPECT_NEAR(pe[8 + 0], std::sin(1.0), 1e-7);
  EXPECT_NEAR(pe[8 + 1], std::cos(1.0), 1e-7);
}

// Changing the inputs at padded positions must not change any output of a non-padded query,
// nor (by symmetry) put gradient from those outputs on the padded tokens.
TEST(Mask, PaddedKeysAreIgnored) {
  for (bool batch_first : {true, false}) {
    ParamStore s;
    Rng rng(4);
    TransformerLayerOptions o;
    o.d_model = 8, o.heads = 2, o.dim_feedforward = 16, o.dropout = 0, o.batch_first = batch_first;
    o.activation = Activation::kGelu;
    TransformerEncoderLayer enc(s.scope("enc"), o, rng);
    s.finalize();
    const int64_t B = 2, L = 5, D = 8;
    Tensor mask(Shape{B, L});
    mask[0 * L + 4] = 1;  // batch 0: last token padded
    mask[1 * L + 1] = 1;  // batch 1: tokens 1 and 3 padded
    mask[1 * L + 3] = 1;
    const Shape xs = batch_first ? Shape{B, L, D} : Shape{L, B, D};
    Tensor x = Tensor::randn(xs, rng);
    auto row = [&](int64_t b, int64_t l) { return batch_first ? (b * L + l) * D : (l * B + b) * D; };
    auto run = [&](const Tensor& in, Tensor* grad) {
      Tape t;
      const Var xv = t.input(in);
      const Var y = enc.forward(t, xv, {t.constant(mask), false});
      // Loss over non-padded outputs only.
      Tensor w(y.shape());
      for (int64_t b = 0; b < B; ++b)
        for (int64_t l = 0; l < L; ++l)
          if (mask[b * L + l] == 0)
            for (int64_t d = 0; d < D; ++d) w[row(b, l) + d] = real(0.1 * (d + 1));
      t.backward(sum(mul(y, t.constant(w))));
      if (grad) *grad = xv.grad_tensor();
      return y.value();
    };
    Tensor g;
    const Tensor y0 = run(x, &g);
    Tensor x2 = x;
    for (int64_t d = 0; d < D; ++d) {
      x2[row(0, 4) + d] += 3;
      x2[row(1, 1) + d] -= 2;
      x2[row(1, 3) + d] *= -5;
    }
    const Tensor y1 = run(x2, nullptr);
    for (int64_t b = 0; b < B; ++b)
      for (int64_t l = 0; l < L; ++l) {
        const bool padded = mask[b * L + l] != 0;
        for (int64_t d = 0; d < D; ++d) {
          if (!padded) EXPECT_EQ(y0[row(b, l) + d], y1[row(b, l) + d]) << "b " << b << " l " << l;
          else EXPECT_EQ(g[row(b, l) + d], 0) << "gradient reached padded token b " << b << " l " << l;
        }
      }
  }
}

TEST(Mask, AllKeysPaddedIsAnError) {
  Tape t;
  Rng rng(1);
  const Var q = t.constant(Tensor::randn(Shape{2, 3, 8}, rng));
  Tensor mask(Shape{2, 3});
  for (int l = 0; l < 3; ++l) mask[3 + l] = 1;
  AttentionOptions o;
  o.heads = 2;
  o.key_padding_mask = t.constant(mask);
  EXPECT_THROW(scaled_dot_product_attention(q, q, q, o), Error);
}

TEST(Dropout, SeededAndReproducible) {
  Tape t;
  Rng data(1);
  const Var x = t.constant(Tensor::full(Shape{100, 100}, 1));
  Rng a(42), b(42), c(43);
  const Tensor ya = dropout(x, real(0.3), &a).value();
  const Tensor yb = dropout(x, real(0.3), &b).value();
  const Tensor yc = dropout(x, real(0.3), &c).value();
  int zeros = 0, differ = 0;
  double total = 0;
  for (int64_t i = 0; i < ya.numel(); ++i) {
    EXPECT_EQ(ya[i], yb[i]);
    zeros += ya[i] == 0;
    differ += ya[i] != yc[i];
    total += ya[i];
    if (ya[i] != 0) EXPECT_FLOAT_EQ(ya[i], real(1) / real(0.7));
  }
  EXPECT_NEAR(zeros / 1e4, 0.3, 0.03);
  EXPECT_NEAR(total / 1e4, 1.0, 0.05);
  EXPECT_GT(differ, 1000);
  // p = 0 or no Rng (evaluation): the identity, the same node.
  EXPECT_EQ(dropout(x, real(0.3), nullptr).id, x.id);
  EXPECT_EQ(dropout(x, real(0), &a).id, x.id);
}

TEST(Dropout, TransformerLayerReproducibleWithSeed) {
  ParamStore s;
  Rng rng(6);
  TransformerLayerOptions o;
  o.d_model = 8, o.heads = 2, o.dim_feedforward = 16, o.dropout = real(0.2);
  TransformerEncoderLayer enc(s.scope("enc"), o, rng);
  s.finalize();
  const Tensor x = Tensor::randn(Shape{5, 3, 8}, rng);
  auto run = [&](Rng* r) {
    Tape t;
    return enc.forward(t, t.constant(x), {}, r).value();
  };
  Rng a(7), b(7), c(8);
  const Tensor ya = run(&a), yb = run(&b), yc = run(&c), ye = run(nullptr), ye2 = run(nullptr);
  int same_c = 0;
  for (int64_t i = 0; i < ya.numel(); ++i) {
    EXPECT_EQ(ya[i], yb[i]);
    EXPECT_EQ(ye[i], ye2[i]);
    same_c += ya[i] == yc[i];
  }
  EXPECT_LT(same_c, ya.numel() / 2);
}

TEST(Errors, NameTheOpAndShapes) {
  ParamStore s;
  Rng rng(1);
  MultiheadAttention mha(s.scope("mha"), {8, 2, true, true, 0}, rng);
  s.finalize();
  Tape t;
  const Var bad = t.constant(Tensor(Shape{2, 3, 6}));
  try {
    mha.forward(t, bad, bad, bad);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("[2, 3, 6]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(MultiheadAttention(s.scope("x"), {8, 3, true, true, 0}, rng), Error);  // 8 % 3
  const Var x = t.constant(Tensor(Shape{4, 5}));
  const Var w = t.constant(Tensor(Shape{3, 4}));
  EXPECT_THROW(linear_act(x, w, Var{}, Activation::kRelu), Error);
  EXPECT_THROW(parse_activation("swish"), Error);
  EXPECT_EQ(parse_activation("gelu"), Activation::kGelu);
}

}  // namespace
}  // namespace pony

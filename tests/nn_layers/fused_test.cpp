// fused_test.cpp: the fused nodes against compositions of the plain autodiff ops, in the float
// build: same values within 1e-5 and same gradients within 1e-4 (relative to the largest
// magnitude of the reference). Covers linear+activation, attention (both layouts, masks, causal,
// the loop and GEMM paths), the harmonic embedding, and whole encoder / decoder layers and ViT
// blocks rebuilt from plain ops with the module's own parameters.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include "autodiff/ops.h"
#include "nn/attention.h"
#include "nn/embedding.h"
#include "nn/fused_attention.h"
#include "nn/fused_math.h"
#include "nn/fused_linear.h"
#include "nn/mlp.h"
#include "nn/transformer.h"

namespace pony {
namespace {

double max_abs(const Tensor& t) {
  double m = 0;
  for (real v : t.values()) m = std::max(m, std::abs(double(v)));
  return m;
}

// max |a - b| relative to max(1, max |b|).
double rel_diff(const Tensor& a, const Tensor& b) {
  EXPECT_EQ(a.shape(), b.shape());
  double d = 0;
  for (int64_t i = 0; i < a.numel(); ++i) d = std::max(d, std::abs(double(a[i]) - double(b[i])));
  return d / std::max(1.0, max_abs(b));
}

// Runs f on fresh inputs, backpropagates a fixed random cotangent; returns output and gradients
// of the inputs followed by the gradients of every parameter in `store` (if any).
struct Outcome {
  Tensor y;
  std::vector<Tensor> grads;
};
using Fn = std::function<Var(Tape&, std::span<const Var>)>;
Outcome run(const std::vector<Tensor>& inputs, const Fn& f, ParamStore* store = nullptr) {
  if (store) store->zero_grad();
  Tape t;
  std::vector<Var> vs;
  for (const Tensor& x : inputs) vs.push_back(t.input(x));
  const Var y = f(t, vs);
  Rng rng(99);
  const Tensor seed = Tensor::randn(y.shape(), rng);
  t.backward(y, seed.data());
  Outcome r{y.value(), {}};
  for (const Var& v : vs) r.grads.push_back(v.grad_tensor());
  if (store)
    for (const Param& p : *store) r.grads.push_back(p.grad_tensor());
  return r;
}

void expect_same(const Outcome& fused, const Outcome& ref, const std::string& what) {
  EXPECT_LE(rel_diff(fused.y, ref.y), 1e-5) << what << ": values";
  ASSERT_EQ(fused.grads.size(), ref.grads.size());
  for (size_t i = 0; i < ref.grads.size(); ++i) {
    EXPECT_GT(max_abs(ref.grads[i]), 0) << what << ": gradient " << i << " is all zero";
    EXPECT_LE(rel_diff(fused.grads[i], ref.grads[i]), 1e-4) << what << ": gradient " << i;
  }
}

std::vector<Tensor> randn(Rng& rng, std::initializer_list<Shape> shapes) {
  std::vector<Tensor> v;
  for (const Shape& s : shapes) v.push_back(Tensor::randn(s, rng));
  return v;
}

TEST(Fused, ExpNonpositiveIsAccurate) {
  double worst = 0;
  for (double x = -87; x <= 0; x += 1.3e-3) {
    const double e = std::exp(double(real(x)));
    worst = std::max(worst, std::abs(double(exp_nonpositive(real(x))) - e) / e);
  }
  EXPECT_LE(worst, 2e-7);
  EXPECT_EQ(exp_nonpositive(real(0)), real(1));
  EXPECT_EQ(exp_nonpositive(-std::numeric_limits<real>::infinity()), real(0));
  EXPECT_EQ(exp_nonpositive(real(-100)), real(0));
}

TEST(Fused, ErfFastIsAccurate) {
  double worst = 0;
  for (double x = -6; x <= 6; x += 1.7e-4) {
    const double e = std::erf(double(real(x)));
    worst = std::max(worst, std::abs(double(erf_fast(real(x))) - e));
  }
  EXPECT_LE(worst, 1.5e-7);
  EXPECT_EQ(erf_fast(real(0)), real(0));
  EXPECT_EQ(erf_fast(real(9)), real(1));
  EXPECT_EQ(erf_fast(real(-9)), real(-1));
}

TEST(Fused, LinearActMatchesLinearThenActivation) {
  Rng rng(1);
  for (Activation a : {Activation::kNone, Activation::kRelu, Activation::kLeakyRelu, Activation::kGelu,
                       Activation::kGeluTanh, Activation::kSigmoid, Activation::kTanh}) {
    for (bool bias : {true, false}) {
      const auto in = randn(rng, {Shape{3, 40, 64}, Shape{96, 64}, Shape{96}});
      const Outcome f = run(in, [&](Tape&, std::span<const Var> v) {
        return linear_act(v[0], v[1], bias ? v[2] : Var{}, a, real(0.2));
      });
      const Outcome u = run(in, [&](Tape&, std::span<const Var> v) {
        return activate(bias ? linear(v[0], v[1], v[2]) : linear(v[0], v[1]), a, real(0.2));
      });
      Outcome f2 = f, u2 = u;
      if (!bias) f2.grads.pop_back(), u2.grads.pop_back();  // the unused bias input
      expect_same(f2, u2, std::string(activation_name(a)) + (bias ? "" : " nobias"));
    }
  }
  // Tall products: few inputs (the first layer of a coordinate MLP, computed without a GEMM, and
  // its backward without storing dz), and more than one block of rows through the GEMM path with
  // its epilogue and the blocked bias sums; x with and without a gradient of its own.
  for (const auto& [xs, ws] : {std::pair{Shape{700, 3}, Shape{48, 3}}, std::pair{Shape{2, 350, 40}, Shape{24, 40}}}) {
    for (Activation a : {Activation::kRelu, Activation::kGelu, Activation::kNone, Activation::kTanh}) {
      for (bool x_grad : {true, false}) {
        const auto in = randn(rng, {xs, ws, Shape{ws[0]}});
        auto fused = [&](Tape& t, std::span<const Var> v) {
          const Var x = x_grad ? v[0] : t.constant(in[0]);
          return linear_act(x, v[1], v[2], a, real(0.2));
        };
        auto plain = [&](Tape& t, std::span<const Var> v) {
          const Var x = x_grad ? v[0] : t.constant(in[0]);
          return activate(linear(x, v[1], v[2]), a, real(0.2));
        };
        Outcome f = run(in, fused), u = run(in, plain);
        if (!x_grad) f.grads.erase(f.grads.begin()), u.grads.erase(u.grads.begin());  // x's input is unused
        expect_same(f, u, "tall " + xs.str() + " " + activation_name(a) + (x_grad ? "" : " constant x"));
      }
    }
  }
  // A short, wide product (80 token rows, as in the transformers) takes the column-split path.
  for (Activation a : {Activation::kRelu, Activation::kGelu, Activation::kNone}) {
    const auto in = randn(rng, {Shape{2, 40, 256}, Shape{1024, 256}, Shape{1024}});
    const Outcome f = run(in, [&](Tape&, std::span<const Var> v) { return linear_act(v[0], v[1], v[2], a); });
    const Outcome u = run(in, [&](Tape&, std::span<const Var> v) { return activate(linear(v[0], v[1], v[2]), a); });
    expect_same(f, u, std::string("short ") + activation_name(a));
  }
}

// The first linear_act in the backward sweep writes dx without a zero fill; the others must add
// to it. One tape, dirtied by a first pass so the recycled arena holds non-zero garbage, then x
// feeds two fused linears and x*x, in the tall (GEMM row split) and the short (column unit) path.
TEST(Fused, LinearActSharedInputAddsEveryConsumer) {
  Rng rng(5);
  for (const auto& [rows, outs] : {std::pair{600, 48}, std::pair{40, 512}}) {
    const auto in = randn(rng, {Shape{rows, 64}, Shape{outs, 64}, Shape{outs}});
    auto f = [&](bool fused, Tape& t, std::span<const Var> v) {
      const Var sq = mul(v[0], v[0]);
      const Var y1 = fused ? linear_act(v[0], v[1], v[2], Activation::kRelu) : relu(linear(v[0], v[1], v[2]));
      const Var y2 = fused ? linear_act(v[0], v[1], Var{}, Activation::kGelu) : gelu(linear(v[0], v[1]));
      return add(add(y1, y2), sum(sq));
    };
    std::vector<Tensor> junk = in;
    for (Tensor& x : junk)
      for (int64_t i = 0; i < x.numel(); ++i) x[i] *= real(1e3);
    Tape t;
    Outcome got;
    for (int pass = 0; pass < 2; ++pass) {
      t.clear();
      std::vector<Var> vs;
      for (const Tensor& x : pass == 0 ? junk : in) vs.push_back(t.input(x));
      const Var y = f(true, t, vs);
      Rng seed_rng(99);
      const Tensor seed = Tensor::randn(y.shape(), seed_rng);
      t.backward(y, seed.data());
      got = Outcome{y.value(), {}};
      for (const Var& v : vs) got.grads.push_back(v.grad_tensor());
    }
    const Outcome ref = run(in, [&](Tape& tt, std::span<const Var> v) { return f(false, tt, v); });
    expect_same(got, ref, "shared input, " + std::to_string(rows) + " rows");
  }
}

// Parameters bound with ParamGrad::kOverwrite start with NaN in their gradient buffers: the first
// linear_act in the backward sweep writes dW and db whole, the second adds, and the result has
// the same bits as accumulating into zeroed buffers. Tall (GEMM), few-input and short paths.
TEST(Fused, LinearActOverwritesFreshParameterGradients) {
  Rng rng(8);
  for (const auto& [rows, ins, outs] : {std::tuple{600, 64, 48}, std::tuple{700, 3, 40}, std::tuple{40, 64, 512}}) {
    const Tensor x = Tensor::randn(Shape{rows, ins}, rng);
    const Tensor w = Tensor::randn(Shape{outs, ins}, rng), b = Tensor::randn(Shape{outs}, rng);
    auto grads = [&](pony::ParamGrad mode) {
      const real junk = mode == pony::ParamGrad::kOverwrite ? std::numeric_limits<real>::quiet_NaN() : real(0);
      Tensor gw(w.shape()), gb(b.shape());
      gw.fill(junk), gb.fill(junk);
      Tape t;
      t.set_param_grad(mode);
      const Var X = t.constant(x), W = t.param(w, gw), B = t.param(b, gb);
      const Var y = add(linear_act(X, W, B, Activation::kRelu), linear_act(X, W, Var{}, Activation::kGelu));
      Rng seed_rng(4);
      const Tensor seed = Tensor::randn(y.shape(), seed_rng);
      t.backward(y, seed.data());
      return std::pair{gw, gb};
    };
    const auto [gw0, gb0] = grads(pony::ParamGrad::kAccumulate);
    const auto [gw1, gb1] = grads(pony::ParamGrad::kOverwrite);
    const std::string what = std::to_string(rows) + " x " + std::to_string(ins) + " -> " + std::to_string(outs);
    EXPECT_GT(max_abs(gw0), 0) << what;
    auto vec = [](const Tensor& g) { return std::vector<real>(g.values().begin(), g.values().end()); };
    EXPECT_EQ(vec(gw1), vec(gw0)) << what;
    EXPECT_EQ(vec(gb1), vec(gb0)) << what;
  }
}

// softmax(Q K^T * scale + mask) V from plain ops; q [B, Lq, E] or [Lq, B, E].
Var reference_attention(Tape& t, Var q, Var k, Var v, int64_t H, bool batch_first, const Tensor* kpm, bool causal) {
  if (!batch_first) q = permute(q, {1, 0, 2}), k = permute(k, {1, 0, 2}), v = permute(v, {1, 0, 2});
  const int64_t B = q.shape()[0], Lq = q.shape()[1], Lk = k.shape()[1], E = q.shape()[2], Dh = E / H;
  auto heads = [&](Var x, int64_t L) { return permute(reshape(x, {B, L, H, Dh}), {0, 2, 1, 3}); };
  Var s = mul(matmul(heads(q, Lq), heads(k, Lk), false, true), real(1) / std::sqrt(real(Dh)));
  if (kpm) {
    Tensor m(Shape{B, 1, 1, Lk});
    for (int64_t i = 0; i < B * Lk; ++i) m[i] = (*kpm)[i] != 0 ? real(-1e30) : real(0);
    s = add(s, t.constant(m));
  }
  if (causal) {
    Tensor m(Shape{Lq, Lk});
    for (int64_t i = 0; i < Lq; ++i)
      for (int64_t j = i + 1; j < Lk; ++j) m[i * Lk + j] = real(-1e30);
    s = add(s, t.constant(m));
  }
  Var o = permute(matmul(softmax(s, -1), heads(v, Lk)), {0, 2, 1, 3});
  o = reshape(o, {B, Lq, E});
  return batch_first ? o : permute(o, {1, 0, 2});
}

TEST(Fused, AttentionMatchesComposition) {
  Rng rng(2);
  struct C {
    bool bf;
    int64_t B, Lq, Lk, E, H;
    bool mask, causal;
  };
  for (const C& c : {C{true, 2, 5, 5, 16, 2, false, false}, C{false, 3, 4, 6, 16, 4, true, false},
                     C{true, 2, 7, 7, 8, 2, true, true}, C{false, 2, 40, 40, 16, 2, true, false},  // GEMM path
                     C{true, 1, 33, 33, 32, 2, false, true},
                     // long sequences: the forward runs in blocks of query rows (the last one short)
                     C{true, 2, 300, 300, 16, 2, true, true}, C{false, 1, 270, 290, 16, 2, true, false}}) {
    const Shape qs = c.bf ? Shape{c.B, c.Lq, c.E} : Shape{c.Lq, c.B, c.E};
    const Shape ks = c.bf ? Shape{c.B, c.Lk, c.E} : Shape{c.Lk, c.B, c.E};
    const auto in = randn(rng, {qs, ks, ks});
    Tensor kpm(Shape{c.B, c.Lk});
    if (c.mask)
      for (int64_t b = 0; b < c.B; ++b) kpm[b * c.Lk + c.Lk - 1 - b] = 1;
    const Outcome f = run(in, [&](Tape& t, std::span<const Var> v) {
      AttentionOptions o;
      o.heads = c.H, o.batch_first = c.bf, o.causal = c.causal;
      if (c.mask) o.key_padding_mask = t.constant(kpm);
      return scaled_dot_product_attention(v[0], v[1], v[2], o);
    });
    const Outcome u = run(in, [&](Tape& t, std::span<const Var> v) {
      return reference_attention(t, v[0], v[1], v[2], c.H, c.bf, c.mask ? &kpm : nullptr, c.causal);
    });
    expect_same(f, u, "attention Lq " + std::to_string(c.Lq) + (c.bf ? " bf" : " seq-first"));
    // Without a gradient nothing is saved and the scores live in per-thread scratch: same values.
    Tape t;
    Var y;
    {
      NoGradGuard no_grad;
      AttentionOptions o;
      o.heads = c.H, o.batch_first = c.bf, o.causal = c.causal;
      if (c.mask) o.key_padding_mask = t.constant(kpm);
      y = scaled_dot_product_attention(t.constant(in[0]), t.constant(in[1]), t.constant(in[2]), o);
    }
    EXPECT_LE(rel_diff(y.value(), u.y), 1e-5) << "no-grad attention Lq " << c.Lq;
  }
}

TEST(Fused, HarmonicMatchesComposition) {
  Rng rng(3);
  const auto in = randn(rng, {Shape{50, 3}});
  const HarmonicEmbedding e{8, real(0.8078), true};
  const Outcome f = run(in, [&](Tape&, std::span<const Var> v) { return e.forward(v[0]); });
  const Outcome u = run(in, [&](Tape&, std::span<const Var> v) {
    Tensor m(Shape{24, 3});
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 8; ++k) m[(c * 8 + k) * 3 + c] = real(0.8078) * real(1 << k);
    const Var xf = linear(v[0], v[0].tape->constant(m));
    return concat({v[0], sin(xf), cos(xf)}, -1);
  });
  expect_same(f, u, "harmonic");
  // The Dual forward's value is the same embedding.
  Tape t;
  const Var x = t.constant(in[0]);
  EXPECT_LE(rel_diff(e.forward(dual_seed(x)).value.value(), f.y), 1e-6);
}

// ---- whole layers against plain-op rebuilds with the same parameters ----

Var P(Tape& t, ParamStore& s, const std::string& name) { return s.bind(t, name); }

Var ref_mha(Tape& t, ParamStore& s, const std::string& pre, Var q, Var kv, int64_t H, bool bf, const Tensor* kpm,
            bool causal) {
  const Var W = P(t, s, pre + ".in_proj_weight"), b = P(t, s, pre + ".in_proj_bias");
  const int64_t E = W.shape()[1];
  const Var qp = linear(q, slice(W, 0, 0, E), slice(b, 0, 0, E));
  const Var kp = linear(kv, slice(W, 0, E, 2 * E), slice(b, 0, E, 2 * E));
  const Var vp = linear(kv, slice(W, 0, 2 * E, 3 * E), slice(b, 0, 2 * E, 3 * E));
  const Var a = reference_attention(t, qp, kp, vp, H, bf, kpm, causal);
  return linear(a, P(t, s, pre + ".out_proj.weight"), P(t, s, pre + ".out_proj.bias"));
}

Var ref_ln(Tape& t, ParamStore& s, const std::string& pre, Var x, real eps) {
  return layer_norm(x, P(t, s, pre + ".weight"), P(t, s, pre + ".bias"), eps);
}

Var ref_ff(Tape& t, ParamStore& s, const std::string& pre, Var x) {
  const Var h = gelu(linear(x, P(t, s, pre + ".linear1.weight"), P(t, s, pre + ".linear1.bias")));
  return linear(h, P(t, s, pre + ".linear2.weight"), P(t, s, pre + ".linear2.bias"));
}

TEST(Fused, EncoderLayerMatchesPlainOps) {
  for (bool bf : {false, true}) {
    ParamStore s;
    Rng rng(4);
    TransformerLayerOptions o;
    o.d_model = 32, o.heads = 4, o.dim_feedforward = 64, o.dropout = 0, o.activation = Activation::kGelu;
    o.batch_first = bf;
    TransformerEncoderLayer enc(s.scope("enc"), o, rng);
    s.finalize();
    for (Param& p : s)  // away from PyTorch's zero biases / unit norms
      for (real& v : p.values()) v += real(0.1 * rng.normal());
    Tensor kpm(Shape{3, 6});
    kpm[5] = 1, kpm[6 + 2] = 1;
    const auto in = randn(rng, {bf ? Shape{3, 6, 32} : Shape{6, 3, 32}});
    const Outcome f = run(in, [&](Tape& t, std::span<const Var> v) { return enc.forward(t, v[0], {t.constant(kpm), false}); }, &s);
    const Outcome u = run(in, [&](Tape& t, std::span<const Var> v) {
      Var x = ref_ln(t, s, "enc.norm1", add(v[0], ref_mha(t, s, "enc.self_attn", v[0], v[0], 4, bf, &kpm, false)), o.layer_norm_eps);
      return ref_ln(t, s, "enc.norm2", add(x, ref_ff(t, s, "enc", x)), o.layer_norm_eps);
    }, &s);
    expect_same(f, u, bf ? "encoder layer bf" : "encoder layer");
  }
}

TEST(Fused, DecoderLayerMatchesPlainOps) {
  ParamStore s;
  Rng rng(5);
  TransformerLayerOptions o;
  o.d_model = 32, o.heads = 4, o.dim_feedforward = 64, o.dropout = 0, o.activation = Activation::kGelu;
  TransformerDecoderLayer dec(s.scope("dec"), o, rng);
  s.finalize();
  for (Param& p : s)
    for (real& v : p.values()) v += real(0.1 * rng.normal());
  Tensor kpm(Shape{2, 5});
  kpm[4] = 1;
  const auto in = randn(rng, {Shape{4, 2, 32}, Shape{5, 2, 32}});
  const Outcome f = run(in, [&](Tape& t, std::span<const Var> v) {
    return dec.forward(t, v[0], v[1], {Var{}, true}, {t.constant(kpm), false});
  }, &s);
  const Outcome u = run(in, [&](Tape& t, std::span<const Var> v) {
    const real eps = o.layer_norm_eps;
    Var x = ref_ln(t, s, "dec.norm1", add(v[0], ref_mha(t, s, "dec.self_attn", v[0], v[0], 4, false, nullptr, true)), eps);
    x = ref_ln(t, s, "dec.norm2", add(x, ref_mha(t, s, "dec.multihead_attn", x, v[1], 4, false, &kpm, false)), eps);
    return ref_ln(t, s, "dec.norm3", add(x, ref_ff(t, s, "dec", x)), eps);
  }, &s);
  expect_same(f, u, "decoder layer");
}

TEST(Fused, ViTBlockMatchesPlainOps) {
  ParamStore s;
  Rng rng(6);
  ViTBlockOptions o;
  o.dim = 32, o.heads = 4, o.mlp_hidden = 64, o.qkv_bias = true;
  ViTBlock blk(s.scope("b"), o, rng);
  s.finalize();
  for (Param& p : s)
    for (real& v : p.values()) v += real(0.1 * rng.normal());
  const auto in = randn(rng, {Shape{2, 9, 32}});
  const Outcome f = run(in, [&](Tape& t, std::span<const Var> v) { return blk.forward(t, v[0]); }, &s);
  const Outcome u = run(in, [&](Tape& t, std::span<const Var> v) {
    const Var n1 = ref_ln(t, s, "b.norm1", v[0], o.eps);
    const Var qkv = linear(n1, P(t, s, "b.attn.qkv.weight"), P(t, s, "b.attn.qkv.bias"));
    const Var a = reference_attention(t, slice(qkv, -1, 0, 32), slice(qkv, -1, 32, 64), slice(qkv, -1, 64, 96), 4, true,
                                      nullptr, false);
    const Var h = add(v[0], linear(a, P(t, s, "b.attn.proj.weight"), P(t, s, "b.attn.proj.bias")));
    const Var n2 = ref_ln(t, s, "b.norm2", h, o.eps);
    const Var m = gelu(linear(n2, P(t, s, "b.mlp.fc1.weight"), P(t, s, "b.mlp.fc1.bias")));
    return add(h, linear(m, P(t, s, "b.mlp.fc2.weight"), P(t, s, "b.mlp.fc2.bias")));
  }, &s);
  expect_same(f, u, "vit block");
}

TEST(Fused, CoordMlpMatchesPlainOps) {
  ParamStore s;
  Rng rng(7);
  CoordMLPOptions o;
  o.in = 3, o.out = 4, o.num_layers = 4, o.hidden = 32, o.harmonics = 6, o.base_freq = real(0.8078), o.feat_dim = 5;
  o.symmetrize = true;
  CoordMLP net(s.scope("net"), o, rng);
  s.finalize();
  const auto in = randn(rng, {Shape{2, 30, 3}, Shape{2, 5}});
  const Outcome f = run(in, [&](Tape& t, std::span<const Var> v) { return net.forward(t, v[0], v[1]); }, &s);
  const Outcome u = run(in, [&](Tape& t, std::span<const Var> v) {
    const Var p = concat({abs(slice(v[0], -1, 0, 1)), slice(v[0], -1, 1, 3)}, -1);
    Tensor m(Shape{18, 3});
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 6; ++k) m[(c * 6 + k) * 3 + c] = real(0.8078) * real(1 << k);
    const Var xf = linear(p, t.constant(m));
    const Var e = concat({p, sin(xf), cos(xf)}, -1);
    Var h = linear(e, P(t, s, "net.in_layer.weight"), P(t, s, "net.in_layer.bias"));
    const Var feat = expand(unsqueeze(v[1], 1), Shape{2, 30, 5});
    h = relu(concat({h, feat}, -1));
    for (int l : {0, 2, 4}) h = relu(linear(h, P(t, s, "net.mlp.network." + std::to_string(l) + ".weight")));
    return linear(h, P(t, s, "net.mlp.network.6.weight"));
  }, &s);
  expect_same(f, u, "coord mlp");
}

}  // namespace
}  // namespace pony

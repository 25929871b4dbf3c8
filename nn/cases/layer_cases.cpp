// layer_cases.cpp: gradient checks of the nn layers. Small sizes throughout (d 8, 2 heads,
// sequences of 3-5, batch 2): the fused ops on their own (every activation, both attention
// layouts, packed / shared / separate operands, padding and causal masks, dropout, the GEMM path
// of long sequences, aliased operands), the embeddings (and their Dual forms), and every module,
// whole encoder / decoder layers included, with the weights as checked inputs.
//
// Kinks: a case's inputs are drawn from a seed, then the case is run once and every kinked
// pre-activation on its tape (relu, leaky_relu, abs, step, fused linear+ReLU/LeakyReLU) is
// measured; inputs are re-drawn (next seed) until all lie at least kMargin from the kink, far
// beyond what the finite-difference steps move them.
#include "nn/cases/layer_cases.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "autodiff/cases/cases.h"
#include "autodiff/ops.h"
#include "nn/attention.h"
#include "nn/conv.h"
#include "nn/embedding.h"
#include "nn/fused_attention.h"
#include "nn/fused_linear.h"
#include "nn/fused_norm.h"
#include "nn/mlp.h"
#include "nn/norm.h"
#include "nn/transformer.h"
#include "nn/cases/kink_distance.h"

PONY_NS_BEGIN

namespace {

constexpr double kMargin = 2e-3;

using Maker = std::function<std::vector<Tensor>(const std::string& seed)>;

// Draws inputs with make(seed) until the case's kinks are clear of them, then registers it.
void add_guarded(GradcheckRegistry& r, const std::string& name, const Maker& make, std::vector<bool> diff,
                 GradcheckFn fn) {
  std::vector<Tensor> inputs;
  for (int attempt = 0; attempt < 200; ++attempt) {
    inputs = make(attempt ? name + "#" + std::to_string(attempt) : name);
    Tape t;
    std::vector<Var> vs;
    for (const Tensor& x : inputs) vs.push_back(t.input(x, true));
    fn(t, vs);
    if (kink_distance(t) >= kMargin) break;
  }
  r.push_back({name, std::move(inputs), std::move(diff), std::move(fn)});
}

// Every parameter of the store, as a perturbed copy (so that unit norms and zero biases do not
// make a special point), in registration order.
std::vector<Tensor> param_inputs(ParamStore& s, const std::string& seed) {
  std::vector<Tensor> out;
  int k = 1000;
  for (const Param& p : s) {
    Tensor v = p.value_tensor();
    const Tensor n = case_randn(seed, k++, p.shape(), 0.2);
    for (int64_t i = 0; i < v.numel(); ++i) v[i] += n[i];
    out.push_back(std::move(v));
  }
  return out;
}

using ModuleFn = std::function<Var(const ParamVars& pv, std::span<const Var> data)>;

// A module case: inputs = data (from make_data; checked unless data_diff says otherwise) then
// every parameter of `store`, all checked.
void add_module_case(GradcheckRegistry& r, const std::string& name, std::shared_ptr<ParamStore> store,
                     const Maker& make_data, std::vector<bool> data_diff, ModuleFn f) {
  store->finalize();
  const size_t nd = make_data(name).size();
  if (data_diff.empty()) data_diff.assign(nd, true);
  std::vector<bool> diff = data_diff;
  diff.resize(nd + store->size(), true);
  Maker make = [store, make_data](const std::string& seed) {
    std::vector<Tensor> d = make_data(seed);
    for (Tensor& p : param_inputs(*store, seed)) d.push_back(std::move(p));
    return d;
  };
  GradcheckFn fn = [store, f, nd](Tape& t, std::span<const Var> in) {
    const ParamVars pv(t, *store, in.subspan(nd));
    return f(pv, in.first(nd));
  };
  add_guarded(r, name, make, std::move(diff), std::move(fn));
}

Maker randn_inputs(std::vector<Shape> shapes, double stddev = 1.0) {
  return [shapes, stddev](const std::string& seed) {
    std::vector<Tensor> v;
    for (size_t i = 0; i < shapes.size(); ++i) v.push_back(case_randn(seed, int(i), shapes[i], stddev));
    return v;
  };
}

// A [B, L] key padding mask with the listed (b, l) pairs padded.
Tensor padding_mask(int64_t B, int64_t L, std::initializer_list<std::pair<int64_t, int64_t>> padded) {
  Tensor m(Shape{B, L});
  for (auto [b, l] : padded) m[b * L + l] = 1;
  return m;
}

// ---- fused linear ----

void linear_act_cases(GradcheckRegistry& r) {
  const Activation acts[] = {Activation::kNone,     Activation::kRelu,    Activation::kLeakyRelu, Activation::kGelu,
                             Activation::kGeluTanh, Activation::kSigmoid, Activation::kTanh};
  for (Activation a : acts) {
    const std::string n = std::string("nn/linear_act/") + activation_name(a);
    add_guarded(r, n, randn_inputs({Shape{2, 3, 5}, Shape{4, 5}, Shape{4}}), {},
                [a](Tape&, std::span<const Var> in) { return linear_act(in[0], in[1], in[2], a, real(0.2)); });
  }
  for (Activation a : {Activation::kNone, Activation::kRelu, Activation::kGelu}) {
    const std::string n = std::string("nn/linear_act/") + activation_name(a) + "/nobias";
    add_guarded(r, n, randn_inputs({Shape{6, 5}, Shape{3, 5}}), {},
                [a](Tape&, std::span<const Var> in) { return linear_act(in[0], in[1], Var{}, a); });
  }
  // x with several consumers: the first linear_act in the backward sweep writes dx without a zero
  // fill (Tape::grad_for_overwrite), the second and x*x add to it. Tall (6 rows > 4 outputs) and
  // short (2 rows < 8 outputs) products take different paths; x as its own weight must add.
  for (const auto& [tag, rows, outs] : {std::tuple{"tall", 6, 4}, std::tuple{"short", 2, 8}}) {
    add_guarded(r, std::string("nn/linear_act/shared_input/") + tag,
                randn_inputs({Shape{rows, 5}, Shape{outs, 5}, Shape{outs}}), {},
                [](Tape&, std::span<const Var> in) {
                  const Var sq = sum(mul(in[0], in[0]));
                  const Var y1 = linear_act(in[0], in[1], in[2], Activation::kRelu);
                  const Var y2 = linear_act(in[0], in[1], Var{}, Activation::kGelu);
                  return add(add(y1, y2), sq);
                });
  }
  add_guarded(r, "nn/linear_act/x_is_weight", randn_inputs({Shape{4, 4}, Shape{4}}), {},
              [](Tape&, std::span<const Var> in) { return linear_act(in[0], in[0], in[1], Activation::kTanh); });
  // Only the weight checked (x a constant), and a one-row input.
  add_guarded(r, "nn/linear_act/relu/weight_only", randn_inputs({Shape{1, 7}, Shape{5, 7}, Shape{5}}),
              {false, true, true},
              [](Tape&, std::span<const Var> in) { return linear_act(in[0], in[1], in[2], Activation::kRelu); });
  // The cases above have at most 16 inputs, which the tall path computes without a GEMM. These
  // take the GEMM with its epilogue (20 inputs), and more than one 256-row block of the blocked
  // bias sums and the small-input backward (300 rows, x constant to keep the case small).
  add_guarded(r, "nn/linear_act/gelu/tall_gemm", randn_inputs({Shape{30, 20}, Shape{6, 20}, Shape{6}}), {},
              [](Tape&, std::span<const Var> in) { return linear_act(in[0], in[1], in[2], Activation::kGelu); });
  add_guarded(r, "nn/linear_act/tanh/tall_gemm_blocks", randn_inputs({Shape{300, 20}, Shape{4, 20}, Shape{4}}),
              {false, true, true},
              [](Tape&, std::span<const Var> in) { return linear_act(in[0], in[1], in[2], Activation::kTanh); });
  add_guarded(r, "nn/linear_act/relu/small_in_blocks", randn_inputs({Shape{300, 3}, Shape{5, 3}, Shape{5}}),
              {false, true, true},
              [](Tape&, std::span<const Var> in) { return linear_act(in[0], in[1], in[2], Activation::kRelu); });
}

// ---- fused add + layer norm ----

void add_norm_cases(GradcheckRegistry& r) {
  struct N {
    const char* name;
    Shape s;
    bool res, w, b;
  };
  for (const N& c : {N{"nn/add_layer_norm/full", Shape{2, 3, 8}, true, true, true},
                     N{"nn/add_layer_norm/no_residual", Shape{5, 8}, false, true, true},
                     N{"nn/add_layer_norm/no_affine", Shape{4, 6}, true, false, false},
                     N{"nn/add_layer_norm/weight_only", Shape{3, 7}, true, true, false},
                     N{"nn/add_layer_norm/split_rows", Shape{64, 64}, true, true, true}}) {
    const int64_t C = c.s[-1];
    std::vector<Shape> shapes{c.s};
    if (c.res) shapes.push_back(c.s);
    shapes.push_back(Shape{C});
    shapes.push_back(Shape{C});
    const bool res = c.res, w = c.w, b = c.b;
    add_guarded(r, c.name, randn_inputs(shapes), {}, [res, w, b](Tape&, std::span<const Var> in) {
      const size_t k = res ? 2 : 1;
      return add_layer_norm(in[0], res ? in[1] : Var{}, w ? in[k] : Var{}, b ? in[k + 1] : Var{}, real(1e-5));
    });
  }
}

// ---- fused attention ----

struct AttnCase {
  std::string name;
  std::vector<Shape> shapes;  // the distinct operands
  int qi = 0, ki = 0, vi = 0;  // which operand feeds q, k, v
  AttentionOptions o;
  Tensor mask;                 // empty: none
  uint64_t dropout_seed = 0;
};

void add_attention(GradcheckRegistry& r, const AttnCase& c) {
  auto fn = [c](Tape& t, std::span<const Var> in) {
    AttentionOptions o = c.o;
    if (c.mask.numel()) o.key_padding_mask = t.constant(c.mask);
    Rng rng(c.dropout_seed);
    if (o.dropout_p > 0) o.rng = &rng;
    return scaled_dot_product_attention(in[static_cast<size_t>(c.qi)], in[static_cast<size_t>(c.ki)],
                                        in[static_cast<size_t>(c.vi)], o);
  };
  add_guarded(r, c.name, randn_inputs(c.shapes), {}, fn);
}

void attention_cases(GradcheckRegistry& r) {
  AttentionOptions packed;
  packed.heads = 2, packed.embed_dim = 8, packed.q_offset = 0, packed.k_offset = 8, packed.v_offset = 16;
  AttentionOptions sep;
  sep.heads = 2, sep.embed_dim = 8;

  add_attention(r, {"nn/attention/self_packed_bf", {Shape{2, 4, 24}}, 0, 0, 0, packed, {}, 0});
  {
    AttentionOptions o = sep;
    o.batch_first = false;
    add_attention(r, {"nn/attention/separate_seqfirst", {Shape{3, 2, 8}, Shape{5, 2, 8}, Shape{5, 2, 8}}, 0, 1, 2, o, {}, 0});
  }
  add_attention(r, {"nn/attention/padding_mask", {Shape{2, 5, 24}}, 0, 0, 0, packed,
                    padding_mask(2, 5, {{0, 4}, {1, 1}, {1, 3}}), 0});
  {
    AttentionOptions o = packed;
    o.causal = true;
    o.batch_first = false;
    add_attention(r, {"nn/attention/causal_seqfirst", {Shape{4, 2, 24}}, 0, 0, 0, o, {}, 0});
    o.batch_first = true;
    add_attention(r, {"nn/attention/causal_padding", {Shape{2, 5, 24}}, 0, 0, 0, o, padding_mask(2, 5, {{1, 3}, {1, 4}}), 0});
  }
  {
    AttentionOptions o = sep;
    o.dropout_p = real(0.3);
    add_attention(r, {"nn/attention/dropout", {Shape{2, 3, 8}, Shape{2, 4, 8}, Shape{2, 4, 8}}, 0, 1, 2, o,
                      padding_mask(2, 4, {{0, 2}}), 11});
  }
  {
    AttentionOptions o;
    o.heads = 2, o.embed_dim = 4;
    add_attention(r, {"nn/attention/gemm_path", {Shape{2, 32, 4}, Shape{2, 33, 4}, Shape{2, 33, 4}}, 0, 1, 2, o,
                      padding_mask(2, 33, {{1, 30}, {1, 31}, {1, 32}}), 0});
    AttentionOptions d;
    d.heads = 1, d.embed_dim = 2, d.dropout_p = real(0.2), d.batch_first = false;
    add_attention(r, {"nn/attention/gemm_path_dropout", {Shape{32, 1, 2}, Shape{32, 1, 2}, Shape{32, 1, 2}}, 0, 1, 2, d,
                      {}, 5});
    AttentionOptions c;
    c.heads = 2, c.embed_dim = 4, c.q_offset = 0, c.k_offset = 4, c.v_offset = 8, c.causal = true;
    add_attention(r, {"nn/attention/gemm_path_causal", {Shape{1, 32, 12}}, 0, 0, 0, c, {}, 0});
  }
  {
    // One operand read at overlapping offsets: heads share gradient columns.
    AttentionOptions o;
    o.heads = 2, o.embed_dim = 4, o.q_offset = 0, o.k_offset = 2, o.v_offset = 4;
    add_attention(r, {"nn/attention/aliased_offsets", {Shape{2, 3, 8}}, 0, 0, 0, o, {}, 0});
  }
  {
    AttentionOptions o = sep;
    o.scale = real(0.7);
    o.heads = 4;
    add_attention(r, {"nn/attention/scale_4heads", {Shape{2, 3, 8}, Shape{2, 3, 8}, Shape{2, 3, 8}}, 0, 1, 2, o, {}, 0});
  }
  {
    AttentionOptions o = sep;
    o.k_offset = 0, o.v_offset = 8;
    add_attention(r, {"nn/attention/kv_shared", {Shape{2, 3, 8}, Shape{2, 5, 16}}, 0, 1, 1, o, padding_mask(2, 5, {{0, 0}}), 0});
  }
  {
    AttentionOptions o = sep;
    o.batch_first = false;
    add_attention(r, {"nn/attention/single_key", {Shape{3, 2, 8}, Shape{1, 2, 8}, Shape{1, 2, 8}}, 0, 1, 2, o, {}, 0});
  }
}

// ---- embeddings ----

void embedding_cases(GradcheckRegistry& r) {
  struct H {
    const char* name;
    Shape s;
    int F;
    double base;
    bool include;
  };
  for (const H& h : {H{"nn/harmonic/F4", Shape{5, 3}, 4, 0.8078, true}, H{"nn/harmonic/F4_noinput", Shape{5, 3}, 4, 0.8078, false},
                     H{"nn/harmonic/3d_F3", Shape{2, 3, 2}, 3, 0.5, true}, H{"nn/harmonic/F0", Shape{4, 3}, 0, 1.0, true}}) {
    const int F = h.F;
    const real base = real(h.base);
    const bool inc = h.include;
    add_guarded(r, h.name, randn_inputs({h.s}), {},
                [F, base, inc](Tape&, std::span<const Var> in) { return harmonic_embedding(in[0], F, base, inc); });
  }
  add_guarded(r, "nn/harmonic/dual_tangent", randn_inputs({Shape{4, 3}}), {}, [](Tape&, std::span<const Var> in) {
    const HarmonicEmbedding e{3, real(0.9), true};
    const Dual d = e.forward(dual_seed(in[0]));
    return add(sum(d.value), d.tangent);  // both parts of the dual
  });
  add_guarded(r, "nn/mirror/axis0", randn_inputs({Shape{4, 3}}), {},
              [](Tape&, std::span<const Var> in) { return mirror(in[0], 0); });
  add_guarded(r, "nn/mirror/axis2_3d", randn_inputs({Shape{2, 2, 3}}), {},
              [](Tape&, std::span<const Var> in) { return mirror(in[0], 2); });
  add_guarded(r, "nn/mirror/dual_axis1", randn_inputs({Shape{4, 3}}), {}, [](Tape&, std::span<const Var> in) {
    const Dual d = mirror(dual_linear(dual_seed(in[0]), in[0].tape->constant(Tensor(Shape{3, 3}, {1, 0.5, 0, 0, 1, 0.3, 0.2, 0, 1}))), 1);
    return add(sum(d.value), d.tangent);
  });
  // The dual's tangent depends on the point only through the mirror's sign: check the value path
  // times a point-dependent weight so the tangent path also carries a gradient.
  add_guarded(r, "nn/mirror/dual_sin", randn_inputs({Shape{5, 3}}), {}, [](Tape&, std::span<const Var> in) {
    const Dual d = dual_sin(mirror(dual_seed(in[0]), 0));
    return add(sum(d.value), d.tangent);
  });
}

// ---- modules ----

std::shared_ptr<ParamStore> new_store() { return std::make_shared<ParamStore>(); }

void basic_module_cases(GradcheckRegistry& r) {
  for (bool bias : {true, false}) {
    auto s = new_store();
    Rng rng(1);
    auto m = std::make_shared<Linear>(s->scope("lin"), 4, 5, bias, rng);
    add_module_case(r, std::string("nn/module/linear") + (bias ? "" : "_nobias"), s, randn_inputs({Shape{3, 4}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
  }
  {
    auto s = new_store();
    Rng rng(2);
    auto m = std::make_shared<MLP>(s->scope("mlp"), MLPOptions{4, 2, 3, 6, 0, Activation::kSigmoid}, rng);
    add_module_case(r, "nn/module/mlp3_sigmoid", s, randn_inputs({Shape{5, 4}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
  }
  {
    auto s = new_store();
    Rng rng(3);
    auto m = std::make_shared<MLP>(s->scope("mlp"), MLPOptions{3, 2, 1, 6, 0, Activation::kNone}, rng);
    add_module_case(r, "nn/module/mlp1", s, randn_inputs({Shape{2, 2, 3}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
  }
  {
    auto s = new_store();
    Rng rng(4);
    auto m = std::make_shared<MLP>(s->scope("mlp"), MLPOptions{3, 2, 4, 6, real(0.3), Activation::kNone}, rng);
    add_module_case(r, "nn/module/mlp4_dropout", s, randn_inputs({Shape{5, 3}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) {
                      Rng drop(9);
                      return m->forward(pv, d[0], &drop);
                    });
  }
  {
    auto s = new_store();
    Rng rng(5);
    CoordMLPOptions o;
    o.in = 3, o.out = 2, o.num_layers = 3, o.hidden = 8, o.harmonics = 3, o.base_freq = real(0.8078);
    o.feat_dim = 3, o.symmetrize = true;
    auto m = std::make_shared<CoordMLP>(s->scope("net"), o, rng);
    add_module_case(r, "nn/module/coord_mlp_feat", s, randn_inputs({Shape{2, 4, 3}, Shape{2, 3}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0], d[1]); });
  }
  {
    auto s = new_store();
    Rng rng(6);
    CoordMLPOptions o;
    o.in = 3, o.out = 1, o.num_layers = 3, o.hidden = 8, o.harmonics = 2, o.base_freq = real(0.8078), o.symmetrize = true;
    auto m = std::make_shared<CoordMLP>(s->scope("sdf"), o, rng);
    add_module_case(r, "nn/module/coord_mlp", s, randn_inputs({Shape{5, 3}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
    add_module_case(r, "nn/module/coord_mlp_eikonal", s, randn_inputs({Shape{6, 3}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return eikonal_loss(m->forward(pv, dual_seed(d[0]))); });
    add_module_case(r, "nn/module/coord_mlp_sdf_gradient", s, randn_inputs({Shape{4, 3}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return dual_gradient(m->forward(pv, dual_seed(d[0]))); });
  }
  {
    auto s = new_store();
    Rng rng(7);
    CoordMLPOptions o;
    o.in = 3, o.out = 1, o.num_layers = 2, o.hidden = 6, o.harmonics = 2, o.feat_dim = 2, o.concat_input = false;
    auto m = std::make_shared<CoordMLP>(s->scope("net"), o, rng);
    add_module_case(r, "nn/module/coord_mlp_dual_feat", s, randn_inputs({Shape{4, 3}, Shape{4, 2}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return dual_gradient(m->forward(pv, dual_seed(d[0]), d[1])); });
  }
  {
    auto s = new_store();
    auto m = std::make_shared<LayerNorm>(s->scope("ln"), 8);
    add_module_case(r, "nn/module/layer_norm", s, randn_inputs({Shape{2, 3, 8}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
  }
  {
    auto s = new_store();
    auto m = std::make_shared<GroupNorm>(s->scope("gn"), 3, 6);
    add_module_case(r, "nn/module/group_norm", s, randn_inputs({Shape{2, 6, 3, 3}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
  }
  {
    auto s = new_store();
    Rng rng(8);
    auto m = std::make_shared<Conv2d>(s->scope("conv"), 3, 4, 3, 2, 1, true, rng);
    add_module_case(r, "nn/module/conv2d", s, randn_inputs({Shape{2, 3, 5, 5}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
  }
  {
    auto s = new_store();
    Rng rng(9);
    auto m = std::make_shared<Encoder32>(s->scope("enc"), 2, 3, 4, rng);
    add_module_case(r, "nn/module/encoder32", s, randn_inputs({Shape{2, 2, 32, 32}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
  }
}

void attention_module_cases(GradcheckRegistry& r) {
  struct M {
    const char* name;
    bool bias, batch_first;
    int mode;  // 0 self, 1 key == value, 2 all separate
    Shape q, kv;
    Tensor mask;
    bool causal;
    real dropout;
  };
  const M ms[] = {
      {"nn/module/mha_self", true, false, 0, Shape{4, 2, 8}, Shape{4, 2, 8}, {}, false, 0},
      {"nn/module/mha_self_nobias_causal", false, true, 0, Shape{2, 4, 8}, Shape{2, 4, 8}, {}, true, 0},
      {"nn/module/mha_cross_mask", true, true, 1, Shape{2, 3, 8}, Shape{2, 5, 8}, padding_mask(2, 5, {{0, 1}, {1, 4}}), false, 0},
      {"nn/module/mha_separate", true, false, 2, Shape{3, 2, 8}, Shape{4, 2, 8}, {}, false, 0},
      {"nn/module/mha_self_dropout", true, true, 0, Shape{2, 4, 8}, Shape{2, 4, 8}, padding_mask(2, 4, {{1, 0}}), false, real(0.25)},
  };
  for (const M& c : ms) {
    auto s = new_store();
    Rng rng(10);
    auto m = std::make_shared<MultiheadAttention>(s->scope("attn"),
                                                  MultiheadAttentionOptions{8, 2, c.bias, c.batch_first, c.dropout}, rng);
    std::vector<Shape> shapes{c.q};
    if (c.mode >= 1) shapes.push_back(c.kv);
    if (c.mode == 2) shapes.push_back(c.kv);
    const Tensor mask = c.mask;
    const int mode = c.mode;
    const bool causal = c.causal;
    const bool drop = c.dropout > 0;
    add_module_case(r, c.name, s, randn_inputs(shapes), {}, [m, mask, mode, causal, drop](const ParamVars& pv, std::span<const Var> d) {
      const Var kpm = mask.numel() ? pv.tape().constant(mask) : Var{};
      Rng dr(3);
      Rng* rng = drop ? &dr : nullptr;
      if (mode == 0) return m->forward(pv, d[0], d[0], d[0], kpm, causal, rng);
      if (mode == 1) return m->forward(pv, d[0], d[1], d[1], kpm, causal, rng);
      return m->forward(pv, d[0], d[1], d[2], kpm, causal, rng);
    });
  }
}

TransformerLayerOptions small_layer(Activation act, bool batch_first, bool norm_first) {
  TransformerLayerOptions o;
  o.d_model = 8, o.heads = 2, o.dim_feedforward = 16, o.dropout = 0, o.activation = act;
  o.batch_first = batch_first, o.norm_first = norm_first;
  return o;
}

void transformer_cases(GradcheckRegistry& r) {
  {
    auto s = new_store();
    Rng rng(11);
    auto m = std::make_shared<TransformerEncoderLayer>(s->scope("enc"), small_layer(Activation::kGelu, false, false), rng);
    add_module_case(r, "nn/module/encoder_layer_gelu", s, randn_inputs({Shape{4, 2, 8}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
    const Tensor mask = padding_mask(2, 4, {{0, 3}, {1, 1}, {1, 2}});
    add_module_case(r, "nn/module/encoder_layer_gelu_mask", s, randn_inputs({Shape{4, 2, 8}}), {},
                    [m, mask](const ParamVars& pv, std::span<const Var> d) {
                      return m->forward(pv, d[0], {pv.tape().constant(mask), false});
                    });
  }
  {
    auto s = new_store();
    Rng rng(12);
    auto m = std::make_shared<TransformerEncoderLayer>(s->scope("enc"), small_layer(Activation::kRelu, true, false), rng);
    const Tensor mask = padding_mask(2, 5, {{0, 0}, {1, 4}});
    add_module_case(r, "nn/module/encoder_layer_relu_bf_mask", s, randn_inputs({Shape{2, 5, 8}}), {},
                    [m, mask](const ParamVars& pv, std::span<const Var> d) {
                      return m->forward(pv, d[0], {pv.tape().constant(mask), false});
                    });
  }
  {
    auto s = new_store();
    Rng rng(13);
    auto m = std::make_shared<TransformerEncoderLayer>(s->scope("enc"), small_layer(Activation::kGelu, true, true), rng);
    add_module_case(r, "nn/module/encoder_layer_norm_first_causal", s, randn_inputs({Shape{2, 3, 8}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0], {Var{}, true}); });
  }
  {
    auto s = new_store();
    Rng rng(14);
    TransformerLayerOptions o = small_layer(Activation::kGelu, false, false);
    o.dropout = real(0.2);
    auto m = std::make_shared<TransformerEncoderLayer>(s->scope("enc"), o, rng);
    add_module_case(r, "nn/module/encoder_layer_dropout", s, randn_inputs({Shape{3, 2, 8}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) {
                      Rng drop(21);
                      return m->forward(pv, d[0], {}, &drop);
                    });
  }
  {
    // Two stacked layers, as the VAE's encoders stack them.
    auto s = new_store();
    Rng rng(15);
    auto l0 = std::make_shared<TransformerEncoderLayer>(s->scope("layers.0"), small_layer(Activation::kGelu, false, false), rng);
    auto l1 = std::make_shared<TransformerEncoderLayer>(s->scope("layers.1"), small_layer(Activation::kGelu, false, false), rng);
    add_module_case(r, "nn/module/encoder_stack2", s, randn_inputs({Shape{3, 2, 8}}), {},
                    [l0, l1](const ParamVars& pv, std::span<const Var> d) { return l1->forward(pv, l0->forward(pv, d[0])); });
  }
  {
    auto s = new_store();
    Rng rng(16);
    auto m = std::make_shared<TransformerDecoderLayer>(s->scope("dec"), small_layer(Activation::kGelu, false, false), rng);
    const Tensor mask = padding_mask(2, 5, {{0, 4}, {1, 0}, {1, 2}});
    add_module_case(r, "nn/module/decoder_layer_causal_mask", s, randn_inputs({Shape{3, 2, 8}, Shape{5, 2, 8}}), {},
                    [m, mask](const ParamVars& pv, std::span<const Var> d) {
                      return m->forward(pv, d[0], d[1], {Var{}, true}, {pv.tape().constant(mask), false});
                    });
    add_module_case(r, "nn/module/decoder_layer_single_memory", s, randn_inputs({Shape{4, 2, 8}, Shape{1, 2, 8}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0], d[1]); });
  }
  {
    auto s = new_store();
    Rng rng(17);
    auto m = std::make_shared<TransformerDecoderLayer>(s->scope("dec"), small_layer(Activation::kRelu, true, true), rng);
    const Tensor tmask = padding_mask(2, 3, {{1, 2}});
    add_module_case(r, "nn/module/decoder_layer_norm_first_bf", s, randn_inputs({Shape{2, 3, 8}, Shape{2, 4, 8}}), {},
                    [m, tmask](const ParamVars& pv, std::span<const Var> d) {
                      return m->forward(pv, d[0], d[1], {pv.tape().constant(tmask), false});
                    });
  }
  for (bool qkv_bias : {false, true}) {
    auto s = new_store();
    Rng rng(18);
    ViTBlockOptions o;
    o.dim = 8, o.heads = 2, o.mlp_hidden = 16, o.qkv_bias = qkv_bias, o.eps = qkv_bias ? real(1e-6) : real(1e-5);
    auto m = std::make_shared<ViTBlock>(s->scope("blocks.0"), o, rng);
    add_module_case(r, std::string("nn/module/vit_block") + (qkv_bias ? "_qkv_bias" : ""), s, randn_inputs({Shape{2, 5, 8}}), {},
                    [m](const ParamVars& pv, std::span<const Var> d) { return m->forward(pv, d[0]); });
  }
}

}  // namespace

void register_nn_cases(GradcheckRegistry& r) {
  linear_act_cases(r);
  add_norm_cases(r);
  attention_cases(r);
  embedding_cases(r);
  basic_module_cases(r);
  attention_module_cases(r);
  transformer_cases(r);
}

PONY_NS_END

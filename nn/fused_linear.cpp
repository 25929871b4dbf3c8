// fused_linear.cpp: the fused linear + bias + activation node; see fused_linear.h.
//
// Shapes: x viewed as [R, I] (R = product of the leading dims), w [O, I], y [R, O].
// Elementwise passes are templated on the activation so the inner loops have no switch. Short
// products (R < O) are split by columns into units of our own (see below), tall ones use gemm()
// with the bias and activation as its epilogue, and tall ones with few inputs skip the GEMM.
// Bias gradients sum each column in row order, or per fixed block of rows with the blocks added
// in order, so the bits do not depend on the thread count.
#include "nn/fused_linear.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "autodiff/gemm.h"
#include "autodiff/ops_linalg.h"
#include "autodiff/ops_elementwise.h"
#include "autodiff/thread_pool.h"
#include "nn/fused_math.h"
#include "nn/fused_parallel.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 1 << 14;  // elements per thread chunk of the elementwise passes

constexpr real kInvSqrt2 = real(0.70710678118654752);
constexpr real kInvSqrt2Pi = real(0.3989422804014327);
constexpr real kSqrt2OverPi = real(0.7978845608028654);

struct FusedLinearAttrs {
  real* z;         // pre-activation [R, O], saved for GELU only
  const real* wt;  // W^T [I, O] of the few-input path (its forward's), for dx; else null
  int64_t R;
  int32_t I, O;    // shape dims are int32 (shape.h); keeps the attrs in Node::kAttrBytes in double
  real slope;
  Activation act;
  bool has_b;
};

template <Activation A>
inline real act_f(real z, real slope) {
  if constexpr (A == Activation::kNone) return z;
  if constexpr (A == Activation::kRelu) return z > 0 ? z : real(0);
  if constexpr (A == Activation::kLeakyRelu) return z > 0 ? z : slope * z;
  if constexpr (A == Activation::kGelu) return real(0.5) * z * (real(1) + erf_fast(z * kInvSqrt2));
  if constexpr (A == Activation::kGeluTanh)
    return real(0.5) * z * (real(1) + std::tanh(kSqrt2OverPi * (z + real(0.044715) * z * z * z)));
  if constexpr (A == Activation::kSigmoid) {
    if (z >= 0) return real(1) / (real(1) + std::exp(-z));
    const real e = std::exp(z);
    return e / (real(1) + e);
  }
  if constexpr (A == Activation::kTanh) return std::tanh(z);
  return z;
}

// dy/dz from z (GELU variants) or from y (the rest: for ReLU/LeakyReLU with slope >= 0, y > 0
// exactly when z > 0).
template <Activation A>
inline real act_df(real z, real y, real slope) {
  if constexpr (A == Activation::kNone) return 1;
  if constexpr (A == Activation::kRelu) return y > 0 ? real(1) : real(0);
  if constexpr (A == Activation::kLeakyRelu) return y > 0 ? real(1) : slope;
  if constexpr (A == Activation::kGelu)
    return real(0.5) * (real(1) + erf_fast(z * kInvSqrt2)) + z * kInvSqrt2Pi * exp_nonpositive(real(-0.5) * z * z);
  if constexpr (A == Activation::kGeluTanh) {
    const real u = kSqrt2OverPi * (z + real(0.044715) * z * z * z);
    const real th = std::tanh(u);
    const real du = kSqrt2OverPi * (real(1) + real(3 * 0.044715) * z * z);
    return real(0.5) * (real(1) + th) + real(0.5) * z * (real(1) - th * th) * du;
  }
  if constexpr (A == Activation::kSigmoid) return y * (real(1) - y);
  if constexpr (A == Activation::kTanh) return real(1) - y * y;
  return 1;
}

constexpr bool keeps_z(Activation a) { return a == Activation::kGelu || a == Activation::kGeluTanh; }

// Splitting the products ourselves: short, wide products (few token rows, as in the
// transformers) are cut into a few blocks of columns, each on gemm_serial, so every block packs
// the small activation matrix once and its own share of the weight, and runs the elementwise
// pass on its block while it is in cache. Blocks are claimed dynamically (fused_parallel.h).
// Each element of C is still summed over K in the same order whatever the split, so the bits do
// not depend on the thread count. Tall products (many rows, the coordinate MLPs) go to gemm(),
// which splits rows.
constexpr double kSplitFlops = 1e6;
// Up to this many rows, re-packing x once per unit costs less than gemm()'s splits.
constexpr int64_t kShortRows = 256;

bool is_short(int64_t R, int64_t O) { return R < O && R <= kShortRows; }
constexpr int64_t kUnitsPerThread = 2;  // a late thread costs at most a fraction of a product

// Units of at least min_tiles 32-wide tiles each. A unit that splits columns (the forward, dx)
// packs the whole activation matrix for itself, so it should run at least 4 tiles off each pack.
int64_t units_for(double flops, int64_t n, int64_t min_tiles = 1) {
  if (flops < kSplitFlops) return 1;
  const int64_t tiles = (n + 31) / 32;
  return std::max<int64_t>(1, std::min<int64_t>(tiles / min_tiles, kUnitsPerThread * ThreadPool::global().size()));
}
constexpr int64_t kColumnUnitTiles = 4;

// Unit u of [0, n) in `units` pieces, boundaries on multiples of 32 (the kernel's tile width).
inline void unit_range(int64_t n, int64_t units, int64_t u, int64_t& b, int64_t& e) {
  const int64_t tiles = (n + 31) / 32;
  b = std::min(n, tiles * u / units * 32);
  e = std::min(n, tiles * (u + 1) / units * 32);
}

template <class F>
void for_rows(int64_t R, int64_t O, F&& f) {
  const int64_t grain = std::max<int64_t>(1, kGrain / std::max<int64_t>(O, 1));
  ThreadPool::global().parallel_for(0, R, grain, [&](int64_t r0, int64_t r1) { f(r0, r1); });
}

// Y holds x W^T; adds the bias, keeps z when asked, applies the activation in place, on rows
// [r0, r1) and columns [c0, c1). Separate branch-free passes over the (cache-hot) row, so each
// vectorises.
template <Activation A>
void epilogue(real* Y, real* Z, const real* bias, int64_t O, real slope, int64_t r0, int64_t r1, int64_t c0,
              int64_t c1) {
  for (int64_t r = r0; r < r1; ++r) {
    real* y = Y + r * O;
    if (bias)
      for (int64_t c = c0; c < c1; ++c) y[c] += bias[c];
    if (Z) std::memcpy(Z + r * O + c0, y + c0, sizeof(real) * static_cast<size_t>(c1 - c0));
    if constexpr (A != Activation::kNone)
      for (int64_t c = c0; c < c1; ++c) y[c] = act_f<A>(y[c], slope);
  }
}

template <Activation A>
void make_dz(real* dz, const real* G, const real* Y, const real* Z, int64_t O, real slope, int64_t r0, int64_t r1,
             int64_t c0, int64_t c1) {
  for (int64_t r = r0; r < r1; ++r) {
    const int64_t o = r * O;
    if constexpr (keeps_z(A)) {
      for (int64_t c = c0; c < c1; ++c) dz[o + c] = G[o + c] * act_df<A>(Z[o + c], real(0), slope);
    } else {
      for (int64_t c = c0; c < c1; ++c) dz[o + c] = G[o + c] * act_df<A>(real(0), Y[o + c], slope);
    }
  }
}

template <class F>
void dispatch(Activation a, F&& f) {
  switch (a) {
    case Activation::kNone: f.template operator()<Activation::kNone>(); return;
    case Activation::kRelu: f.template operator()<Activation::kRelu>(); return;
    case Activation::kLeakyRelu: f.template operator()<Activation::kLeakyRelu>(); return;
    case Activation::kGelu: f.template operator()<Activation::kGelu>(); return;
    case Activation::kGeluTanh: f.template operator()<Activation::kGeluTanh>(); return;
    case Activation::kSigmoid: f.template operator()<Activation::kSigmoid>(); return;
    case Activation::kTanh: f.template operator()<Activation::kTanh>(); return;
  }
}

// ---- tall products with few inputs (the first layer of a coordinate MLP: I = 3 for a point) ----
// A GEMM with K = I this small is a pass over memory, not arithmetic: the forward computes each
// row of y directly from W^T (I rows of O, in cache), and the backward never stores dz: one pass
// over blocks of rows forms each row of dz in L1 and adds it into that block's partial sums of
// dW and db (and its dot products with W into dx). Blocks are a fixed number of rows and their
// partials are added in block order, so the bits do not depend on the thread count.
constexpr int64_t kSmallIn = 16;
constexpr int64_t kBlockRows = 256;

bool is_small_in(int64_t R, int64_t I, int64_t O) { return I <= kSmallIn && !is_short(R, O); }

template <Activation A>
void small_in_forward_rows(const real* __restrict X, const real* __restrict Wt, const real* bias, real* __restrict Y,
                           real* Z, int64_t I, int64_t O, real slope, int64_t r0, int64_t r1) {
  for (int64_t r = r0; r < r1; ++r) {
    real* __restrict y = Y + r * O;
    const real* x = X + r * I;
    if (bias) std::memcpy(y, bias, sizeof(real) * size_t(O));
    else std::fill(y, y + O, real(0));
    for (int64_t i = 0; i < I; ++i) {
      const real xi = x[i];
      const real* __restrict w = Wt + i * O;
      for (int64_t c = 0; c < O; ++c) y[c] += xi * w[c];
    }
    epilogue<A>(Y, Z, nullptr, O, slope, r, r + 1, 0, O);
  }
}

// Partials of block b: dW^T rows [I, O] then db [O], at part + b * (I + 1) * O.
template <Activation A>
void small_in_backward_block(const real* G, const real* Y, const real* Zs, const real* X, const real* Wt, real slope,
                             int64_t I, int64_t O, int64_t r0, int64_t r1, real* __restrict dz, real* __restrict part,
                             real* gx, real beta_x) {
  real* __restrict pw = part;
  real* __restrict pb = part + I * O;
  std::fill(part, part + (I + 1) * O, real(0));
  for (int64_t r = r0; r < r1; ++r) {
    make_dz<A>(dz, G + r * O, Y + r * O, Zs ? Zs + r * O : nullptr, O, slope, 0, 1, 0, O);
    for (int64_t c = 0; c < O; ++c) pb[c] += dz[c];
    const real* x = X + r * I;
    for (int64_t i = 0; i < I; ++i) {
      const real xi = x[i];
      real* __restrict w = pw + i * O;
      for (int64_t c = 0; c < O; ++c) w[c] += dz[c] * xi;
    }
    if (gx)
      for (int64_t i = 0; i < I; ++i) {
        const real* __restrict w = Wt + i * O;
        real s = 0;
        for (int64_t c = 0; c < O; ++c) s += dz[c] * w[c];
        real& g = gx[r * I + i];
        g = beta_x == real(0) ? s : g + s;
      }
  }
}

// Block partials part[b * n, +n) summed in block order into part[0, n) (the bits do not depend on
// the thread count that filled them).
void sum_block_partials(real* part, int64_t blocks, int64_t n) {
  for (int64_t j = 0; j < n; ++j) {
    real s = 0;
    for (int64_t b = 0; b < blocks; ++b) s += part[b * n + j];
    part[j] = s;
  }
}

// W [O, I] -> W^T [I, O] in the tape's arena.
real* transpose_weight(Tape& t, const real* W, int64_t O, int64_t I) {
  real* Wt = t.alloc(I * O);
  for (int64_t o = 0; o < O; ++o)
    for (int64_t i = 0; i < I; ++i) Wt[i * O + o] = W[o * I + i];
  return Wt;
}

void small_in_backward(Tape& t, const FusedLinearAttrs& at, const Node& n, const real* X, real* gx, real beta_x,
                       real* gw, real beta_w, real* gb) {
  const int64_t R = at.R, I = at.I, O = at.O;
  const int64_t blocks = (R + kBlockRows - 1) / kBlockRows;
  const real* Wt = gx ? at.wt : nullptr;
  real* part = t.alloc(blocks * (I + 1) * O);
  real* dz = t.alloc(blocks * O);  // one row of dz per block
  ThreadPool::global().parallel_for(0, blocks, 1, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      const int64_t r0 = b * kBlockRows, r1 = std::min(R, r0 + kBlockRows);
      dispatch(at.act, [&]<Activation A>() {
        small_in_backward_block<A>(n.grad, n.value, at.z, X, Wt, at.slope, I, O, r0, r1, dz + b * O,
                                   part + b * (I + 1) * O, gx, beta_x);
      });
    }
  });
  sum_block_partials(part, blocks, (I + 1) * O);
  if (gw)
    for (int64_t o = 0; o < O; ++o)
      for (int64_t i = 0; i < I; ++i) {
        real& g = gw[o * I + i];
        g = beta_w == real(0) ? part[i * O + o] : g + part[i * O + o];  // a fresh buffer is not read
      }
  if (gb)
    for (int64_t o = 0; o < O; ++o) gb[o] += part[I * O + o];
}

// dz = dy * act'(.) on blocks of kBlockRows rows in parallel, each block also summing its columns
// into partial[b * O, +O); db then adds the partials in block order (the bits do not depend on the
// thread count). Fusing the sums saves a pass over dz.
void make_dz_and_bias_grad(Tape& t, const FusedLinearAttrs& at, const Node& n, real* dz, real* gb) {
  const int64_t R = at.R, O = at.O;
  const int64_t blocks = (R + kBlockRows - 1) / kBlockRows;
  real* part = gb ? t.alloc(blocks * O) : nullptr;
  const int64_t grain = std::max<int64_t>(1, kGrain / (kBlockRows * O));
  ThreadPool::global().parallel_for(0, blocks, grain, [&](int64_t b0, int64_t b1) {
    for (int64_t b = b0; b < b1; ++b) {
      const int64_t r0 = b * kBlockRows, r1 = std::min(R, r0 + kBlockRows);
      dispatch(at.act, [&]<Activation A>() { make_dz<A>(dz, n.grad, n.value, at.z, O, at.slope, r0, r1, 0, O); });
      if (!part) continue;
      real* __restrict p = part + b * O;
      std::fill(p, p + O, real(0));
      for (int64_t r = r0; r < r1; ++r) {
        const real* __restrict d = dz + r * O;
        for (int64_t c = 0; c < O; ++c) p[c] += d[c];
      }
    }
  });
  if (!part) return;
  sum_block_partials(part, blocks, O);
  for (int64_t c = 0; c < O; ++c) gb[c] += part[c];
}


void linear_act_backward(Tape& t, const Node& n) {
  const FusedLinearAttrs at = Tape::attrs<FusedLinearAttrs>(n);
  const int64_t R = at.R, I = at.I, O = at.O;
  // dx is written by one product over all of it, so a first writer skips the zero fill (beta 0);
  // unless x is also w or b, whose products would then add into an unfilled buffer.
  const int32_t ix = t.input_id(n, 0);
  const bool x_distinct = ix != t.input_id(n, 1) && !(at.has_b && ix == t.input_id(n, 2));
  bool gx_fresh = false;
  real* gx = x_distinct ? t.grad_for_overwrite(ix, gx_fresh) : t.grad_of(ix);
  const real beta_x = gx_fresh ? real(0) : real(1);
  // dW and db are written whole too: a parameter bound with ParamGrad::kOverwrite (no zero_grad)
  // comes fresh to its first writer. x doubling as w was taken above and is not fresh again.
  bool gw_fresh = false, gb_fresh = false;
  real* gw = t.grad_for_overwrite(t.input_id(n, 1), gw_fresh);
  real* gb = at.has_b ? t.grad_for_overwrite(t.input_id(n, 2), gb_fresh) : nullptr;
  if (gb && gb_fresh) std::fill(gb, gb + O, real(0));  // O floats: sums below add into it
  const real beta_w = gw_fresh ? real(0) : real(1);
  if (!gx && !gw && !gb) return;
  const real* X = t.input(n, 0).value;
  const real* W = t.input(n, 1).value;
  const real* dz = n.grad;
  if (is_small_in(R, I, O)) {
    small_in_backward(t, at, n, X, gx, beta_x, gw, beta_w, gb);
    return;
  }
  real* buf = at.act != Activation::kNone ? t.alloc(R * O) : nullptr;
  auto fill_dz = [&](int64_t r0, int64_t r1, int64_t c0, int64_t c1) {
    if (buf) dispatch(at.act, [&]<Activation A>() { make_dz<A>(buf, n.grad, n.value, at.z, O, at.slope, r0, r1, c0, c1); });
  };
  if (buf) dz = buf;
  const double flops = 2.0 * double(R) * double(I) * double(O);
  if (!is_short(R, O)) {  // tall: blocks of rows in parallel for dz and db, then the library's splits
    if (buf) make_dz_and_bias_grad(t, at, n, buf, gb);
    else if (gb) add_column_sums(dz, R, O, gb);
    if (gx) gemm(false, false, R, I, O, real(1), dz, O, W, I, beta_x, gx, I);
    if (gw) gemm(true, false, O, I, R, real(1), dz, O, X, I, beta_w, gw, I);
    return;
  }
  // Short: dz first (only with an activation; otherwise it is the incoming gradient), then ONE
  // region whose units are either rows [o0, o1) of dW with their part of db, or columns [i0, i1)
  // of dx; all of them only read dz.
  const int64_t units_o = units_for(flops, O);
  if (buf)
    run_units(units_o, [&](int64_t u) {
      int64_t o0, o1;
      unit_range(O, units_o, u, o0, o1);
      fill_dz(0, R, o0, o1);
    });
  const int64_t uo = gw || gb ? units_o : 0;
  const int64_t ui = gx ? units_for(flops, I, kColumnUnitTiles) : 0;
  run_units(uo + ui, [&](int64_t u) {
    if (u < uo) {
      int64_t o0, o1;
      unit_range(O, uo, u, o0, o1);
      if (o0 >= o1) return;
      if (gw) gemm_serial(true, false, o1 - o0, I, R, real(1), dz + o0, O, X, I, beta_w, gw + o0 * I, I);
      if (gb)
        for (int64_t r = 0; r < R; ++r)
          for (int64_t c = o0; c < o1; ++c) gb[c] += dz[r * O + c];
      return;
    }
    int64_t i0, i1;
    unit_range(I, ui, u - uo, i0, i1);
    if (i0 < i1) gemm_serial(false, false, R, i1 - i0, O, real(1), dz, O, W + i0, I, beta_x, gx + i0, I);
  });
}

}  // namespace

const char* activation_name(Activation a) {
  switch (a) {
    case Activation::kNone: return "none";
    case Activation::kRelu: return "relu";
    case Activation::kLeakyRelu: return "leaky_relu";
    case Activation::kGelu: return "gelu";
    case Activation::kGeluTanh: return "gelu_tanh";
    case Activation::kSigmoid: return "sigmoid";
    case Activation::kTanh: return "tanh";
  }
  return "?";
}

Activation parse_activation(std::string_view name) {
  for (Activation a : {Activation::kNone, Activation::kRelu, Activation::kLeakyRelu, Activation::kGelu,
                       Activation::kGeluTanh, Activation::kSigmoid, Activation::kTanh})
    if (name == activation_name(a)) return a;
  throw_error("activation: unknown name '", name,
              "' (expected none, relu, leaky_relu, gelu, gelu_tanh, sigmoid or tanh)");
}

Var activate(Var x, Activation a, real slope) {
  switch (a) {
    case Activation::kNone: return x;
    case Activation::kRelu: return relu(x);
    case Activation::kLeakyRelu: return leaky_relu(x, slope);
    case Activation::kGelu: return gelu(x);
    case Activation::kGeluTanh: return gelu_tanh(x);
    case Activation::kSigmoid: return sigmoid(x);
    case Activation::kTanh: return tanh(x);
  }
  return x;
}

Activation linear_act_activation(const Node& n) {
  PONY_CHECK(std::strcmp(n.op, "linear_act") == 0, "linear_act_activation: node is a '", n.op, "'");
  return Tape::attrs<FusedLinearAttrs>(n).act;
}

Var linear_act(Var x, Var w, Var b, Activation act, real slope) {
  PONY_CHECK(x.valid() && w.valid() && x.tape == w.tape && (!b.valid() || b.tape == x.tape),
             "linear_act: operands on different tapes (or empty)");
  const Shape xs = x.shape(), ws = w.shape();
  PONY_CHECK(ws.ndim == 2, "linear_act: weight must be [out, in], got ", ws.str(), " for x ", xs.str());
  PONY_CHECK(xs.ndim >= 1 && xs.dims[xs.ndim - 1] == ws.dims[1], "linear_act: x ", xs.str(), " vs weight ",
             ws.str(), " (expected x [..., ", ws.dims[1], "])");
  const int64_t I = ws.dims[1], O = ws.dims[0];
  if (b.valid())
    PONY_CHECK(b.ndim() == 1 && b.shape()[0] == O, "linear_act: bias ", b.shape().str(), " vs weight ", ws.str(),
               " (expected [", O, "])");
  PONY_CHECK(act != Activation::kLeakyRelu || slope >= 0, "linear_act: leaky_relu slope ", slope,
             " must be >= 0 (the backward reads the sign of the output)");
  int64_t R = 1;
  for (int i = 0; i + 1 < xs.ndim; ++i) R *= xs.dims[i];
  Shape ys = xs;
  ys.dims[ys.ndim - 1] = static_cast<int32_t>(O);

  Tape& t = *x.tape;
  Var y = b.valid() ? t.record("linear_act", ys, {x, w, b}, &linear_act_backward)
                    : t.record("linear_act", ys, {x, w}, &linear_act_backward);
  const bool saving = y.requires_grad();
  real* Z = saving && keeps_z(act) ? t.alloc(R * O) : nullptr;
  real* Y = y.data();
  const real* X = x.data();
  const real* Wp = w.data();
  const real* bias = b.valid() ? b.data() : nullptr;
  const bool plain = act == Activation::kNone && !bias;
  const bool small_in = is_small_in(R, I, O);
  const real* Wt = small_in ? transpose_weight(t, Wp, O, I) : nullptr;  // the backward's dx reuses it
  t.attrs<FusedLinearAttrs>(y) = {Z, Wt, R, int32_t(I), int32_t(O), slope, act, b.valid()};
  if (small_in) {
    for_rows(R, O, [&](int64_t r0, int64_t r1) {
      dispatch(act, [&]<Activation A>() { small_in_forward_rows<A>(X, Wt, bias, Y, Z, I, O, slope, r0, r1); });
    });
    return y;
  }
  if (!is_short(R, O)) {  // tall: the library's GEMM, with bias and activation on each block as it completes
    auto finish = [&](int64_t r0, int64_t r1, int64_t c0, int64_t c1) {
      dispatch(act, [&]<Activation A>() { epilogue<A>(Y, Z, bias, O, slope, r0, r1, c0, c1); });
    };
    const GemmEpilogue ep{[](void* f, int64_t r0, int64_t r1, int64_t c0, int64_t c1) {
                            (*static_cast<decltype(finish)*>(f))(r0, r1, c0, c1);
                          },
                          &finish};
    gemm(false, true, R, O, I, real(1), X, I, Wp, I, real(0), Y, O, plain ? nullptr : &ep);
    return y;
  }
  const int64_t units = units_for(2.0 * double(R) * double(I) * double(O), O, kColumnUnitTiles);
  run_units(units, [&](int64_t u) {
    int64_t o0, o1;
    unit_range(O, units, u, o0, o1);
    if (o0 >= o1) return;
    gemm_serial(false, true, R, o1 - o0, I, real(1), X, I, Wp + o0 * I, I, real(0), Y + o0, O);
    if (!plain) dispatch(act, [&]<Activation A>() { epilogue<A>(Y, Z, bias, O, slope, 0, R, o0, o1); });
  });
  return y;
}

PONY_NS_END

// ops_elementwise.cpp: unary and broadcasting binary elementwise ops with their backward.
//
// Each unary op is a small struct with f(x, attrs) and df(x, y, attrs) = dy/dx (y = f(x) is passed
// so that exp, sigmoid, tanh and sqrt reuse their output). One template records and runs them.
#include "autodiff/ops_elementwise.h"

#include <algorithm>
#include <cmath>

#include "autodiff/broadcast.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 1 << 15;  // elements per thread chunk; smaller tensors run inline

struct UnaryAttrs {
  real p0, p1;
};

template <class F>
void parallel_elements(int64_t n, F&& f) {
  ThreadPool::global().parallel_for(0, n, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) f(i);
  });
}

template <class Op>
void unary_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  const real* x = t.input(n, 0).value;
  const real* y = n.value;
  const real* g = n.grad;
  const UnaryAttrs at = Tape::attrs<UnaryAttrs>(n);
  parallel_elements(n.numel(), [&](int64_t i) { ga[i] += g[i] * Op::df(x[i], y[i], at); });
}

template <class Op>
Var unary(Var a, real p0 = 0, real p1 = 0) {
  Tape& t = *a.tape;
  const Shape shape = a.shape();
  Var out = t.record(Op::name, shape, {a}, &unary_backward<Op>);
  const UnaryAttrs at{p0, p1};
  t.attrs<UnaryAttrs>(out) = at;
  const real* x = a.data();
  real* y = out.data();
  parallel_elements(shape.numel(), [&](int64_t i) { y[i] = Op::f(x[i], at); });
  return out;
}

using A = const UnaryAttrs&;
constexpr real kSqrt2 = real(1.4142135623730951);
constexpr real kInvSqrt2Pi = real(0.3989422804014327);
constexpr real kSqrt2OverPi = real(0.7978845608028654);

struct Neg { static constexpr const char* name = "neg";
  static real f(real x, A) { return -x; } static real df(real, real, A) { return -1; } };
struct Exp { static constexpr const char* name = "exp";
  static real f(real x, A) { return std::exp(x); } static real df(real, real y, A) { return y; } };
struct Log { static constexpr const char* name = "log";
  static real f(real x, A) { return std::log(x); } static real df(real x, real, A) { return real(1) / x; } };
struct Sqrt { static constexpr const char* name = "sqrt";
  static real f(real x, A) { return std::sqrt(x); } static real df(real, real y, A) { return real(0.5) / y; } };
struct Rsqrt { static constexpr const char* name = "rsqrt";
  static real f(real x, A) { return real(1) / std::sqrt(x); }
  static real df(real x, real y, A) { return real(-0.5) * y / x; } };
struct Pow { static constexpr const char* name = "pow";
  static real f(real x, A a) { return std::pow(x, a.p0); }
  static real df(real x, real, A a) { return a.p0 == 0 ? real(0) : a.p0 * std::pow(x, a.p0 - 1); } };
struct Abs { static constexpr const char* name = "abs";
  static real f(real x, A) { return std::abs(x); }
  static real df(real x, real, A) { return x > 0 ? real(1) : (x < 0 ? real(-1) : real(0)); } };
struct Square { static constexpr const char* name = "square";
  static real f(real x, A) { return x * x; } static real df(real x, real, A) { return 2 * x; } };
struct Relu { static constexpr const char* name = "relu";
  static real f(real x, A) { return x > 0 ? x : real(0); } static real df(real x, real, A) { return x > 0 ? real(1) : real(0); } };
struct LeakyRelu { static constexpr const char* name = "leaky_relu";
  static real f(real x, A a) { return x > 0 ? x : a.p0 * x; }
  static real df(real x, real, A a) { return x > 0 ? real(1) : a.p0; } };
struct Gelu { static constexpr const char* name = "gelu";
  static real f(real x, A) { return real(0.5) * x * (real(1) + std::erf(x / kSqrt2)); }
  static real df(real x, real, A) {
    return real(0.5) * (real(1) + std::erf(x / kSqrt2)) + x * kInvSqrt2Pi * std::exp(real(-0.5) * x * x);
  } };
struct GeluTanh { static constexpr const char* name = "gelu_tanh";
  static real f(real x, A) {
    return real(0.5) * x * (real(1) + std::tanh(kSqrt2OverPi * (x + real(0.044715) * x * x * x)));
  }
  static real df(real x, real, A) {
    const real u = kSqrt2OverPi * (x + real(0.044715) * x * x * x);
    const real th = std::tanh(u);
    const real du = kSqrt2OverPi * (real(1) + real(3 * 0.044715) * x * x);
    return real(0.5) * (real(1) + th) + real(0.5) * x * (real(1) - th * th) * du;
  } };
struct Sigmoid { static constexpr const char* name = "sigmoid";
  static real f(real x, A) {
    // Split by sign so that exp never overflows.
    if (x >= 0) return real(1) / (real(1) + std::exp(-x));
    const real e = std::exp(x);
    return e / (real(1) + e);
  }
  static real df(real, real y, A) { return y * (real(1) - y); } };
struct Tanh { static constexpr const char* name = "tanh";
  static real f(real x, A) { return std::tanh(x); } static real df(real, real y, A) { return real(1) - y * y; } };
struct Softplus { static constexpr const char* name = "softplus";
  // p0 = beta, p1 = threshold: PyTorch returns x itself where beta * x > threshold.
  static real f(real x, A a) {
    const real bx = a.p0 * x;
    if (bx > a.p1) return x;
    return (std::max(bx, real(0)) + std::log1p(std::exp(-std::abs(bx)))) / a.p0;
  }
  static real df(real x, real, A a) {
    const real bx = a.p0 * x;
    if (bx > a.p1) return 1;
    return Sigmoid::f(bx, a);
  } };
struct Sin { static constexpr const char* name = "sin";
  static real f(real x, A) { return std::sin(x); } static real df(real x, real, A) { return std::cos(x); } };
struct Cos { static constexpr const char* name = "cos";
  static real f(real x, A) { return std::cos(x); } static real df(real x, real, A) { return -std::sin(x); } };
struct Clamp { static constexpr const char* name = "clamp";
  static real f(real x, A a) { return x < a.p0 ? a.p0 : (x > a.p1 ? a.p1 : x); }
  static real df(real x, real, A a) { return (x > a.p0 && x < a.p1) ? real(1) : real(0); } };
struct AddScalar { static constexpr const char* name = "add_scalar";
  static real f(real x, A a) { return x + a.p0; } static real df(real, real, A) { return 1; } };
struct MulScalar { static constexpr const char* name = "mul_scalar";
  static real f(real x, A a) { return x * a.p0; } static real df(real, real, A a) { return a.p0; } };
struct RsubScalar { static constexpr const char* name = "rsub_scalar";
  static real f(real x, A a) { return a.p0 - x; } static real df(real, real, A) { return -1; } };

// ---- binary ----

enum class BinOp { kAdd, kSub, kMul, kDiv };

struct BinaryAttrs {
  BinOp op;
};

inline real apply(BinOp op, real a, real b) {
  switch (op) {
    case BinOp::kAdd: return a + b;
    case BinOp::kSub: return a - b;
    case BinOp::kMul: return a * b;
    case BinOp::kDiv: return a / b;
  }
  return 0;
}

void binary_backward(Tape& t, const Node& n) {
  const Node& na = t.input(n, 0);
  const Node& nb = t.input(n, 1);
  real* ga = t.input_grad(n, 0);
  real* gb = t.input_grad(n, 1);
  const BinOp op = Tape::attrs<BinaryAttrs>(n).op;
  const BroadcastPlan plan(na.shape, nb.shape, n.op);
  const real* a = na.value;
  const real* b = nb.value;
  const real* g = n.grad;
  auto da = [&](int64_t i, int64_t ia, int64_t ib) -> real {
    switch (op) {
      case BinOp::kAdd: case BinOp::kSub: return g[i];
      case BinOp::kMul: return g[i] * b[ib];
      case BinOp::kDiv: return g[i] / b[ib];
    }
    (void)ia;
    return 0;
  };
  auto db = [&](int64_t i, int64_t ia, int64_t ib) -> real {
    switch (op) {
      case BinOp::kAdd: return g[i];
      case BinOp::kSub: return -g[i];
      case BinOp::kMul: return g[i] * a[ia];
      case BinOp::kDiv: return -g[i] * a[ia] / (b[ib] * b[ib]);
    }
    return 0;
  };
  if (plan.kind == BroadcastPlan::kSame) {
    parallel_elements(plan.n, [&](int64_t i) {
      if (ga) ga[i] += da(i, i, i);
      if (gb) gb[i] += db(i, i, i);
    });
    return;
  }
  // An operand of the output's shape takes one term per element: any chunking will do.
  real* const ga_full = plan.na == plan.n ? ga : nullptr;
  real* const gb_full = plan.nb == plan.n ? gb : nullptr;
  if (ga_full || gb_full)
    ThreadPool::global().parallel_for(0, plan.n, kGrain, [&](int64_t lo, int64_t hi) {
      plan.for_each(lo, hi, [&](int64_t i, int64_t ia, int64_t ib) {
        if (ga_full) ga_full[ia] += da(i, ia, ib);
        if (gb_full) gb_full[ib] += db(i, ia, ib);
      });
    });
  // A broadcast operand receives sums over its stretched dims, each in output order (fixed
  // bits). A prefix operand's elements sum disjoint runs of the output: parallel over them.
  real* const ga_sum = ga_full ? nullptr : ga;
  real* const gb_sum = gb_full ? nullptr : gb;
  if (!ga_sum && !gb_sum) return;
  if (plan.kind == BroadcastPlan::kPrefixA || plan.kind == BroadcastPlan::kPrefixB) {
    const bool prefix_a = plan.kind == BroadcastPlan::kPrefixA;
    real* const gs = prefix_a ? ga_sum : gb_sum;
    const int64_t inner = plan.inner;
    ThreadPool::global().parallel_for(0, plan.n / inner, std::max<int64_t>(1, kGrain / inner), [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r)
        for (int64_t i = r * inner; i < (r + 1) * inner; ++i) gs[r] += prefix_a ? da(i, r, i) : db(i, i, r);
    });
    return;
  }
  const auto sum_range = [&](int64_t lo, int64_t hi) {
    plan.for_each(lo, hi, [&](int64_t i, int64_t ia, int64_t ib) {
      if (ga_sum) ga_sum[ia] += da(i, ia, ib);
      if (gb_sum) gb_sum[ib] += db(i, ia, ib);
    });
  };
  // Operands not stretched along dim 0 ([V,3,C] * [V,1,C], the forward-mode tangents times an
  // activation's slope) receive disjoint elements from each leading index: blocks of the output
  // along dim 0 run in parallel, each in order. Otherwise one serial sweep.
  const int64_t lead = plan.out.ndim > 0 ? plan.out.dims[0] : 1;
  if (lead > 1 && (!ga_sum || plan.stride_a[0] != 0) && (!gb_sum || plan.stride_b[0] != 0)) {
    const int64_t block = plan.n / lead;
    ThreadPool::global().parallel_for(0, lead, std::max<int64_t>(1, kGrain / std::max<int64_t>(block, 1)),
                                      [&](int64_t d0, int64_t d1) { sum_range(d0 * block, d1 * block); });
    return;
  }
  sum_range(0, plan.n);
}

Var binary(const char* name, BinOp op, Var a, Var b) {
  PONY_CHECK(a.tape == b.tape && a.valid(), name, ": operands on different tapes");
  Tape& t = *a.tape;
  const BroadcastPlan plan(a.shape(), b.shape(), name);
  Var out = t.record(name, plan.out, {a, b}, &binary_backward);
  t.attrs<BinaryAttrs>(out) = {op};
  const real* x = a.data();
  const real* y = b.data();
  real* z = out.data();
  // Outputs are disjoint, and for_each starts anywhere: every layout runs in parallel.
  ThreadPool::global().parallel_for(0, plan.n, kGrain, [&](int64_t lo, int64_t hi) {
    plan.for_each(lo, hi, [&](int64_t i, int64_t ia, int64_t ib) { z[i] = apply(op, x[ia], y[ib]); });
  });
  return out;
}

// ---- where ----
// Each operand is planned against the output shape, so offset_a(i) is its offset for element i.

void where_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 1);
  real* gb = t.input_grad(n, 2);
  const BroadcastPlan pc(t.input(n, 0).shape, n.shape, "where");
  const BroadcastPlan pa(t.input(n, 1).shape, n.shape, "where");
  const BroadcastPlan pb(t.input(n, 2).shape, n.shape, "where");
  const real* c = t.input(n, 0).value;
  const real* g = n.grad;
  for (int64_t i = 0; i < n.numel(); ++i) {
    if (c[pc.offset_a(i)] != 0) {
      if (ga) ga[pa.offset_a(i)] += g[i];
    } else if (gb) {
      gb[pb.offset_a(i)] += g[i];
    }
  }
}

}  // namespace

Var add(Var a, Var b) { return binary("add", BinOp::kAdd, a, b); }
Var sub(Var a, Var b) { return binary("sub", BinOp::kSub, a, b); }
Var mul(Var a, Var b) { return binary("mul", BinOp::kMul, a, b); }
Var div(Var a, Var b) { return binary("div", BinOp::kDiv, a, b); }
Var add(Var a, real s) { return unary<AddScalar>(a, s); }
Var mul(Var a, real s) { return unary<MulScalar>(a, s); }
Var rsub(real s, Var a) { return unary<RsubScalar>(a, s); }

Var neg(Var a) { return unary<Neg>(a); }
Var exp(Var a) { return unary<Exp>(a); }
Var log(Var a) { return unary<Log>(a); }
Var sqrt(Var a) { return unary<Sqrt>(a); }
Var rsqrt(Var a) { return unary<Rsqrt>(a); }
Var pow(Var a, real p) { return unary<Pow>(a, p); }
Var abs(Var a) { return unary<Abs>(a); }
Var square(Var a) { return unary<Square>(a); }
Var relu(Var a) { return unary<Relu>(a); }
Var leaky_relu(Var a, real slope) { return unary<LeakyRelu>(a, slope); }
Var gelu(Var a) { return unary<Gelu>(a); }
Var gelu_tanh(Var a) { return unary<GeluTanh>(a); }
Var sigmoid(Var a) { return unary<Sigmoid>(a); }
Var tanh(Var a) { return unary<Tanh>(a); }
Var softplus(Var a, real beta, real threshold) {
  PONY_CHECK(beta > 0, "softplus: beta must be positive, got ", beta);
  return unary<Softplus>(a, beta, threshold);
}
Var sin(Var a) { return unary<Sin>(a); }
Var cos(Var a) { return unary<Cos>(a); }
Var clamp(Var a, real lo, real hi) {
  PONY_CHECK(lo <= hi, "clamp: lo ", lo, " > hi ", hi);
  return unary<Clamp>(a, lo, hi);
}

Var step(Var a) {
  Tape& t = *a.tape;
  Var out = t.record("step", a.shape(), {a}, nullptr);
  const real* x = a.data();
  real* y = out.data();
  parallel_elements(a.numel(), [&](int64_t i) { y[i] = x[i] > 0 ? real(1) : real(0); });
  return out;
}

Var where(Var cond, Var a, Var b) {
  Tape& t = *a.tape;
  PONY_CHECK(cond.tape == a.tape && a.tape == b.tape, "where: operands on different tapes");
  const Shape out_shape = broadcast_shapes(broadcast_shapes(cond.shape(), a.shape(), "where"), b.shape(), "where");
  Var out = t.record("where", out_shape, {cond, a, b}, &where_backward);
  const BroadcastPlan pc(cond.shape(), out_shape, "where");
  const BroadcastPlan pa(a.shape(), out_shape, "where");
  const BroadcastPlan pb(b.shape(), out_shape, "where");
  const real* c = cond.data();
  const real* x = a.data();
  const real* y = b.data();
  real* z = out.data();
  for (int64_t i = 0; i < out.numel(); ++i)
    z[i] = c[pc.offset_a(i)] != 0 ? x[pa.offset_a(i)] : y[pb.offset_a(i)];
  return out;
}

PONY_NS_END

// ops_loss.cpp: pointwise losses (L1, MSE, BCE, BCE with logits) with PyTorch's semantics.
//
// pred and target must have the same shape (no broadcasting, unlike the elementwise ops); the BCE
// weight broadcasts to pred's shape. Reduction kNone returns pred's shape, kSum and kMean a 0-dim
// Var. Each loss is a struct with the elementwise value f(p, t) and its partials dp, dt; one
// template records, runs and differentiates them. Sums go through fixed-size blocks of double
// partials combined in order, so the result does not depend on the thread count.
#include "autodiff/ops_loss.h"

#include <algorithm>
#include <cmath>
#include <type_traits>

#include "autodiff/broadcast.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 1 << 14;  // elements per thread chunk; smaller tensors run inline
constexpr int64_t kBlock = 1 << 13;  // elements per partial sum (fixed: determinism)

struct L1 {
  static constexpr const char* name = "l1_loss";
  static real f(real p, real t) { return std::abs(p - t); }
  static real dp(real p, real t) { return p > t ? real(1) : (p < t ? real(-1) : real(0)); }
  static real dt(real p, real t) { return -dp(p, t); }
};

struct Mse {
  static constexpr const char* name = "mse_loss";
  static real f(real p, real t) { return (p - t) * (p - t); }
  static real dp(real p, real t) { return 2 * (p - t); }
  static real dt(real p, real t) { return -2 * (p - t); }
};

struct Bce {
  static constexpr const char* name = "bce_loss";
  // PyTorch clamps each log at -100 so that p = 0 or 1 gives a finite loss.
  static real log_p(real p) { return std::max(std::log(p), real(-100)); }
  static real log_1mp(real p) { return std::max(std::log1p(-p), real(-100)); }
  static real f(real p, real t) { return (t - 1) * log_1mp(p) - t * log_p(p); }
  // PyTorch's backward: (p - t) / max(p (1 - p), 1e-12).
  static real dp(real p, real t) { return (p - t) / std::max((1 - p) * p, real(1e-12)); }
  static real dt(real p, real) { return log_1mp(p) - log_p(p); }
};

struct BceLogits {
  static constexpr const char* name = "bce_with_logits_loss";
  static real f(real x, real t) { return std::max(x, real(0)) - x * t + std::log1p(std::exp(-std::abs(x))); }
  static real dp(real x, real t) {
    const real sig = x >= 0 ? 1 / (1 + std::exp(-x)) : std::exp(x) / (1 + std::exp(x));
    return sig - t;
  }
  static real dt(real x, real) { return -x; }
};

struct LossAttrs {
  Reduction reduction;
  bool has_weight;
};

// The weight plan is (pred, weight) when there is a weight, else (pred, pred): kSame, w unused.
BroadcastPlan weight_plan(const Node& p, const Node* w, const char* op) {
  return BroadcastPlan(p.shape, w ? w->shape : p.shape, op);
}

template <class L>
void loss_backward(Tape& t, const Node& n) {
  const LossAttrs at = Tape::attrs<LossAttrs>(n);
  // The loss is usually the first consumer to reach pred's gradient (an image's, megabytes):
  // then it writes it rather than adding to zeros. The target's is taken after, so a target that
  // is pred itself adds to what pred's line wrote.
  bool overwrite_p = false;
  real* gp = t.grad_for_overwrite(t.input_id(n, 0), overwrite_p);
  real* gt = t.input_grad(n, 1);
  real* gw = at.has_weight ? t.input_grad(n, 2) : nullptr;
  const Node& np = t.input(n, 0);
  const Node* nw = at.has_weight ? &t.input(n, 2) : nullptr;
  const BroadcastPlan plan = weight_plan(np, nw, n.op);
  const real* p = np.value;
  const real* tg = t.input(n, 1).value;
  const real* w = nw ? nw->value : nullptr;
  const real* g = n.grad;
  const int64_t N = np.numel();
  const bool reduced = at.reduction != Reduction::kNone;
  const real g0 = reduced ? (at.reduction == Reduction::kMean ? g[0] / real(N) : g[0]) : real(0);
  const auto sweep = [&](auto overwrite) {
    ThreadPool::global().parallel_for(0, N, kGrain, [&](int64_t b, int64_t e) {
      plan.for_each(b, e, [&](int64_t i, int64_t, int64_t iw) {
        real gi = reduced ? g0 : g[i];
        if (w) gi *= w[iw];
        if (gp) {
          const real d = gi * L::dp(p[i], tg[i]);
          if constexpr (decltype(overwrite)::value) gp[i] = d;
          else gp[i] += d;
        }
        if (gt) gt[i] += gi * L::dt(p[i], tg[i]);
      });
    });
  };
  if (overwrite_p) sweep(std::true_type{});
  else if (gp || gt) sweep(std::false_type{});
  if (gw) {
    auto add_w = [&](int64_t i, int64_t, int64_t iw) { gw[iw] += (reduced ? g0 : g[i]) * L::f(p[i], tg[i]); };
    if (plan.kind == BroadcastPlan::kSame) {
      ThreadPool::global().parallel_for(0, N, kGrain, [&](int64_t b, int64_t e) { plan.for_each(b, e, add_w); });
    } else {
      plan.for_each(0, N, add_w);  // several elements share a weight: serial keeps the order fixed
    }
  }
}

template <class L>
Var pointwise_loss(Var pred, Var target, const Var* weight, Reduction r) {
  const char* name = L::name;
  PONY_CHECK(pred.valid() && target.valid() && pred.tape == target.tape, name,
             ": pred and target must be variables on the same tape");
  PONY_CHECK(pred.shape() == target.shape(), name, ": pred ", pred.shape().str(), " vs target ",
             target.shape().str(), " (shapes must match; the target is not broadcast)");
  Tape& t = *pred.tape;
  const Node* nw = nullptr;
  if (weight) {
    PONY_CHECK(weight->valid() && weight->tape == pred.tape, name, ": weight must be a variable on the same tape");
    nw = &weight->node();
    PONY_CHECK(broadcast_shapes(pred.shape(), nw->shape, name) == pred.shape(), name, ": weight ",
               nw->shape.str(), " does not broadcast to pred ", pred.shape().str());
  }
  const BroadcastPlan plan = weight_plan(pred.node(), nw, name);
  const int64_t N = pred.numel();
  const real* p = pred.data();
  const real* tg = target.data();
  if constexpr (std::is_same_v<L, Bce>) {
    for (int64_t i = 0; i < N; ++i)
      PONY_CHECK(p[i] >= 0 && p[i] <= 1, name, ": pred ", pred.shape().str(), " element ", i, " = ", p[i],
                 " is not a probability in [0, 1]");
  }
  const Shape out_shape = r == Reduction::kNone ? pred.shape() : Shape{};
  Var out = weight ? t.record(name, out_shape, {pred, target, *weight}, &loss_backward<L>)
                   : t.record(name, out_shape, {pred, target}, &loss_backward<L>);
  t.attrs<LossAttrs>(out) = {r, weight != nullptr};
  const real* w = weight ? weight->data() : nullptr;
  auto value = [&](int64_t i, int64_t iw) { return w ? L::f(p[i], tg[i]) * w[iw] : L::f(p[i], tg[i]); };
  real* y = out.data();
  if (r == Reduction::kNone) {
    ThreadPool::global().parallel_for(0, N, kGrain, [&](int64_t b, int64_t e) {
      plan.for_each(b, e, [&](int64_t i, int64_t, int64_t iw) { y[i] = value(i, iw); });
    });
    return out;
  }
  const int64_t nb = (N + kBlock - 1) / kBlock;
  double* part = t.alloc_as<double>(std::max<int64_t>(nb, 1));
  ThreadPool::global().parallel_for(0, nb, std::max<int64_t>(1, kGrain / kBlock), [&](int64_t b, int64_t e) {
    for (int64_t k = b; k < e; ++k) {
      double s = 0;
      plan.for_each(k * kBlock, std::min(N, (k + 1) * kBlock),
                    [&](int64_t i, int64_t, int64_t iw) { s += double(value(i, iw)); });
      part[k] = s;
    }
  });
  double s = 0;
  for (int64_t k = 0; k < nb; ++k) s += part[k];
  // The mean of nothing is NaN, like PyTorch.
  y[0] = real(r == Reduction::kMean ? s / double(N) : s);
  return out;
}

}  // namespace

Var l1_loss(Var pred, Var target, Reduction r) { return pointwise_loss<L1>(pred, target, nullptr, r); }
Var mse_loss(Var pred, Var target, Reduction r) { return pointwise_loss<Mse>(pred, target, nullptr, r); }
Var bce_loss(Var p, Var target, Reduction r) { return pointwise_loss<Bce>(p, target, nullptr, r); }
Var bce_loss(Var p, Var target, Var weight, Reduction r) { return pointwise_loss<Bce>(p, target, &weight, r); }
Var bce_with_logits_loss(Var logits, Var target, Reduction r) {
  return pointwise_loss<BceLogits>(logits, target, nullptr, r);
}

PONY_NS_END

// linear.cpp: ParamVars, Linear and dropout; see linear.h.
#include "nn/linear.h"

#include <cmath>
#include <vector>

#include "autodiff/ops_elementwise.h"

PONY_NS_BEGIN

ParamVars::ParamVars(Tape& tape, ParamStore& store, std::span<const Var> vars)
    : tape_(&tape), store_(&store), vars_(vars) {
  PONY_CHECK(vars.size() == store.size(), "ParamVars: ", vars.size(), " Vars for a store of ", store.size(),
             " parameters");
  size_t i = 0;
  for (const Param& p : store) index_.emplace(&p, i++);
  for (size_t k = 0; k < vars.size(); ++k) {
    const Param& p = *std::next(store.begin(), static_cast<std::ptrdiff_t>(k));
    PONY_CHECK(vars[k].valid() && vars[k].tape == &tape && vars[k].shape() == p.shape(), "ParamVars: Var ", k,
               " does not match parameter '", p.name(), "' ", p.shape().str());
  }
}

Var ParamVars::operator()(ParamStore& store, Param& p) const {
  if (!store_) return store.bind(*tape_, p);
  PONY_CHECK(&store == store_, "ParamVars: parameter '", p.name(), "' belongs to another store");
  return vars_[index_.at(&p)];
}

Linear::Linear(ParamScope scope, int64_t in, int64_t out, bool bias, Rng& rng)
    : store_(&scope.store()), in_(in), out_(out) {
  PONY_CHECK(in >= 1 && out >= 1, "Linear '", scope.prefix(), "': sizes ", in, " -> ", out, " must be positive");
  const real bound = real(1) / std::sqrt(real(in));
  weight_ = &scope.add("weight", Shape{out, in}, init::uniform(rng, -bound, bound));
  if (bias) bias_ = &scope.add("bias", Shape{out}, init::uniform(rng, -bound, bound));
}

Linear::Linear(ParamScope scope, int64_t in, int64_t out, bool bias, const ParamInit& weight_init,
               const ParamInit& bias_init)
    : store_(&scope.store()), in_(in), out_(out) {
  PONY_CHECK(in >= 1 && out >= 1, "Linear '", scope.prefix(), "': sizes ", in, " -> ", out, " must be positive");
  weight_ = &scope.add("weight", Shape{out, in}, weight_init);
  if (bias) bias_ = &scope.add("bias", Shape{out}, bias_init);
}

Var Linear::forward(const ParamVars& pv, Var x, Activation act, real slope) const {
  return linear_act(x, weight(pv), bias(pv), act, slope);
}

Dual Linear::forward(const ParamVars& pv, const Dual& x) const { return dual_linear(x, weight(pv), bias(pv)); }

Var dropout(Var x, real p, Rng* rng) {
  PONY_CHECK(p >= 0 && p < 1, "dropout: p = ", p, " must be in [0, 1)");
  if (p == 0 || !rng) return x;
  const int64_t n = x.numel();
  thread_local std::vector<real> mask;
  mask.resize(static_cast<size_t>(n));
  const real keep = real(1) / (real(1) - p);
  for (int64_t i = 0; i < n; ++i) mask[static_cast<size_t>(i)] = rng->uniform() < double(p) ? real(0) : keep;
  return mul(x, x.tape->constant(x.shape(), mask.data()));
}

PONY_NS_END

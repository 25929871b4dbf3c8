// linear.h: ParamVars (how a module's parameters become tape Vars), the Linear module, dropout.
//
// Modules are built on a ParamScope: the constructor registers the parameters under PyTorch's
// state_dict names ("weight", "bias", ...) and initialises them as PyTorch does from a seeded
// Rng. After store.finalize(), values may be overwritten by name (fixtures, checkpoints) and the
// forward reads them in place. A forward takes `const ParamVars&`, which a Tape converts to
// implicitly (bind from the store: module.forward(tape, x)); gradient checks instead hand in the
// case's input Vars, one per parameter in registration order, so that weights are checked inputs.
//
// Linear: x [..., in] -> [..., out], weight [out, in], bias [out] (optional).
#pragma once
#include <cstdint>
#include <span>
#include <unordered_map>

#include "autodiff/dual.h"
#include "autodiff/tape.h"
#include "nn/fused_linear.h"
#include "nn/params.h"

PONY_NS_BEGIN

class ParamVars {
 public:
  // Binds each parameter from its store (ParamStore::bind) on `tape`.
  ParamVars(Tape& tape) : tape_(&tape) {}  // NOLINT: implicit on purpose, forward(tape, x)
  // Parameter i of `store` (registration order) is vars[i]; vars.size() must equal store.size().
  ParamVars(Tape& tape, ParamStore& store, std::span<const Var> vars);

  Tape& tape() const { return *tape_; }
  // True when parameters are bound from their stores on demand (the first constructor), so that
  // a ParamVars on another tape gives the same values; false for explicit Vars.
  bool binds_from_store() const { return store_ == nullptr; }
  Var operator()(ParamStore& store, Param& p) const;
  // An optional parameter: empty Var for nullptr.
  Var operator()(ParamStore& store, Param* p) const { return p ? (*this)(store, *p) : Var{}; }

 private:
  Tape* tape_;
  ParamStore* store_ = nullptr;
  std::span<const Var> vars_;
  std::unordered_map<const Param*, size_t> index_;
};

class Linear {
 public:
  Linear() = default;
  // PyTorch's default init: weight and bias ~ U(-1/sqrt(in), 1/sqrt(in)), weight drawn first.
  Linear(ParamScope scope, int64_t in, int64_t out, bool bias, Rng& rng);
  // Explicit initialisers (e.g. timm's normal(0, 0.02) weights and zero biases).
  Linear(ParamScope scope, int64_t in, int64_t out, bool bias, const ParamInit& weight_init,
         const ParamInit& bias_init);

  // act(x W^T + b) as one fused node.
  Var forward(const ParamVars& pv, Var x, Activation act = Activation::kNone, real slope = real(0.01)) const;
  // Forward-mode tangents (for spatial gradients): value and tangent through the same weights.
  Dual forward(const ParamVars& pv, const Dual& x) const;

  Var weight(const ParamVars& pv) const { return pv(*store_, *weight_); }
  Var bias(const ParamVars& pv) const { return pv(*store_, bias_); }
  Param& weight_param() const { return *weight_; }
  Param* bias_param() const { return bias_; }
  int64_t in_features() const { return in_; }
  int64_t out_features() const { return out_; }

 private:
  ParamStore* store_ = nullptr;
  Param* weight_ = nullptr;
  Param* bias_ = nullptr;
  int64_t in_ = 0, out_ = 0;
};

// Inverted dropout: zeroes each element with probability p and scales the rest by 1/(1-p), with
// the mask drawn from rng in element order. Identity when p == 0 or rng is null (evaluation).
Var dropout(Var x, real p, Rng* rng);

PONY_NS_END

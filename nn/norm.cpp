// norm.cpp: LayerNorm and GroupNorm modules; see norm.h.
#include "nn/norm.h"

#include "autodiff/ops_nn.h"
#include "nn/fused_norm.h"

PONY_NS_BEGIN

LayerNorm::LayerNorm(ParamScope scope, int64_t dim, real eps, bool affine, bool bias)
    : store_(&scope.store()), dim_(dim), eps_(eps) {
  PONY_CHECK(dim >= 1 && eps > 0, "LayerNorm '", scope.prefix(), "': dim ", dim, ", eps ", eps);
  if (affine) {
    weight_ = &scope.add("weight", Shape{dim}, init::constant(1));
    if (bias) bias_ = &scope.add("bias", Shape{dim}, init::zeros());
  }
}

Var LayerNorm::forward(const ParamVars& pv, Var x, Var residual) const {
  PONY_CHECK(x.valid() && x.ndim() >= 1 && x.shape()[-1] == dim_, "LayerNorm: x ",
             x.valid() ? x.shape().str() : std::string("(empty)"), ", expected [..., ", dim_, "]");
  return add_layer_norm(x, residual, pv(*store_, weight_), pv(*store_, bias_), eps_);
}

GroupNorm::GroupNorm(ParamScope scope, int groups, int64_t channels, real eps, bool affine)
    : store_(&scope.store()), groups_(groups), channels_(channels), eps_(eps) {
  PONY_CHECK(groups >= 1 && channels >= 1 && channels % groups == 0 && eps > 0, "GroupNorm '", scope.prefix(), "': ",
             channels, " channels in ", groups, " groups (must divide), eps ", eps);
  if (affine) {
    weight_ = &scope.add("weight", Shape{channels}, init::constant(1));
    bias_ = &scope.add("bias", Shape{channels}, init::zeros());
  }
}

Var GroupNorm::forward(const ParamVars& pv, Var x) const {
  PONY_CHECK(x.valid() && x.ndim() >= 2 && x.shape()[1] == channels_, "GroupNorm: x ",
             x.valid() ? x.shape().str() : std::string("(empty)"), ", expected [N, ", channels_, ", ...]");
  return group_norm(x, groups_, pv(*store_, weight_), pv(*store_, bias_), eps_);
}

PONY_NS_END

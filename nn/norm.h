// norm.h: LayerNorm and GroupNorm modules (PyTorch names "weight", "bias"; init ones / zeros).
//
// LayerNorm: x [..., dim] normalised over the last dim, optionally of x + residual in one fused
// node (fused_norm.h; the post-LN blocks' norm(x + block(x))). GroupNorm: x [N, C, *spatial], C
// split into `groups` contiguous blocks (autodiff/ops_nn.h's group_norm).
#pragma once
#include "nn/linear.h"

PONY_NS_BEGIN

class LayerNorm {
 public:
  LayerNorm() = default;
  // affine = elementwise_affine; bias only matters when affine (PyTorch's bias=False drops it).
  LayerNorm(ParamScope scope, int64_t dim, real eps = real(1e-5), bool affine = true, bool bias = true);
  Var forward(const ParamVars& pv, Var x, Var residual = Var{}) const;
  real eps() const { return eps_; }
  int64_t dim() const { return dim_; }

 private:
  ParamStore* store_ = nullptr;
  Param* weight_ = nullptr;
  Param* bias_ = nullptr;
  int64_t dim_ = 0;
  real eps_ = real(1e-5);
};

class GroupNorm {
 public:
  GroupNorm() = default;
  GroupNorm(ParamScope scope, int groups, int64_t channels, real eps = real(1e-5), bool affine = true);
  Var forward(const ParamVars& pv, Var x) const;

 private:
  ParamStore* store_ = nullptr;
  Param* weight_ = nullptr;
  Param* bias_ = nullptr;
  int groups_ = 1;
  int64_t channels_ = 0;
  real eps_ = real(1e-5);
};

PONY_NS_END

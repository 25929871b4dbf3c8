// conv.h: the Conv2d module and the Encoder32 conv head (REFERENCE.md section 4).
//
// Conv2d: x [N, Cin, H, W] -> [N, Cout, Ho, Wo], square kernel, zero padding; "weight"
// [Cout, Cin, k, k] and "bias" [Cout], PyTorch's init U(-1/sqrt(Cin*k*k), +1/sqrt(Cin*k*k)).
//
// Encoder32 (MagicPony's, names of its nn.Sequential "network"): x [N, cin, 32, 32] ->
//   network.0 Conv4x4 s2 p1 (cin -> nf, no bias), network.1 GroupNorm(nf/4), LeakyReLU(0.2),
//   network.3 Conv4x4 s2 p1 (nf -> nf), network.4 GN, LReLU,
//   network.6 Conv4x4 s2 p1 (nf -> nf), network.7 GN, LReLU,
//   network.9 Conv4x4 s1 p0 (nf -> cout)           -> [N, cout] (32 -> 16 -> 8 -> 4 -> 1).
// All convs are bias-free; GroupNorm eps 1e-5 with affine weights; no output activation.
#pragma once
#include "nn/linear.h"
#include "nn/norm.h"

PONY_NS_BEGIN

class Conv2d {
 public:
  Conv2d() = default;
  Conv2d(ParamScope scope, int64_t cin, int64_t cout, int kernel, int stride, int padding, bool bias, Rng& rng);
  Var forward(const ParamVars& pv, Var x) const;

 private:
  ParamStore* store_ = nullptr;
  Param* weight_ = nullptr;
  Param* bias_ = nullptr;
  int64_t cin_ = 0;
  int stride_ = 1, padding_ = 0;
};

class Encoder32 {
 public:
  Encoder32() = default;
  Encoder32(ParamScope scope, int64_t cin, int64_t cout, int64_t nf, Rng& rng);
  Var forward(const ParamVars& pv, Var x) const;

 private:
  Conv2d conv_[4];
  GroupNorm norm_[3];
};

PONY_NS_END

// conv.cpp: Conv2d and Encoder32; see conv.h.
#include "nn/conv.h"

#include <cmath>
#include <string>

#include "autodiff/ops.h"

PONY_NS_BEGIN

Conv2d::Conv2d(ParamScope scope, int64_t cin, int64_t cout, int kernel, int stride, int padding, bool bias, Rng& rng)
    : store_(&scope.store()), cin_(cin), stride_(stride), padding_(padding) {
  PONY_CHECK(cin >= 1 && cout >= 1 && kernel >= 1 && stride >= 1 && padding >= 0, "Conv2d '", scope.prefix(), "': ",
             cin, " -> ", cout, ", kernel ", kernel, ", stride ", stride, ", padding ", padding);
  const real bound = real(1) / std::sqrt(real(cin * kernel * kernel));
  weight_ = &scope.add("weight", Shape{cout, cin, kernel, kernel}, init::uniform(rng, -bound, bound));
  if (bias) bias_ = &scope.add("bias", Shape{cout}, init::uniform(rng, -bound, bound));
}

Var Conv2d::forward(const ParamVars& pv, Var x) const {
  PONY_CHECK(x.valid() && x.ndim() == 4 && x.shape()[1] == cin_, "Conv2d: x ",
             x.valid() ? x.shape().str() : std::string("(empty)"), ", expected [N, ", cin_, ", H, W]");
  return conv2d(x, pv(*store_, *weight_), pv(*store_, bias_), stride_, padding_);
}

Encoder32::Encoder32(ParamScope scope, int64_t cin, int64_t cout, int64_t nf, Rng& rng) {
  PONY_CHECK(nf >= 4 && nf % 4 == 0, "Encoder32 '", scope.prefix(), "': nf ", nf, " must be a multiple of 4");
  ParamScope net = scope.scope("network");
  for (int l = 0; l < 4; ++l) {
    const int64_t in = l == 0 ? cin : nf, out = l == 3 ? cout : nf;
    conv_[l] = Conv2d(net.scope(std::to_string(3 * l)), in, out, 4, l == 3 ? 1 : 2, l == 3 ? 0 : 1, false, rng);
    if (l < 3) norm_[l] = GroupNorm(net.scope(std::to_string(3 * l + 1)), static_cast<int>(nf / 4), nf);
  }
}

Var Encoder32::forward(const ParamVars& pv, Var x) const {
  PONY_CHECK(x.valid() && x.ndim() == 4 && x.shape()[2] == 32 && x.shape()[3] == 32, "Encoder32: x ",
             x.valid() ? x.shape().str() : std::string("(empty)"), ", expected [N, C, 32, 32]");
  Var h = x;
  for (int l = 0; l < 3; ++l) h = leaky_relu(norm_[l].forward(pv, conv_[l].forward(pv, h)), real(0.2));
  h = conv_[3].forward(pv, h);
  return reshape(h, Shape{h.shape()[0], h.shape()[1]});
}

PONY_NS_END

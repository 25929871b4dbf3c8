// mirror_width.h: x [N,H,W,...] mirrored along W (image x), as data: frames, masks, feature and
// token maps. The tests build mirrored inputs with it to check the model's mirror equivariance;
// the model itself mirrors on the tape with flip() (autodiff/ops_shape.h).
#pragma once
#include <algorithm>

#include "autodiff/tensor.h"
#include "autodiff/error.h"

namespace pony::test {

inline Tensor mirror_width(const Tensor& x) {
  const Shape& s = x.shape();
  PONY_CHECK(s.ndim >= 3, "mirror_width: needs [N,H,W,...], got ", s.str());
  Tensor out(s);
  const int64_t rows = s[0] * s[1], W = s[2], C = rows * W > 0 ? x.numel() / (rows * W) : 0;
  for (int64_t r = 0; r < rows; ++r)
    for (int64_t w = 0; w < W; ++w)
      std::copy_n(x.data() + (r * W + (W - 1 - w)) * C, C, out.data() + (r * W + w) * C);
  return out;
}

}  // namespace pony::test

// repeat_frames.h: one mesh's vertices [V,3] copied into N frames [N,V,3], the instance-mesh
// layout of the posing tests.
#pragma once
#include <algorithm>

#include "autodiff/tensor.h"

namespace pony::test {

inline Tensor repeat_frames(const Tensor& v, int64_t N) {
  const int64_t n = v.numel();
  Tensor out(Shape{N, v.shape()[0], 3});
  for (int64_t k = 0; k < N; ++k) std::copy_n(v.data(), n, out.data() + k * n);
  return out;
}

}  // namespace pony::test

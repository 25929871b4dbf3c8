// embedding.cpp: the Dual harmonic embedding, mirroring and the sinusoidal encoding; see embedding.h.
#include "nn/embedding.h"

#include <cmath>
#include <vector>

#include "autodiff/ops.h"

PONY_NS_BEGIN

Dual HarmonicEmbedding::forward(const Dual& x) const {
  PONY_CHECK(x.value.valid() && x.value.ndim() == 2, "HarmonicEmbedding: dual value must be [N, C]");
  const int64_t C = x.value.shape()[1], F = freqs;
  if (F == 0) {
    PONY_CHECK(include_input, "HarmonicEmbedding: no frequencies and no raw input");
    return x;
  }
  // Row c*F + k of the frequency matrix picks coordinate c times w_k: x W^T lands in the
  // coordinate-major layout, and w_k * x_c + 0 is the same product the fused op forms.
  Tensor m(Shape{C * F, C});
  for (int64_t c = 0; c < C; ++c)
    for (int64_t k = 0; k < F; ++k) m[(c * F + k) * C + c] = base * real(std::ldexp(1.0, int(k)));
  const Dual xf = dual_linear(x, x.value.tape->constant(m));
  if (include_input) return dual_concat({x, dual_sin(xf), dual_cos(xf)});
  return dual_concat({dual_sin(xf), dual_cos(xf)});
}

Var mirror(Var x, int axis) {
  PONY_CHECK(x.valid() && x.ndim() >= 1, "mirror: x must have a feature dim");
  const int64_t C = x.shape()[-1];
  PONY_CHECK(axis >= 0 && axis < C, "mirror: axis ", axis, " out of range for x ", x.shape().str());
  std::vector<Var> parts;
  if (axis > 0) parts.push_back(slice(x, -1, 0, axis));
  parts.push_back(abs(slice(x, -1, axis, axis + 1)));
  if (axis + 1 < C) parts.push_back(slice(x, -1, axis + 1, C));
  return parts.size() == 1 ? parts[0] : concat(std::span<const Var>(parts), -1);
}

Dual mirror(const Dual& x, int axis) {
  PONY_CHECK(x.value.valid() && x.value.ndim() == 2 && x.tangent.valid() && x.tangent.ndim() == 3,
             "mirror: dual value must be [N, C] with tangent [N, K, C]");
  const int64_t C = x.value.shape()[1];
  PONY_CHECK(axis >= 0 && axis < C, "mirror: axis ", axis, " out of range for x ", x.value.shape().str());
  const Var col = slice(x.value, -1, axis, axis + 1);              // [N, 1]
  const Var sign = sub(step(col), step(neg(col)));                  // detached, 0 at 0
  const Var tcol = mul(slice(x.tangent, -1, axis, axis + 1), unsqueeze(sign, 1));  // [N, K, 1]
  std::vector<Var> vs, ts;
  if (axis > 0) {
    vs.push_back(slice(x.value, -1, 0, axis));
    ts.push_back(slice(x.tangent, -1, 0, axis));
  }
  vs.push_back(abs(col));
  ts.push_back(tcol);
  if (axis + 1 < C) {
    vs.push_back(slice(x.value, -1, axis + 1, C));
    ts.push_back(slice(x.tangent, -1, axis + 1, C));
  }
  if (vs.size() == 1) return {vs[0], ts[0]};
  return {concat(std::span<const Var>(vs), -1), concat(std::span<const Var>(ts), -1)};
}

Tensor sinusoidal_encoding(int64_t length, int64_t dim) {
  PONY_CHECK(length >= 0 && dim >= 1, "sinusoidal_encoding: length ", length, " and dim ", dim,
             " (need length >= 0, dim >= 1)");
  Tensor pe(Shape{length, dim});
  for (int64_t i = 0; 2 * i < dim; ++i) {
    const double rate = std::exp(-std::log(10000.0) * double(2 * i) / double(dim));
    for (int64_t pos = 0; pos < length; ++pos) {
      const double a = double(pos) * rate;
      pe[pos * dim + 2 * i] = real(std::sin(a));
      if (2 * i + 1 < dim) pe[pos * dim + 2 * i + 1] = real(std::cos(a));
    }
  }
  return pe;
}

PONY_NS_END

// dual.cpp: forward-mode tangents as compositions of tape ops; see dual.h.
#include "autodiff/dual.h"

#include "autodiff/ops.h"

PONY_NS_BEGIN

namespace {

void check_dual(const Dual& d, const char* op) {
  PONY_CHECK(d.value.valid() && d.tangent.valid(), op, ": empty dual");
  const Shape& v = d.value.shape();
  const Shape& t = d.tangent.shape();
  PONY_CHECK(v.ndim == 2 && t.ndim == 3 && t[0] == v[0] && t[2] == v[1], op, ": value ", v.str(), " and tangent ",
             t.str(), " do not match ([N, D] and [N, K, D])");
}

// Multiplies the tangent [N, K, D] by a per-value factor [N, D] (broadcast over K).
Var scale_tangent(Var tangent, Var factor) { return mul(tangent, unsqueeze(factor, 1)); }

}  // namespace

Dual dual_seed(Var x) {
  PONY_CHECK(x.ndim() == 2, "dual_seed: expected points [N, K], got ", x.shape().str());
  const int64_t n = x.shape()[0], k = x.shape()[1];
  Tensor eye(Shape{1, k, k});
  for (int64_t i = 0; i < k; ++i) eye[i * k + i] = 1;
  Var t = expand(x.tape->constant(eye), Shape{n, k, k});
  return {x, t};
}

Dual dual_linear(const Dual& x, Var w, Var b) {
  check_dual(x, "dual_linear");
  Var v = b.valid() ? linear(x.value, w, b) : linear(x.value, w);
  return {v, linear(x.tangent, w)};
}

Dual dual_relu(const Dual& x) {
  check_dual(x, "dual_relu");
  return {relu(x.value), scale_tangent(x.tangent, step(x.value))};
}

Dual dual_abs(const Dual& x) {
  check_dual(x, "dual_abs");
  // sign(x) = step(x) - step(-x), detached (its derivative is zero away from 0).
  Var sign = sub(step(x.value), step(neg(x.value)));
  return {abs(x.value), scale_tangent(x.tangent, sign)};
}

Dual dual_sin(const Dual& x) {
  check_dual(x, "dual_sin");
  return {sin(x.value), scale_tangent(x.tangent, cos(x.value))};
}

Dual dual_cos(const Dual& x) {
  check_dual(x, "dual_cos");
  return {cos(x.value), scale_tangent(x.tangent, neg(sin(x.value)))};
}

Dual dual_scale(const Dual& x, real s) { return {mul(x.value, s), mul(x.tangent, s)}; }

Dual dual_add(const Dual& a, const Dual& b) { return {add(a.value, b.value), add(a.tangent, b.tangent)}; }

Dual dual_add(const Dual& a, Var constant) { return {add(a.value, constant), a.tangent}; }

Dual dual_mul(const Dual& a, const Dual& b) {
  check_dual(a, "dual_mul");
  check_dual(b, "dual_mul");
  Var t = add(scale_tangent(a.tangent, b.value), scale_tangent(b.tangent, a.value));
  return {mul(a.value, b.value), t};
}

Dual dual_concat(std::initializer_list<Dual> parts) {
  std::vector<Var> vs, ts;
  for (const Dual& d : parts) {
    check_dual(d, "dual_concat");
    vs.push_back(d.value);
    ts.push_back(d.tangent);
  }
  return {concat(std::span<const Var>(vs), -1), concat(std::span<const Var>(ts), -1)};
}

Var dual_gradient(const Dual& f) {
  check_dual(f, "dual_gradient");
  PONY_CHECK(f.value.shape()[1] == 1, "dual_gradient: expected a scalar field [N, 1], got ", f.value.shape().str());
  return reshape(f.tangent, Shape{f.tangent.shape()[0], f.tangent.shape()[1]});
}

Var eikonal_loss(const Dual& f) {
  Var g = dual_gradient(f);
  Var norm = sqrt(sum(square(g), {-1}));
  return mean(square(add(norm, real(-1))));
}

PONY_NS_END

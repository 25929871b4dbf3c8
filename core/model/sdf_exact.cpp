// sdf_exact.cpp: the pass-through op of sdf_exact.h.
#include "core/model/sdf_exact.h"

#include <algorithm>

PONY_NS_BEGIN

namespace {
void with_exact_values_backward(Tape& t, const Node& n) {
  real* g = t.input_grad(n, 0);
  if (!g) return;
  const int64_t count = n.numel();
  for (int64_t i = 0; i < count; ++i) g[i] += n.grad[i];
}
}  // namespace

Var with_exact_values(Var x, const real* values) {
  Var out = x.tape->record("with_exact_values", x.shape(), {x}, &with_exact_values_backward);
  std::copy(values, values + x.numel(), out.data());
  return out;
}

PONY_NS_END

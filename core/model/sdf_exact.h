// sdf_exact.h: a pass-through op that replaces a value but keeps its gradient path.
//
// with_exact_values(x, v) has the value v (numel(x) reals, copied) and the gradient of x (identity
// backward). BaseShape uses it to give the sparse SDF re-evaluation at the surface edges exactly
// the values that decided the surface topology, so GEMM blocking differences between the two
// passes can never flip a sign or move a vertex. v must equal x up to rounding for the gradient
// to be the gradient of the value.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

Var with_exact_values(Var x, const real* values);

PONY_NS_END

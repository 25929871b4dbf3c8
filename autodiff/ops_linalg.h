// ops_linalg.h: matrix products on the fast GEMM (gemm.h).
//
// matmul(a, b): a [..., M, K] x b [..., K, N] -> [..., M, N]. 2-D x 2-D is a plain product; with
// batch dims, both batch prefixes broadcast (a [B, M, K] x b [K, N] shares b across the batch).
// trans_a / trans_b read the last two dims of an operand transposed (no copy).
// linear(x, w, b): x [..., in] w [out, in] (PyTorch layout) b [out] or empty -> [..., out].
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

Var matmul(Var a, Var b, bool trans_a = false, bool trans_b = false);
Var linear(Var x, Var w);
Var linear(Var x, Var w, Var b);

// out[c] += sum over rows r of d[r, c] for a row-major d [rows, cols]: the bias gradient of a
// linear layer. Column tiles run in parallel, each summing its rows in order (deterministic).
// Shared by linear's backward and nn's fused layers.
void add_column_sums(const real* d, int64_t rows, int64_t cols, real* out);

PONY_NS_END

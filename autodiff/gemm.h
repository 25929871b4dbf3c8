// gemm.h: dense matrix products on the library's thread pool.
//
// C[M,N] = alpha * op(A) * op(B) + beta * C, all row-major with leading dimensions (row strides)
// lda, ldb, ldc. op(A) is A[M,K] or, with trans_a, the transpose of A stored as [K,M]; likewise B.
// In float on AVX-512 machines the kernel is our own (gemm.cpp); in double, or without AVX-512,
// it is Eigen's single-threaded GEMM. Either way the product is split into blocks of C across the
// library's one pool, each block written by one thread, so results do not depend on timing.
#pragma once
#include <cstdint>

#include "autodiff/scalar.h"

PONY_NS_BEGIN

// Called on each block of C once its values are final: rows [r0, r1), columns [c0, c1). Blocks
// are disjoint, cover C once, and are called on whichever thread computed them, right after it
// did, so a pass over C (bias, activation) finds the block in cache: usually one micro-panel of
// 14 rows by up to 768 columns (blocks of rows after a K-split product's partials are added; in
// the double build, the Eigen block each thread computed).
struct GemmEpilogue {
  void (*fn)(void* ctx, int64_t r0, int64_t r1, int64_t c0, int64_t c1);
  void* ctx;
  void operator()(int64_t r0, int64_t r1, int64_t c0, int64_t c1) const { fn(ctx, r0, r1, c0, c1); }
};

void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, real alpha, const real* A, int64_t lda,
          const real* B, int64_t ldb, real beta, real* C, int64_t ldc,
          const GemmEpilogue* epilogue = nullptr);

// Single-threaded variant (for callers that parallelise at a coarser level).
void gemm_serial(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, real alpha, const real* A,
                 int64_t lda, const real* B, int64_t ldb, real beta, real* C, int64_t ldc);

PONY_NS_END

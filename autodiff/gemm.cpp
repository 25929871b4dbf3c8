// gemm.cpp: Eigen-backed GEMM blocks scheduled on the pony thread pool; see gemm.h.
#define EIGEN_DONT_PARALLELIZE
#include "autodiff/gemm.h"

#include <Eigen/Core>

#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {
using Mat = Eigen::Matrix<real, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CMap = Eigen::Map<const Mat, 0, Eigen::OuterStride<>>;
using MMap = Eigen::Map<Mat, 0, Eigen::OuterStride<>>;

template <class OpA, class OpB>
void product(const OpA& a, const OpB& b, real alpha, real beta, MMap& c) {
  if (beta == real(0)) {
    c.noalias() = alpha * (a * b);
  } else {
    if (beta != real(1)) c *= beta;
    c.noalias() += alpha * (a * b);
  }
}
}  // namespace

void gemm_serial(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, real alpha, const real* A,
                 int64_t lda, const real* B, int64_t ldb, real beta, real* C, int64_t ldc) {
  if (M <= 0 || N <= 0) return;
  MMap c(C, M, N, Eigen::OuterStride<>(ldc));
  if (K <= 0) {
    if (beta == real(0)) c.setZero(); else c *= beta;
    return;
  }
  CMap a(A, trans_a ? K : M, trans_a ? M : K, Eigen::OuterStride<>(lda));
  CMap b(B, trans_b ? N : K, trans_b ? K : N, Eigen::OuterStride<>(ldb));
  if (!trans_a && !trans_b) product(a, b, alpha, beta, c);
  else if (trans_a && !trans_b) product(a.transpose(), b, alpha, beta, c);
  else if (!trans_a && trans_b) product(a, b.transpose(), alpha, beta, c);
  else product(a.transpose(), b.transpose(), alpha, beta, c);
}

void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, real alpha, const real* A, int64_t lda,
          const real* B, int64_t ldb, real beta, real* C, int64_t ldc) {
  ThreadPool& pool = ThreadPool::global();
  const double flops = 2.0 * double(M) * double(N) * double(K);
  // Below ~1 MFLOP a thread hand-off costs more than it saves.
  if (pool.size() == 1 || flops < 1e6) {
    gemm_serial(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
    return;
  }
  // Split the larger output dimension into blocks that are multiples of 16 (one AVX-512 vector).
  if (M >= N) {
    const int64_t blocks = (M + 15) / 16;
    pool.parallel_for(0, blocks, 1, [&](int64_t b0, int64_t b1) {
      const int64_t r0 = b0 * 16, r1 = std::min(M, b1 * 16);
      const real* a = trans_a ? A + r0 : A + r0 * lda;
      gemm_serial(trans_a, trans_b, r1 - r0, N, K, alpha, a, lda, B, ldb, beta, C + r0 * ldc, ldc);
    });
  } else {
    const int64_t blocks = (N + 15) / 16;
    pool.parallel_for(0, blocks, 1, [&](int64_t b0, int64_t b1) {
      const int64_t c0 = b0 * 16, c1 = std::min(N, b1 * 16);
      const real* b = trans_b ? B + c0 * ldb : B + c0;
      gemm_serial(trans_a, trans_b, M, c1 - c0, K, alpha, A, lda, b, ldb, beta, C + c0, ldc);
    });
  }
}

PONY_NS_END

// gemm_test.cpp: gemm() and gemm_serial() (float build) against a naive triple loop in double, for
// all four transpose combinations, odd sizes, alpha/beta, and leading dimensions wider than the
// matrices. Storage is row-major: op(A) is A[M,K] or, transposed, A stored as [K,M] (gemm.h).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "autodiff/gemm.h"
#include "autodiff/thread_pool.h"
#include "autodiff/tensor.h"

namespace {

using pony::real;

struct Dims {
  int64_t M, N, K;
};

std::vector<real> random_matrix(int64_t rows, int64_t ld, pony::Rng& rng) {
  std::vector<real> m(static_cast<size_t>(rows * ld));
  for (auto& v : m) v = real(rng.uniform(-1, 1));
  return m;
}

// C = alpha * op(A) op(B) + beta * C in double, on the same storage conventions.
void naive(bool ta, bool tb, const Dims& d, double alpha, const std::vector<real>& A, int64_t lda,
           const std::vector<real>& B, int64_t ldb, double beta, std::vector<double>& C, int64_t ldc) {
  for (int64_t i = 0; i < d.M; ++i)
    for (int64_t j = 0; j < d.N; ++j) {
      double s = 0;
      for (int64_t k = 0; k < d.K; ++k) {
        const double a = ta ? A[size_t(k * lda + i)] : A[size_t(i * lda + k)];
        const double b = tb ? B[size_t(j * ldb + k)] : B[size_t(k * ldb + j)];
        s += a * b;
      }
      double& c = C[size_t(i * ldc + j)];
      c = alpha * s + (beta == 0 ? 0.0 : beta * c);
    }
}

void check_gemm(bool serial, bool ta, bool tb, const Dims& d, real alpha, real beta, int64_t pad) {
  pony::Rng rng(uint64_t(d.M * 1000003 + d.N * 1009 + d.K) * 4 + ta * 2 + tb);
  const int64_t a_rows = ta ? d.K : d.M, a_cols = ta ? d.M : d.K;
  const int64_t b_rows = tb ? d.N : d.K, b_cols = tb ? d.K : d.N;
  const int64_t lda = a_cols + pad, ldb = b_cols + 2 * pad, ldc = d.N + 3 * pad;
  const auto A = random_matrix(a_rows, lda, rng);
  const auto B = random_matrix(b_rows, ldb, rng);
  auto C = random_matrix(d.M, ldc, rng);
  if (beta == 0) {
    // beta = 0 must not read C (op outputs start as uninitialised arena memory): plant NaNs.
    for (int64_t i = 0; i < d.M; ++i)
      for (int64_t j = 0; j < d.N; ++j) C[size_t(i * ldc + j)] = std::numeric_limits<real>::quiet_NaN();
  }
  std::vector<double> ref(C.begin(), C.end());
  naive(ta, tb, d, alpha, A, lda, B, ldb, beta, ref, ldc);
  const auto C_before = C;
  if (serial)
    pony::gemm_serial(ta, tb, d.M, d.N, d.K, alpha, A.data(), lda, B.data(), ldb, beta, C.data(), ldc);
  else
    pony::gemm(ta, tb, d.M, d.N, d.K, alpha, A.data(), lda, B.data(), ldb, beta, C.data(), ldc);

  // Tolerance: relative 1e-4 of the magnitude the sum is built from (|alpha| sum |a||b| + |beta c|).
  int bad = 0;
  for (int64_t i = 0; i < d.M; ++i) {
    for (int64_t j = 0; j < ldc; ++j) {
      const size_t at = size_t(i * ldc + j);
      if (j >= d.N) {
        if (!(C[at] == C_before[at]) && bad++ < 5) ADD_FAILURE() << "padding column written at " << i << "," << j;
        continue;
      }
      double mag = 0;
      for (int64_t k = 0; k < d.K; ++k) {
        const double a = ta ? A[size_t(k * lda + i)] : A[size_t(i * lda + k)];
        const double b = tb ? B[size_t(j * ldb + k)] : B[size_t(k * ldb + j)];
        mag += std::abs(a * b);
      }
      mag = std::abs(alpha) * mag + (beta == 0 ? 0.0 : std::abs(beta * double(C_before[at])));
      const double err = std::abs(double(C[at]) - ref[at]);
      if (!(err <= 1e-4 * std::max(mag, 1e-3)) && bad++ < 5)
        ADD_FAILURE() << (serial ? "gemm_serial" : "gemm") << " ta=" << ta << " tb=" << tb << " " << d.M << "x"
                      << d.N << "x" << d.K << " alpha=" << alpha << " beta=" << beta << " pad=" << pad << " at ("
                      << i << "," << j << "): got " << C[at] << " want " << ref[at];
    }
  }
  EXPECT_EQ(bad, 0);
}

// {20, 45, 4100} and {40, 3, 2300} are deep enough to be cut along K (gemm.cpp's segments);
// {40, 3, 2300} is also computed transposed (fewer than 32 columns), so its partials are added
// into a strided C.
const Dims kDims[] = {{1, 1, 1},    {17, 33, 5},  {300, 257, 129}, {40, 301, 50},
                      {5, 1, 64},   {1, 70, 3},   {64, 64, 64},    {20, 45, 4100}, {40, 3, 2300},
                      {60, 1600, 170}};  // tall, its packed B larger than an L2: column-block x row units

TEST(Gemm, MatchesNaiveForAllTransposesSizesAndScales) {
  for (const Dims& d : kDims)
    for (bool ta : {false, true})
      for (bool tb : {false, true})
        for (auto [alpha, beta] : {std::pair<real, real>{1, 0}, {real(0.5), real(-1.25)}, {-2, 1}})
          for (int64_t pad : {0, 3}) check_gemm(false, ta, tb, d, alpha, beta, pad);
}

TEST(Gemm, SerialVariantMatchesNaive) {
  for (const Dims& d : kDims)
    for (bool ta : {false, true})
      for (bool tb : {false, true}) check_gemm(true, ta, tb, d, real(0.75), real(0.5), 2);
}

TEST(Gemm, ZeroInnerDimensionScalesC) {
  std::vector<real> C = {1, 2, 3, 4, 5, 6};
  real dummy = 0;
  pony::gemm(false, false, 2, 3, 0, 1, &dummy, 1, &dummy, 3, real(2), C.data(), 3);
  EXPECT_EQ(C, (std::vector<real>{2, 4, 6, 8, 10, 12}));
  pony::gemm(false, false, 2, 3, 0, 1, &dummy, 1, &dummy, 3, real(0), C.data(), 3);
  EXPECT_EQ(C, (std::vector<real>(6, 0)));
}

TEST(Gemm, ParallelResultIsBitIdenticalRunToRun) {
  const Dims d{300, 257, 129};
  pony::Rng rng(3);
  const auto A = random_matrix(d.M, d.K, rng), B = random_matrix(d.K, d.N, rng);
  std::vector<real> C1(size_t(d.M * d.N)), C2(size_t(d.M * d.N));
  pony::gemm(false, false, d.M, d.N, d.K, 1, A.data(), d.K, B.data(), d.N, 0, C1.data(), d.N);
  for (int rep = 0; rep < 3; ++rep) {
    pony::gemm(false, false, d.M, d.N, d.K, 1, A.data(), d.K, B.data(), d.N, 0, C2.data(), d.N);
    EXPECT_EQ(C1, C2);
  }
}

// The bits of C do not depend on how the product is split: gemm() on the pool and gemm_serial()
// on one thread agree exactly, for tall, wide, deep (K-split) and transposed products.
TEST(Gemm, PoolAndSerialResultsAreBitIdentical) {
  if (pony::ThreadPool::global().size() < 2) GTEST_SKIP() << "one thread: nothing to compare (set PONY_THREADS=2)";
  for (const Dims& d : {Dims{700, 96, 200}, Dims{30, 900, 300}, Dims{256, 256, 4096}, Dims{256, 3, 4096},
                        Dims{96, 64, 2048}, Dims{300, 1700, 400}, Dims{900, 300, 1500}}) {
    for (bool ta : {false, true}) {
      pony::Rng rng(uint64_t(d.M + d.N + d.K));
      const auto A = random_matrix(ta ? d.K : d.M, ta ? d.M : d.K, rng);
      const auto B = random_matrix(d.K, d.N, rng);
      const auto C0 = random_matrix(d.M, d.N, rng);
      auto serial = C0, pooled = C0;
      const int64_t lda = ta ? d.M : d.K;
      pony::gemm_serial(ta, false, d.M, d.N, d.K, real(0.5), A.data(), lda, B.data(), d.N, real(1), serial.data(), d.N);
      pony::gemm(ta, false, d.M, d.N, d.K, real(0.5), A.data(), lda, B.data(), d.N, real(1), pooled.data(), d.N);
      EXPECT_EQ(serial, pooled) << d.M << "x" << d.N << "x" << d.K << " ta=" << ta;
    }
  }
}

// The epilogue sees every element of C exactly once, and only after its value is final: each call
// copies its block to a second matrix and counts the visits; afterwards the copy equals C and every
// count is 1. Tall (row units), wide (column units), deep (K-split) and transposed products.
TEST(Gemm, EpilogueVisitsEachFinalElementOnce) {
  for (const Dims& d : {Dims{700, 96, 200}, Dims{30, 900, 300}, Dims{256, 256, 4096}, Dims{300, 5, 64},
                        Dims{20, 20, 10}, Dims{300, 1700, 400}}) {
    pony::Rng rng(uint64_t(d.M * 7 + d.N));
    const auto A = random_matrix(d.M, d.K, rng), B = random_matrix(d.K, d.N, rng);
    std::vector<real> C(size_t(d.M * d.N)), seen(C.size(), real(-7));
    std::vector<int> visits(C.size(), 0);
    struct Ctx {
      const std::vector<real>* c;
      std::vector<real>* seen;
      std::vector<int>* visits;
      int64_t n;
    } ctx{&C, &seen, &visits, d.N};
    const pony::GemmEpilogue ep{[](void* p, int64_t r0, int64_t r1, int64_t c0, int64_t c1) {
                                  auto& x = *static_cast<Ctx*>(p);
                                  for (int64_t i = r0; i < r1; ++i)
                                    for (int64_t j = c0; j < c1; ++j) {
                                      const size_t at = size_t(i * x.n + j);
                                      (*x.seen)[at] = (*x.c)[at];
                                      ++(*x.visits)[at];  // blocks are disjoint: no two threads share one
                                    }
                                },
                                &ctx};
    pony::gemm(false, false, d.M, d.N, d.K, 1, A.data(), d.K, B.data(), d.N, 0, C.data(), d.N, &ep);
    EXPECT_EQ(seen, C) << d.M << "x" << d.N << "x" << d.K;
    EXPECT_EQ(visits, std::vector<int>(C.size(), 1)) << d.M << "x" << d.N << "x" << d.K;
  }
}

}  // namespace

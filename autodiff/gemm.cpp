// gemm.cpp: dense products on the pony thread pool; see gemm.h.
//
// float with AVX-512: our own packed kernel (the BLIS loop structure). A 14 x 32 tile of C lives
// in 28 zmm registers; each k step loads 32 floats of packed B and broadcasts 14 floats of packed
// A into the FMAs. Loop order, outermost first: N blocks of NC columns, K blocks of about KC
// (packed B block, ~L2), 14-row micro-panels of A (packed, ~L1), 32-column panels of B (kernel).
// Packing transposes 16 x 16 blocks in registers when an operand is stored the other way round.
// Products with fewer than 32 columns are computed transposed (C^T = B^T A^T), so the 32-wide
// vector dimension is the long one; with a single micro-panel of rows, row-major B is read in
// place rather than packed (each element is used once).
//
// Parallel products: a tall C is cut into units of up to 56 rows after all of B has been packed
// once (by the pool, into the caller's buffer), or, when that packed B would not fit in L2, into
// units of 768 columns by up to 112 rows; a short C into units of up to 64 or 128 columns, each
// packing its own operands. Threads claim units from a counter, so a thread the OS has
// descheduled does not hold the product up. Deep products with a small C (weight gradients) are
// cut along K instead (run_segments).
// Each element of C is summed in the same order whoever computes it: the bits do not depend on
// PONY_THREADS or on timing. An optional epilogue (gemm.h) runs on each block of C as it becomes
// final, on the thread that computed it.
//
// double (gradient checks) and machines without AVX-512: Eigen's single-threaded GEMM per block.
#define EIGEN_DONT_PARALLELIZE
#include "autodiff/gemm.h"

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <memory>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"

#if defined(__AVX512F__) && !defined(PONY_DOUBLE)
#define PONY_GEMM_AVX512 1
#include <immintrin.h>
#endif

PONY_NS_BEGIN

namespace {

// Below ~1 MFLOP a thread hand-off costs more than it saves.
constexpr double kParallelFlops = 1e6;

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

void scale_c(int64_t M, int64_t N, real beta, real* C, int64_t ldc) {
  for (int64_t i = 0; i < M; ++i) {
    real* c = C + i * ldc;
    if (beta == real(0)) std::fill(c, c + N, real(0));
    else for (int64_t j = 0; j < N; ++j) c[j] *= beta;
  }
}

[[maybe_unused]] void eigen_gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, real alpha,
                                 const real* A, int64_t lda, const real* B, int64_t ldb, real beta, real* C,
                                 int64_t ldc) {
  MMap c(C, M, N, Eigen::OuterStride<>(ldc));
  CMap a(A, trans_a ? K : M, trans_a ? M : K, Eigen::OuterStride<>(lda));
  CMap b(B, trans_b ? N : K, trans_b ? K : N, Eigen::OuterStride<>(ldb));
  if (!trans_a && !trans_b) product(a, b, alpha, beta, c);
  else if (trans_a && !trans_b) product(a.transpose(), b, alpha, beta, c);
  else if (!trans_a && trans_b) product(a, b.transpose(), alpha, beta, c);
  else product(a.transpose(), b.transpose(), alpha, beta, c);
}

#ifdef PONY_GEMM_AVX512

constexpr int MR = 14;          // rows of a C tile (broadcast dimension)
constexpr int NR = 32;          // columns of a C tile (two zmm vectors)
constexpr int64_t KC = 384;     // depth of a packed block
constexpr int64_t NC = 768;     // columns of a packed B block: KC * NC floats = 1.2 MB, in L2

// A strided matrix view: element (i, k) is p[i * rs + k * cs].
struct View {
  const float* p;
  int64_t rs, cs;
};

inline __mmask16 low_mask(int n) { return n >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << (n > 0 ? n : 0)) - 1); }

// In-register transpose of a 16 x 16 block: out[j] lane i = in[i] lane j.
inline void transpose16(const __m512 (&in)[16], __m512 (&out)[16]) {
  __m512 t[16], u[16], v[16];
  for (int i = 0; i < 8; ++i) {
    t[2 * i] = _mm512_unpacklo_ps(in[2 * i], in[2 * i + 1]);
    t[2 * i + 1] = _mm512_unpackhi_ps(in[2 * i], in[2 * i + 1]);
  }
  for (int i = 0; i < 4; ++i) {
    u[4 * i + 0] = _mm512_shuffle_ps(t[4 * i + 0], t[4 * i + 2], 0x44);
    u[4 * i + 1] = _mm512_shuffle_ps(t[4 * i + 0], t[4 * i + 2], 0xEE);
    u[4 * i + 2] = _mm512_shuffle_ps(t[4 * i + 1], t[4 * i + 3], 0x44);
    u[4 * i + 3] = _mm512_shuffle_ps(t[4 * i + 1], t[4 * i + 3], 0xEE);
  }
  for (int j = 0; j < 4; ++j) {
    v[4 * j + 0] = _mm512_shuffle_f32x4(u[j], u[4 + j], 0x88);
    v[4 * j + 1] = _mm512_shuffle_f32x4(u[j], u[4 + j], 0xDD);
    v[4 * j + 2] = _mm512_shuffle_f32x4(u[8 + j], u[12 + j], 0x88);
    v[4 * j + 3] = _mm512_shuffle_f32x4(u[8 + j], u[12 + j], 0xDD);
  }
  for (int j = 0; j < 4; ++j) {
    out[j] = _mm512_shuffle_f32x4(v[4 * j + 0], v[4 * j + 2], 0x88);
    out[j + 4] = _mm512_shuffle_f32x4(v[4 * j + 1], v[4 * j + 3], 0x88);
    out[j + 8] = _mm512_shuffle_f32x4(v[4 * j + 0], v[4 * j + 2], 0xDD);
    out[j + 12] = _mm512_shuffle_f32x4(v[4 * j + 1], v[4 * j + 3], 0xDD);
  }
}

// Ap[k * MR + r] = A(i0 + r, k0 + k) for r < mr, 0 for mr <= r < MR.
void pack_a(const View& A, int64_t i0, int mr, int64_t k0, int64_t kc, float* __restrict Ap) {
  const float* base = A.p + i0 * A.rs + k0 * A.cs;
  const __mmask16 m = low_mask(mr), store = low_mask(MR);
  if (A.rs == 1) {  // a column of the panel is contiguous
    for (int64_t k = 0; k < kc; ++k)
      _mm512_mask_storeu_ps(Ap + k * MR, store, _mm512_maskz_loadu_ps(m, base + k * A.cs));
    return;
  }
  int64_t k = 0;
  if (A.cs == 1) {  // rows contiguous: transpose 16 columns at a time
    __m512 in[16], out[16];
    for (int r = mr; r < 16; ++r) in[r] = _mm512_setzero_ps();
    for (; k + 16 <= kc; k += 16) {
      for (int r = 0; r < mr; ++r) in[r] = _mm512_loadu_ps(base + r * A.rs + k);
      transpose16(in, out);
      for (int j = 0; j < 16; ++j) _mm512_mask_storeu_ps(Ap + (k + j) * MR, store, out[j]);
    }
  }
  for (; k < kc; ++k)
    for (int r = 0; r < MR; ++r) Ap[k * MR + r] = r < mr ? base[r * A.rs + k * A.cs] : 0.f;
}

// Panel by panel of NR columns: Bp[p * kc * NR + k * NR + j] = B(k0 + k, j0 + p * NR + j), zero-padded.
void pack_b(const View& B, int64_t k0, int64_t kc, int64_t j0, int64_t nc, float* __restrict Bp) {
  for (int64_t jp = 0; jp < nc; jp += NR) {
    const int nr = static_cast<int>(std::min<int64_t>(NR, nc - jp));
    const float* base = B.p + k0 * B.rs + (j0 + jp) * B.cs;
    float* dst = Bp + (jp / NR) * kc * NR;
    const __mmask16 m0 = low_mask(nr), m1 = low_mask(nr - 16);
    if (B.cs == 1) {
      for (int64_t k = 0; k < kc; ++k) {
        const float* s = base + k * B.rs;
        _mm512_store_ps(dst + k * NR, _mm512_maskz_loadu_ps(m0, s));
        _mm512_store_ps(dst + k * NR + 16, _mm512_maskz_loadu_ps(m1, s + 16));
      }
      continue;
    }
    int64_t k = 0;
    if (B.rs == 1) {  // columns contiguous (B given transposed): transpose 16 x 16 blocks
      __m512 in[16], out[16];
      for (int h = 0; h < 2; ++h) {
        const int cols = std::min(16, nr - 16 * h);
        if (cols <= 0) {
          for (int64_t kk = 0; kk + 16 <= kc; ++kk) _mm512_store_ps(dst + kk * NR + 16 * h, _mm512_setzero_ps());
          continue;
        }
        for (int j = cols; j < 16; ++j) in[j] = _mm512_setzero_ps();
        for (int64_t kk = 0; kk + 16 <= kc; kk += 16) {
          for (int j = 0; j < cols; ++j) in[j] = _mm512_loadu_ps(base + (16 * h + j) * B.cs + kk);
          transpose16(in, out);
          for (int i = 0; i < 16; ++i) _mm512_store_ps(dst + (kk + i) * NR + 16 * h, out[i]);
        }
      }
      k = kc / 16 * 16;
    }
    for (; k < kc; ++k)
      for (int j = 0; j < NR; ++j) dst[k * NR + j] = j < nr ? base[k * B.rs + j * B.cs] : 0.f;
  }
}

// C tile (R x nr, at C with strides rsc, csc) = alpha * Ap^T Bp + beta * C. Bp is a packed panel
// (rows NR apart) or, Direct, B itself (rows ldb apart, nr valid columns, read with masks).
template <int R, bool Direct>
void kernel(int64_t kc, const float* __restrict Ap, const float* __restrict Bp, int64_t ldb, float* C, int64_t rsc,
            int64_t csc, int nr, float alpha, float beta) {
  __m512 c0[R], c1[R];
  const __mmask16 m0 = low_mask(nr), m1 = low_mask(nr - 16);
  if (csc == 1) {
    // The tile of C is read (beta != 0) or written only after the k loop; fetching its lines
    // now, for writing, hides the misses behind the FMAs (C is often a fresh multi-MB tensor).
#pragma GCC unroll 14
    for (int r = 0; r < R; ++r) {
      _mm_prefetch(reinterpret_cast<const char*>(C + r * rsc), _MM_HINT_ET0);
      _mm_prefetch(reinterpret_cast<const char*>(C + r * rsc + nr - 1), _MM_HINT_ET0);
    }
  }
#pragma GCC unroll 14
  for (int r = 0; r < R; ++r) c0[r] = c1[r] = _mm512_setzero_ps();
#pragma GCC unroll 2
  for (int64_t k = 0; k < kc; ++k) {
    __m512 b0, b1;
    if constexpr (Direct) {
      b0 = _mm512_maskz_loadu_ps(m0, Bp);
      b1 = _mm512_maskz_loadu_ps(m1, Bp + 16);
    } else {
      b0 = _mm512_load_ps(Bp);
      b1 = _mm512_load_ps(Bp + 16);
    }
#pragma GCC unroll 14
    for (int r = 0; r < R; ++r) {
      const __m512 a = _mm512_set1_ps(Ap[r]);
      c0[r] = _mm512_fmadd_ps(a, b0, c0[r]);
      c1[r] = _mm512_fmadd_ps(a, b1, c1[r]);
    }
    Ap += MR;
    Bp += Direct ? ldb : NR;
  }
  const __m512 va = _mm512_set1_ps(alpha), vb = _mm512_set1_ps(beta);
  if (csc == 1) {
#pragma GCC unroll 14
    for (int r = 0; r < R; ++r) {
      float* c = C + r * rsc;
      __m512 x0 = _mm512_mul_ps(va, c0[r]), x1 = _mm512_mul_ps(va, c1[r]);
      if (beta != 0.f) {  // beta == 0 must not read C (it may hold NaN)
        x0 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m0, c), x0);
        x1 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m1, c + 16), x1);
      }
      _mm512_mask_storeu_ps(c, m0, x0);
      _mm512_mask_storeu_ps(c + 16, m1, x1);
    }
  } else {  // transposed problem: C tile columns are contiguous in memory
    alignas(64) float t[R][NR];
    for (int r = 0; r < R; ++r) {
      _mm512_store_ps(t[r], _mm512_mul_ps(va, c0[r]));
      _mm512_store_ps(t[r] + 16, _mm512_mul_ps(va, c1[r]));
    }
    for (int j = 0; j < nr; ++j) {
      float* c = C + j * csc;
      for (int r = 0; r < R; ++r) c[r * rsc] = beta == 0.f ? t[r][j] : t[r][j] + beta * c[r * rsc];
    }
  }
}

using KernelFn = void (*)(int64_t, const float*, const float*, int64_t, float*, int64_t, int64_t, int, float, float);
template <bool D>
constexpr KernelFn kKernels[MR + 1] = {nullptr,       kernel<1, D>,  kernel<2, D>,  kernel<3, D>,  kernel<4, D>,
                                       kernel<5, D>,  kernel<6, D>,  kernel<7, D>,  kernel<8, D>,  kernel<9, D>,
                                       kernel<10, D>, kernel<11, D>, kernel<12, D>, kernel<13, D>, kernel<14, D>};

// A 64-byte aligned float buffer that only grows (no allocation once warm).
struct Buffer {
  struct Free {
    void operator()(float* p) const { std::free(p); }
  };
  std::unique_ptr<float, Free> p;
  size_t cap = 0;
  float* get(size_t n) {
    if (n > cap) {
      const size_t bytes = (sizeof(float) * n + 63) / 64 * 64;
      p.reset(static_cast<float*>(std::aligned_alloc(64, bytes)));
      PONY_CHECK(p != nullptr, "gemm: out of memory for a ", bytes, "-byte packing buffer");
      cap = n;
    }
    return p.get();
  }
};

// Per thread: a packed A micro-panel, a packed B block, and (for the caller of a parallel
// product) all of B packed, which the workers read while the caller waits in the product, and
// the partial products of a K-split product.
struct PackBuffers {
  Buffer a, b, shared_b, partial;
};

PackBuffers& pack_buffers() {
  thread_local PackBuffers buf;
  return buf;
}

struct Problem {
  View a, b;
  float* c;
  int64_t rsc, csc;
  int64_t M, N, K;
  float alpha, beta;
  int64_t kstep;  // depth of the K blocks
  const GemmEpilogue* epilogue = nullptr;
  bool transposed = false;  // the problem is C^T = B^T A^T: its rows are the caller's columns
};

// The caller's epilogue on rows [m0, m1) and columns [n0, n1) of the problem.
inline void finish_block(const Problem& p, int64_t m0, int64_t m1, int64_t n0, int64_t n1) {
  if (!p.epilogue) return;
  if (p.transposed) (*p.epilogue)(n0, n1, m0, m1);
  else (*p.epilogue)(m0, m1, n0, n1);
}

// Equal K blocks (512 -> 2 x 256 rather than 384 + 128) keep every pass efficient.
int64_t k_step(int64_t K) {
  const int64_t kblocks = (K + KC - 1) / KC;
  return (K + kblocks - 1) / kblocks;
}

// C[m0:m1, jc:jc+nc] += the K block at pc, from B packed at bp (panels of kc x NR), or read in
// place when bp is null.
void run_panels(const Problem& p, const float* bp, float* ap, int64_t m0, int64_t m1, int64_t jc, int64_t nc,
                int64_t pc, int64_t kc) {
  const float beta = pc == 0 ? p.beta : 1.f;
  const float* bdirect = p.b.p + pc * p.b.rs + jc;
  for (int64_t ic = m0; ic < m1; ic += MR) {
    const int mr = static_cast<int>(std::min<int64_t>(MR, m1 - ic));
    pack_a(p.a, ic, mr, pc, kc, ap);
    const KernelFn kern = bp ? kKernels<false>[mr] : kKernels<true>[mr];
    float* crow = p.c + ic * p.rsc;
    for (int64_t jr = 0; jr < nc; jr += NR) {
      const int nr = static_cast<int>(std::min<int64_t>(NR, nc - jr));
      const float* b = bp ? bp + (jr / NR) * kc * NR : bdirect + jr;
      kern(kc, ap, b, p.b.rs, crow + (jc + jr) * p.csc, p.rsc, p.csc, nr, p.alpha, beta);
    }
    if (pc + kc == p.K) finish_block(p, ic, ic + mr, jc, jc + nc);
  }
}

// C[m0:m1, n0:n1] on this thread, packing the B blocks it needs itself. With one micro-panel of
// rows, each element of B is used once: row-major B is then read in place, not packed.
void run_block(const Problem& p, int64_t m0, int64_t m1, int64_t n0, int64_t n1) {
  if (m0 >= m1 || n0 >= n1) return;
  PackBuffers& buf = pack_buffers();
  float* ap = buf.a.get(MR * KC);
  const bool direct = p.b.cs == 1 && m1 - m0 <= MR;
  float* bp = direct ? nullptr : buf.b.get(KC * NC);
  for (int64_t jc = n0; jc < n1; jc += NC) {
    const int64_t nc = std::min(NC, n1 - jc);
    for (int64_t pc = 0; pc < p.K; pc += p.kstep) {
      const int64_t kc = std::min(p.kstep, p.K - pc);
      if (!direct) pack_b(p.b, pc, kc, jc, nc, bp);
      run_panels(p, bp, ap, m0, m1, jc, nc, pc, kc);
    }
  }
}

// Rows m0:m1 and columns n0:n1 (n0 a multiple of NC) of C, from all of B packed at shared (K
// block at pc starts at pc * npad, NC-column blocks at (jc / NC) * kc * NC within it). The unit's
// micro-panels of A are packed once per K block and kept for every column block (a product wider
// than NC, such as a ViT's qkv or MLP projection, would otherwise pack them once per column
// block). Each element of C still adds its K blocks in order.
void run_rows(const Problem& p, const float* shared, int64_t npad, int64_t m0, int64_t m1, int64_t n0, int64_t n1) {
  const int64_t panels = (m1 - m0 + MR - 1) / MR;
  float* ap = pack_buffers().a.get(size_t(panels * MR * p.kstep));
  for (int64_t pc = 0; pc < p.K; pc += p.kstep) {
    const int64_t kc = std::min(p.kstep, p.K - pc);
    const float beta = pc == 0 ? p.beta : 1.f;
    for (int64_t i = 0; i < panels; ++i) {
      const int64_t ic = m0 + i * MR;
      pack_a(p.a, ic, static_cast<int>(std::min<int64_t>(MR, m1 - ic)), pc, kc, ap + i * MR * kc);
    }
    for (int64_t jc = n0; jc < n1; jc += NC) {
      const int64_t nc = std::min(NC, n1 - jc);
      const float* bp = shared + pc * npad + jc * kc;
      for (int64_t i = 0; i < panels; ++i) {
        const int64_t ic = m0 + i * MR;
        const int mr = static_cast<int>(std::min<int64_t>(MR, m1 - ic));
        const KernelFn kern = kKernels<false>[mr];
        float* crow = p.c + ic * p.rsc;
        for (int64_t jr = 0; jr < nc; jr += NR) {
          const int nr = static_cast<int>(std::min<int64_t>(NR, nc - jr));
          kern(kc, ap + i * MR * kc, bp + (jr / NR) * kc * NR, p.b.rs, crow + (jc + jr) * p.csc, p.rsc, p.csc, nr,
               p.alpha, beta);
        }
        if (pc + kc == p.K) finish_block(p, ic, ic + mr, jc, jc + nc);
      }
    }
  }
}

Problem make_problem(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A,
                     int64_t lda, const float* B, int64_t ldb, float beta, float* C, int64_t ldc,
                     const GemmEpilogue* epilogue) {
  Problem p{{A, trans_a ? 1 : lda, trans_a ? lda : 1}, {B, trans_b ? 1 : ldb, trans_b ? ldb : 1}, C, ldc, 1, M, N,
            K, alpha, beta, k_step(K), epilogue, false};
  if (N < NR && M > N) {
    // C^T = B^T A^T: the long dimension becomes the vector one.
    p = Problem{{B, p.b.cs, p.b.rs}, {A, p.a.cs, p.a.rs}, C, 1, ldc, N, M, K, alpha, beta, p.kstep, epilogue, true};
  }
  return p;
}

// Floats of B packed per chunk when the pool packs all of B.
constexpr int64_t kPackGrain = 1 << 16;
// Packed B of at most this many floats (1 MB) stays in L2 while row units re-read it.
constexpr int64_t kSharedBL2 = int64_t(1) << 18;
// All of B is packed once when it takes at most this many floats (64 MB).
constexpr int64_t kSharedBMax = int64_t(16) << 20;

// `tiles` (micro-panels of rows, or panels of columns) cut into `count` units of nearly equal
// size, at most `max_tiles` each, and a whole number of units per thread, so that when every
// thread runs they finish together. Unit u is tiles [first(u), first(u + 1)).
struct Split {
  int64_t tiles, count;
  Split(int64_t tiles, int threads, int64_t max_tiles) : tiles(tiles) {
    const int64_t rounds = (tiles + threads * max_tiles - 1) / (threads * max_tiles);
    count = std::min(tiles, rounds * threads);
  }
  int64_t first(int64_t u) const { return tiles * u / count; }
};

// Deep products with a small C (weight gradients: C is [out, in], K the batch of points) are cut
// along K into segments. Split by rows or columns instead, every thread would read all of the
// operand the split does not cut, several MB from L3 for a 256 x 4096 x 256 product; cut along K,
// each thread reads only its share of both. Segment s > 0 goes to a partial product, and
// C = (segment 0 with alpha, beta) + partial 1 + partial 2 + ..., added in that order. The number
// of segments depends on the shape only, and the serial path takes the same segments, so the bits
// still do not depend on the thread count.
constexpr int64_t kSegmentK = 1024;         // the least depth of a segment
constexpr int64_t kMaxSegments = 8;
constexpr int64_t kSegmentMaxC = 1 << 18;   // floats of C (1 MB): the partials stay cheap to add

int64_t k_segments(const Problem& p) {
  if (p.K < 2 * kSegmentK || p.M * p.N > kSegmentMaxC || p.K < 4 * std::max(p.M, p.N)) return 1;
  return std::min(kMaxSegments, p.K / kSegmentK);
}

void run_segments(const Problem& p, int64_t segments, bool parallel) {
  ThreadPool& pool = ThreadPool::global();
  const int64_t mn = p.M * p.N;
  float* partial = pack_buffers().partial.get(size_t((segments - 1) * mn));
  auto run_segment = [&](int64_t s) {
    Problem q = p;
    const int64_t k0 = p.K * s / segments, k1 = p.K * (s + 1) / segments;
    q.a.p += k0 * p.a.cs;
    q.b.p += k0 * p.b.rs;
    q.K = k1 - k0;
    q.kstep = k_step(q.K);
    q.epilogue = nullptr;  // C is final only once the partials are added
    if (s > 0) {  // partials are row-major [M, N] in the problem's orientation
      q.c = partial + (s - 1) * mn;
      q.rsc = p.N;
      q.csc = 1;
      q.beta = 0.f;
    }
    run_block(q, 0, q.M, 0, q.N);
  };
  if (parallel) {
    std::atomic<int64_t> next{0};
    pool.parallel_for(0, pool.size(), 1, [&](int64_t, int64_t) {
      for (int64_t s; (s = next.fetch_add(1, std::memory_order_relaxed)) < segments;) run_segment(s);
    });
  } else {
    for (int64_t s = 0; s < segments; ++s) run_segment(s);
  }
  auto reduce_rows = [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      float* c = p.c + i * p.rsc;
      for (int64_t s = 1; s < segments; ++s) {
        const float* q = partial + (s - 1) * mn + i * p.N;
        if (p.csc == 1)
          for (int64_t j = 0; j < p.N; ++j) c[j] += q[j];
        else
          for (int64_t j = 0; j < p.N; ++j) c[j * p.csc] += q[j];
      }
    }
    finish_block(p, i0, i1, 0, p.N);
  };
  if (parallel)
    pool.parallel_for(0, p.M, std::max<int64_t>(1, 8192 / p.N), [&](int64_t b, int64_t e) { reduce_rows(b, e); });
  else
    reduce_rows(0, p.M);
}

void avx512_gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, float alpha, const float* A,
                 int64_t lda, const float* B, int64_t ldb, float beta, float* C, int64_t ldc, bool parallel,
                 const GemmEpilogue* epilogue) {
  const Problem p = make_problem(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc, epilogue);
  ThreadPool& pool = ThreadPool::global();
  const int threads = pool.size();
  if (const int64_t segments = k_segments(p); segments > 1) {
    run_segments(p, segments, parallel && threads > 1);
    return;
  }
  if (!parallel || threads == 1 || 2.0 * double(M) * double(N) * double(K) < kParallelFlops) {
    run_block(p, 0, p.M, 0, p.N);
    return;
  }
  // Threads claim units of work from a counter rather than owning fixed shares, so a thread the
  // OS has descheduled does not hold the product up. Every element of C is still summed in the
  // same order, whoever computes it.
  std::atomic<int64_t> next{0};
  auto claim = [&next](int64_t count, int64_t* u) {
    *u = next.fetch_add(1, std::memory_order_relaxed);
    return *u < count;
  };
  const int64_t npad = (p.N + NR - 1) / NR * NR;
  const int64_t mp = (p.M + MR - 1) / MR, np = npad / NR;
  // Short products split columns: each unit packs its own share of B and all of A (in 4-panel
  // units when B is larger than an L2, so that each unit's share is worth its pass over A).
  const bool deep = p.K * npad > kSharedBL2 && np >= 2 * int64_t(threads);
  if (mp < 2 * int64_t(threads)) {
    // Columns are handed out; each unit packs its own share of B and the A blocks it reads.
    const Split cols(np, threads, deep ? 4 : 2);
    pool.parallel_for(0, threads, 1, [&](int64_t, int64_t) {
      for (int64_t u; claim(cols.count, &u);)
        run_block(p, 0, p.M, cols.first(u) * NR, std::min(p.N, cols.first(u + 1) * NR));
    });
    return;
  }
  // Tall: units of up to 4 micro-panels over all columns. A unit re-reads the B blocks it needs, so
  // it should not be much smaller: 4 x 14 rows of work per float of B read. When B is larger than
  // an L2 (a ViT's qkv and MLP products), units are an NC-column block by up to 8 micro-panels:
  // units are claimed column block by column block, so a thread's next unit finds that block's B
  // in its L2, and each unit packs its rows of A once per K block. (Splitting columns instead, as
  // short products do, would pack all of A once per column unit: ten times for the ViT's qkv.)
  const bool wide = p.K * npad > kSharedBL2;
  const int64_t col_blocks = wide ? (p.N + NC - 1) / NC : 1;
  const Split rows(mp, threads, wide ? 8 : 4);
  auto row_range = [&](int64_t u, int64_t* m0, int64_t* m1) {
    *m0 = rows.first(u) * MR;
    *m1 = std::min(p.M, rows.first(u + 1) * MR);
  };
  if (p.K * npad > kSharedBMax) {  // too big to pack once: each unit packs the B blocks it reads
    pool.parallel_for(0, threads, 1, [&](int64_t, int64_t) {
      int64_t m0, m1;
      for (int64_t u; claim(rows.count, &u);) {
        row_range(u, &m0, &m1);
        run_block(p, m0, m1, 0, p.N);
      }
    });
    return;
  }
  // All of B is packed once, into the caller's buffer, panel by panel across the pool.
  float* shared = pack_buffers().shared_b.get(size_t(p.K * npad));
  const int64_t kblocks = (p.K + p.kstep - 1) / p.kstep, panels = npad / NR;
  pool.parallel_for(0, kblocks * panels, std::max<int64_t>(1, kPackGrain / (NR * p.kstep)), [&](int64_t b, int64_t e) {
    for (int64_t item = b; item < e; ++item) {
      const int64_t pc = item / panels * p.kstep, j = item % panels * NR;
      const int64_t kc = std::min(p.kstep, p.K - pc);
      pack_b(p.b, pc, kc, j, std::min<int64_t>(NR, p.N - j), shared + pc * npad + j * kc);
    }
  });
  pool.parallel_for(0, threads, 1, [&](int64_t, int64_t) {
    int64_t m0, m1;
    for (int64_t u; claim(rows.count * col_blocks, &u);) {
      row_range(u % rows.count, &m0, &m1);
      const int64_t n0 = wide ? u / rows.count * NC : 0, n1 = wide ? std::min(p.N, n0 + NC) : p.N;
      run_rows(p, shared, npad, m0, m1, n0, n1);
    }
  });
}

#endif  // PONY_GEMM_AVX512

}  // namespace

void gemm_serial(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, real alpha, const real* A,
                 int64_t lda, const real* B, int64_t ldb, real beta, real* C, int64_t ldc) {
  if (M <= 0 || N <= 0) return;
  if (K <= 0 || alpha == real(0)) {
    scale_c(M, N, beta, C, ldc);
    return;
  }
#ifdef PONY_GEMM_AVX512
  avx512_gemm(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc, false, nullptr);
#else
  eigen_gemm(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#endif
}

void gemm(bool trans_a, bool trans_b, int64_t M, int64_t N, int64_t K, real alpha, const real* A, int64_t lda,
          const real* B, int64_t ldb, real beta, real* C, int64_t ldc, const GemmEpilogue* epilogue) {
  if (M <= 0 || N <= 0) return;
  if (K <= 0 || alpha == real(0)) {
    scale_c(M, N, beta, C, ldc);
    if (epilogue) (*epilogue)(0, M, 0, N);
    return;
  }
#ifdef PONY_GEMM_AVX512
  avx512_gemm(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc, true, epilogue);
#else
  ThreadPool& pool = ThreadPool::global();
  const double flops = 2.0 * double(M) * double(N) * double(K);
  if (pool.size() == 1 || flops < kParallelFlops) {
    eigen_gemm(trans_a, trans_b, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
    if (epilogue) (*epilogue)(0, M, 0, N);
    return;
  }
  // Split the larger output dimension into blocks that are multiples of 16 (one AVX-512 vector).
  if (M >= N) {
    const int64_t blocks = (M + 15) / 16;
    pool.parallel_for(0, blocks, 1, [&](int64_t b0, int64_t b1) {
      const int64_t r0 = b0 * 16, r1 = std::min(M, b1 * 16);
      const real* a = trans_a ? A + r0 : A + r0 * lda;
      eigen_gemm(trans_a, trans_b, r1 - r0, N, K, alpha, a, lda, B, ldb, beta, C + r0 * ldc, ldc);
      if (epilogue) (*epilogue)(r0, r1, 0, N);
    });
  } else {
    const int64_t blocks = (N + 15) / 16;
    pool.parallel_for(0, blocks, 1, [&](int64_t b0, int64_t b1) {
      const int64_t c0 = b0 * 16, c1 = std::min(N, b1 * 16);
      const real* b = trans_b ? B + c0 * ldb : B + c0;
      eigen_gemm(trans_a, trans_b, M, c1 - c0, K, alpha, A, lda, b, ldb, beta, C + c0, ldc);
      if (epilogue) (*epilogue)(0, M, c0, c1);
    });
  }
#endif
}

PONY_NS_END

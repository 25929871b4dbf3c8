// ops_linalg.cpp: matmul (batched, broadcasting, transposed operands) and linear, all on gemm().
//
// Shapes: an operand's last two dims are its matrix, stored row-major; with its trans flag it is
// read as the transpose (op(A) = A^T), through gemm's flags and leading dimensions, never a copy.
// op(a) is [M, K], op(b) is [K, N], out is [batch..., M, N] where the batch prefixes broadcast.
// linear: x [..., in] is one [rows, in] matrix, w [out, in] (PyTorch), y = x w^T + b.
#include "autodiff/ops_linalg.h"

#include <algorithm>
#include <cstring>

#include "autodiff/broadcast.h"
#include "autodiff/gemm.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

// gemm() itself goes parallel above ~1 MFLOP; below that, batches are spread over the pool
// instead, each matrix on gemm_serial, in chunks of at least this much work.
constexpr double kParallelGemmFlops = 1e6;
constexpr double kBatchChunkFlops = 2.5e5;

struct MatmulAttrs {
  int32_t M, N, K;
  bool trans_a, trans_b;
  bool folded;  // b is shared and a not transposed: the batch is one [batch*M, K] x [K, N] gemm
};

Shape prefix_of(const Shape& s) {
  Shape p;
  p.ndim = s.ndim - 2;
  for (int i = 0; i < p.ndim; ++i) p.dims[i] = s.dims[i];
  return p;
}

// One gemm term of the batch: C_i (+)= op(X_{x(i)}) op(Y_{y(i)}).
struct Term {
  bool tx, ty;
  int64_t m, n, k;  // the product's dims
  const real* x;
  int64_t ldx, x_stride;  // x_stride: elements between batch matrices
  const real* y;
  int64_t ldy, y_stride;
  real* c;
  int64_t ldc, c_stride;
  real beta;
};

// Runs C_{co(i)} = op(X_{xo(i)}) op(Y_{yo(i)}) + beta C_{co(i)} for batch i in [0, count); xo, yo, co
// map i to a matrix index of each operand, and C has c_count matrices. When several i share one C
// (a broadcast operand's gradient, beta = 1) they accumulate in increasing i, grouped by destination
// so that groups run in parallel without races and the bits do not depend on the thread count.
template <class XOff, class YOff, class COff>
void run_batch(Tape& t, const Term& tm, int64_t count, int64_t c_count, XOff xo, YOff yo, COff co) {
  const double flops = 2.0 * double(tm.m) * double(tm.n) * double(tm.k);
  auto one = [&](int64_t i, bool serial) {
    const real* x = tm.x + xo(i) * tm.x_stride;
    const real* y = tm.y + yo(i) * tm.y_stride;
    real* c = tm.c + co(i) * tm.c_stride;
    if (serial) gemm_serial(tm.tx, tm.ty, tm.m, tm.n, tm.k, real(1), x, tm.ldx, y, tm.ldy, tm.beta, c, tm.ldc);
    else gemm(tm.tx, tm.ty, tm.m, tm.n, tm.k, real(1), x, tm.ldx, y, tm.ldy, tm.beta, c, tm.ldc);
  };
  ThreadPool& pool = ThreadPool::global();
  if (count == 1 || flops >= kParallelGemmFlops || pool.size() == 1) {
    for (int64_t i = 0; i < count; ++i) one(i, false);
    return;
  }
  const int64_t grain = std::max<int64_t>(1, int64_t(kBatchChunkFlops / std::max(flops, 1.0)));
  if (c_count == count) {  // every output batch owns its destination
    pool.parallel_for(0, count, grain, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) one(i, true);
    });
    return;
  }
  if (c_count == 1) {  // one shared destination: a fixed serial order
    for (int64_t i = 0; i < count; ++i) one(i, true);
    return;
  }
  // Counting sort of the batch by destination, stable, so each group keeps increasing i.
  int64_t* start = t.alloc_as<int64_t>(c_count + 1);
  int64_t* order = t.alloc_as<int64_t>(count);
  std::fill(start, start + c_count + 1, int64_t(0));
  for (int64_t i = 0; i < count; ++i) ++start[co(i) + 1];
  for (int64_t j = 0; j < c_count; ++j) start[j + 1] += start[j];
  int64_t* fill = t.alloc_as<int64_t>(c_count);
  std::copy(start, start + c_count, fill);
  for (int64_t i = 0; i < count; ++i) order[fill[co(i)]++] = i;
  const int64_t per_group = count / c_count;
  const int64_t ggrain = std::max<int64_t>(1, grain / std::max<int64_t>(per_group, 1));
  pool.parallel_for(0, c_count, ggrain, [&](int64_t b, int64_t e) {
    for (int64_t j = b; j < e; ++j)
      for (int64_t p = start[j]; p < start[j + 1]; ++p) one(order[p], true);
  });
}

void matmul_backward(Tape& t, const Node& n) {
  const Node& na = t.input(n, 0);
  const Node& nb = t.input(n, 1);
  real* ga = t.input_grad(n, 0);
  real* gb = t.input_grad(n, 1);
  const MatmulAttrs at = Tape::attrs<MatmulAttrs>(n);
  const int64_t M = at.M, N = at.N, K = at.K;
  const bool ta = at.trans_a, tb = at.trans_b;
  const int64_t lda = na.shape.dims[na.shape.ndim - 1], ldb = nb.shape.dims[nb.shape.ndim - 1];
  const real* A = na.value;
  const real* B = nb.value;
  const real* G = n.grad;

  if (at.folded) {  // !ta, b shared: A is [R, K] with R = batch * M
    int64_t R = 1;
    for (int d = 0; d + 1 < na.shape.ndim; ++d) R *= na.shape.dims[d];
    if (ga) gemm(false, !tb, R, K, N, real(1), G, N, B, ldb, real(1), ga, K);
    if (gb) {
      if (!tb) gemm(true, false, K, N, R, real(1), A, K, G, N, real(1), gb, N);
      else gemm(true, false, N, K, R, real(1), G, N, A, K, real(1), gb, K);
    }
    return;
  }

  const BroadcastPlan plan(prefix_of(na.shape), prefix_of(nb.shape), "matmul");
  const int64_t count = plan.n;
  auto ao = [&](int64_t i) { return plan.offset_a(i); };
  auto bo = [&](int64_t i) { return plan.offset_b(i); };
  auto go = [](int64_t i) { return i; };
  const int64_t MK = M * K, KN = K * N, MN = M * N;
  if (ga) {
    // d op(A) = G op(B)^T; stored transposed when ta: dA = op(B) G^T.
    if (!ta) run_batch(t, {false, !tb, M, K, N, G, N, MN, B, ldb, KN, ga, K, MK, real(1)}, count, plan.na, go, bo, ao);
    else run_batch(t, {tb, true, K, M, N, B, ldb, KN, G, N, MN, ga, M, MK, real(1)}, count, plan.na, bo, go, ao);
  }
  if (gb) {
    // d op(B) = op(A)^T G; stored transposed when tb: dB = G^T op(A).
    if (!tb) run_batch(t, {!ta, false, K, N, M, A, lda, MK, G, N, MN, gb, N, KN, real(1)}, count, plan.nb, ao, go, bo);
    else run_batch(t, {true, ta, N, K, M, G, N, MN, A, lda, MK, gb, K, KN, real(1)}, count, plan.nb, go, ao, bo);
  }
}

struct LinearAttrs {
  int64_t rows, in, out;
};

constexpr int64_t kRowGrain = 1 << 15;  // elements per chunk for the bias passes

void linear_backward(Tape& t, const Node& n) {
  const LinearAttrs at = Tape::attrs<LinearAttrs>(n);
  const int64_t R = at.rows, I = at.in, O = at.out;
  const real* X = t.input(n, 0).value;
  const real* W = t.input(n, 1).value;
  const real* G = n.grad;
  if (real* gx = t.input_grad(n, 0)) gemm(false, false, R, I, O, real(1), G, O, W, I, real(1), gx, I);
  if (real* gw = t.input_grad(n, 1)) gemm(true, false, O, I, R, real(1), G, O, X, I, real(1), gw, I);
  if (n.in_count < 3) return;
  real* gbias = t.input_grad(n, 2);
  if (!gbias) return;
  add_column_sums(G, R, O, gbias);
}

Var linear_impl(Var x, Var w, const Var* b) {
  PONY_CHECK(x.valid() && w.valid() && x.tape == w.tape && (!b || b->tape == x.tape),
             "linear: operands on different tapes (or empty)");
  const Shape xs = x.shape(), ws = w.shape();
  PONY_CHECK(ws.ndim == 2, "linear: weight must be [out, in], got ", ws.str(), " for x ", xs.str());
  PONY_CHECK(xs.ndim >= 1 && xs.dims[xs.ndim - 1] == ws.dims[1], "linear: x ", xs.str(), " vs weight ", ws.str(),
             " (expected x [..., ", ws.dims[1], "])");
  const int64_t I = ws.dims[1], O = ws.dims[0];
  if (b) {
    const Shape bs = b->shape();
    PONY_CHECK(bs.ndim == 1 && bs.dims[0] == O, "linear: bias ", bs.str(), " vs weight ", ws.str(),
               " (expected [", O, "])");
  }
  int64_t R = 1;
  for (int i = 0; i + 1 < xs.ndim; ++i) R *= xs.dims[i];
  Shape ys = xs;
  ys.dims[ys.ndim - 1] = static_cast<int32_t>(O);
  Tape& t = *x.tape;
  Var y = b ? t.record("linear", ys, {x, w, *b}, &linear_backward) : t.record("linear", ys, {x, w}, &linear_backward);
  t.attrs<LinearAttrs>(y) = {R, I, O};
  real* Y = y.data();
  if (b) {
    // Rows start as the bias and the gemm accumulates onto them: no second pass over y.
    const real* bias = b->data();
    const int64_t grain = std::max<int64_t>(1, kRowGrain / std::max<int64_t>(O, 1));
    ThreadPool::global().parallel_for(0, R, grain, [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r) std::memcpy(Y + r * O, bias, sizeof(real) * static_cast<size_t>(O));
    });
  }
  gemm(false, true, R, O, I, real(1), x.data(), I, w.data(), I, b ? real(1) : real(0), Y, O);
  return y;
}

}  // namespace

Var matmul(Var a, Var b, bool trans_a, bool trans_b) {
  PONY_CHECK(a.valid() && b.valid() && a.tape == b.tape, "matmul: operands on different tapes (or empty)");
  const Shape as = a.shape(), bs = b.shape();
  PONY_CHECK(as.ndim >= 2 && bs.ndim >= 2, "matmul: both operands need at least 2 dims (1-D vectors are not ",
             "supported; unsqueeze them), got ", as.str(), " vs ", bs.str());
  const int64_t ra = as.dims[as.ndim - 2], ca = as.dims[as.ndim - 1];
  const int64_t rb = bs.dims[bs.ndim - 2], cb = bs.dims[bs.ndim - 1];
  const int64_t M = trans_a ? ca : ra, K = trans_a ? ra : ca;
  const int64_t Kb = trans_b ? cb : rb, N = trans_b ? rb : cb;
  PONY_CHECK(K == Kb, "matmul: inner dims differ: ", as.str(), (trans_a ? "^T" : ""), " vs ", bs.str(),
             (trans_b ? "^T" : ""), " (", K, " vs ", Kb, ")");
  const Shape pa = prefix_of(as), pb = prefix_of(bs);
  for (int i = 1; i <= std::min(pa.ndim, pb.ndim); ++i) {
    const int32_t da = pa.dims[pa.ndim - i], db = pb.dims[pb.ndim - i];
    PONY_CHECK(da == db || da == 1 || db == 1, "matmul: batch dims of ", as.str(), " and ", bs.str(),
               " do not broadcast");
  }
  const BroadcastPlan plan(pa, pb, "matmul");
  PONY_CHECK(plan.out.ndim + 2 <= Shape::kMaxDims, "matmul: ", as.str(), " vs ", bs.str(), " gives more than ",
             Shape::kMaxDims, " dims");
  Shape os = plan.out;
  os.ndim += 2;
  os.dims[os.ndim - 2] = static_cast<int32_t>(M);
  os.dims[os.ndim - 1] = static_cast<int32_t>(N);
  const bool folded = !trans_a && plan.nb == 1 && plan.na == plan.n;

  Tape& t = *a.tape;
  Var out = t.record("matmul", os, {a, b}, &matmul_backward);
  t.attrs<MatmulAttrs>(out) = {static_cast<int32_t>(M), static_cast<int32_t>(N), static_cast<int32_t>(K), trans_a,
                               trans_b, folded};
  const real* A = a.data();
  const real* B = b.data();
  real* C = out.data();
  if (folded) {
    gemm(false, trans_b, plan.n * M, N, K, real(1), A, K, B, cb, real(0), C, N);
    return out;
  }
  const Term tm{trans_a, trans_b, M, N, K, A, ca, M * K, B, cb, K * N, C, N, M * N, real(0)};
  run_batch(t, tm, plan.n, plan.n, [&](int64_t i) { return plan.offset_a(i); },
            [&](int64_t i) { return plan.offset_b(i); }, [](int64_t i) { return i; });
  return out;
}

Var linear(Var x, Var w) { return linear_impl(x, w, nullptr); }
Var linear(Var x, Var w, Var b) { return linear_impl(x, w, &b); }

void add_column_sums(const real* d, int64_t rows, int64_t cols, real* out) {
  // Each tile's sums stay in a local accumulator (registers); tiles are independent.
  constexpr int64_t kTile = 64;
  const int64_t tiles = (cols + kTile - 1) / kTile;
  const int64_t grain = std::max<int64_t>(1, kRowGrain / std::max<int64_t>(rows * kTile, 1));
  ThreadPool::global().parallel_for(0, tiles, grain, [&](int64_t b, int64_t e) {
    for (int64_t tile = b; tile < e; ++tile) {
      const int64_t c0 = tile * kTile, w = std::min(kTile, cols - c0);
      real acc[kTile] = {};
      for (int64_t r = 0; r < rows; ++r) {
        const real* row = d + r * cols + c0;
        for (int64_t c = 0; c < w; ++c) acc[c] += row[c];
      }
      for (int64_t c = 0; c < w; ++c) out[c0 + c] += acc[c];
    }
  });
}

PONY_NS_END

// fused_attention.cpp: the fused multi-head attention node; see fused_attention.h.
//
// Per (batch b, head h) the operands are strided matrices inside the token buffers: row i of
// Q_bh is at Q + b*bq + q_off + h*Dh + i*ldq (ldq = C for batch_first, B*C for sequence first),
// so both layouts are plain leading-dimension GEMM operands and the loops read contiguous head
// vectors. Everything a backward needs beyond the inputs (P, the dropout scales, the geometry)
// sits in one arena block that the node's attrs point to.
#include "nn/fused_attention.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "autodiff/gemm.h"
#include "autodiff/thread_pool.h"
#include "nn/fused_math.h"
#include "nn/fused_parallel.h"

PONY_NS_BEGIN

namespace {

// Work (multiply-adds) per thread chunk; (b, h) pairs are grouped until a chunk has this much.
constexpr int64_t kGrainWork = 1 << 15;
// Above this many scores per (b, h) the products go through gemm_serial.
constexpr int64_t kGemmScores = 1024;

struct Plan {
  int64_t B, H, Lq, Lk, Dh, E;
  int64_t ldq, ldk, ldv, ldo;  // row strides inside one batch element
  int64_t bq, bk, bv, bo;      // offsets between batch elements
  int64_t q_off, k_off, v_off;
  real scale;
  real* P;             // [B*H, Lq, Lk] probabilities (saved) or null
  real* D;             // [B*H, Lq, Lk] dropout scales (0 or 1/(1-p)) or null
  const real* kpm;     // key padding mask [B, Lk] (in the mask node's value) or null
  bool causal;
  bool heads_serial;   // aliased inputs whose head columns overlap: one task per batch element
};

struct AttnAttrs {
  const Plan* plan;
};

// Per-thread buffers for values a backward does not need (reused, so warm steps do not allocate).
real* scratch(int slot, int64_t n) {
  thread_local std::vector<real> bufs[3];
  auto& b = bufs[slot];
  if (static_cast<int64_t>(b.size()) < n) b.resize(static_cast<size_t>(n));
  return b.data();
}

// Sixteen independent partial sums vectorise without reassociating a float reduction.
inline real dot(const real* __restrict a, const real* __restrict b, int64_t n) {
  constexpr int kL = 16;
  real acc[kL] = {};
  int64_t k = 0;
  for (; k + kL <= n; k += kL)
    for (int l = 0; l < kL; ++l) acc[l] += a[k + l] * b[k + l];
  real s = 0;
  for (; k < n; ++k) s += a[k] * b[k];
  for (int w = kL / 2; w > 0; w /= 2)
    for (int l = 0; l < w; ++l) acc[l] += acc[l + w];
  return acc[0] + s;
}

inline void axpy(real a, const real* __restrict x, real* __restrict y, int64_t n) {
  for (int64_t k = 0; k < n; ++k) y[k] += a * x[k];
}

struct HeadView {
  const real *q, *k, *v;
  real* o;
};

HeadView head_view(const Plan& p, const real* Q, const real* K, const real* V, real* O, int64_t b, int64_t h) {
  return {Q + b * p.bq + p.q_off + h * p.Dh, K + b * p.bk + p.k_off + h * p.Dh, V + b * p.bv + p.v_off + h * p.Dh,
          O ? O + b * p.bo + h * p.Dh : nullptr};
}

// Masked scores of row i become -inf, so the softmax below needs no mask.
void mask_row(const Plan& p, int64_t b, int64_t i, real* s) {
  constexpr real kNegInf = -std::numeric_limits<real>::infinity();
  if (p.kpm) {
    const real* m = p.kpm + b * p.Lk;
    for (int64_t j = 0; j < p.Lk; ++j)
      if (m[j] != 0) s[j] = kNegInf;
  }
  if (p.causal)
    for (int64_t j = i + 1; j < p.Lk; ++j) s[j] = kNegInf;
}

// Row of scores in, exponentials exp(s - max) out (masked -inf entries become exactly 0); returns
// their sum. At least one entry is finite (checked before recording). The max and the sum use
// independent lanes and the exponentials a loop of their own, so all three vectorise.
real exp_row(int64_t n, real* s) {
  constexpr int kL = 16;
  real lane[kL];
  for (int l = 0; l < kL; ++l) lane[l] = -std::numeric_limits<real>::infinity();
  int64_t j = 0;
  for (; j + kL <= n; j += kL)
    for (int l = 0; l < kL; ++l) lane[l] = lane[l] > s[j + l] ? lane[l] : s[j + l];
  real m = -std::numeric_limits<real>::infinity();
  for (; j < n; ++j) m = std::max(m, s[j]);
  for (int l = 0; l < kL; ++l) m = std::max(m, lane[l]);
  for (j = 0; j < n; ++j) s[j] = exp_nonpositive(s[j] - m);
  real sum = 0;
  for (int l = 0; l < kL; ++l) lane[l] = 0;
  for (j = 0; j + kL <= n; j += kL)
    for (int l = 0; l < kL; ++l) lane[l] += s[j + l];
  for (; j < n; ++j) sum += s[j];
  for (int w = kL / 2; w > 0; w /= 2)
    for (int l = 0; l < w; ++l) lane[l] += lane[l + w];
  return lane[0] + sum;
}

// Row of scores in, probabilities out.
void softmax_row(int64_t n, real* s) {
  const real inv = real(1) / exp_row(n, s);
  for (int64_t j = 0; j < n; ++j) s[j] *= inv;
}

// Forward of query rows [i0, i1) of one (b, h): their rows of P (at S, (i1 - i0) x Lk; Dbh the
// dropout scales of the same rows) and of the head's output columns.
void forward_rows(const Plan& p, const HeadView& hv, int64_t b, int64_t i0, int64_t i1, real* S, const real* Dbh) {
  const int64_t Lq = i1 - i0, Lk = p.Lk, Dh = p.Dh;
  const real* q = hv.q + i0 * p.ldq;
  real* o = hv.o + i0 * p.ldo;
  const bool big = Lq * Lk >= kGemmScores;
  if (big) gemm_serial(false, true, Lq, Lk, Dh, p.scale, q, p.ldq, hv.k, p.ldk, real(0), S, Lk);
  // Inference (nothing saved, no dropout) leaves each row of S unnormalised and scales the output
  // row instead: Dh multiplies per row rather than Lk.
  const bool defer = big && !p.P && !Dbh;
  real* inv_sum = defer ? scratch(0, Lq) : nullptr;
  for (int64_t i = 0; i < Lq; ++i) {
    real* s = S + i * Lk;
    if (!big) {
      const real* qi = q + i * p.ldq;
      for (int64_t j = 0; j < Lk; ++j) s[j] = p.scale * dot(qi, hv.k + j * p.ldk, Dh);
    }
    mask_row(p, b, i0 + i, s);
    if (defer) inv_sum[i] = real(1) / exp_row(Lk, s);
    else softmax_row(Lk, s);
  }
  if (defer) {
    gemm_serial(false, false, Lq, Dh, Lk, real(1), S, Lk, hv.v, p.ldv, real(0), o, p.ldo);
    for (int64_t i = 0; i < Lq; ++i)
      for (int64_t d = 0; d < Dh; ++d) o[i * p.ldo + d] *= inv_sum[i];
    return;
  }
  if (big) {
    const real* A = S;
    if (Dbh) {
      real* pd = scratch(1, Lq * Lk);
      for (int64_t x = 0; x < Lq * Lk; ++x) pd[x] = S[x] * Dbh[x];
      A = pd;
    }
    gemm_serial(false, false, Lq, Dh, Lk, real(1), A, Lk, hv.v, p.ldv, real(0), o, p.ldo);
    return;
  }
  for (int64_t i = 0; i < Lq; ++i) {
    real* oi = o + i * p.ldo;
    std::fill(oi, oi + Dh, real(0));
    const real* s = S + i * Lk;
    const real* d = Dbh ? Dbh + i * Lk : nullptr;
    for (int64_t j = 0; j < Lk; ++j) {
      const real w = d ? s[j] * d[j] : s[j];
      if (w != 0) axpy(w, hv.v + j * p.ldv, oi, Dh);
    }
  }
}

// Query rows per forward task. A long sequence's scores (1025 x 1025 per head in the ViT: 4 MB)
// would go through memory three times (product, softmax, product); blocks of 56 rows (four GEMM
// micro-panels) keep each block's scores in L2 from the first product to the second, and give the
// pool many more tasks than there are heads.
constexpr int64_t kBlockScores = 1 << 16;
int64_t forward_rows_per_task(int64_t Lq, int64_t Lk) { return Lq * Lk <= kBlockScores ? Lq : 56; }

struct Grads {
  real *q, *k, *v;  // base pointers (null when not needed)
};

// Backward of one (b, h), accumulating into the head's rows and columns of the input gradients.
void backward_head(const Plan& p, const HeadView& hv, const real* dO, const Grads& g, int64_t b, int64_t h) {
  const int64_t Lq = p.Lq, Lk = p.Lk, Dh = p.Dh;
  const int64_t bh = b * p.H + h;
  const real* P = p.P + bh * Lq * Lk;
  const real* Dbh = p.D ? p.D + bh * Lq * Lk : nullptr;
  const real* dOh = dO + b * p.bo + h * p.Dh;
  real* gq = g.q ? g.q + b * p.bq + p.q_off + h * Dh : nullptr;
  real* gk = g.k ? g.k + b * p.bk + p.k_off + h * Dh : nullptr;
  real* gv = g.v ? g.v + b * p.bv + p.v_off + h * Dh : nullptr;
  real* dS = scratch(0, Lq * Lk);  // dP, then dS in place
  if (Lq * Lk >= kGemmScores) {
    gemm_serial(false, true, Lq, Lk, Dh, real(1), dOh, p.ldo, hv.v, p.ldv, real(0), dS, Lk);
    if (gv) {
      const real* A = P;
      if (Dbh) {
        real* pd = scratch(1, Lq * Lk);
        for (int64_t x = 0; x < Lq * Lk; ++x) pd[x] = P[x] * Dbh[x];
        A = pd;
      }
      gemm_serial(true, false, Lk, Dh, Lq, real(1), A, Lk, dOh, p.ldo, real(1), gv, p.ldv);
    }
    for (int64_t i = 0; i < Lq; ++i) {
      real* ds = dS + i * Lk;
      const real* pr = P + i * Lk;
      if (Dbh)
        for (int64_t j = 0; j < Lk; ++j) ds[j] *= Dbh[i * Lk + j];
      real rd = 0;
      for (int64_t j = 0; j < Lk; ++j) rd += pr[j] * ds[j];
      for (int64_t j = 0; j < Lk; ++j) ds[j] = pr[j] * (ds[j] - rd);
    }
    if (gq) gemm_serial(false, false, Lq, Dh, Lk, p.scale, dS, Lk, hv.k, p.ldk, real(1), gq, p.ldq);
    if (gk) gemm_serial(true, false, Lk, Dh, Lq, p.scale, dS, Lk, hv.q, p.ldq, real(1), gk, p.ldk);
    return;
  }
  for (int64_t i = 0; i < Lq; ++i) {
    const real* pr = P + i * Lk;
    const real* d = Dbh ? Dbh + i * Lk : nullptr;
    const real* doi = dOh + i * p.ldo;
    real* ds = dS + i * Lk;
    real rd = 0;
    for (int64_t j = 0; j < Lk; ++j) {
      if (pr[j] == 0) {  // masked (or underflowed): contributes nothing anywhere
        ds[j] = 0;
        continue;
      }
      real dp = dot(doi, hv.v + j * p.ldv, Dh);
      if (gv) axpy(d ? pr[j] * d[j] : pr[j], doi, gv + j * p.ldv, Dh);
      if (d) dp *= d[j];
      ds[j] = dp;
      rd += pr[j] * dp;
    }
    for (int64_t j = 0; j < Lk; ++j) ds[j] = pr[j] * (ds[j] - rd);
    if (gq) {
      real* gqi = gq + i * p.ldq;
      for (int64_t j = 0; j < Lk; ++j)
        if (ds[j] != 0) axpy(p.scale * ds[j], hv.k + j * p.ldk, gqi, Dh);
    }
    if (gk) {
      const real* qi = hv.q + i * p.ldq;
      for (int64_t j = 0; j < Lk; ++j)
        if (ds[j] != 0) axpy(p.scale * ds[j], qi, gk + j * p.ldk, Dh);
    }
  }
}

// Runs f(b, h) over all pairs, in units of about kGrainWork claimed dynamically; with
// heads_serial one task owns all heads of a batch element.
template <class F>
void for_pairs(const Plan& p, F&& f) {
  const int64_t work = std::max<int64_t>(1, 2 * p.Lq * p.Lk * p.Dh);
  const int64_t tasks = p.heads_serial ? p.B : p.B * p.H;
  const int64_t per_task = p.heads_serial ? work * p.H : work;
  const int64_t grain = std::max<int64_t>(1, kGrainWork / per_task);
  const int64_t units = (tasks + grain - 1) / grain;
  run_units(units, [&](int64_t u) {
    for (int64_t t = u * grain; t < std::min(tasks, (u + 1) * grain); ++t) {
      if (p.heads_serial) {
        for (int64_t h = 0; h < p.H; ++h) f(t, h);
      } else {
        f(t / p.H, t % p.H);
      }
    }
  });
}

void attention_backward(Tape& t, const Node& n) {
  const Plan& p = *Tape::attrs<AttnAttrs>(n).plan;
  const Grads g{t.input_grad(n, 0), t.input_grad(n, 1), t.input_grad(n, 2)};
  if (!g.q && !g.k && !g.v) return;
  const real* Q = t.input(n, 0).value;
  const real* K = t.input(n, 1).value;
  const real* V = t.input(n, 2).value;
  for_pairs(p, [&](int64_t b, int64_t h) {
    backward_head(p, head_view(p, Q, K, V, nullptr, b, h), n.grad, g, b, h);
  });
}

void check_operand(const char* what, Var x, bool batch_first, int64_t B, int64_t L, int64_t off, int64_t E,
                   Var q) {
  const Shape& s = x.shape();
  PONY_CHECK(s.ndim == 3, "attention: ", what, " ", s.str(), " must be 3-D token rows (",
             batch_first ? "[B, L, C]" : "[L, B, C]", ")");
  const int64_t b = batch_first ? s[0] : s[1];
  PONY_CHECK(b == B, "attention: ", what, " ", s.str(), " vs q ", q.shape().str(), ": batch sizes differ");
  if (L >= 0) {
    const int64_t l = batch_first ? s[1] : s[0];
    PONY_CHECK(l == L, "attention: ", what, " ", s.str(), " vs the other key/value operand: lengths differ");
  }
  PONY_CHECK(off >= 0 && off + E <= s[2], "attention: ", what, " ", s.str(), " has no columns [", off, ", ", off + E,
             ") for embed_dim ", E);
}

}  // namespace

Var scaled_dot_product_attention(Var q, Var k, Var v, const AttentionOptions& o) {
  PONY_CHECK(q.valid() && k.valid() && v.valid() && q.tape == k.tape && q.tape == v.tape,
             "attention: operands on different tapes (or empty)");
  PONY_CHECK(q.ndim() == 3, "attention: q ", q.shape().str(), " must be 3-D token rows");
  const bool bf = o.batch_first;
  const Shape qs = q.shape(), ks = k.shape(), vs = v.shape();
  const int64_t B = bf ? qs[0] : qs[1], Lq = bf ? qs[1] : qs[0];
  const int64_t E = o.embed_dim > 0 ? o.embed_dim : qs[2] - o.q_offset;
  PONY_CHECK(o.heads >= 1 && E >= 1 && E % o.heads == 0, "attention: embed_dim ", E, " is not a positive multiple of ",
             o.heads, " heads (q ", qs.str(), ")");
  check_operand("q", q, bf, B, -1, o.q_offset, E, q);
  check_operand("k", k, bf, B, -1, o.k_offset, E, q);
  const int64_t Lk = ks.ndim == 3 ? (bf ? ks[1] : ks[0]) : 0;
  check_operand("v", v, bf, B, Lk, o.v_offset, E, q);
  PONY_CHECK(Lq >= 1 && Lk >= 1, "attention: empty sequence (q ", qs.str(), ", k ", ks.str(), ")");
  PONY_CHECK(o.dropout_p >= 0 && o.dropout_p < 1, "attention: dropout_p ", o.dropout_p, " must be in [0, 1)");
  PONY_CHECK(o.dropout_p == 0 || o.rng, "attention: dropout_p ", o.dropout_p, " > 0 needs an Rng");
  const real* kpm = nullptr;
  if (o.key_padding_mask.valid()) {
    const Var& m = o.key_padding_mask;
    PONY_CHECK(m.tape == q.tape, "attention: key_padding_mask on another tape");
    PONY_CHECK(m.ndim() == 2 && m.shape()[0] == B && m.shape()[1] == Lk, "attention: key_padding_mask ",
               m.shape().str(), " vs k ", ks.str(), ", expected [", B, ", ", Lk, "]");
    kpm = m.data();
  }
  // Every query row needs an unmasked key: the first unpadded key must exist (and be key 0 when
  // causal, for query 0).
  for (int64_t b = 0; b < B; ++b) {
    int64_t first = 0;
    while (kpm && first < Lk && kpm[b * Lk + first] != 0) ++first;
    PONY_CHECK(first < Lk, "attention: every key of batch element ", b, " is padded (key_padding_mask ",
               o.key_padding_mask.shape().str(), ")");
    PONY_CHECK(!o.causal || first == 0, "attention: causal query 0 of batch element ", b,
               " sees only padded keys (key 0 is padded)");
  }

  Plan p{};
  p.B = B, p.H = o.heads, p.Lq = Lq, p.Lk = Lk, p.Dh = E / o.heads, p.E = E;
  p.ldq = bf ? qs[2] : B * qs[2];
  p.ldk = bf ? ks[2] : B * ks[2];
  p.ldv = bf ? vs[2] : B * vs[2];
  p.ldo = bf ? E : B * E;
  p.bq = bf ? Lq * qs[2] : qs[2];
  p.bk = bf ? Lk * ks[2] : ks[2];
  p.bv = bf ? Lk * vs[2] : vs[2];
  p.bo = bf ? Lq * E : E;
  p.q_off = o.q_offset, p.k_off = o.k_offset, p.v_off = o.v_offset;
  p.scale = o.scale != 0 ? o.scale : real(1) / std::sqrt(real(p.Dh));
  p.kpm = kpm;
  p.causal = o.causal;
  // Two operands that are one node with different offsets: head h of one may share columns with
  // head h' of the other, so their gradients must not be accumulated by different tasks.
  auto clash = [&](Var a, int64_t oa, Var b2, int64_t ob) { return a.id == b2.id && oa != ob && std::abs(oa - ob) < E; };
  p.heads_serial = clash(q, o.q_offset, k, o.k_offset) || clash(q, o.q_offset, v, o.v_offset) ||
                   clash(k, o.k_offset, v, o.v_offset);

  Shape os = qs;
  os.dims[2] = static_cast<int32_t>(E);
  Tape& t = *q.tape;
  Var out = o.key_padding_mask.valid()
                ? t.record("attention", os, {q, k, v, o.key_padding_mask}, &attention_backward)
                : t.record("attention", os, {q, k, v}, &attention_backward);
  const bool saving = out.requires_grad();
  const int64_t scores = B * p.H * Lq * Lk;
  if (saving) p.P = t.alloc(scores);
  if (o.dropout_p > 0) {
    p.D = t.alloc(scores);
    const real keep = real(1) / (real(1) - o.dropout_p);
    for (int64_t x = 0; x < scores; ++x) p.D[x] = o.rng->uniform() < double(o.dropout_p) ? real(0) : keep;
  }
  Plan* saved = t.alloc_as<Plan>(1);
  *saved = p;
  t.attrs<AttnAttrs>(out) = {saved};

  const real* Q = q.data();
  const real* K = k.data();
  const real* V = v.data();
  real* O = out.data();
  // Forward tasks write disjoint rows of P and of the output: (b, h, row block) triples.
  const int64_t rows = forward_rows_per_task(Lq, Lk), blocks = (Lq + rows - 1) / rows;
  auto run_block = [&](int64_t b, int64_t h, int64_t blk) {
    const int64_t bh = b * p.H + h, i0 = blk * rows, i1 = std::min(Lq, i0 + rows);
    const int64_t at = bh * Lq * Lk + i0 * Lk;
    real* S = p.P ? p.P + at : scratch(2, (i1 - i0) * Lk);
    forward_rows(p, head_view(p, Q, K, V, O, b, h), b, i0, i1, S, p.D ? p.D + at : nullptr);
  };
  if (blocks == 1) {
    for_pairs(p, [&](int64_t b, int64_t h) { run_block(b, h, 0); });
  } else {
    run_units(B * p.H * blocks, [&](int64_t u) { run_block(u / blocks / p.H, u / blocks % p.H, u % blocks); });
  }
  return out;
}

PONY_NS_END

// ops_geometry.cpp: fused small-vector and rotation ops of ops_geometry.h, each one tape node with a
// hand-written backward.
//
// Shapes: the last dim (n for dot/normalize, 3 for vectors, 4 for quaternions) is the item; all
// leading dims are batch dims. Two-operand ops (dot, cross, look_at_rotation) broadcast their batch
// dims NumPy-style; matrices come out as [..., 3, 3] row-major. Backward recomputes the few
// intermediates from the inputs instead of saving them (a handful of flops per item); only
// euler_xyz_to_matrix saves its sines and cosines, which cost more than the rest of its backward.
#include "autodiff/ops_geometry.h"

#include <algorithm>
#include <cmath>

#include "autodiff/broadcast.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

// Items per thread chunk for the 3x3 kernels (each ~100-300 flops); smaller batches run inline.
constexpr int64_t kItemGrain = 2048;
// Elements per chunk for the row kernels whose cost scales with the row length (dot, normalize).
constexpr int64_t kElemGrain = 1 << 15;

int64_t row_grain(int64_t row) { return std::max<int64_t>(1, kElemGrain / std::max<int64_t>(row, 1)); }

Shape batch_of(const Shape& s) {
  Shape b;
  b.ndim = s.ndim - 1;
  for (int i = 0; i < b.ndim; ++i) b.dims[i] = s.dims[i];
  return b;
}

Shape append(const Shape& s, std::initializer_list<int32_t> tail) {
  Shape o = s;
  for (int32_t d : tail) o.dims[o.ndim++] = d;
  return o;
}

// Checks that a and b are [..., n] with broadcastable batch dims, naming the op and both full shapes
// (BroadcastPlan would only name the batch parts).
void check_pair(const char* op, Var a, Var b, int64_t n_required) {
  PONY_CHECK(a.valid() && b.valid() && a.tape == b.tape, op, ": operands on different tapes (or empty)");
  const Shape& sa = a.shape();
  const Shape& sb = b.shape();
  PONY_CHECK(sa.ndim >= 1 && sb.ndim >= 1, op, ": ", sa.str(), " vs ", sb.str(), ": operands need a last dim");
  PONY_CHECK(sa[-1] == sb[-1], op, ": ", sa.str(), " vs ", sb.str(), ": last dims differ");
  PONY_CHECK(n_required < 0 || sa[-1] == n_required, op, ": ", sa.str(), " vs ", sb.str(), ": last dim must be ",
             n_required);
  const int nd = std::max(sa.ndim, sb.ndim) - 1;
  for (int i = 0; i < nd; ++i) {
    const int ia = sa.ndim - 1 - nd + i, ib = sb.ndim - 1 - nd + i;
    const int32_t da = ia >= 0 ? sa.dims[ia] : 1, db = ib >= 0 ? sb.dims[ib] : 1;
    PONY_CHECK(da == db || da == 1 || db == 1, op, ": ", sa.str(), " vs ", sb.str(), ": batch dims do not broadcast");
  }
}

void check_unary(const char* op, Var a, int64_t n_required, int max_ndim) {
  PONY_CHECK(a.valid(), op, ": empty variable");
  const Shape& s = a.shape();
  PONY_CHECK(s.ndim >= 1 && (n_required < 0 || s[-1] == n_required), op, ": got ", a.shape().str(),
             ", expected [..., ", n_required, "]");
  PONY_CHECK(s.ndim <= max_ndim, op, ": ", s.str(), " has too many dims for the output (at most ", max_ndim, ")");
}

// Forward over batch items of a broadcast pair: f(i, ia, ib) with i the output item. Items write
// disjoint outputs, so chunks run in parallel.
template <class F>
void pair_forward(const BroadcastPlan& p, int64_t grain, F&& f) {
  ThreadPool::global().parallel_for(0, p.n, grain, [&](int64_t lo, int64_t hi) { p.for_each(lo, hi, f); });
}

// Backward over batch items of a broadcast pair: f(i, ia, ib, da, db) adds item i's contributions
// into the gradient rows da (of a, length ra) and db (of b, length rb), each null when that operand
// needs no gradient. All items run in parallel. An operand with one row per item gets its own rows;
// a broadcast operand gets a zeroed scratch row per item (on the arena), summed afterwards in item
// order, so the bits do not depend on the thread count.
template <class F>
void pair_backward(Tape& t, const BroadcastPlan& p, int64_t grain, int64_t ra, int64_t rb, real* ga, real* gb,
                   F&& f) {
  real* sa = (ga && p.na != p.n) ? t.alloc(p.n * ra) : nullptr;
  real* sb = (gb && p.nb != p.n) ? t.alloc(p.n * rb) : nullptr;
  ThreadPool::global().parallel_for(0, p.n, grain, [&](int64_t lo, int64_t hi) {
    if (sa) std::fill(sa + lo * ra, sa + hi * ra, real(0));
    if (sb) std::fill(sb + lo * rb, sb + hi * rb, real(0));
    p.for_each(lo, hi, [&](int64_t i, int64_t ia, int64_t ib) {
      real* da = sa ? sa + i * ra : (ga ? ga + ia * ra : nullptr);
      real* db = sb ? sb + i * rb : (gb ? gb + ib * rb : nullptr);
      f(i, ia, ib, da, db);
    });
  });
  if (sa || sb)
    p.for_each(0, p.n, [&](int64_t i, int64_t ia, int64_t ib) {
      if (sa)
        for (int64_t k = 0; k < ra; ++k) ga[ia * ra + k] += sa[i * ra + k];
      if (sb)
        for (int64_t k = 0; k < rb; ++k) gb[ib * rb + k] += sb[i * rb + k];
    });
}

template <class F>
void rows_parallel(int64_t n, int64_t grain, F&& f) {
  ThreadPool::global().parallel_for(0, n, grain, [&](int64_t lo, int64_t hi) {
    for (int64_t i = lo; i < hi; ++i) f(i);
  });
}

// ---- 3-vector helpers (plain arrays, inlined) ----

inline void cross3(const real* a, const real* b, real* c) {
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}
inline real dot3(const real* a, const real* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// y = x / max(|x|, eps); returns the divisor.
inline real normalize3(const real* x, real eps, real* y) {
  const real d = std::max(std::sqrt(dot3(x, x)), eps);
  for (int k = 0; k < 3; ++k) y[k] = x[k] / d;
  return d;
}
// Gradient of normalize at x with output y and divisor d: (g - y (y.g)) / d where the norm is the
// divisor, g / eps where the clamp is active.
inline void normalize3_backward(const real* y, real d, bool clamped, const real* g, real* gx) {
  const real yg = clamped ? real(0) : dot3(y, g);
  for (int k = 0; k < 3; ++k) gx[k] = (g[k] - y[k] * yg) / d;
}

// <A, B> of two 3x3 matrices.
inline real frob3(const real* A, const real* B) {
  real s = 0;
  for (int k = 0; k < 9; ++k) s += A[k] * B[k];
  return s;
}

// ---- dot ----

void dot_backward(Tape& t, const Node& n) {
  const Node& na = t.input(n, 0);
  const Node& nb = t.input(n, 1);
  real* ga = t.input_grad(n, 0);
  real* gb = t.input_grad(n, 1);
  const int64_t m = na.shape[-1];
  const BroadcastPlan p(batch_of(na.shape), batch_of(nb.shape), "dot");
  const real* a = na.value;
  const real* b = nb.value;
  const real* g = n.grad;
  pair_backward(t, p, row_grain(m), m, m, ga, gb, [&](int64_t i, int64_t ia, int64_t ib, real* da, real* db) {
    const real gi = g[i];
    const real* ar = a + ia * m;
    const real* br = b + ib * m;
    if (da)
      for (int64_t k = 0; k < m; ++k) da[k] += gi * br[k];
    if (db)
      for (int64_t k = 0; k < m; ++k) db[k] += gi * ar[k];
  });
}

// ---- cross ----

void cross_backward(Tape& t, const Node& n) {
  const Node& na = t.input(n, 0);
  const Node& nb = t.input(n, 1);
  real* ga = t.input_grad(n, 0);
  real* gb = t.input_grad(n, 1);
  const BroadcastPlan p(batch_of(na.shape), batch_of(nb.shape), "cross");
  const real* a = na.value;
  const real* b = nb.value;
  const real* g = n.grad;
  // <g, a x b> = <a, b x g> = <b, g x a>.
  pair_backward(t, p, kItemGrain, 3, 3, ga, gb, [&](int64_t i, int64_t ia, int64_t ib, real* da, real* db) {
    real c[3];
    if (da) {
      cross3(b + 3 * ib, g + 3 * i, c);
      for (int k = 0; k < 3; ++k) da[k] += c[k];
    }
    if (db) {
      cross3(g + 3 * i, a + 3 * ia, c);
      for (int k = 0; k < 3; ++k) db[k] += c[k];
    }
  });
}

// ---- normalize ----

struct NormalizeAttrs {
  real eps;
};

void normalize_backward(Tape& t, const Node& n) {
  real* gx = t.input_grad(n, 0);
  if (!gx) return;
  const Node& nx = t.input(n, 0);
  const int64_t m = nx.shape[-1];
  const int64_t rows = m ? nx.numel() / m : 0;
  const real eps = Tape::attrs<NormalizeAttrs>(n).eps;
  const real* x = nx.value;
  const real* y = n.value;
  const real* g = n.grad;
  rows_parallel(rows, row_grain(m), [&](int64_t r) {
    const real* xr = x + r * m;
    const real* yr = y + r * m;
    const real* gr = g + r * m;
    real ss = 0;
    for (int64_t k = 0; k < m; ++k) ss += xr[k] * xr[k];
    const real norm = std::sqrt(ss);
    real* out = gx + r * m;
    if (norm > eps) {
      real yg = 0;
      for (int64_t k = 0; k < m; ++k) yg += yr[k] * gr[k];
      for (int64_t k = 0; k < m; ++k) out[k] += (gr[k] - yr[k] * yg) / norm;
    } else {
      for (int64_t k = 0; k < m; ++k) out[k] += gr[k] / eps;
    }
  });
}

// ---- euler_xyz_to_matrix ----

// R = Rx(a) Ry(b) Rz(c) multiplied out:
//   [ cb cc,               -cb sc,              sb     ]
//   [ sa sb cc + ca sc,    -sa sb sc + ca cc,   -sa cb ]
//   [ -ca sb cc + sa sc,   ca sb sc + sa cc,    ca cb  ]
// Its derivatives are again made of R's own entries: dR/da has rows (0, -R2, R1); dR/db has rows
// (dR0/db, sa R0, -ca R0) with dR0/db = (-sb cc, sb sc, cb); dR/dc has columns (R:1, -R:0, 0).
// The forward saves (cos, sin) of the three angles so that backward needs no trig.
inline void euler_matrix(const real* cs, real* R) {
  const real ca = cs[0], sa = cs[1], cb = cs[2], sb = cs[3], cc = cs[4], sc = cs[5];
  const real sbcc = sb * cc, sbsc = sb * sc;
  R[0] = cb * cc;            R[1] = -cb * sc;           R[2] = sb;
  R[3] = sa * sbcc + ca * sc; R[4] = -sa * sbsc + ca * cc; R[5] = -sa * cb;
  R[6] = -ca * sbcc + sa * sc; R[7] = ca * sbsc + sa * cc; R[8] = ca * cb;
}

struct EulerAttrs {
  const real* trig;  // [items, 6] on the arena: cos a, sin a, cos b, sin b, cos c, sin c
};

void euler_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  const int64_t items = t.input(n, 0).numel() / 3;
  const real* trig = Tape::attrs<EulerAttrs>(n).trig;
  const real* Rv = n.value;
  const real* g = n.grad;
  rows_parallel(items, kItemGrain, [&](int64_t i) {
    const real* cs = trig + 6 * i;
    const real ca = cs[0], sa = cs[1], sb = cs[3], cc = cs[4], sc = cs[5];
    const real* R = Rv + 9 * i;
    const real* G = g + 9 * i;
    real* o = ga + 3 * i;
    o[0] += dot3(G + 6, R + 3) - dot3(G + 3, R + 6);
    const real dR0[3] = {-sb * cc, sb * sc, cs[2]};
    o[1] += dot3(G, dR0) + sa * dot3(G + 3, R) - ca * dot3(G + 6, R);
    o[2] += (G[0] * R[1] + G[3] * R[4] + G[6] * R[7]) - (G[1] * R[0] + G[4] * R[3] + G[7] * R[6]);
  });
}

// ---- quaternion_to_matrix ----
// R = I + s P(q) with s = 2 / |q|^2 and P quadratic in q, which equals the rotation of q / |q|
// (PyTorch3D's formula); the gradient goes through both s and P.

inline void quat_p(const real* q, real* P) {
  const real r = q[0], i = q[1], j = q[2], k = q[3];
  P[0] = -(j * j + k * k); P[1] = i * j - k * r;     P[2] = i * k + j * r;
  P[3] = i * j + k * r;    P[4] = -(i * i + k * k);  P[5] = j * k - i * r;
  P[6] = i * k - j * r;    P[7] = j * k + i * r;     P[8] = -(i * i + j * j);
}

void quaternion_backward(Tape& t, const Node& n) {
  real* gq = t.input_grad(n, 0);
  if (!gq) return;
  const Node& nq = t.input(n, 0);
  const int64_t items = nq.numel() / 4;
  const real* qv = nq.value;
  const real* g = n.grad;
  rows_parallel(items, kItemGrain, [&](int64_t it) {
    const real* q = qv + 4 * it;
    const real* G = g + 9 * it;
    const real r = q[0], i = q[1], j = q[2], k = q[3];
    const real n2 = r * r + i * i + j * j + k * k;
    const real s = real(2) / n2;
    real P[9];
    quat_p(q, P);
    const real gp = frob3(G, P);
    // <G, dP/dq_m> for m = w, x, y, z.
    const real dr = k * (G[3] - G[1]) + j * (G[2] - G[6]) + i * (G[7] - G[5]);
    const real di = j * (G[1] + G[3]) + k * (G[2] + G[6]) - 2 * i * (G[4] + G[8]) + r * (G[7] - G[5]);
    const real dj = -2 * j * (G[0] + G[8]) + i * (G[1] + G[3]) + r * (G[2] - G[6]) + k * (G[5] + G[7]);
    const real dk = -2 * k * (G[0] + G[4]) + r * (G[3] - G[1]) + i * (G[2] + G[6]) + j * (G[5] + G[7]);
    // ds/dq_m = -2 s q_m / |q|^2.
    const real c = -2 * s * gp / n2;
    real* o = gq + 4 * it;
    o[0] += s * dr + c * r;
    o[1] += s * di + c * i;
    o[2] += s * dj + c * j;
    o[3] += s * dk + c * k;
  });
}

// ---- look_at_rotation ----

constexpr real kLookEps = real(1e-12);

// The forward chain of one item; backward reruns it to get the divisors.
struct LookAt {
  real f[3], v[3], r[3], w[3], u[3];
  real df, dv, dw;  // divisors of the three normalisations
  LookAt(const real* fwd, const real* up) {
    df = normalize3(fwd, kLookEps, f);
    cross3(up, f, v);
    dv = normalize3(v, kLookEps, r);
    cross3(f, r, w);
    dw = normalize3(w, kLookEps, u);
  }
};

void look_at_backward(Tape& t, const Node& n) {
  const Node& nf = t.input(n, 0);
  const Node& nu = t.input(n, 1);
  real* gfwd = t.input_grad(n, 0);
  real* gup = t.input_grad(n, 1);
  const BroadcastPlan p(batch_of(nf.shape), batch_of(nu.shape), "look_at_rotation");
  const real* fwd = nf.value;
  const real* up = nu.value;
  const real* g = n.grad;
  pair_backward(t, p, kItemGrain, 3, 3, gfwd, gup, [&](int64_t i, int64_t ia, int64_t ib, real* dfwd, real* dup) {
    const real* upi = up + 3 * ib;
    const LookAt L(fwd + 3 * ia, upi);
    const real* gr = g + 9 * i;  // rows: r, u', f
    const real* gu = gr + 3;
    const real* gf = gr + 6;
    // u' = N(w), w = f x r.
    real gw[3], t3[3];
    normalize3_backward(L.u, L.dw, !(L.dw > kLookEps), gu, gw);
    real gf_tot[3], gr_tot[3];
    cross3(L.r, gw, t3);
    for (int k = 0; k < 3; ++k) gf_tot[k] = gf[k] + t3[k];
    cross3(gw, L.f, t3);
    for (int k = 0; k < 3; ++k) gr_tot[k] = gr[k] + t3[k];
    // r = N(v), v = up x f.
    real gv[3];
    normalize3_backward(L.r, L.dv, !(L.dv > kLookEps), gr_tot, gv);
    cross3(gv, upi, t3);
    for (int k = 0; k < 3; ++k) gf_tot[k] += t3[k];
    if (dup) {
      cross3(L.f, gv, t3);
      for (int k = 0; k < 3; ++k) dup[k] += t3[k];
    }
    // f = N(forward).
    if (dfwd) {
      normalize3_backward(L.f, L.df, !(L.df > kLookEps), gf_tot, t3);
      for (int k = 0; k < 3; ++k) dfwd[k] += t3[k];
    }
  });
}

}  // namespace

Var dot(Var a, Var b, bool keepdim) {
  check_pair("dot", a, b, -1);
  Tape& t = *a.tape;
  const int64_t m = a.shape()[-1];
  const BroadcastPlan p(batch_of(a.shape()), batch_of(b.shape()), "dot");
  const Shape out_shape = keepdim ? append(p.out, {1}) : p.out;
  Var out = t.record("dot", out_shape, {a, b}, &dot_backward);
  const real* x = a.data();
  const real* y = b.data();
  real* z = out.data();
  pair_forward(p, row_grain(m), [&](int64_t i, int64_t ia, int64_t ib) {
    const real* xr = x + ia * m;
    const real* yr = y + ib * m;
    real s = 0;
    for (int64_t k = 0; k < m; ++k) s += xr[k] * yr[k];
    z[i] = s;
  });
  return out;
}

Var cross(Var a, Var b) {
  check_pair("cross", a, b, 3);
  Tape& t = *a.tape;
  const BroadcastPlan p(batch_of(a.shape()), batch_of(b.shape()), "cross");
  Var out = t.record("cross", append(p.out, {3}), {a, b}, &cross_backward);
  const real* x = a.data();
  const real* y = b.data();
  real* z = out.data();
  pair_forward(p, kItemGrain, [&](int64_t i, int64_t ia, int64_t ib) { cross3(x + 3 * ia, y + 3 * ib, z + 3 * i); });
  return out;
}

Var normalize(Var a, real eps) {
  check_unary("normalize", a, -1, Shape::kMaxDims);
  PONY_CHECK(eps > 0, "normalize: eps must be positive, got ", eps);
  Tape& t = *a.tape;
  const Shape shape = a.shape();
  Var out = t.record("normalize", shape, {a}, &normalize_backward);
  t.attrs<NormalizeAttrs>(out) = {eps};
  const int64_t m = shape[-1];
  const int64_t rows = m ? shape.numel() / m : 0;
  const real* x = a.data();
  real* y = out.data();
  rows_parallel(rows, row_grain(m), [&](int64_t r) {
    const real* xr = x + r * m;
    real ss = 0;
    for (int64_t k = 0; k < m; ++k) ss += xr[k] * xr[k];
    const real d = std::max(std::sqrt(ss), eps);
    for (int64_t k = 0; k < m; ++k) y[r * m + k] = xr[k] / d;
  });
  return out;
}

Var euler_xyz_to_matrix(Var angles) {
  check_unary("euler_xyz_to_matrix", angles, 3, Shape::kMaxDims - 1);
  Tape& t = *angles.tape;
  const Shape in = angles.shape();
  const int64_t items = in.numel() / 3;
  Var out = t.record("euler_xyz_to_matrix", append(batch_of(in), {3, 3}), {angles}, &euler_backward);
  real* trig = out.requires_grad() ? t.alloc(6 * items) : nullptr;
  t.attrs<EulerAttrs>(out) = {trig};
  const real* ang = angles.data();
  real* R = out.data();
  rows_parallel(items, kItemGrain, [&](int64_t i) {
    real cs[6];
    for (int k = 0; k < 3; ++k) {
      cs[2 * k] = std::cos(ang[3 * i + k]);
      cs[2 * k + 1] = std::sin(ang[3 * i + k]);
    }
    if (trig) std::copy(cs, cs + 6, trig + 6 * i);
    euler_matrix(cs, R + 9 * i);
  });
  return out;
}

Var quaternion_to_matrix(Var q) {
  check_unary("quaternion_to_matrix", q, 4, Shape::kMaxDims - 1);
  Tape& t = *q.tape;
  const Shape in = q.shape();
  Var out = t.record("quaternion_to_matrix", append(batch_of(in), {3, 3}), {q}, &quaternion_backward);
  const real* qv = q.data();
  real* R = out.data();
  // A zero quaternion has no rotation; like the reference it yields non-finite values.
  rows_parallel(in.numel() / 4, kItemGrain, [&](int64_t i) {
    const real* qi = qv + 4 * i;
    const real s = real(2) / (qi[0] * qi[0] + qi[1] * qi[1] + qi[2] * qi[2] + qi[3] * qi[3]);
    real P[9];
    quat_p(qi, P);
    real* Ri = R + 9 * i;
    for (int k = 0; k < 9; ++k) Ri[k] = s * P[k] + (k % 4 == 0 ? real(1) : real(0));
  });
  return out;
}

Var look_at_rotation(Var forward, Var up) {
  check_pair("look_at_rotation", forward, up, 3);
  const int nd = std::max(forward.ndim(), up.ndim());
  PONY_CHECK(nd <= Shape::kMaxDims - 1, "look_at_rotation: ", forward.shape().str(), " vs ", up.shape().str(),
             ": too many dims for the output (at most ", Shape::kMaxDims - 1, ")");
  Tape& t = *forward.tape;
  const BroadcastPlan p(batch_of(forward.shape()), batch_of(up.shape()), "look_at_rotation");
  Var out = t.record("look_at_rotation", append(p.out, {3, 3}), {forward, up}, &look_at_backward);
  const real* fwd = forward.data();
  const real* upv = up.data();
  real* R = out.data();
  pair_forward(p, kItemGrain, [&](int64_t i, int64_t ia, int64_t ib) {
    const LookAt L(fwd + 3 * ia, upv + 3 * ib);
    real* Ri = R + 9 * i;
    for (int k = 0; k < 3; ++k) {
      Ri[k] = L.r[k];
      Ri[3 + k] = L.u[k];
      Ri[6 + k] = L.f[k];
    }
  });
  return out;
}

PONY_NS_END

// ops_reduce.cpp: sum / mean / max over any set of axes, and softmax / log_softmax along one axis.
//
// A reduction is planned by dropping size-1 dims and merging neighbouring dims of the same kind
// (kept or reduced). When the reduced dims form one block the input is viewed as
// [outer, R, inner] and swept `inner` lanes at a time, with R cut into fixed-size chunks whose
// partial results are combined in chunk order: long reductions run in parallel and their bits do
// not depend on the thread count. Other patterns (e.g. axes {0, 2} of a 4-dim tensor) walk the
// reduced offsets with an odometer, for a block of neighbouring outputs at once when the innermost
// dim is kept. The output holds the kept dims in order,
// contiguous, so keepdim changes the shape only, never the memory layout. Sums accumulate in
// double. Backward passes write each input element from exactly one output element, so they are
// parallel and race-free.
#include "autodiff/ops_reduce.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 1 << 15;   // elements of work per thread chunk; less runs inline
constexpr int64_t kLanes = 64;        // inner elements swept together in the [outer, R, inner] view
constexpr int64_t kChunk = 1 << 14;   // input elements per work item along R (fixed: determinism)

using acc_t = double;

// Runs f(item_begin, item_end) over `items` work items of roughly `work` elements each.
template <class F>
void run_items(int64_t items, int64_t work, F&& f) {
  const int64_t grain = std::max<int64_t>(1, kGrain / std::max<int64_t>(1, work));
  ThreadPool::global().parallel_for(0, items, grain, [&](int64_t b, int64_t e) { f(b, e); });
}

uint32_t axis_mask(const Shape& s, std::span<const int> axes, const char* op) {
  if (axes.empty()) return (1u << s.ndim) - 1;
  uint32_t m = 0;
  for (int a : axes) {
    PONY_CHECK(a >= -s.ndim && a < s.ndim, op, ": axis ", a, " out of range for shape ", s.str());
    const int d = a < 0 ? a + s.ndim : a;
    PONY_CHECK(!((m >> d) & 1u), op, ": axis ", a, " given twice for shape ", s.str());
    m |= 1u << d;
  }
  return m;
}

struct ReducePlan {
  Shape out;
  int64_t n_out = 1, n_red = 1;  // output elements; input elements reduced into each
  bool simple = false;           // [outer, R = n_red, inner] view applies
  int64_t outer = 1, inner = 1;
  // General path: kept dims (their product indexes the output) and reduced dims, coalesced;
  // `lane` is the size of the innermost kept dim when it is innermost in the input (stride 1).
  int nk = 0, nr = 0;
  int64_t lane = 1;
  int64_t ksize[Shape::kMaxDims] = {}, kstride[Shape::kMaxDims] = {};
  int64_t rsize[Shape::kMaxDims] = {}, rstride[Shape::kMaxDims] = {};

  ReducePlan(const Shape& s, uint32_t mask, bool keepdim) {
    int64_t od[Shape::kMaxDims];
    int on = 0;
    for (int d = 0; d < s.ndim; ++d) {
      if ((mask >> d) & 1u) {
        n_red *= s.dims[d];
        if (keepdim) od[on++] = 1;
      } else {
        n_out *= s.dims[d];
        od[on++] = s.dims[d];
      }
    }
    out = Shape(std::span<const int64_t>(od, static_cast<size_t>(on)));

    int64_t st[Shape::kMaxDims];
    int64_t acc = 1;
    for (int d = s.ndim - 1; d >= 0; --d) {
      st[d] = acc;
      acc *= s.dims[d];
    }
    // Groups of neighbouring dims of one kind, outermost first.
    bool gred[Shape::kMaxDims];
    int64_t gsize[Shape::kMaxDims], gstride[Shape::kMaxDims];
    int ng = 0;
    for (int d = 0; d < s.ndim; ++d) {
      if (s.dims[d] == 1) continue;
      const bool red = (mask >> d) & 1u;
      if (ng > 0 && gred[ng - 1] == red) {
        gsize[ng - 1] *= s.dims[d];
        gstride[ng - 1] = st[d];
      } else {
        gred[ng] = red;
        gsize[ng] = s.dims[d];
        gstride[ng] = st[d];
        ++ng;
      }
    }
    int n_red_groups = 0, first_red = -1;
    for (int g = 0; g < ng; ++g)
      if (gred[g]) {
        ++n_red_groups;
        if (first_red < 0) first_red = g;
      }
    if (n_red_groups <= 1) {
      simple = true;
      for (int g = 0; g < ng; ++g) {
        if (gred[g]) continue;
        if (first_red < 0 || g < first_red) outer *= gsize[g];
        else inner *= gsize[g];
      }
      return;
    }
    if (!gred[ng - 1]) lane = gsize[ng - 1];
    for (int g = 0; g < ng; ++g) {
      if (gred[g]) {
        rsize[nr] = gsize[g];
        rstride[nr++] = gstride[g];
      } else {
        ksize[nk] = gsize[g];
        kstride[nk++] = gstride[g];
      }
    }
  }

  // Input offset of the first element reduced into output element o (general path).
  int64_t base(int64_t o) const {
    int64_t off = 0;
    for (int k = nk - 1; k >= 0; --k) {
      off += (o % ksize[k]) * kstride[k];
      o /= ksize[k];
    }
    return off;
  }
  // Visits the input offsets reduced into the output element at `base_off` as runs along the
  // innermost reduced dim, f(first_offset, count, stride), in increasing offset order (so "first"
  // means lowest flat index).
  template <class F>
  void for_runs(int64_t base_off, F&& f) const {
    const int last = nr - 1;
    int64_t idx[Shape::kMaxDims] = {};
    int64_t off = base_off;
    for (;;) {
      f(off, rsize[last], rstride[last]);
      int d = last - 1;
      for (; d >= 0; --d) {
        off += rstride[d];
        if (++idx[d] < rsize[d]) break;
        off -= rstride[d] * rsize[d];
        idx[d] = 0;
      }
      if (d < 0) return;
    }
  }
};

// General path: f(o0, base, nl) for runs of nl <= kLanes outputs o0, o0 + 1, ... that are
// neighbours along the innermost kept dim, so input offsets base + l serve lane l.
template <class F>
void general_blocks(const ReducePlan& p, F&& f) {
  const int64_t L = std::min(p.lane, kLanes), nbl = (p.lane + L - 1) / L;
  run_items((p.n_out / p.lane) * nbl, p.n_red * L, [&](int64_t b, int64_t e) {
    for (int64_t it = b; it < e; ++it) {
      const int64_t l0 = (it % nbl) * L, o0 = (it / nbl) * p.lane + l0;
      f(o0, p.base(o0), std::min(L, p.lane - l0));
    }
  });
}

struct ReduceAttrs {
  uint32_t mask;
  real scale;       // sum: 1, mean: 1 / n_red
  int64_t* arg;     // max: input offset of each output's maximum (arena), null without gradient
};

// ---- sum / mean ----

inline acc_t sum_contiguous(const real* x, int64_t n) {
  acc_t a[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int64_t i = 0;
  for (; i + 8 <= n; i += 8)
    for (int k = 0; k < 8; ++k) a[k] += acc_t(x[i + k]);
  for (; i < n; ++i) a[0] += acc_t(x[i]);
  return ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
}

void sum_forward(Tape& t, const ReducePlan& p, const real* x, real* y, acc_t scale) {
  if (p.n_out == 0) return;
  const int64_t R = p.n_red;
  if (R == 0) {
    std::fill(y, y + p.n_out, real(acc_t(0) * scale));  // mean of nothing is NaN, like PyTorch
    return;
  }
  if (!p.simple) {
    general_blocks(p, [&](int64_t o0, int64_t b0, int64_t nl) {
      acc_t acc[kLanes];
      for (int64_t l = 0; l < nl; ++l) acc[l] = 0;
      p.for_runs(b0, [&](int64_t off, int64_t cnt, int64_t st) {
        if (nl == 1 && st == 1) {
          acc[0] += sum_contiguous(x + off, cnt);
          return;
        }
        for (int64_t j = 0; j < cnt; ++j) {
          const real* xr = x + off + j * st;
          for (int64_t l = 0; l < nl; ++l) acc[l] += acc_t(xr[l]);
        }
      });
      for (int64_t l = 0; l < nl; ++l) y[o0 + l] = real(acc[l] * scale);
    });
    return;
  }
  const int64_t outer = p.outer, inner = p.inner;
  const int64_t L = std::min(inner, kLanes);
  const int64_t nbi = (inner + L - 1) / L;
  const int64_t rc = std::max<int64_t>(1, kChunk / L);
  const int64_t nbr = (R + rc - 1) / rc;
  acc_t* part = nbr > 1 ? t.alloc_as<acc_t>(outer * nbr * inner) : nullptr;
  run_items(outer * nbr * nbi, rc * L, [&](int64_t b, int64_t e) {
    acc_t acc[kLanes];
    for (int64_t it = b; it < e; ++it) {
      const int64_t bi = it % nbi, br = (it / nbi) % nbr, o = it / (nbi * nbr);
      const int64_t i0 = bi * L, nl = std::min(L, inner - i0);
      const int64_t r0 = br * rc, r1 = std::min(R, r0 + rc);
      if (inner == 1) {
        acc[0] = sum_contiguous(x + o * R + r0, r1 - r0);
      } else {
        for (int64_t l = 0; l < nl; ++l) acc[l] = 0;
        for (int64_t r = r0; r < r1; ++r) {
          const real* row = x + (o * R + r) * inner + i0;
          for (int64_t l = 0; l < nl; ++l) acc[l] += acc_t(row[l]);
        }
      }
      if (part) {
        acc_t* d = part + (o * nbr + br) * inner + i0;
        for (int64_t l = 0; l < nl; ++l) d[l] = acc[l];
      } else {
        real* d = y + o * inner + i0;
        for (int64_t l = 0; l < nl; ++l) d[l] = real(acc[l] * scale);
      }
    }
  });
  if (!part) return;
  run_items(p.n_out, nbr, [&](int64_t b, int64_t e) {
    for (int64_t q = b; q < e; ++q) {
      const int64_t o = q / inner, i = q % inner;
      acc_t s = 0;
      for (int64_t br = 0; br < nbr; ++br) s += part[(o * nbr + br) * inner + i];
      y[q] = real(s * scale);
    }
  });
}

void sum_backward(Tape& t, const Node& n) {
  real* gx = t.input_grad(n, 0);
  if (!gx) return;
  const Node& in = t.input(n, 0);
  const ReduceAttrs at = Tape::attrs<ReduceAttrs>(n);
  const ReducePlan p(in.shape, at.mask, false);
  const real* g = n.grad;
  const real s = at.scale;
  if (p.n_out == 0 || p.n_red == 0) return;
  if (!p.simple) {
    general_blocks(p, [&](int64_t o0, int64_t b0, int64_t nl) {
      real go[kLanes];
      for (int64_t l = 0; l < nl; ++l) go[l] = g[o0 + l] * s;
      p.for_runs(b0, [&](int64_t off, int64_t cnt, int64_t st) {
        if (nl == 1 && st == 1) {
          for (int64_t j = 0; j < cnt; ++j) gx[off + j] += go[0];
          return;
        }
        for (int64_t j = 0; j < cnt; ++j) {
          real* gr = gx + off + j * st;
          for (int64_t l = 0; l < nl; ++l) gr[l] += go[l];
        }
      });
    });
    return;
  }
  const int64_t R = p.n_red, inner = p.inner;
  if (R == 1) {  // nothing actually reduced: input and output share the layout
    run_items(p.n_out, 1, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) gx[i] += g[i] * s;
    });
    return;
  }
  // Input row (o, r) of the [outer, R, inner] view receives output row o; rows in chunks.
  const int64_t rc = std::max<int64_t>(1, kChunk / inner), nbr = (R + rc - 1) / rc;
  run_items(p.outer * nbr, rc * inner, [&](int64_t b, int64_t e) {
    for (int64_t it = b; it < e; ++it) {
      const int64_t o = it / nbr, r0 = (it % nbr) * rc, r1 = std::min(R, r0 + rc);
      const real* go = g + o * inner;
      real* dst = gx + (o * R + r0) * inner;
      if (inner == 1) {
        const real v = go[0] * s;
        for (int64_t r = 0; r < r1 - r0; ++r) dst[r] += v;
      } else {
        for (int64_t r = 0; r < r1 - r0; ++r)
          for (int64_t i = 0; i < inner; ++i) dst[r * inner + i] += go[i] * s;
      }
    }
  });
}

Var sum_or_mean(const char* name, Var a, std::span<const int> axes, bool keepdim, bool mean) {
  const Shape shape = a.shape();
  const uint32_t mask = axis_mask(shape, axes, name);
  const ReducePlan p(shape, mask, keepdim);
  Tape& t = *a.tape;
  Var out = t.record(name, p.out, {a}, &sum_backward);
  const acc_t scale = mean ? acc_t(1) / acc_t(p.n_red) : acc_t(1);
  t.attrs<ReduceAttrs>(out) = {mask, real(scale), nullptr};
  sum_forward(t, p, a.data(), out.data(), scale);
  return out;
}

// ---- max ----

// NaN wins (and the first NaN stays), like torch.max.
inline bool better(real v, real best) { return v > best || (v != v && best == best); }

// Index of the first maximum of x[0, n), n >= 1: a max pass on 32-byte vectors (GCC vector
// extensions; the autovectoriser leaves this loop scalar), then a search for the first element
// equal to it. v - v is NaN exactly for NaN and inf inputs: then a plain first-better loop decides
// (NaN wins, the first NaN stays), as torch.max does.
using vreal = real __attribute__((vector_size(32)));
constexpr int64_t kVec = 32 / sizeof(real);

inline int64_t argmax_contiguous(const real* x, int64_t n) {
  real best = x[0], nonfinite = 0;
  int64_t i = 0;
  if (n >= kVec) {
    vreal m, bad = {};
    std::memcpy(&m, x, sizeof m);
    for (; i + kVec <= n; i += kVec) {
      vreal v;
      std::memcpy(&v, x + i, sizeof v);
      m = v > m ? v : m;
      bad += v - v;
    }
    for (int64_t k = 0; k < kVec; ++k) {
      best = m[k] > best ? m[k] : best;
      nonfinite += bad[k];
    }
  }
  for (; i < n; ++i) {
    best = x[i] > best ? x[i] : best;
    nonfinite += x[i] - x[i];
  }
  if (nonfinite != nonfinite) {
    int64_t bi = 0;
    for (i = 1; i < n; ++i)
      if (better(x[i], x[bi])) bi = i;
    return bi;
  }
  for (i = 0; x[i] != best; ++i) {
  }
  return i;
}

void max_forward(Tape& t, const ReducePlan& p, const real* x, real* y, int64_t* arg) {
  if (p.n_out == 0) return;
  const int64_t R = p.n_red;
  if (!p.simple) {
    general_blocks(p, [&](int64_t o0, int64_t b0, int64_t nl) {
      real best[kLanes];
      int64_t bix[kLanes];
      for (int64_t l = 0; l < nl; ++l) {
        best[l] = x[b0 + l];
        bix[l] = b0 + l;
      }
      // Runs come in increasing offset order and `better` is strict: the first maximum stays.
      p.for_runs(b0, [&](int64_t off, int64_t cnt, int64_t st) {
        if (nl == 1 && st == 1) {
          const int64_t k = off + argmax_contiguous(x + off, cnt);
          if (better(x[k], best[0])) {
            best[0] = x[k];
            bix[0] = k;
          }
          return;
        }
        for (int64_t j = 0; j < cnt; ++j) {
          const int64_t row = off + j * st;
          for (int64_t l = 0; l < nl; ++l)
            if (better(x[row + l], best[l])) {
              best[l] = x[row + l];
              bix[l] = row + l;
            }
        }
      });
      for (int64_t l = 0; l < nl; ++l) {
        y[o0 + l] = best[l];
        if (arg) arg[o0 + l] = bix[l];
      }
    });
    return;
  }
  const int64_t outer = p.outer, inner = p.inner;
  const int64_t L = std::min(inner, kLanes);
  const int64_t nbi = (inner + L - 1) / L;
  const int64_t rc = std::max<int64_t>(1, kChunk / L);
  const int64_t nbr = (R + rc - 1) / rc;
  real* pbest = nullptr;
  int64_t* parg = nullptr;
  if (nbr > 1) {
    pbest = t.alloc(outer * nbr * inner);
    parg = t.alloc_as<int64_t>(outer * nbr * inner);
  }
  run_items(outer * nbr * nbi, rc * L, [&](int64_t b, int64_t e) {
    real best[kLanes];
    int64_t bix[kLanes];
    for (int64_t it = b; it < e; ++it) {
      const int64_t bi = it % nbi, br = (it / nbi) % nbr, o = it / (nbi * nbr);
      const int64_t i0 = bi * L, nl = std::min(L, inner - i0);
      const int64_t r0 = br * rc, r1 = std::min(R, r0 + rc);
      const int64_t first = (o * R + r0) * inner + i0;
      if (inner == 1) {
        bix[0] = first + argmax_contiguous(x + first, r1 - r0);
        best[0] = x[bix[0]];
      } else {
        for (int64_t l = 0; l < nl; ++l) {
          best[l] = x[first + l];
          bix[l] = first + l;
        }
        for (int64_t r = r0 + 1; r < r1; ++r) {
          const int64_t row = (o * R + r) * inner + i0;
          for (int64_t l = 0; l < nl; ++l)
            if (better(x[row + l], best[l])) {
              best[l] = x[row + l];
              bix[l] = row + l;
            }
        }
      }
      real* db = pbest ? pbest + (o * nbr + br) * inner + i0 : y + o * inner + i0;
      int64_t* da = parg ? parg + (o * nbr + br) * inner + i0 : (arg ? arg + o * inner + i0 : nullptr);
      for (int64_t l = 0; l < nl; ++l) db[l] = best[l];
      if (da)
        for (int64_t l = 0; l < nl; ++l) da[l] = bix[l];
    }
  });
  if (!pbest) return;
  // Chunks are combined in increasing R order with a strict comparison: the first maximum wins.
  run_items(p.n_out, nbr, [&](int64_t b, int64_t e) {
    for (int64_t q = b; q < e; ++q) {
      const int64_t o = q / inner, i = q % inner;
      int64_t k = (o * nbr) * inner + i;
      real bv = pbest[k];
      int64_t ba = parg[k];
      for (int64_t br = 1; br < nbr; ++br) {
        k = (o * nbr + br) * inner + i;
        if (better(pbest[k], bv)) {
          bv = pbest[k];
          ba = parg[k];
        }
      }
      y[q] = bv;
      if (arg) arg[q] = ba;
    }
  });
}

void max_backward(Tape& t, const Node& n) {
  real* gx = t.input_grad(n, 0);
  if (!gx) return;
  const int64_t* arg = Tape::attrs<ReduceAttrs>(n).arg;
  const real* g = n.grad;
  // Distinct outputs have distinct maxima, so the writes never collide.
  run_items(n.numel(), 1, [&](int64_t b, int64_t e) {
    for (int64_t o = b; o < e; ++o) gx[arg[o]] += g[o];
  });
}

// ---- softmax / log_softmax ----

struct SoftmaxAttrs {
  int32_t axis;  // normalised; -1 for a 0-dim input
};

struct AxisView {
  int64_t outer = 1, n = 1, inner = 1;
};

AxisView axis_view(const Shape& s, int axis) {
  AxisView v;
  if (axis < 0) return v;
  for (int d = 0; d < s.ndim; ++d) {
    if (d < axis) v.outer *= s.dims[d];
    else if (d == axis) v.n = s.dims[d];
    else v.inner *= s.dims[d];
  }
  return v;
}

int softmax_axis(const Shape& s, int axis, const char* op) {
  if (s.ndim == 0) {  // like PyTorch: a 0-dim tensor has one implicit axis
    PONY_CHECK(axis == 0 || axis == -1, op, ": axis ", axis, " out of range for shape ", s.str());
    return -1;
  }
  PONY_CHECK(axis >= -s.ndim && axis < s.ndim, op, ": axis ", axis, " out of range for shape ", s.str());
  return axis < 0 ? axis + s.ndim : axis;
}

// Calls f(base, lanes) for blocks of up to kLanes lines along the axis; element k of lane l is at
// base + k * inner + l.
template <class F>
void for_line_blocks(const AxisView& v, F&& f) {
  const int64_t L = std::min(v.inner, kLanes);
  if (L == 0 || v.outer == 0 || v.n == 0) return;
  const int64_t nbi = (v.inner + L - 1) / L;
  run_items(v.outer * nbi, v.n * L, [&](int64_t b, int64_t e) {
    for (int64_t it = b; it < e; ++it) {
      const int64_t o = it / nbi, i0 = (it % nbi) * L;
      f(o * v.n * v.inner + i0, std::min(L, v.inner - i0));
    }
  });
}

// One contiguous line (axis is the last dim): the common case, without lane bookkeeping.
template <bool kLog>
void softmax_row(const real* x, real* y, int64_t n) {
  real m = x[0];
  for (int64_t k = 1; k < n; ++k) m = std::max(m, x[k]);
  acc_t s = 0;
  for (int64_t k = 0; k < n; ++k) {
    const real ev = std::exp(x[k] - m);
    if (!kLog) y[k] = ev;
    s += acc_t(ev);
  }
  if (kLog) {
    const acc_t ls = std::log(s);
    for (int64_t k = 0; k < n; ++k) y[k] = real(acc_t(x[k] - m) - ls);
  } else {
    const acc_t inv = acc_t(1) / s;
    for (int64_t k = 0; k < n; ++k) y[k] = real(acc_t(y[k]) * inv);
  }
}

template <bool kLog>
void softmax_row_backward(const real* y, const real* g, real* gx, int64_t n) {
  acc_t d = 0;
  for (int64_t k = 0; k < n; ++k) d += kLog ? acc_t(g[k]) : acc_t(g[k]) * acc_t(y[k]);
  for (int64_t k = 0; k < n; ++k) {
    if (kLog) gx[k] += real(acc_t(g[k]) - std::exp(acc_t(y[k])) * d);
    else gx[k] += real(acc_t(y[k]) * (acc_t(g[k]) - d));
  }
}

template <bool kLog>
void softmax_forward(const AxisView& v, const real* x, real* y) {
  const int64_t n = v.n, st = v.inner;
  for_line_blocks(v, [&](int64_t base, int64_t nl) {
    if (st == 1) return softmax_row<kLog>(x + base, y + base, n);
    real m[kLanes];
    acc_t s[kLanes];
    for (int64_t l = 0; l < nl; ++l) {
      m[l] = x[base + l];
      s[l] = 0;
    }
    for (int64_t k = 1; k < n; ++k)
      for (int64_t l = 0; l < nl; ++l) m[l] = std::max(m[l], x[base + k * st + l]);
    for (int64_t k = 0; k < n; ++k)
      for (int64_t l = 0; l < nl; ++l) {
        const int64_t j = base + k * st + l;
        const real ev = std::exp(x[j] - m[l]);
        if (!kLog) y[j] = ev;
        s[l] += acc_t(ev);
      }
    for (int64_t l = 0; l < nl; ++l) {
      if (kLog) s[l] = std::log(s[l]);
      else s[l] = acc_t(1) / s[l];
    }
    for (int64_t k = 0; k < n; ++k)
      for (int64_t l = 0; l < nl; ++l) {
        const int64_t j = base + k * st + l;
        if (kLog) y[j] = real(acc_t(x[j] - m[l]) - s[l]);
        else y[j] = real(acc_t(y[j]) * s[l]);
      }
  });
}

// softmax: dx = y * (g - <g, y>);  log_softmax: dx = g - exp(y) * sum(g).
template <bool kLog>
void softmax_backward(Tape& t, const Node& nd) {
  real* gx = t.input_grad(nd, 0);
  if (!gx) return;
  const AxisView v = axis_view(nd.shape, Tape::attrs<SoftmaxAttrs>(nd).axis);
  const real* y = nd.value;
  const real* g = nd.grad;
  const int64_t n = v.n, st = v.inner;
  for_line_blocks(v, [&](int64_t base, int64_t nl) {
    if (st == 1) return softmax_row_backward<kLog>(y + base, g + base, gx + base, n);
    acc_t d[kLanes];
    for (int64_t l = 0; l < nl; ++l) d[l] = 0;
    for (int64_t k = 0; k < n; ++k)
      for (int64_t l = 0; l < nl; ++l) {
        const int64_t j = base + k * st + l;
        d[l] += kLog ? acc_t(g[j]) : acc_t(g[j]) * acc_t(y[j]);
      }
    for (int64_t k = 0; k < n; ++k)
      for (int64_t l = 0; l < nl; ++l) {
        const int64_t j = base + k * st + l;
        if (kLog) gx[j] += real(acc_t(g[j]) - std::exp(acc_t(y[j])) * d[l]);
        else gx[j] += real(acc_t(y[j]) * (acc_t(g[j]) - d[l]));
      }
  });
}

template <bool kLog>
Var softmax_impl(const char* name, Var a, int axis) {
  const Shape shape = a.shape();
  const int ax = softmax_axis(shape, axis, name);
  Tape& t = *a.tape;
  Var out = t.record(name, shape, {a}, &softmax_backward<kLog>);
  t.attrs<SoftmaxAttrs>(out) = {ax};
  softmax_forward<kLog>(axis_view(shape, ax), a.data(), out.data());
  return out;
}

}  // namespace

Var sum(Var a, std::span<const int> axes, bool keepdim) { return sum_or_mean("sum", a, axes, keepdim, false); }
Var mean(Var a, std::span<const int> axes, bool keepdim) { return sum_or_mean("mean", a, axes, keepdim, true); }
Var sum(Var a) { return sum(a, std::span<const int>(), false); }
Var mean(Var a) { return mean(a, std::span<const int>(), false); }
Var sum(Var a, std::initializer_list<int> axes, bool keepdim) {
  return sum(a, std::span<const int>(axes.begin(), axes.size()), keepdim);
}
Var mean(Var a, std::initializer_list<int> axes, bool keepdim) {
  return mean(a, std::span<const int>(axes.begin(), axes.size()), keepdim);
}

Var max(Var a, std::span<const int> axes, bool keepdim) {
  const Shape shape = a.shape();
  const uint32_t mask = axis_mask(shape, axes, "max");
  const ReducePlan p(shape, mask, keepdim);
  PONY_CHECK(p.n_red > 0 || p.n_out == 0, "max: reduction over an empty axis of shape ", shape.str());
  Tape& t = *a.tape;
  Var out = t.record("max", p.out, {a}, &max_backward);
  int64_t* arg = out.requires_grad() ? t.alloc_as<int64_t>(p.n_out) : nullptr;
  t.attrs<ReduceAttrs>(out) = {mask, real(1), arg};
  max_forward(t, p, a.data(), out.data(), arg);
  return out;
}
Var max(Var a, std::initializer_list<int> axes, bool keepdim) {
  return max(a, std::span<const int>(axes.begin(), axes.size()), keepdim);
}

Var softmax(Var a, int axis) { return softmax_impl<false>("softmax", a, axis); }
Var log_softmax(Var a, int axis) { return softmax_impl<true>("log_softmax", a, axis); }

PONY_NS_END

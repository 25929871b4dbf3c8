// ops_shape.cpp: shape and indexing ops with their backward; every output is a contiguous copy.
//
// Shapes are row-major. Negative axes count from the back. Index tensors hold integral values
// stored as `real`; they are validated (integral, in range) before anything is recorded, and never
// receive a gradient. Backward passes that scatter (index_select, gather, expand) add their
// contributions in a fixed order and split parallel work only where destinations cannot collide.
#include "autodiff/ops_shape.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>

#include "autodiff/broadcast.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 1 << 15;  // elements per thread chunk; smaller tensors run inline

int64_t chunk_grain(int64_t work_per_item) {
  return std::max<int64_t>(1, kGrain / std::max<int64_t>(work_per_item, 1));
}

void contiguous_strides(const Shape& s, int64_t* st) {
  int64_t acc = 1;
  for (int d = s.ndim - 1; d >= 0; --d) {
    st[d] = acc;
    acc *= s.dims[d];
  }
}

int64_t prod(const Shape& s, int from, int to) {
  int64_t p = 1;
  for (int d = from; d < to; ++d) p *= s.dims[d];
  return p;
}

// Calls f(i, o1, o2) for elements i in [begin, end) of `s` in row-major order, where o1 and o2 are
// the offsets sum_d idx[d] * st1[d] and sum_d idx[d] * st2[d] of the element's multi-index.
template <class F>
void strided_walk(const Shape& s, const int64_t* st1, const int64_t* st2, int64_t begin, int64_t end, F&& f) {
  const int nd = s.ndim;
  int64_t idx[Shape::kMaxDims] = {};
  int64_t rem = begin, o1 = 0, o2 = 0;
  for (int d = nd - 1; d >= 0; --d) {
    idx[d] = rem % s.dims[d];
    rem /= s.dims[d];
    o1 += idx[d] * st1[d];
    o2 += idx[d] * st2[d];
  }
  for (int64_t i = begin; i < end; ++i) {
    f(i, o1, o2);
    for (int d = nd - 1; d >= 0; --d) {
      o1 += st1[d];
      o2 += st2[d];
      if (++idx[d] < s.dims[d]) break;
      o1 -= st1[d] * s.dims[d];
      o2 -= st2[d] * s.dims[d];
      idx[d] = 0;
    }
  }
}

void add_into(real* dst, const real* src, int64_t n) {
  ThreadPool::global().parallel_for(0, n, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) dst[i] += src[i];
  });
}

void check_same_tape(const char* op, Var a, Var b) {
  PONY_CHECK(a.valid() && b.valid() && a.tape == b.tape, op, ": operands on different tapes (or empty)");
}

// Index values: integral and in [0, size). Checked before recording, so kernels may trust them.
void check_indices(const char* op, Var idx, int64_t size, int axis, const Shape& of) {
  const real* v = idx.data();
  const int64_t n = idx.numel();
  for (int64_t i = 0; i < n; ++i) {
    PONY_CHECK(std::floor(v[i]) == v[i], op, ": index ", v[i], " at position ", i, " of index ", idx.shape().str(),
               " is not an integer");
    PONY_CHECK(v[i] >= 0 && v[i] < real(size), op, ": index ", int64_t(v[i]), " at position ", i,
               " out of range [0, ", size, ") for axis ", axis, " of ", of.str());
  }
}

// For error messages only (built when a check fails).
template <class T>
std::string dims_str(std::span<const T> d) {
  std::string s = "(";
  for (size_t i = 0; i < d.size(); ++i) s += (i ? ", " : "") + std::to_string(d[i]);
  return s + ")";
}

inline int64_t ix(const real* v, int64_t i) { return static_cast<int64_t>(v[i]); }

// ---- copies that keep the element order: reshape, squeeze, unsqueeze ----

void same_order_backward(Tape& t, const Node& n) {
  if (real* ga = t.input_grad(n, 0)) add_into(ga, n.grad, n.numel());
}

Var same_order(const char* op, Var a, const Shape& shape) {
  Tape& t = *a.tape;
  Var out = t.record(op, shape, {a}, &same_order_backward);
  std::memcpy(out.data(), a.data(), sizeof(real) * static_cast<size_t>(shape.numel()));
  return out;
}

Var reshape_dims(Var a, std::span<const int64_t> dims) {
  PONY_CHECK(a.valid(), "reshape: empty variable");
  const Shape from = a.shape();
  PONY_CHECK(dims.size() <= size_t(Shape::kMaxDims), "reshape: ", from.str(), " to ", dims.size(), " dims, at most ",
             Shape::kMaxDims, " supported");
  int64_t d[Shape::kMaxDims];
  int infer = -1;
  int64_t known = 1;
  for (size_t i = 0; i < dims.size(); ++i) {
    d[i] = dims[i];
    if (d[i] == -1) {
      PONY_CHECK(infer < 0, "reshape: ", from.str(), " to ", dims_str(dims), ": more than one -1");
      infer = static_cast<int>(i);
    } else {
      PONY_CHECK(d[i] >= 0, "reshape: ", from.str(), " to ", dims_str(dims), ": negative size");
      known *= d[i];
    }
  }
  if (infer >= 0) {
    PONY_CHECK(known > 0 && from.numel() % known == 0, "reshape: ", from.str(), " to ", dims_str(dims),
               ": cannot infer the -1 dim");
    d[infer] = from.numel() / known;
    known *= d[infer];
  }
  PONY_CHECK(known == from.numel(), "reshape: ", from.str(), " (", from.numel(), " elements) to ", dims_str(dims),
             " (", known, " elements)");
  return same_order("reshape", a, Shape(std::span<const int64_t>(d, dims.size())));
}

// ---- permute ----

struct PermuteAttrs {
  int8_t order[Shape::kMaxDims];
};

// Input strides seen from the output's dims: output dim i walks input dim order[i].
void permuted_strides(const Shape& in, const int8_t* order, int64_t* st) {
  int64_t in_st[Shape::kMaxDims] = {};
  contiguous_strides(in, in_st);
  for (int i = 0; i < in.ndim; ++i) st[i] = in_st[order[i]];
}

void permute_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  int64_t st[Shape::kMaxDims];
  permuted_strides(t.input(n, 0).shape, Tape::attrs<PermuteAttrs>(n).order, st);
  const real* g = n.grad;
  // A permutation is a bijection, so chunks write disjoint input elements.
  ThreadPool::global().parallel_for(0, n.numel(), kGrain, [&](int64_t b, int64_t e) {
    strided_walk(n.shape, st, st, b, e, [&](int64_t i, int64_t o, int64_t) { ga[o] += g[i]; });
  });
}

Var permute_impl(Var a, const int* order, int count) {
  PONY_CHECK(a.valid(), "permute: empty variable");
  const Shape in = a.shape();
  const std::span<const int> ord(order, static_cast<size_t>(count));
  PONY_CHECK(count == in.ndim, "permute: order ", dims_str(ord), " for ", in.str(), " needs ", in.ndim, " entries");
  PermuteAttrs at{};
  bool seen[Shape::kMaxDims] = {};
  int64_t in_st[Shape::kMaxDims] = {}, st[Shape::kMaxDims] = {};
  contiguous_strides(in, in_st);
  Shape out;
  out.ndim = in.ndim;
  for (int i = 0; i < count; ++i) {
    const int o = order[i] < 0 ? order[i] + in.ndim : order[i];
    PONY_CHECK(o >= 0 && o < in.ndim && !seen[o], "permute: order ", dims_str(ord),
               " is not a permutation of the dims of ", in.str());
    seen[o] = true;
    at.order[i] = static_cast<int8_t>(o);
    out.dims[i] = in.dims[o];
    st[i] = in_st[o];
  }
  Tape& t = *a.tape;
  Var y = t.record("permute", out, {a}, &permute_backward);
  t.attrs<PermuteAttrs>(y) = at;
  const real* x = a.data();
  real* v = y.data();
  ThreadPool::global().parallel_for(0, out.numel(), kGrain, [&](int64_t b, int64_t e) {
    strided_walk(out, st, st, b, e, [&](int64_t i, int64_t o, int64_t) { v[i] = x[o]; });
  });
  return y;
}

// ---- concat ----

struct AxisAttrs {
  int32_t axis;
};

void concat_backward(Tape& t, const Node& n) {
  const int axis = Tape::attrs<AxisAttrs>(n).axis;
  const int64_t outer = prod(n.shape, 0, axis), inner = prod(n.shape, axis + 1, n.shape.ndim);
  const int64_t out_chunk = int64_t(n.shape.dims[axis]) * inner;
  int64_t off = 0;
  for (int k = 0; k < n.in_count; ++k) {
    const int64_t chunk = int64_t(t.input(n, k).shape.dims[axis]) * inner;
    if (real* gk = t.input_grad(n, k)) {
      const real* g = n.grad + off;
      ThreadPool::global().parallel_for(0, outer, chunk_grain(chunk), [&](int64_t b, int64_t e) {
        for (int64_t o = b; o < e; ++o)
          for (int64_t c = 0; c < chunk; ++c) gk[o * chunk + c] += g[o * out_chunk + c];
      });
    }
    off += chunk;
  }
}

// ---- slice ----

struct SliceAttrs {
  int32_t axis;
  int64_t start, step;
};

void slice_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  const SliceAttrs at = Tape::attrs<SliceAttrs>(n);
  const Shape& in = t.input(n, 0).shape;
  const int64_t inner = prod(in, at.axis + 1, in.ndim), size = in.dims[at.axis], len = n.shape.dims[at.axis];
  const real* g = n.grad;
  // Each output row maps to a distinct input row: rows may run in parallel.
  ThreadPool::global().parallel_for(0, prod(in, 0, at.axis) * len, chunk_grain(inner), [&](int64_t b, int64_t e) {
    for (int64_t r = b; r < e; ++r) {
      const int64_t o = r / len, j = r % len;
      real* dst = ga + (o * size + at.start + j * at.step) * inner;
      const real* src = g + r * inner;
      for (int64_t c = 0; c < inner; ++c) dst[c] += src[c];
    }
  });
}

// ---- index_select ----

void index_select_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  const int axis = Tape::attrs<AxisAttrs>(n).axis;
  const Shape& in = t.input(n, 0).shape;
  const real* idx = t.input(n, 1).value;
  const int64_t outer = prod(in, 0, axis), inner = prod(in, axis + 1, in.ndim);
  const int64_t size = in.dims[axis], cnt = n.shape.dims[axis];
  const real* g = n.grad;
  // Repeated indices collide only within one (outer, column) pair: split work over outer rows and
  // column blocks, and add the selected rows of each block in index order.
  constexpr int64_t kBlock = 256;
  const int64_t blocks = (inner + kBlock - 1) / kBlock;
  ThreadPool::global().parallel_for(0, outer * blocks, chunk_grain(cnt * std::min(inner, kBlock)),
                                    [&](int64_t b, int64_t e) {
    for (int64_t u = b; u < e; ++u) {
      const int64_t o = u / blocks, c0 = (u % blocks) * kBlock, c1 = std::min(inner, c0 + kBlock);
      for (int64_t j = 0; j < cnt; ++j) {
        real* dst = ga + (o * size + ix(idx, j)) * inner;
        const real* src = g + (o * cnt + j) * inner;
        for (int64_t c = c0; c < c1; ++c) dst[c] += src[c];
      }
    }
  });
}

// ---- gather / scatter_add ----
// Both walk the index tensor's elements; `st` are the data tensor's strides with the indexed axis
// zeroed, so an element's offset is its walk offset plus index * axis stride.

void zero_axis_strides(const Shape& s, int axis, int64_t* st) {
  contiguous_strides(s, st);
  st[axis] = 0;
}

void gather_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  const int axis = Tape::attrs<AxisAttrs>(n).axis;
  const Shape& as = t.input(n, 0).shape;
  const real* idx = t.input(n, 1).value;
  int64_t st[Shape::kMaxDims];
  zero_axis_strides(as, axis, st);
  const int64_t astride = prod(as, axis + 1, as.ndim);
  const int64_t outer = prod(n.shape, 0, axis), per_outer = prod(n.shape, axis, n.shape.ndim);
  const real* g = n.grad;
  // Two index elements hit the same input only if they differ in the gathered axis alone, so
  // distinct outer coordinates run in parallel; within one, row-major order fixes the sum order.
  ThreadPool::global().parallel_for(0, outer, chunk_grain(per_outer), [&](int64_t b, int64_t e) {
    strided_walk(n.shape, st, st, b * per_outer, e * per_outer,
                 [&](int64_t i, int64_t o, int64_t) { ga[o + ix(idx, i) * astride] += g[i]; });
  });
}

void scatter_add_backward(Tape& t, const Node& n) {
  if (real* gbase = t.input_grad(n, 0)) add_into(gbase, n.grad, n.numel());
  real* gsrc = t.input_grad(n, 2);
  if (!gsrc) return;
  const int axis = Tape::attrs<AxisAttrs>(n).axis;
  const Node& ni = t.input(n, 1);
  const real* idx = ni.value;
  int64_t st_out[Shape::kMaxDims], st_src[Shape::kMaxDims];
  zero_axis_strides(n.shape, axis, st_out);
  contiguous_strides(t.input(n, 2).shape, st_src);
  const int64_t ostride = prod(n.shape, axis + 1, n.shape.ndim);
  const real* g = n.grad;
  // The gradient of src is a gather of the output gradient; each src element is written once.
  ThreadPool::global().parallel_for(0, ni.numel(), kGrain, [&](int64_t b, int64_t e) {
    strided_walk(ni.shape, st_out, st_src, b, e,
                 [&](int64_t i, int64_t o, int64_t s) { gsrc[s] += g[o + ix(idx, i) * ostride]; });
  });
}

// ---- expand ----

void expand_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  const BroadcastPlan plan(t.input(n, 0).shape, n.shape, "expand");
  const real* g = n.grad;
  if (plan.kind == BroadcastPlan::kSame) {
    add_into(ga, g, plan.n);
    return;
  }
  if (plan.kind == BroadcastPlan::kSuffixA) {
    // Only leading dims were added or stretched: parallel over a's elements, reps in order.
    const int64_t na = plan.na, reps = plan.n / na;
    ThreadPool::global().parallel_for(0, na, chunk_grain(reps), [&](int64_t b, int64_t e) {
      for (int64_t r = 0; r < reps; ++r)
        for (int64_t j = b; j < e; ++j) ga[j] += g[r * na + j];
    });
    return;
  }
  if (plan.kind == BroadcastPlan::kPrefixA) {
    // Only trailing dims were stretched: each of a's elements sums one run of g, in order.
    const int64_t inner = plan.inner;
    ThreadPool::global().parallel_for(0, plan.na, chunk_grain(inner), [&](int64_t b, int64_t e) {
      for (int64_t j = b; j < e; ++j)
        for (int64_t c = 0; c < inner; ++c) ga[j] += g[j * inner + c];
    });
    return;
  }
  // General stretch pattern: each element of a sums its terms in output order. Unstretched
  // along dim 0, blocks of the output along it are disjoint in a and run in parallel.
  const auto sum_range = [&](int64_t lo, int64_t hi) {
    plan.for_each(lo, hi, [&](int64_t i, int64_t ia, int64_t) { ga[ia] += g[i]; });
  };
  const int64_t lead = plan.out.ndim > 0 ? plan.out.dims[0] : 1;
  if (lead > 1 && plan.stride_a[0] != 0) {
    const int64_t block = plan.n / lead;
    ThreadPool::global().parallel_for(0, lead, chunk_grain(block),
                                      [&](int64_t d0, int64_t d1) { sum_range(d0 * block, d1 * block); });
    return;
  }
  sum_range(0, plan.n);
}

}  // namespace

Var reshape(Var a, const Shape& shape) {
  int64_t d[Shape::kMaxDims];
  for (int i = 0; i < shape.ndim; ++i) d[i] = shape.dims[i];
  return reshape_dims(a, std::span<const int64_t>(d, static_cast<size_t>(shape.ndim)));
}

Var reshape(Var a, std::initializer_list<int64_t> dims) {
  return reshape_dims(a, std::span<const int64_t>(dims.begin(), dims.size()));
}

Var permute(Var a, std::initializer_list<int> order) {
  return permute_impl(a, order.begin(), static_cast<int>(order.size()));
}

Var transpose(Var a, int d0, int d1) {
  PONY_CHECK(a.valid(), "transpose: empty variable");
  const Shape s = a.shape();
  const int n = s.ndim;
  PONY_CHECK(d0 >= -n && d0 < n && d1 >= -n && d1 < n, "transpose: dims (", d0, ", ", d1, ") out of range for ",
             s.str());
  int order[Shape::kMaxDims];
  for (int i = 0; i < n; ++i) order[i] = i;
  std::swap(order[d0 < 0 ? d0 + n : d0], order[d1 < 0 ? d1 + n : d1]);
  return permute_impl(a, order, n);
}

Var concat(std::span<const Var> parts, int axis) {
  PONY_CHECK(!parts.empty(), "concat: no parts");
  const Var& p0 = parts[0];
  PONY_CHECK(p0.valid(), "concat: empty variable");
  const Shape s0 = p0.shape();
  PONY_CHECK(s0.ndim >= 1, "concat: cannot concatenate 0-dim tensors");
  PONY_CHECK(axis >= -s0.ndim && axis < s0.ndim, "concat: axis ", axis, " out of range for ", s0.str());
  const int ax = axis < 0 ? axis + s0.ndim : axis;
  Shape out = s0;
  int64_t total = 0;
  for (size_t k = 0; k < parts.size(); ++k) {
    check_same_tape("concat", p0, parts[k]);
    const Shape sk = parts[k].shape();
    bool ok = sk.ndim == s0.ndim;
    for (int d = 0; ok && d < s0.ndim; ++d) ok = d == ax || sk.dims[d] == s0.dims[d];
    PONY_CHECK(ok, "concat: part ", k, " ", sk.str(), " vs part 0 ", s0.str(), " along axis ", axis);
    total += sk.dims[ax];
  }
  PONY_CHECK(total <= INT32_MAX, "concat: axis ", axis, " grows to ", total);
  out.dims[ax] = static_cast<int32_t>(total);
  Tape& t = *p0.tape;
  Var y = t.record("concat", out, parts, &concat_backward);
  t.attrs<AxisAttrs>(y) = {ax};
  const int64_t outer = prod(out, 0, ax), inner = prod(out, ax + 1, out.ndim);
  const int64_t out_chunk = total * inner;
  real* v = y.data();
  ThreadPool::global().parallel_for(0, outer, chunk_grain(out_chunk), [&](int64_t b, int64_t e) {
    for (int64_t o = b; o < e; ++o) {
      real* dst = v + o * out_chunk;
      for (const Var& p : parts) {
        const int64_t chunk = int64_t(p.shape().dims[ax]) * inner;
        std::memcpy(dst, p.data() + o * chunk, sizeof(real) * static_cast<size_t>(chunk));
        dst += chunk;
      }
    }
  });
  return y;
}

Var concat(std::initializer_list<Var> parts, int axis) {
  return concat(std::span<const Var>(parts.begin(), parts.size()), axis);
}

namespace {
// y's rows along `ax` are a's rows start + j * step (j < y's size there); slice and flip share
// this and slice_backward, whose row map it is (step is -1 for flip).
Var record_rows(const char* op, Var a, int ax, int64_t start, int64_t step, int64_t len) {
  const Shape in = a.shape();
  Shape out = in;
  out.dims[ax] = static_cast<int32_t>(len);
  Tape& t = *a.tape;
  Var y = t.record(op, out, {a}, &slice_backward);
  t.attrs<SliceAttrs>(y) = {ax, start, step};
  const int64_t inner = prod(in, ax + 1, in.ndim), size = in.dims[ax];
  const real* x = a.data();
  real* v = y.data();
  ThreadPool::global().parallel_for(0, prod(in, 0, ax) * len, chunk_grain(inner), [&](int64_t b, int64_t en) {
    for (int64_t r = b; r < en; ++r) {
      const int64_t o = r / len, j = r % len;
      std::memcpy(v + r * inner, x + (o * size + start + j * step) * inner, sizeof(real) * static_cast<size_t>(inner));
    }
  });
  return y;
}
}  // namespace

Var slice(Var a, int axis, int64_t start, int64_t end, int64_t step) {
  PONY_CHECK(a.valid(), "slice: empty variable");
  const Shape in = a.shape();
  PONY_CHECK(in.ndim >= 1 && axis >= -in.ndim && axis < in.ndim, "slice: axis ", axis, " out of range for ", in.str());
  PONY_CHECK(step > 0, "slice: step must be positive, got ", step, " for ", in.str());
  const int ax = axis < 0 ? axis + in.ndim : axis;
  const int64_t size = in.dims[ax];
  // Python semantics: negative bounds count from the back, then both clamp to [0, size].
  auto norm = [size](int64_t v) { return std::clamp<int64_t>(v < 0 ? v + size : v, 0, size); };
  const int64_t s = norm(start), e = norm(end);
  const int64_t len = e > s ? (e - s + step - 1) / step : 0;
  return record_rows("slice", a, ax, s, step, len);
}

Var flip(Var a, int axis) {
  PONY_CHECK(a.valid(), "flip: empty variable");
  const Shape in = a.shape();
  PONY_CHECK(in.ndim >= 1 && axis >= -in.ndim && axis < in.ndim, "flip: axis ", axis, " out of range for ", in.str());
  const int ax = axis < 0 ? axis + in.ndim : axis;
  return record_rows("flip", a, ax, in.dims[ax] - 1, -1, in.dims[ax]);
}

Var index_select(Var a, int axis, Var idx) {
  check_same_tape("index_select", a, idx);
  const Shape in = a.shape();
  PONY_CHECK(in.ndim >= 1 && axis >= -in.ndim && axis < in.ndim, "index_select: axis ", axis, " out of range for ",
             in.str());
  PONY_CHECK(idx.ndim() <= 1, "index_select: index must be 1-D, got ", idx.shape().str(), " for ", in.str());
  const int ax = axis < 0 ? axis + in.ndim : axis;
  check_indices("index_select", idx, in.dims[ax], axis, in);
  const int64_t cnt = idx.numel(), size = in.dims[ax];
  Shape out = in;
  out.dims[ax] = static_cast<int32_t>(cnt);
  Tape& t = *a.tape;
  Var y = t.record("index_select", out, {a, idx}, &index_select_backward);
  t.attrs<AxisAttrs>(y) = {ax};
  const int64_t inner = prod(in, ax + 1, in.ndim);
  const real* x = a.data();
  const real* id = idx.data();
  real* v = y.data();
  ThreadPool::global().parallel_for(0, prod(in, 0, ax) * cnt, chunk_grain(inner), [&](int64_t b, int64_t e) {
    for (int64_t r = b; r < e; ++r) {
      const int64_t o = r / cnt, j = r % cnt;
      std::memcpy(v + r * inner, x + (o * size + ix(id, j)) * inner, sizeof(real) * static_cast<size_t>(inner));
    }
  });
  return y;
}

Var gather(Var a, int axis, Var idx) {
  check_same_tape("gather", a, idx);
  const Shape as = a.shape(), is = idx.shape();
  PONY_CHECK(as.ndim >= 1 && axis >= -as.ndim && axis < as.ndim, "gather: axis ", axis, " out of range for ",
             as.str());
  const int ax = axis < 0 ? axis + as.ndim : axis;
  bool ok = is.ndim == as.ndim;
  for (int d = 0; ok && d < as.ndim; ++d) ok = d == ax || is.dims[d] <= as.dims[d];
  PONY_CHECK(ok, "gather: index ", is.str(), " vs input ", as.str(), " (same ndim, no larger off axis ", axis, ")");
  check_indices("gather", idx, as.dims[ax], axis, as);
  Tape& t = *a.tape;
  Var y = t.record("gather", is, {a, idx}, &gather_backward);
  t.attrs<AxisAttrs>(y) = {ax};
  int64_t st[Shape::kMaxDims];
  zero_axis_strides(as, ax, st);
  const int64_t astride = prod(as, ax + 1, as.ndim);
  const real* x = a.data();
  const real* id = idx.data();
  real* v = y.data();
  ThreadPool::global().parallel_for(0, is.numel(), kGrain, [&](int64_t b, int64_t e) {
    strided_walk(is, st, st, b, e, [&](int64_t i, int64_t o, int64_t) { v[i] = x[o + ix(id, i) * astride]; });
  });
  return y;
}

Var scatter_add(Var base, int axis, Var idx, Var src) {
  check_same_tape("scatter_add", base, idx);
  check_same_tape("scatter_add", base, src);
  const Shape bs = base.shape(), is = idx.shape(), ss = src.shape();
  PONY_CHECK(bs.ndim >= 1 && axis >= -bs.ndim && axis < bs.ndim, "scatter_add: axis ", axis, " out of range for ",
             bs.str());
  const int ax = axis < 0 ? axis + bs.ndim : axis;
  bool ok = is.ndim == bs.ndim && ss.ndim == bs.ndim;
  for (int d = 0; ok && d < bs.ndim; ++d) ok = is.dims[d] <= ss.dims[d] && (d == ax || is.dims[d] <= bs.dims[d]);
  PONY_CHECK(ok, "scatter_add: base ", bs.str(), " index ", is.str(), " src ", ss.str(),
             " (same ndim; index no larger than src, nor than base off axis ", axis, ")");
  check_indices("scatter_add", idx, bs.dims[ax], axis, bs);
  Tape& t = *base.tape;
  Var y = t.record("scatter_add", bs, {base, idx, src}, &scatter_add_backward);
  t.attrs<AxisAttrs>(y) = {ax};
  real* v = y.data();
  std::memcpy(v, base.data(), sizeof(real) * static_cast<size_t>(bs.numel()));
  int64_t st_out[Shape::kMaxDims], st_src[Shape::kMaxDims];
  zero_axis_strides(bs, ax, st_out);
  contiguous_strides(ss, st_src);
  const int64_t ostride = prod(bs, ax + 1, bs.ndim);
  const int64_t outer = prod(is, 0, ax), per_outer = prod(is, ax, is.ndim);
  const real* id = idx.data();
  const real* sv = src.data();
  // As in gather's backward: collisions only within one outer coordinate, added in row-major order.
  ThreadPool::global().parallel_for(0, outer, chunk_grain(per_outer), [&](int64_t b, int64_t e) {
    strided_walk(is, st_out, st_src, b * per_outer, e * per_outer,
                 [&](int64_t i, int64_t o, int64_t s) { v[o + ix(id, i) * ostride] += sv[s]; });
  });
  return y;
}

Var expand(Var a, const Shape& shape) {
  PONY_CHECK(a.valid(), "expand: empty variable");
  const Shape in = a.shape();
  bool ok = in.ndim <= shape.ndim;
  for (int i = 0; ok && i < in.ndim; ++i) {
    const int32_t d = in.dims[i], s = shape.dims[shape.ndim - in.ndim + i];
    ok = d == s || d == 1;
  }
  PONY_CHECK(ok, "expand: ", in.str(), " cannot expand to ", shape.str());
  const BroadcastPlan plan(in, shape, "expand");
  Tape& t = *a.tape;
  Var y = t.record("expand", shape, {a}, &expand_backward);
  const real* x = a.data();
  real* v = y.data();
  ThreadPool::global().parallel_for(0, plan.n, kGrain, [&](int64_t b, int64_t e) {
    plan.for_each(b, e, [&](int64_t i, int64_t ia, int64_t) { v[i] = x[ia]; });
  });
  return y;
}

Var unsqueeze(Var a, int axis) {
  PONY_CHECK(a.valid(), "unsqueeze: empty variable");
  const Shape in = a.shape();
  PONY_CHECK(in.ndim < Shape::kMaxDims, "unsqueeze: ", in.str(), " already has ", Shape::kMaxDims, " dims");
  PONY_CHECK(axis >= -(in.ndim + 1) && axis <= in.ndim, "unsqueeze: axis ", axis, " out of range for ", in.str());
  const int ax = axis < 0 ? axis + in.ndim + 1 : axis;
  Shape out;
  out.ndim = in.ndim + 1;
  for (int i = 0, j = 0; i < out.ndim; ++i) out.dims[i] = i == ax ? 1 : in.dims[j++];
  return same_order("unsqueeze", a, out);
}

Var squeeze(Var a, int axis) {
  PONY_CHECK(a.valid(), "squeeze: empty variable");
  const Shape in = a.shape();
  PONY_CHECK(in.ndim >= 1 && axis >= -in.ndim && axis < in.ndim, "squeeze: axis ", axis, " out of range for ",
             in.str());
  const int ax = axis < 0 ? axis + in.ndim : axis;
  PONY_CHECK(in.dims[ax] == 1, "squeeze: axis ", axis, " of ", in.str(), " has size ", in.dims[ax], ", expected 1");
  Shape out;
  out.ndim = in.ndim - 1;
  for (int i = 0, j = 0; i < in.ndim; ++i)
    if (i != ax) out.dims[j++] = in.dims[i];
  return same_order("squeeze", a, out);
}

PONY_NS_END

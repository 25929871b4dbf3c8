// broadcast.cpp: see broadcast.h.
#include "autodiff/broadcast.h"

#include <algorithm>

namespace pony {

Shape broadcast_shapes(const Shape& a, const Shape& b, const char* op) {
  Shape out;
  out.ndim = std::max(a.ndim, b.ndim);
  for (int i = 0; i < out.ndim; ++i) {
    const int ia = a.ndim - out.ndim + i, ib = b.ndim - out.ndim + i;
    const int32_t da = ia >= 0 ? a.dims[ia] : 1, db = ib >= 0 ? b.dims[ib] : 1;
    PONY_CHECK(da == db || da == 1 || db == 1, op, ": shapes ", a.str(), " and ", b.str(), " do not broadcast");
    out.dims[i] = da == 1 ? db : da;
  }
  return out;
}

static bool is_suffix(const Shape& small, const Shape& out) {
  // `small` (after dropping leading 1s) equals the trailing dims of `out`.
  int s0 = 0;
  while (s0 < small.ndim && small.dims[s0] == 1) ++s0;
  const int len = small.ndim - s0;
  if (len > out.ndim) return false;
  for (int i = 0; i < len; ++i)
    if (small.dims[s0 + i] != out.dims[out.ndim - len + i]) return false;
  return true;
}

// `small` (right-aligned against `out`) equals out's first k dims and is 1 on the others, k >= 1;
// sets inner to the product of out's other dims.
static bool is_prefix(const Shape& small, const Shape& out, int64_t& inner) {
  const auto dim = [&](int d) { const int i = small.ndim - out.ndim + d; return i >= 0 ? small.dims[i] : 1; };
  int k = out.ndim;
  while (k > 0 && dim(k - 1) == 1) --k;
  if (k == 0) return false;
  for (int d = 0; d < k; ++d)
    if (dim(d) != out.dims[d]) return false;
  inner = 1;
  for (int d = k; d < out.ndim; ++d) inner *= out.dims[d];
  return true;
}

BroadcastPlan::BroadcastPlan(const Shape& a, const Shape& b, const char* op) {
  out = broadcast_shapes(a, b, op);
  n = out.numel();
  na = a.numel();
  nb = b.numel();
  // Row-major strides of each operand expressed in output dims, 0 where it broadcasts.
  int64_t sa = 1, sb = 1;
  for (int i = out.ndim - 1; i >= 0; --i) {
    const int ia = a.ndim - out.ndim + i, ib = b.ndim - out.ndim + i;
    const int32_t da = ia >= 0 ? a.dims[ia] : 1, db = ib >= 0 ? b.dims[ib] : 1;
    stride_a[i] = da == 1 ? 0 : sa;
    stride_b[i] = db == 1 ? 0 : sb;
    sa *= da;
    sb *= db;
  }
  if (na == n && nb == n) kind = kSame;
  else if (na == 1) kind = kScalarA;
  else if (nb == 1) kind = kScalarB;
  else if (nb == n && is_suffix(a, out)) kind = kSuffixA;
  else if (na == n && is_suffix(b, out)) kind = kSuffixB;
  else if (nb == n && is_prefix(a, out, inner)) kind = kPrefixA;
  else if (na == n && is_prefix(b, out, inner)) kind = kPrefixB;
  else kind = kGeneral;
}

}  // namespace pony

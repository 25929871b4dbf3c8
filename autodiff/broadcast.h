// broadcast.h: NumPy-style broadcasting of two shapes (trailing dims aligned, size-1 dims stretch).
//
// BroadcastPlan gives, for every element of the output, the offsets into both operands; it has
// fast paths for the common layouts (same shape, scalar operand, operand that is a suffix of the
// output like a bias, operand that is a prefix of it like a per-pixel scalar [P,1] against
// [P,C]) and an odometer walk for the rest.
#pragma once
#include <algorithm>
#include <cstdint>

#include "autodiff/shape.h"

namespace pony {

Shape broadcast_shapes(const Shape& a, const Shape& b, const char* op);

struct BroadcastPlan {
  enum Kind { kSame, kScalarA, kScalarB, kSuffixA, kSuffixB, kPrefixA, kPrefixB, kGeneral };
  Kind kind = kGeneral;
  Shape out;
  int64_t n = 0, na = 0, nb = 0;
  // kPrefixA / kPrefixB: the smaller operand has the output's leading dims and 1 on the rest, so
  // element i of the output reads element i / inner of it.
  int64_t inner = 1;
  int64_t stride_a[Shape::kMaxDims] = {}, stride_b[Shape::kMaxDims] = {};  // 0 on broadcast dims

  BroadcastPlan(const Shape& a, const Shape& b, const char* op);

  // Offsets into a and b of output element i (O(ndim); for_each is the fast walk).
  int64_t offset_a(int64_t i) const { return offset(i, stride_a); }
  int64_t offset_b(int64_t i) const { return offset(i, stride_b); }
  int64_t offset(int64_t i, const int64_t* stride) const {
    int64_t o = 0;
    for (int d = out.ndim - 1; d >= 0; --d) {
      o += (i % out.dims[d]) * stride[d];
      i /= out.dims[d];
    }
    return o;
  }

  // Calls f(i, ia, ib) for output elements [begin, end) in order.
  template <class F>
  void for_each(int64_t begin, int64_t end, F&& f) const {
    switch (kind) {
      case kSame: for (int64_t i = begin; i < end; ++i) f(i, i, i); return;
      case kScalarA: for (int64_t i = begin; i < end; ++i) f(i, int64_t(0), i); return;
      case kScalarB: for (int64_t i = begin; i < end; ++i) f(i, i, int64_t(0)); return;
      case kSuffixA: for (int64_t i = begin; i < end; ++i) f(i, i % na, i); return;
      case kSuffixB: for (int64_t i = begin; i < end; ++i) f(i, i, i % nb); return;
      case kPrefixA:
      case kPrefixB:
        // A run of `inner` elements per row of the small operand: one division per row.
        for (int64_t i = begin; i < end;) {
          const int64_t row = i / inner, stop = std::min(end, (row + 1) * inner);
          if (kind == kPrefixA) for (; i < stop; ++i) f(i, row, i);
          else for (; i < stop; ++i) f(i, i, row);
        }
        return;
      case kGeneral: break;
    }
    // The odometer advances a row of the last dim at a time; inside a row both offsets move by
    // 0 or 1, and the common stride pairs get loops of their own (they vectorise).
    const int nd = out.ndim;
    int64_t idx[Shape::kMaxDims] = {};
    int64_t rem = begin, ia = 0, ib = 0;
    for (int d = nd - 1; d >= 0; --d) {
      idx[d] = rem % out.dims[d];
      rem /= out.dims[d];
      ia += idx[d] * stride_a[d];
      ib += idx[d] * stride_b[d];
    }
    const int64_t last = out.dims[nd - 1], sa = stride_a[nd - 1], sb = stride_b[nd - 1];
    for (int64_t i = begin; i < end;) {
      const int64_t run = std::min(end - i, last - idx[nd - 1]);
      if (sa == 1 && sb == 1) for (int64_t j = 0; j < run; ++j) f(i + j, ia + j, ib + j);
      else if (sa == 1 && sb == 0) for (int64_t j = 0; j < run; ++j) f(i + j, ia + j, ib);
      else if (sa == 0 && sb == 1) for (int64_t j = 0; j < run; ++j) f(i + j, ia, ib + j);
      else for (int64_t j = 0; j < run; ++j) f(i + j, ia + j * sa, ib + j * sb);
      i += run;
      ia += run * sa;
      ib += run * sb;
      idx[nd - 1] += run;
      if (idx[nd - 1] < last) break;  // only the last run of [begin, end) can stop inside a row
      ia -= sa * last;
      ib -= sb * last;
      idx[nd - 1] = 0;
      for (int d = nd - 2; d >= 0; --d) {
        ia += stride_a[d];
        ib += stride_b[d];
        if (++idx[d] < out.dims[d]) break;
        ia -= stride_a[d] * out.dims[d];
        ib -= stride_b[d] * out.dims[d];
        idx[d] = 0;
      }
    }
  }
};

}  // namespace pony

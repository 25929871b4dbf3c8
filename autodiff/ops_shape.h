// ops_shape.h: shape and indexing ops. All outputs are contiguous copies (row-major).
//
// Indices are given as Vars holding integral values (stored as real; exact below 2^24 in float).
// They carry no gradient. Out-of-range indices throw pony::Error naming the op and the index.
#pragma once
#include <initializer_list>
#include <span>

#include "autodiff/tape.h"

PONY_NS_BEGIN

Var reshape(Var a, const Shape& shape);  // one dim may be -1 (inferred)
Var reshape(Var a, std::initializer_list<int64_t> dims);
Var permute(Var a, std::initializer_list<int> order);  // out dim i = in dim order[i]
Var transpose(Var a, int d0, int d1);
Var concat(std::span<const Var> parts, int axis);
Var concat(std::initializer_list<Var> parts, int axis);
// Elements [start, end) with step along axis; negative start/end count from the back.
Var slice(Var a, int axis, int64_t start, int64_t end, int64_t step = 1);
// flip(a, axis): a reversed along axis (torch.flip with one dim).
Var flip(Var a, int axis);
// index_select(a, axis, idx [n]) -> a's shape with dim axis = n (torch.index_select).
Var index_select(Var a, int axis, Var idx);
// gather(a, axis, idx): out[i][j][k] = a[i][idx[i][j][k]][k] for axis 1 (torch.gather);
// idx has a's ndim, and its sizes may be smaller than a's on the non-gathered axes.
Var gather(Var a, int axis, Var idx);
// scatter_add(base, axis, idx, src): out = base; out[..idx..] += src (torch.scatter_add).
// Deterministic: contributions are added in src's row-major order.
Var scatter_add(Var base, int axis, Var idx, Var src);
// expand(a, shape): broadcast a to shape (size-1 dims stretch, leading dims added); gradient sums.
Var expand(Var a, const Shape& shape);
Var unsqueeze(Var a, int axis);
Var squeeze(Var a, int axis);

PONY_NS_END

// shape.h: Shape, up to 6 dimensions, row-major. A 0-dim shape is a scalar (numel 1).
#pragma once
#include <cstdint>
#include <initializer_list>
#include <span>
#include <string>

#include "autodiff/error.h"

namespace pony {

struct Shape {
  static constexpr int kMaxDims = 6;
  int32_t dims[kMaxDims] = {0, 0, 0, 0, 0, 0};
  int32_t ndim = 0;

  Shape() = default;
  Shape(std::initializer_list<int64_t> d) { assign(std::span<const int64_t>(d.begin(), d.size())); }
  explicit Shape(std::span<const int64_t> d) { assign(d); }

  void assign(std::span<const int64_t> d) {
    PONY_CHECK(d.size() <= kMaxDims, "Shape: ", d.size(), " dims, at most ", kMaxDims, " supported");
    ndim = static_cast<int32_t>(d.size());
    for (int i = 0; i < ndim; ++i) {
      PONY_CHECK(d[i] >= 0 && d[i] <= INT32_MAX, "Shape: dim ", i, " = ", d[i], " out of range");
      dims[i] = static_cast<int32_t>(d[i]);
    }
  }
  int64_t numel() const {
    int64_t n = 1;
    for (int i = 0; i < ndim; ++i) n *= dims[i];
    return n;
  }
  // Size of dim i; negative i counts from the back (-1 is the last dim).
  int64_t operator[](int i) const { return dims[axis(i)]; }
  int axis(int i) const {
    int a = i < 0 ? i + ndim : i;
    PONY_CHECK(a >= 0 && a < ndim, "Shape ", str(), ": axis ", i, " out of range");
    return a;
  }
  bool operator==(const Shape& o) const {
    if (ndim != o.ndim) return false;
    for (int i = 0; i < ndim; ++i)
      if (dims[i] != o.dims[i]) return false;
    return true;
  }
  bool operator!=(const Shape& o) const { return !(*this == o); }
  std::string str() const {
    std::string s = "[";
    for (int i = 0; i < ndim; ++i) s += (i ? ", " : "") + std::to_string(dims[i]);
    return s + "]";
  }
};

}  // namespace pony

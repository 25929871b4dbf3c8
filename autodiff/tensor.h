// tensor.h: Tensor, an owning, contiguous, row-major array of `real` with a Shape.
//
// Tensors hold parameters, gradients, data and results outside the tape. Inside a forward pass
// values live on the tape (see tape.h, Var); Tensor is what goes in and comes out.
#pragma once
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "autodiff/aligned_allocator.h"
#include "autodiff/scalar.h"
#include "autodiff/shape.h"

PONY_NS_BEGIN

class Rng;

class Tensor {
 public:
  Tensor() = default;
  explicit Tensor(const Shape& shape);  // zero-filled
  Tensor(const Shape& shape, std::span<const real> values);
  Tensor(const Shape& shape, std::initializer_list<real> values)
      : Tensor(shape, std::span<const real>(values.begin(), values.size())) {}

  static Tensor zeros(const Shape& shape) { return Tensor(shape); }
  static Tensor full(const Shape& shape, real value);
  static Tensor randn(const Shape& shape, Rng& rng, real stddev = 1);
  static Tensor uniform(const Shape& shape, Rng& rng, real lo, real hi);

  const Shape& shape() const { return shape_; }
  int64_t numel() const { return static_cast<int64_t>(data_.size()); }
  int ndim() const { return shape_.ndim; }
  real* data() { return data_.data(); }
  const real* data() const { return data_.data(); }
  std::span<real> values() { return data_; }
  std::span<const real> values() const { return data_; }
  real& operator[](int64_t i) { return data_[static_cast<size_t>(i)]; }
  real operator[](int64_t i) const { return data_[static_cast<size_t>(i)]; }
  real item() const;  // the value of a one-element tensor

  void fill(real v);
  // Same data, new shape with the same number of elements.
  Tensor reshaped(const Shape& shape) const;

 private:
  Shape shape_;
  std::vector<real, AlignedAllocator<real>> data_;
};

// Seeded generator (xoshiro256**): reproducible across platforms, state saved in checkpoints.
class Rng {
 public:
  explicit Rng(uint64_t seed = 0) { seed_with(seed); }
  void seed_with(uint64_t seed);
  uint64_t next_u64();
  double uniform();                 // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal();                  // standard normal (Box-Muller, no cached pair: state is s_ only)
  std::span<const uint64_t, 4> state() const { return std::span<const uint64_t, 4>(s_, 4); }
  void set_state(std::span<const uint64_t, 4> s) {
    for (int i = 0; i < 4; ++i) s_[i] = s[i];
  }

 private:
  uint64_t s_[4];
};

PONY_NS_END

// tensor.cpp: Tensor storage and the seeded Rng; see tensor.h.
#include "autodiff/tensor.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <new>

PONY_NS_BEGIN

Tensor::Tensor(const Shape& shape) : shape_(shape), data_(static_cast<size_t>(shape.numel()), real(0)) {}

Tensor::Tensor(const Shape& shape, std::span<const real> values) : shape_(shape) {
  PONY_CHECK(static_cast<int64_t>(values.size()) == shape.numel(), "Tensor: shape ", shape.str(), " needs ",
             shape.numel(), " values, got ", values.size());
  data_.assign(values.begin(), values.end());
}

Tensor Tensor::full(const Shape& shape, real value) {
  Tensor t(shape);
  t.fill(value);
  return t;
}

Tensor Tensor::randn(const Shape& shape, Rng& rng, real stddev) {
  Tensor t(shape);
  for (auto& v : t.data_) v = static_cast<real>(rng.normal()) * stddev;
  return t;
}

Tensor Tensor::uniform(const Shape& shape, Rng& rng, real lo, real hi) {
  Tensor t(shape);
  for (auto& v : t.data_) v = static_cast<real>(rng.uniform(lo, hi));
  return t;
}

real Tensor::item() const {
  PONY_CHECK(numel() == 1, "Tensor::item: shape ", shape_.str(), " has ", numel(), " elements, expected 1");
  return data_[0];
}

void Tensor::fill(real v) { std::fill(data_.begin(), data_.end(), v); }

Tensor Tensor::reshaped(const Shape& shape) const {
  PONY_CHECK(shape.numel() == numel(), "Tensor::reshaped: ", shape_.str(), " -> ", shape.str(),
             " changes the element count");
  Tensor t = *this;
  t.shape_ = shape;
  return t;
}

static inline uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

void Rng::seed_with(uint64_t seed) {
  // splitmix64 expands the seed into the four state words.
  uint64_t z = seed;
  for (auto& s : s_) {
    z += 0x9e3779b97f4a7c15ull;
    uint64_t x = z;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    s = x ^ (x >> 31);
  }
}

uint64_t Rng::next_u64() {
  const uint64_t result = rotl(s_[1] * 5, 7) * 9;
  const uint64_t t = s_[1] << 17;
  s_[2] ^= s_[0];
  s_[3] ^= s_[1];
  s_[1] ^= s_[2];
  s_[0] ^= s_[3];
  s_[2] ^= t;
  s_[3] = rotl(s_[3], 45);
  return result;
}

double Rng::uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }

double Rng::normal() {
  double u1 = uniform();
  double u2 = uniform();
  if (u1 < 1e-300) u1 = 1e-300;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

PONY_NS_END

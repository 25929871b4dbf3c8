// case_helpers.cpp: seeded random inputs for gradcheck cases, and the list of all autodiff cases.
#include "autodiff/cases/cases.h"

PONY_NS_BEGIN

static uint64_t seed_of(const std::string& name, int index) {
  return std::hash<std::string>{}(name) * 1000003ull + static_cast<uint64_t>(index);
}

Tensor case_randn(const std::string& name, int index, const Shape& shape, double stddev) {
  Rng rng(seed_of(name, index));
  return Tensor::randn(shape, rng, real(stddev));
}

Tensor case_uniform(const std::string& name, int index, const Shape& shape, double lo, double hi) {
  Rng rng(seed_of(name, index));
  return Tensor::uniform(shape, rng, real(lo), real(hi));
}

PONY_NS_END

// fuzz_checkpoint.cpp: fuzz target for the checkpoint reader (nn/checkpoint.h load_checkpoint,
// through a scratch file) into a small model with an Adam optimizer: the safetensors container,
// the metadata (format, iteration, RNG state, scalar, optim, optim.steps JSON) and the checks of
// every tensor against the model. A rejected file must leave the model, the optimizer and the
// generator as they were (load validates before changing anything). pony::Error is the only
// acceptable failure. Built plain (CTest driver) or with -DPONY_LIBFUZZER; see fuzz_common.h.
#include <algorithm>
#include <array>
#include <cstring>

#include "autodiff/error.h"
#include "fuzz_common.h"
#include "nn/checkpoint.h"

using pony::fuzz::violated;

namespace {

void build(pony::ParamStore& store) {
  pony::Rng rng(3);
  store.add("enc.fc.weight", pony::Shape{3, 2}, pony::init::normal(rng, pony::real(0.3)));
  store.add("enc.fc.bias", pony::Shape{3}, pony::init::constant(pony::real(0.5)));
  store.add("head.scale", pony::Shape{}, pony::init::constant(pony::real(1.5)));
  store.finalize();
}

std::vector<pony::real> values_of(const pony::ParamStore& store) {
  std::vector<pony::real> v;
  for (const pony::Param& p : store)
    for (pony::real x : p.values()) v.push_back(x);
  return v;
}

bool fuzz_one(const uint8_t* data, size_t size) {
  const auto path = pony::fuzz::write_scratch("step_00000010.safetensors", data, size);
  pony::ParamStore store;
  build(store);
  pony::Adam adam(store, {});
  pony::Rng rng(5);
  const std::vector<pony::real> before = values_of(store);
  const auto state_of = [](const pony::Rng& r) {
    std::array<uint64_t, 4> a;
    std::copy(r.state().begin(), r.state().end(), a.begin());
    return a;
  };
  const std::array<uint64_t, 4> rng_before = state_of(rng);
  try {
    pony::read_checkpoint_state(path.string());
  } catch (const pony::Error&) {
  }
  try {
    pony::load_checkpoint(path.string(), store, &adam, &rng);
    return true;
  } catch (const pony::Error&) {
    const std::vector<pony::real> after = values_of(store);
    if (std::memcmp(before.data(), after.data(), before.size() * sizeof(pony::real)) != 0 || state_of(rng) != rng_before)
      violated("fuzz_checkpoint", "a rejected checkpoint changed the model or the generator");
    return false;
  }
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

std::vector<pony::fuzz::Bytes> seeds() {
  std::vector<pony::fuzz::Bytes> out;
  pony::ParamStore store;
  build(store);
  pony::Adam adam(store, {});
  pony::Rng rng(11);
  for (pony::real& g : store.grads()) g = pony::real(0.25);
  adam.step();
  const auto path = pony::fuzz::scratch_path("seed.safetensors");
  pony::save_checkpoint(path.string(), store, &adam, 1234, rng, R"({"preset": "tiny", "note": "x"})");
  out.push_back(pony::fuzz::read_all(path.string()));
  adam.step();
  pony::save_checkpoint(path.string(), store, &adam, 0, rng, "{}");
  out.push_back(pony::fuzz::read_all(path.string()));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_checkpoint", ".safetensors", fuzz_one, seeds,
                                {"\"__metadata__\":", "\"optim.steps\":", "\"iteration\":", "\"rng_state\":",
                                 "\"scalar\":\"f64\"", "\"optim\":\"adamw\"", "\"F64\"", "\"F16\"", "optim.exp_avg.",
                                 "optim.exp_avg_sq.", "\"data_offsets\":", "ffffffffffffffff,", "{\\\"a\\\":1}"}});
}
#endif

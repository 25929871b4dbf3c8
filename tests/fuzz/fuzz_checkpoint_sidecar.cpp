// fuzz_checkpoint_sidecar.cpp: fuzz target for the checkpoint sidecar (core/train/checkpoints.h:
// step_<iter>.json beside step_<iter>.safetensors, through a scratch folder). For each input the
// sidecar is replaced and Checkpoints::verify, Checkpoints::list and resolve_checkpoint run on the
// one fixed checkpoint file. verify and resolve_checkpoint may only throw pony::Error; list() must
// not throw at all (a corrupt sidecar is skipped with a warning); an accepted sidecar must agree
// with the file's size and checksum. Built plain (CTest driver) or with -DPONY_LIBFUZZER; see
// fuzz_common.h.
#include <fstream>

#include "autodiff/error.h"
#include "core/train/checkpoints.h"
#include "fuzz_common.h"
#include "nn/params.h"

using pony::fuzz::violated;
namespace fs = std::filesystem;

namespace {

// The scratch checkpoint folder with one complete checkpoint (its sidecar is the first seed).
const fs::path& checkpoint_dir() {
  static const fs::path dir = [] {
    const fs::path d = pony::fuzz::scratch_path("checkpoints");
    fs::remove_all(d);
    pony::ParamStore store;
    store.add("w", pony::Shape{2, 3}, pony::init::constant(pony::real(0.5)));
    store.finalize();
    pony::Rng rng(1);
    pony::train::Checkpoints(d, 0).save(store, nullptr, 10, rng, "pretrain", 0, "{}");
    return d;
  }();
  return dir;
}

bool fuzz_one(const uint8_t* data, size_t size) {
  const fs::path file = checkpoint_dir() / "step_00000010.safetensors";
  {
    std::ofstream out(checkpoint_dir() / "step_00000010.json", std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  bool accepted = false;
  try {
    const pony::train::CheckpointInfo info = pony::train::Checkpoints::verify(file);
    if (info.bytes != fs::file_size(file) || info.checksum != pony::train::file_checksum(file))
      violated("fuzz_checkpoint_sidecar", "verify accepted a sidecar that disagrees with the file");
    accepted = true;
  } catch (const pony::Error&) {
  }
  const auto listed = pony::train::Checkpoints(checkpoint_dir(), 0, [](const std::string&) {}).list();
  if (listed.size() != (accepted ? 1u : 0u)) violated("fuzz_checkpoint_sidecar", "list() disagrees with verify()");
  try {
    pony::train::resolve_checkpoint(file);
  } catch (const pony::Error&) {
  }
  return accepted;
}

}  // namespace

PONY_FUZZ_LIBFUZZER_ENTRY(fuzz_one)

#ifndef PONY_LIBFUZZER
namespace {

std::vector<pony::fuzz::Bytes> seeds() {
  return {pony::fuzz::read_all((checkpoint_dir() / "step_00000010.json").string())};
}

}  // namespace

int main(int argc, char** argv) {
  return pony::fuzz::fuzz_main(argc, argv,
                               {"fuzz_checkpoint_sidecar", ".json", fuzz_one, seeds,
                                {"\"phase_begin\": \"x\"", "\"phase_begin\": 1.5", "\"bytes\": -1", "\"iter\": 1e3",
                                 "\"file\": \"../step_00000010.safetensors\"", "\"rng_state\": [1,2,3,4]", "null",
                                 "\"fnv1a64\": \"zz\"", "\"fnv1a64\": \"\"", "[", "{}"}});
}
#endif

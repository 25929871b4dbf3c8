// checkpoint.h: a training checkpoint in one safetensors file.
//
// Tensors: every parameter under its own name, and with an optimizer "optim.exp_avg.<name>" and
// "optim.exp_avg_sq.<name>". Metadata (strings): "format" = "ponymation.checkpoint",
// "format_version" = "1", "iteration" (decimal), "rng_state" (the four xoshiro words as 16-digit
// hex, comma-separated), "config" (the run's JSON text, stored verbatim), "scalar" ("f32" or
// "f64"), and with an optimizer "optim" ("adam" or "adamw") and "optim.steps" (a JSON object of
// per-parameter step counts). Values are stored in the build's own precision (F32 or F64), so a
// save/load round trip is bit-exact. Writing is atomic (temporary name, fsync, rename).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "autodiff/scalar.h"
#include "autodiff/tensor.h"
#include "nn/optim.h"
#include "nn/params.h"

PONY_NS_BEGIN

struct CheckpointState {
  int64_t iteration = 0;
  std::array<uint64_t, 4> rng_state{};
  std::string config;  // JSON text
};

// Errors: store not finalized, a parameter named "optim.*" (reserved), I/O failure (the previous
// file at `path` is then left as it was).
void save_checkpoint(const std::string& path, const ParamStore& store, const Adam* optim, int64_t iteration,
                     const Rng& rng, std::string_view config);

// Validates the whole file against `store` (and `optim` if given) before changing anything: every
// parameter present with the same shape, no unknown tensors, optimizer state for every parameter.
// All mismatches are reported together, by name. Then restores the values, the optimizer state and
// (if `rng` is given) the generator, and returns iteration, RNG state and config. An optimizer
// state in the file is ignored when `optim` is null.
// allow_missing_prefixes: parameters under one of these prefixes (ParamStore::name_has_prefix)
// that the file does not hold at all keep their current values (and optimizer state), so a
// stage-2 model with its freshly seeded "vae" can start from a stage-1 checkpoint. Anything else
// missing, and a wrong shape under a prefix, is still an error.
CheckpointState load_checkpoint(const std::string& path, ParamStore& store, Adam* optim = nullptr, Rng* rng = nullptr,
                                const std::vector<std::string>& allow_missing_prefixes = {});

// Only the metadata (iteration, RNG state, config), e.g. to read a run's config before building it.
CheckpointState read_checkpoint_state(const std::string& path);

PONY_NS_END

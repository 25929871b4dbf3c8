// tiny_checkpoint.h: a `tiny`-preset Ponymation model with random weights saved as a run's
// checkpoint (with or without the stage-2 VAE), for the inference tests and cli_sample.sh.
#pragma once
#include <filesystem>
#include <string>

#include "core/config/run_config.h"
#include "core/train/checkpoints.h"
#include "core/train/ponymation_step.h"
#include "nn/optim.h"

namespace pony::test {

// Writes RUN/checkpoints/step_<iter> (with Adam state, as training writes it) and its `last`
// pointer; returns the checkpoint file.
inline std::filesystem::path save_tiny_model(const std::filesystem::path& run, bool with_vae, uint64_t seed = 3,
                                             const std::string& preset = "tiny") {
  config::RunConfig cfg = config::preset_config(preset);
  cfg.train.seed = seed;
  train::PonymationModel model(cfg, false, with_vae);
  train::Checkpoints ck(run / "checkpoints", 2);
  const Adam adam(model.params(), AdamOptions{});
  return ck.save(model.params(), &adam, 40, Rng(seed), with_vae ? "stage2" : "stage1", 30, config::to_json(cfg))
      .file;
}

}  // namespace pony::test

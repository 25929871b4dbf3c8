// export_command.cpp: `pony export`: a trained run's newest (or a named) checkpoint as a model
// directory (core/train/checkpoints.h export_model): the parameters, iteration and config without
// the optimizer state, for shipping and for --model in every other command.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"
#include "core/train/checkpoints.h"
#include "core/train/predict_frames.h"
#include "nn/checkpoint.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony export --model RUN|CHECKPOINT --out DIR\n"
      "Writes DIR/model.safetensors (the model's parameters, iteration and config, without the\n"
      "optimizer state) and DIR/model.json (its size and checksum). DIR then works as --model for\n"
      "eval, sample and animate.\n\n"
      "  --model M   a run directory, its checkpoints/ folder, checkpoints/last, a checkpoint or a\n"
      "              model directory\n"
      "  --out DIR   the model directory (created; an existing model there is replaced)\n");
}

}  // namespace

int export_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  Args args(argv, {}, {"model", "out"}, "export");
  args.reject_positional();
  const auto model_path = args.get("model"), out = args.get("out");
  PONY_CHECK(model_path && out, "pony export: --model and --out are required (see --help)");
  // Loading builds the model from the checkpoint's config and validates every tensor.
  const train::LoadedModel m = train::load_model(*model_path);
  const CheckpointState state = read_checkpoint_state(m.checkpoint.string());
  const std::filesystem::path file = train::export_model(*out, m.model->params(), m.iter, state.config);
  std::printf("%s\n", file.string().c_str());
  std::fprintf(stderr, "pony export: %s (iteration %lld%s) -> %s (%.1f MB)\n", m.checkpoint.string().c_str(),
               static_cast<long long>(m.iter), m.model->has_vae() ? ", with the motion VAE" : "",
               file.string().c_str(), double(std::filesystem::file_size(file)) / 1e6);
  return 0;
}

}  // namespace pony::cli

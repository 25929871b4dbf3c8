// predict_frames.h: a trained model's per-frame reconstructions of a dataset split, as the
// prediction records of core/eval (posed mesh and bone midpoints in camera coordinates, the
// rendered mask when the model renders at the dataset's resolution, the predicted viewpoint's azimuth),
// and loading a model from a checkpoint.
#pragma once
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/eval/eval_types.h"
#include "core/train/ponymation_step.h"

namespace pony::train {

struct LoadedModel {
  std::unique_ptr<PonymationModel> model;
  int64_t iter = 0;
  std::filesystem::path checkpoint;
};

// `path`: a run directory, its checkpoints/ folder, `last`, a sidecar or a .safetensors file
// (resolve_checkpoint). The config is the one stored in the checkpoint; the model has the motion
// VAE (has_vae()) when the checkpoint holds "vae.*" parameters.
LoadedModel load_model(const std::filesystem::path& path);

// Every frame of root/split in order (single frames, no flip), `batch` frames per forward pass.
std::vector<eval::FramePrediction> predict_split(PonymationModel& model, int64_t iter,
                                                 const std::filesystem::path& root, const std::string& split,
                                                 int batch = 8);

}  // namespace pony::train

// metrics_json.h: every metric of `pony eval` over one evaluated split, and metrics.json.
//
// metrics.json: {"split", "mask_iou", "pck", "velocity_error", "kp3d_error", "azimuth_error_deg",
// "counts": {"frames", "train_frames", "mask_frames_rendered", "pck_pairs", "pck_keypoint_pairs",
// "pck_keypoint_types", "velocity_steps", "velocity_skipped", "velocity_min_displacement",
// "kp3d_frames", "azimuth_frames"},
// "pck_per_keypoint": {name: fraction or null},
// "per_sequence": {sequence: {"frames", "mask_iou", "azimuth_error_deg", "velocity_steps",
// "velocity_error", "velocity_magnitude_ratio" (mean |d^_t| / |d_t|)}} (means over its frames or
// used steps, to tell a few failed clips from a uniform shortfall), "definitions": {metric: one line}}.
// Velocity and 3D errors need training-split predictions for their map; without them they are
// null. A split with no moving consecutive frames makes velocity_error throw (no silent zero).
#pragma once
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/eval/angle_stats.h"
#include "core/eval/azimuth.h"
#include "core/eval/eval_types.h"
#include "core/eval/keypoint_transfer.h"
#include "core/eval/mask_iou.h"
#include "core/eval/motion_metrics.h"

namespace pony::eval {

struct EvalOptions {
  MaskIouOptions mask;
  PckOptions pck;
  VelocityOptions velocity;
  Kp3dOptions kp3d;
};

struct EvalReport {
  std::string split = "test";
  std::optional<MaskIouResult> mask;
  std::optional<PckResult> pck;
  std::optional<VelocityResult> velocity;
  std::optional<Kp3dResult> kp3d;
  std::optional<AzimuthResult> azimuth;
  std::optional<AngleStats> angles;  // the test predictions' bone angles per sequence (angle_stats.h)
  int frames = 0, train_frames = 0;
  std::vector<std::string> sequences;  // per evaluated frame, the truths' order (per_sequence)
};

// All metrics; predictions are aligned to the truths here (align_predictions), so any order
// works. Bad inputs throw pony::Error; only "no training predictions" leaves metrics null.
EvalReport evaluate(const std::vector<FramePrediction>& train_predictions, const std::vector<FrameTruth>& train_truths,
                    const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                    const EvalOptions& options = {}, const std::string& split = "test");

std::string metrics_to_json(const EvalReport& report);
// Atomic (data::write_text_atomic): a failed run leaves no partial metrics.json.
void write_metrics_json(const std::filesystem::path& path, const EvalReport& report);

}  // namespace pony::eval

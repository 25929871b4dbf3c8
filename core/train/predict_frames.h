// predict_frames.h: a trained model's per-frame reconstructions of a dataset split, as the
// prediction records of core/eval (posed mesh and bone midpoints in camera coordinates, the
// rendered mask when the model renders at the dataset's resolution, the predicted viewpoint's azimuth),
// loading a model from a checkpoint, and the articulation-headroom diagnostic (bone angles, and
// optionally the camera, fitted per frame, fit_bone_angles). Angles are [N,20,3] radians; raw angles the network's outputs
// before tanh(0.1 raw) times the per-bone scale (render/skeleton_angles.h).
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

struct PredictOptions {
  int batch = 8;  // frames per forward pass
  // Articulation headroom (a diagnostic, not the model's prediction): with fit_angle_steps > 0,
  // each frame's bone angles are fitted to its own mask, features and colours by that many Adam
  // steps on the training losses (the reconstruction terms, weighted as in config.loss), every
  // parameter of the model fixed. The raw angles start from the network's (or from 0 before
  // articulation is on) and pass through the same constraints (tanh(0.1 raw) times the per-bone
  // scale), so the fitted pose is one the network could output. The gap between the metrics
  // with and without fitting is what a better articulation network could gain with this shape.
  int fit_angle_steps = 0;
  double fit_angle_lr = 0.3;  // Adam's step in raw units (about 1.8 degrees at 60 degrees' scale)
  // With fit_camera_lr > 0, the same steps also fit a correction of each frame's camera
  // (correct_camera; Adam's step of this size in radians and scene units): the gap then bounds
  // what a better viewpoint and articulation could gain with this shape. It cannot leave the
  // hypothesis the pose head chose (a local fit), so a flipped view stays flipped.
  double fit_camera_lr = 0;
};

// The camera with a correction: w2c' = [R E(c_r) | t + c_t] for w2c = [R | t], E the XYZ Euler
// rotation of c_r = correction[:, 0:3] (about the object's origin, in its frame) and c_t =
// correction[:, 3:6] (camera frame). correction [N,6], w2c [N,4,4] -> [N,4,4]; zero is the identity.
Var correct_camera(Var w2c, Var correction);

// Raw angles [N,20,3] whose constraint map (constrain_bone_angles) gives `angles`: atanh(angle /
// scale) / 0.1, and 0 where a bone's axis is fixed (scale 0); clamped just inside the bounds.
Tensor raw_from_angles(const Tensor& angles, const AngleConstraints& constraints);

// PredictOptions::fit_angle_steps on one batch of frames: `steps` Adam steps of `lr` on raw angles
// [N,20,3] from raw_start. The model's parameters are frozen meanwhile and restored after.
// With camera_lr > 0 the camera corrections [N,6] (from 0) are fitted too, at that step.
struct AngleFit {
  Tensor raw;             // the fitted raw angles
  Tensor camera;          // the fitted camera corrections [N,6] (correct_camera); empty without
  double first_loss = 0;  // the weighted reconstruction loss at raw_start
  double last_loss = 0;   // and after the last step
};
AngleFit fit_bone_angles(PonymationModel& model, int64_t iter, const FrameBatch& frames, const Tensor& raw_start,
                         int steps, double lr, double camera_lr = 0);

// Every frame of root/split in order (single frames, no flip).
std::vector<eval::FramePrediction> predict_split(PonymationModel& model, int64_t iter,
                                                 const std::filesystem::path& root, const std::string& split,
                                                 const PredictOptions& options = {});

}  // namespace pony::train

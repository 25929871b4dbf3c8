// motion_eval.h: `pony eval --motion`: the motion chamfer distance and motion strength of a
// model's motion VAE (REFERENCE.md section 11), with three baselines, from a dataset split with
// ground truth. Needs the assembled model (core/train), so it is its own library, pony_eval_motion.
//
// Windows: every test sequence is cut into non-overlapping windows of T frames from its first
// frame (T = options.frames, or the shortest sequence's length capped at the reference's 10).
// Each window is reconstructed as one T-frame clip (the model's native clip mode: the deformation
// averaged over the clip, the skeleton estimated on its instance mesh), which gives per frame the
// predicted w2c (the "viewpoints estimated on the test clips"), the stage-1 angles, the rest
// skeleton of the reconstructed instance, and the ground-truth keypoints_2d.
//
// MCD. Generated sequence i (i = 0..samples-1) uses window i mod W: its T angle frames are posed
// on that window's reconstructed instance skeleton (as the reference's generate() poses samples on
// one frame's reconstructed instance, section 12), the posed bone midpoints (the joints of
// predict_split) are moved into camera space by the window's per-frame predicted w2c and
// projected with the model's camera; the joints-to-keypoints map of the velocity metric (the
// same fit on the training split) gives 17 keypoints per frame. The reference set is the
// windows' ground-truth keypoints_2d (all 17, visible or not, as the map is fitted). Units: every
// coordinate is in pixels of a 256-pixel crop (crop pixels times 256 / image size), so MCD is in
// px^2 (motion_chamfer.h: mean squared keypoint distance).
// Generators: "vae" = sample() (z = 1.5 N(0, I)); "static" = all angles zero (the rest pose of
// the instance) for the whole sequence; "random" = angles uniform within the angle constraints,
// independently per frame (uniform in (-1, 1) times angle_constraint_scale); "recon" = each
// window's own stage-1 angles (one sequence per window).
//
// Motion strength (motion_strength.h). The first strength_samples sequences of each generator
// (recon: the first strength_samples windows) are posed on the model's mean shape (the base mesh
// without instance deformation, skeleton estimated on it), seen by the window's first predicted
// camera held fixed for all frames (the reference's generate() repeats one frame's camera), and
// rendered textured by render_vis with the texture conditioned on that first frame, at
// render_size x render_size (256) whatever the model's image size: the RenderConfig's
// image_size is overridden and the perspective (a field of view) does not depend on it.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/eval/angle_stats.h"
#include "core/eval/eval_types.h"
#include "core/eval/keypoint_regressor.h"
#include "core/eval/motion_chamfer.h"
#include "core/eval/motion_strength.h"
#include "core/model/posing.h"
#include "core/train/ponymation_step.h"

namespace pony::eval {

constexpr double kMotionCropPixels = 256;

struct MotionEvalOptions {
  int samples = 100;           // generated sequences per generator (vae, static, random)
  int frames = 0;              // T; 0 = the shortest evaluated sequence, at most 10
  uint64_t seed = 0;
  int strength_samples = 16;   // rendered sequences per generator (at most samples / windows)
  int render_size = 256;
  double ridge = 1e-6;
  MotionStrengthOptions strength;
};

struct MotionWindow {
  std::string sequence;
  int first_frame = 0;    // index of the window's first frame in its sequence
  Tensor w2c;             // [T,4,4] predicted per frame
  Tensor feat_out;        // [T,F]
  Tensor recon_angles;    // [T,20,3] stage-1 angles (zeros while articulation is off)
  PosingState posing;     // skeleton of the reconstructed instance, B = 1
  KeypointSequence truth; // T x [17,2], 256-pixel crop
};

struct MotionSets {
  std::vector<KeypointSequence> truth, vae, static_pose, random, recon;
};

struct MotionEvalResult {
  ChamferResult mcd, mcd_static, mcd_random, mcd_recon;
  MotionStrengthResult strength, strength_static, strength_random, strength_recon;
  AngleStats recon_angles;  // how much the stage-1 reconstructions' bones move, per group
  int frames = 0, windows = 0, samples = 0, train_frames = 0, render_size = 0;
  MotionSets sets;
};

// The velocity metric's map, fitted in 256-pixel crop coordinates. Throws pony::Error as
// fit_keypoint_regressor, or when predictions and truths do not match (align_predictions).
KeypointRegressor fit_motion_map(const std::vector<FramePrediction>& train_predictions,
                                 const std::vector<FrameTruth>& train_truths, double ridge = 1e-6);

// The windows of root/split (see the header comment); frames = 0 picks T. Throws pony::Error
// naming the sequence when a frame lacks ground truth, or when no sequence has T frames.
std::vector<MotionWindow> motion_windows(train::PonymationModel& model, int64_t iter,
                                         const std::filesystem::path& root, const std::string& split,
                                         int frames = 0);

// Angles [T,20,3] posed on the window's skeleton, projected by its cameras, mapped: T x [17,2].
KeypointSequence window_keypoints(const MotionWindow& window, const Tensor& angles, const KeypointRegressor& map,
                                  const Perspective& perspective, int image_size);

// The model's mean shape (the base mesh at iter's grid, no instance deformation) with its
// skeleton and skinning weights, for T frames (B = 1). Throws pony::Error when the mesh is empty.
struct MeanShape {
  Tensor vertices;             // [V,3]
  std::vector<int32_t> faces;  // [F,3]
  PosingState posing;
};
MeanShape mean_shape(const train::PonymationModel& model, int64_t iter, int T);

// The mean shape posed by angles [T,20,3], seen by the window's first predicted camera for every
// frame, textured as that frame, rendered at size x size: T RGB frames (CV_8UC3).
std::vector<cv::Mat> render_motion(const train::PonymationModel& model, const MeanShape& mean, const Tensor& angles,
                                   const MotionWindow& window, int size);

Tensor static_angles(int T);                                                    // [T,20,3] zeros
Tensor random_angles(int T, const AngleConstraints& constraints, Rng& rng);     // [T,20,3]

// The whole evaluation. Throws pony::Error when the model has no VAE (naming `checkpoint`).
MotionEvalResult evaluate_motion(train::PonymationModel& model, int64_t iter, const std::filesystem::path& root,
                                 const std::string& split, const std::vector<FramePrediction>& train_predictions,
                                 const std::vector<FrameTruth>& train_truths, const MotionEvalOptions& options = {},
                                 const std::string& checkpoint = "");

// metrics_json with the motion keys added: mcd, mcd_static, mcd_random, mcd_recon,
// motion_strength{,_static,_random,_recon}, "motion_counts" and one-line "definitions".
std::string add_motion_metrics(const std::string& metrics_json, const MotionEvalResult& result,
                               const MotionEvalOptions& options);

}  // namespace pony::eval

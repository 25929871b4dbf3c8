// motion_metrics.h: the metrics that need the joints-to-keypoints map (keypoint_regressor.h),
// fitted on the training split's predictions and applied to the evaluated split.
//
// Velocity error (REFERENCE.md section 11): the map is fitted from the predicted joints
// projected with the predicted camera (crop pixels) to keypoints_2d (all 17, visible or not:
// the synthetic truth projects every keypoint). Along each sequence, for consecutive frames
// t-1, t (the truths' order, which is frame order), d_t = the 34-vector of ground-truth
// keypoint displacements and d^_t the mapped prediction's; the error is the mean over steps of
// |d^_t - d_t| / |d_t|. Steps where the animal barely moves are skipped: |d_t| / sqrt(17) (the
// RMS keypoint displacement) below min_displacement times the image size (default 0.01, i.e.
// 2.56 px at 256 px), since the ratio is meaningless there.
//
// 3D keypoint error: the map goes from joints_cam to keypoints_3d. The ground-truth points are
// world coordinates and the prediction's are its camera's, so the fit alternates (rounds times)
// between aligning each training frame's mapped joints onto its keypoints by a similarity
// (Umeyama) and refitting the map on the aligned joints, starting from the ground truth in its
// own camera's coordinates (w2c). The map commutes with similarities, so this minimises the
// aligned error. On the evaluated split each frame's mapped joints are similarity-aligned to
// keypoints_3d and the error is the mean keypoint distance over the 17 keypoints, in body
// lengths: the median over the sequence's frames of |nose - root_of_tail| in keypoints_3d.
// The metric is the mean over frames.
#pragma once
#include <vector>

#include "core/eval/eval_types.h"
#include "core/eval/keypoint_regressor.h"

namespace pony::eval {

struct VelocityOptions {
  double min_displacement = 0.01;  // RMS keypoint displacement below this fraction of the image is skipped
  double ridge = 1e-6;
};

struct VelocityResult {
  double error = 0;
  int steps = 0;          // consecutive pairs used
  int skipped = 0;        // consecutive pairs below min_displacement
  int frames = 0;         // evaluated frames
  int train_frames = 0;   // frames the map was fitted on
  double min_displacement = 0;  // the threshold used (fraction of the image size)
  // Per used step: its error, |d^_t| / |d_t| (below 1: the prediction moves less than the
  // animal; far above: it jitters), and the index (in the truths' order) of its second frame.
  std::vector<double> step_errors, step_magnitude_ratios;
  std::vector<int> step_frames;
  KeypointRegressor map;
};

// Every prediction needs joints_cam with the same J. Throws pony::Error naming what is wrong,
// or when no step is left to average.
VelocityResult velocity_error(const std::vector<FramePrediction>& train_predictions,
                              const std::vector<FrameTruth>& train_truths,
                              const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                              const VelocityOptions& options = {});

struct Kp3dOptions {
  int rounds = 3;
  double ridge = 1e-6;
};

struct Kp3dResult {
  double error = 0;  // body lengths
  int frames = 0;
  int train_frames = 0;
  KeypointRegressor map;
};

Kp3dResult keypoint_3d_error(const std::vector<FramePrediction>& train_predictions,
                             const std::vector<FrameTruth>& train_truths,
                             const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                             const Kp3dOptions& options = {});

// Helpers (exposed for tests): joints [J,2] in crop pixels of the prediction's camera; the
// ground truth's keypoints_2d [17,2], keypoints_3d [17,3] in world and in its camera.
Eigen::MatrixXd projected_joints(const FramePrediction& p);
Eigen::MatrixXd joints_matrix(const FramePrediction& p);
Eigen::MatrixXd keypoints_2d_matrix(const data::GroundTruth& gt);
Eigen::MatrixXd keypoints_3d_world(const data::GroundTruth& gt);
Eigen::MatrixXd keypoints_3d_camera(const data::GroundTruth& gt);

}  // namespace pony::eval

// azimuth.h: the viewpoint (azimuth) error: the camera's yaw around the animal, predicted versus
// ground truth, in degrees.
//
// Convention (the canonical frame of DATA.md: x lateral, y up, z toward the head): azimuth =
// atan2(c.x, c.z) in degrees of the camera centre c seen from the animal, so 0 = the camera in
// front of the head, 90 = the camera on the animal's +x side, +-180 = behind the tail. The
// model's value: azimuth_from_object_pose of its canonical-to-camera rotation and translation.
//
// Ground truth from _gt.json: the root bone (the first bone with parent -1) carries the body's
// axes, fixed per sequence in the bone's own frame (a rig may give its root any rest rotation):
// up = the normalised mean over the sequence's frames of R_root^T y (world up), forward = the
// mean of R_root^T (neck - root_of_tail) (keypoints_3d, the torso axis) made orthogonal to up.
// Per frame: f = R_root forward, u = R_root up, l = u x f (the canonical frame's x, y, z), c =
// camera centre (from w2c) - the midpoint of neck and root_of_tail, azimuth = atan2(c . l, c . f).
// Like the model's canonical frame, these axes tilt with the body. The error is the absolute
// difference wrapped into [0, 180], averaged over frames.
#pragma once
#include <vector>

#include <Eigen/Core>

#include "core/data/dataset_format.h"
#include "core/eval/eval_types.h"

namespace pony::eval {

// R [3,3], t [3]: x_cam = R x_canonical + t.
double azimuth_from_object_pose(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation);

// |a - b| wrapped into [0, 180].
double azimuth_difference_deg(double a_deg, double b_deg);

// The body's axes in the root bone's frame (unit, orthogonal), from a sequence's frames.
struct BodyAxes {
  Eigen::Vector3d forward = Eigen::Vector3d::UnitZ(), up = Eigen::Vector3d::UnitY();
};
// Throws pony::Error naming the frame when it has no root bone or fewer than 17 keypoints_3d, or
// when the axes are degenerate (torso vertical).
BodyAxes root_body_axes(const std::vector<const data::GroundTruth*>& frames);

// The ground-truth azimuth of one frame (see above).
double ground_truth_azimuth_deg(const data::GroundTruth& gt, const BodyAxes& axes);

struct AzimuthResult {
  double error_deg = 0;
  std::vector<double> truth_deg;        // per frame, the truths' order
  std::vector<double> error_per_frame;  // |predicted - truth| wrapped to [0, 180], same order
  int frames = 0;
};

// predictions[i] must be truths[i]'s frame (check_aligned).
AzimuthResult azimuth_error(const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths);

}  // namespace pony::eval

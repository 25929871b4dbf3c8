// azimuth.cpp: predicted and ground-truth azimuths and their error (azimuth.h).
#include "core/eval/azimuth.h"

#include <cmath>
#include <map>

#include <Eigen/Geometry>

#include "autodiff/error.h"

namespace pony::eval {

namespace {

constexpr int kNeck = 3, kRootOfTail = 4;
constexpr double kDeg = 180.0 / M_PI;

const data::GroundTruthBone& root_bone(const data::GroundTruth& gt) {
  for (const auto& b : gt.bones)
    if (b.parent < 0) return b;
  throw_error("azimuth: ground truth of frame ", gt.frame, " (", gt.asset, ") has no root bone (parent -1) among its ",
              gt.bones.size(), " bones");
}

Eigen::Matrix4d mat(const std::array<double, 16>& m) {
  Eigen::Matrix4d out;
  for (int i = 0; i < 16; ++i) out(i / 4, i % 4) = m[size_t(i)];
  return out;
}

}  // namespace

double azimuth_from_object_pose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  const Eigen::Vector3d c = -R.transpose() * t;
  PONY_CHECK(std::hypot(c.x(), c.z()) > 0, "azimuth_from_object_pose: the camera is straight above or below the object");
  return std::atan2(c.x(), c.z()) * kDeg;
}

double azimuth_difference_deg(double a, double b) {
  double d = std::fmod(std::fabs(a - b), 360.0);
  return d > 180 ? 360 - d : d;
}

BodyAxes root_body_axes(const std::vector<const data::GroundTruth*>& frames) {
  PONY_CHECK(!frames.empty(), "root_body_axes: no frames");
  Eigen::Vector3d forward = Eigen::Vector3d::Zero(), up = Eigen::Vector3d::Zero();
  for (const data::GroundTruth* gt : frames) {
    PONY_CHECK(gt->keypoints_3d.size() == size_t(data::kNumKeypoints), "root_body_axes: frame ", gt->frame, " (",
               gt->asset, ") holds ", gt->keypoints_3d.size(), " keypoints_3d, expected ", data::kNumKeypoints);
    const Eigen::Matrix3d R = mat(root_bone(*gt).world).topLeftCorner<3, 3>();
    const auto& a = gt->keypoints_3d[kNeck];
    const auto& b = gt->keypoints_3d[kRootOfTail];
    const Eigen::Vector3d torso(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    PONY_CHECK(torso.norm() > 0, "root_body_axes: frame ", gt->frame, " has its neck at its root_of_tail");
    forward += R.transpose() * torso.normalized();
    up += R.transpose() * Eigen::Vector3d::UnitY();
  }
  PONY_CHECK(up.norm() > 1e-6 * double(frames.size()), "root_body_axes: the world's up averages to zero in the root bone's frame");
  BodyAxes axes;
  axes.up = up.normalized();
  forward -= forward.dot(axes.up) * axes.up;
  PONY_CHECK(forward.norm() > 1e-6 * double(frames.size()), "root_body_axes: the torso axis is vertical or averages to zero");
  axes.forward = forward.normalized();
  return axes;
}

double ground_truth_azimuth_deg(const data::GroundTruth& gt, const BodyAxes& axes) {
  PONY_CHECK(gt.keypoints_3d.size() == size_t(data::kNumKeypoints), "ground_truth_azimuth_deg: frame ", gt.frame,
             " holds ", gt.keypoints_3d.size(), " keypoints_3d, expected ", data::kNumKeypoints);
  const Eigen::Matrix3d R = mat(root_bone(gt).world).topLeftCorner<3, 3>();
  const Eigen::Matrix4d w2c = mat(gt.w2c);
  const Eigen::Vector3d f = R * axes.forward, u = R * axes.up, l = u.cross(f);
  const auto& a = gt.keypoints_3d[kNeck];
  const auto& b = gt.keypoints_3d[kRootOfTail];
  const Eigen::Vector3d origin(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]));
  const Eigen::Vector3d centre = -w2c.topLeftCorner<3, 3>().transpose() * w2c.topRightCorner<3, 1>();
  const Eigen::Vector3d c = centre - origin;
  PONY_CHECK(std::hypot(c.dot(l), c.dot(f)) > 0, "ground_truth_azimuth_deg: frame ", gt.frame,
             ": the camera is straight above or below the animal");
  return std::atan2(c.dot(l), c.dot(f)) * kDeg;
}

AzimuthResult azimuth_error(const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths) {
  check_aligned(predictions, truths, "azimuth_error");
  PONY_CHECK(!truths.empty(), "azimuth_error: no frames");
  std::map<std::string, std::vector<const data::GroundTruth*>> by_sequence;
  for (const FrameTruth& t : truths) by_sequence[t.sequence].push_back(&t.gt);
  std::map<std::string, BodyAxes> axes;
  for (const auto& [seq, frames] : by_sequence) axes[seq] = root_body_axes(frames);
  AzimuthResult r;
  double sum = 0;
  for (size_t i = 0; i < truths.size(); ++i) {
    PONY_CHECK(std::isfinite(predictions[i].azimuth_deg), "azimuth_error: prediction ",
               frame_key(predictions[i].sequence, predictions[i].frame), " has a non-finite azimuth_deg");
    const double gt = ground_truth_azimuth_deg(truths[i].gt, axes[truths[i].sequence]);
    r.truth_deg.push_back(gt);
    r.error_per_frame.push_back(azimuth_difference_deg(predictions[i].azimuth_deg, gt));
    sum += r.error_per_frame.back();
  }
  r.frames = int(truths.size());
  r.error_deg = sum / r.frames;
  return r;
}

}  // namespace pony::eval

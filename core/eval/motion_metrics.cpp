// motion_metrics.cpp: velocity error and 3D keypoint error (motion_metrics.h).
#include "core/eval/motion_metrics.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/Geometry>

#include "autodiff/error.h"
#include "core/eval/mesh_camera.h"

namespace pony::eval {

namespace {

constexpr int kNose = 2, kRootOfTail = 4;

void check_joint_counts(const std::vector<FramePrediction>& a, const std::vector<FramePrediction>& b, const char* what) {
  size_t J = 0;
  for (const auto* set : {&a, &b})
    for (const FramePrediction& p : *set) {
      PONY_CHECK(!p.joints_cam.empty() && p.joints_cam.size() % 3 == 0, what, ": prediction ",
                 frame_key(p.sequence, p.frame), ": joints_cam holds ", p.joints_cam.size(),
                 " values, expected a non-empty multiple of 3 ([J,3])");
      if (J == 0) J = p.joints_cam.size();
      PONY_CHECK(p.joints_cam.size() == J, what, ": prediction ", frame_key(p.sequence, p.frame), " has ",
                 p.joints_cam.size() / 3, " joints but others have ", J / 3);
    }
}

}  // namespace

Eigen::MatrixXd joints_matrix(const FramePrediction& p) {
  const Eigen::Index J = Eigen::Index(p.joints_cam.size() / 3);
  Eigen::MatrixXd out(J, 3);
  for (Eigen::Index j = 0; j < J; ++j)
    for (int d = 0; d < 3; ++d) out(j, d) = p.joints_cam[size_t(3 * j + d)];
  PONY_CHECK(out.allFinite(), "prediction ", frame_key(p.sequence, p.frame), ": joints_cam holds a non-finite value");
  return out;
}

Eigen::MatrixXd projected_joints(const FramePrediction& p) {
  const Eigen::MatrixXd j3 = joints_matrix(p);
  Eigen::MatrixXd out(j3.rows(), 2);
  const std::string what = "prediction " + frame_key(p.sequence, p.frame) + " joints_cam";
  for (Eigen::Index j = 0; j < j3.rows(); ++j) {
    const double q[3] = {j3(j, 0), j3(j, 1), j3(j, 2)};
    const auto uv = project_camera_point(q, p.fov_y_deg, p.image_size, what.c_str());
    out(j, 0) = uv[0];
    out(j, 1) = uv[1];
  }
  return out;
}

Eigen::MatrixXd keypoints_2d_matrix(const data::GroundTruth& gt) {
  Eigen::MatrixXd out(Eigen::Index(gt.keypoints_2d.size()), 2);
  for (size_t k = 0; k < gt.keypoints_2d.size(); ++k) {
    out(Eigen::Index(k), 0) = gt.keypoints_2d[k][0];
    out(Eigen::Index(k), 1) = gt.keypoints_2d[k][1];
  }
  return out;
}

Eigen::MatrixXd keypoints_3d_world(const data::GroundTruth& gt) {
  Eigen::MatrixXd out(Eigen::Index(gt.keypoints_3d.size()), 3);
  for (size_t k = 0; k < gt.keypoints_3d.size(); ++k)
    for (int d = 0; d < 3; ++d) out(Eigen::Index(k), d) = gt.keypoints_3d[k][size_t(d)];
  return out;
}

Eigen::MatrixXd keypoints_3d_camera(const data::GroundTruth& gt) {
  Eigen::Matrix4d w2c;
  for (int i = 0; i < 16; ++i) w2c(i / 4, i % 4) = gt.w2c[size_t(i)];
  const Eigen::MatrixXd w = keypoints_3d_world(gt);
  return ((w2c.topLeftCorner<3, 3>() * w.transpose()).colwise() + w2c.topRightCorner<3, 1>()).transpose();
}

VelocityResult velocity_error(const std::vector<FramePrediction>& train_predictions,
                              const std::vector<FrameTruth>& train_truths,
                              const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                              const VelocityOptions& options) {
  const char* what = "velocity_error";
  check_aligned(train_predictions, train_truths, "velocity_error (training split)");
  check_aligned(predictions, truths, "velocity_error");
  PONY_CHECK(!train_truths.empty(), what, ": no training frames to fit the joints-to-keypoints map");
  PONY_CHECK(options.min_displacement >= 0, what, ": min_displacement ", options.min_displacement, " must be >= 0");
  check_joint_counts(train_predictions, predictions, what);
  for (const auto* set : {&train_predictions, &predictions})
    for (size_t i = 0; i < set->size(); ++i) {
      const FramePrediction& p = (*set)[i];
      const FrameTruth& t = (set == &predictions ? truths : train_truths)[i];
      PONY_CHECK(p.image_size == t.gt.image_size, what, ": prediction ", frame_key(p.sequence, p.frame),
                 " has image_size ", p.image_size, " but its ground truth ", t.gt.image_size);
    }

  std::vector<Eigen::MatrixXd> X, Y;
  for (size_t i = 0; i < train_truths.size(); ++i) {
    X.push_back(projected_joints(train_predictions[i]));
    Y.push_back(keypoints_2d_matrix(train_truths[i].gt));
  }
  VelocityResult r;
  r.map = fit_keypoint_regressor(X, Y, options.ridge, "velocity_error: fitting the 2D map on the training split");
  r.train_frames = int(train_truths.size());
  r.frames = int(truths.size());
  r.min_displacement = options.min_displacement;

  double sum = 0;
  Eigen::MatrixXd prev_hat, prev_gt;
  for (size_t i = 0; i < truths.size(); ++i) {
    const Eigen::MatrixXd hat = r.map.apply(projected_joints(predictions[i]));
    const Eigen::MatrixXd gt = keypoints_2d_matrix(truths[i].gt);
    if (i > 0 && truths[i].sequence == truths[i - 1].sequence) {
      PONY_CHECK(truths[i].frame > truths[i - 1].frame, what, ": frames of sequence ", truths[i].sequence,
                 " are not in increasing order (", truths[i - 1].frame, " then ", truths[i].frame, ")");
      const Eigen::MatrixXd d = gt - prev_gt, d_hat = hat - prev_hat;
      const double norm = d.norm();
      if (norm / std::sqrt(double(d.rows())) < options.min_displacement * truths[i].gt.image_size) {
        ++r.skipped;
      } else {
        r.step_errors.push_back((d_hat - d).norm() / norm);
        r.step_magnitude_ratios.push_back(d_hat.norm() / norm);
        r.step_frames.push_back(int(i));
        sum += r.step_errors.back();
        ++r.steps;
      }
    }
    prev_hat = hat;
    prev_gt = gt;
  }
  PONY_CHECK(r.steps > 0, what, ": no consecutive frames with motion to measure (", r.skipped,
             " steps below min_displacement ", options.min_displacement, " of the image)");
  r.error = sum / r.steps;
  return r;
}

Kp3dResult keypoint_3d_error(const std::vector<FramePrediction>& train_predictions,
                             const std::vector<FrameTruth>& train_truths,
                             const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                             const Kp3dOptions& options) {
  const char* what = "keypoint_3d_error";
  check_aligned(train_predictions, train_truths, "keypoint_3d_error (training split)");
  check_aligned(predictions, truths, what);
  PONY_CHECK(!train_truths.empty(), what, ": no training frames to fit the joints-to-keypoints map");
  PONY_CHECK(!truths.empty(), what, ": no frames to evaluate");
  PONY_CHECK(options.rounds >= 0, what, ": rounds ", options.rounds, " must be >= 0");
  check_joint_counts(train_predictions, predictions, what);

  std::vector<Eigen::MatrixXd> X, Y;
  for (size_t i = 0; i < train_truths.size(); ++i) {
    X.push_back(joints_matrix(train_predictions[i]));
    Y.push_back(keypoints_3d_camera(train_truths[i].gt));
  }
  Kp3dResult r;
  const char* fit_what = "keypoint_3d_error: fitting the 3D map on the training split";
  r.map = fit_keypoint_regressor(X, Y, options.ridge, fit_what);
  for (int round = 0; round < options.rounds; ++round) {
    // Moving each frame's joints by the similarity that aligns its mapped joints moves the mapped
    // joints the same way (the map commutes with similarities).
    std::vector<Eigen::MatrixXd> aligned(X.size());
    for (size_t i = 0; i < X.size(); ++i) {
      const Eigen::MatrixXd mapped = r.map.apply(X[i]);
      const Eigen::Matrix4d T = Eigen::umeyama(mapped.transpose(), Y[i].transpose(), true);
      aligned[i] = ((T.topLeftCorner<3, 3>() * X[i].transpose()).colwise() + T.topRightCorner<3, 1>()).transpose();
    }
    X = std::move(aligned);
    r.map = fit_keypoint_regressor(X, Y, options.ridge, fit_what);
  }
  r.train_frames = int(train_truths.size());

  std::map<std::string, std::vector<double>> lengths;
  for (const FrameTruth& t : truths) {
    const auto& a = t.gt.keypoints_3d[kNose];
    const auto& b = t.gt.keypoints_3d[kRootOfTail];
    lengths[t.sequence].push_back(std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]));
  }
  std::map<std::string, double> body;
  for (auto& [seq, v] : lengths) {
    std::sort(v.begin(), v.end());
    const double median = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
    PONY_CHECK(median > 0, what, ": sequence ", seq, " has zero body length (nose at root_of_tail)");
    body[seq] = median;
  }
  double sum = 0;
  for (size_t i = 0; i < truths.size(); ++i) {
    const Eigen::MatrixXd gt = keypoints_3d_world(truths[i].gt);
    const Eigen::MatrixXd aligned = similarity_align(r.map.apply(joints_matrix(predictions[i])), gt);
    sum += (aligned - gt).rowwise().norm().mean() / body[truths[i].sequence];
  }
  r.frames = int(truths.size());
  r.error = sum / r.frames;
  return r;
}

}  // namespace pony::eval

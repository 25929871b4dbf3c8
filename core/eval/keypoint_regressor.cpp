// keypoint_regressor.cpp: constrained least-squares fit of the joints-to-keypoints map, and
// Umeyama similarity alignment (keypoint_regressor.h).
#include "core/eval/keypoint_regressor.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include "autodiff/error.h"

namespace pony::eval {

Eigen::MatrixXd KeypointRegressor::apply(const Eigen::MatrixXd& joints) const {
  PONY_CHECK(joints.rows() == weights.cols(), "KeypointRegressor::apply: ", joints.rows(),
             " joints but the map was fitted on ", weights.cols());
  return weights * joints;
}

KeypointRegressor fit_keypoint_regressor(const std::vector<Eigen::MatrixXd>& joints,
                                         const std::vector<Eigen::MatrixXd>& keypoints, double ridge,
                                         const char* what) {
  PONY_CHECK(!joints.empty(), what, ": no samples to fit the joints-to-keypoints map");
  PONY_CHECK(joints.size() == keypoints.size(), what, ": ", joints.size(), " joint sets but ", keypoints.size(),
             " keypoint sets");
  const Eigen::Index J = joints[0].rows(), D = joints[0].cols(), K = keypoints[0].rows();
  PONY_CHECK(J > 0 && D > 0 && K > 0, what, ": empty joints or keypoints");
  // Normal equations accumulated sample by sample: M = A^T A, R = A^T B over rows (sample, axis).
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(J, J), R = Eigen::MatrixXd::Zero(J, K);
  for (size_t s = 0; s < joints.size(); ++s) {
    PONY_CHECK(joints[s].rows() == J && joints[s].cols() == D, what, ": sample ", s, " has joints ", joints[s].rows(),
               "x", joints[s].cols(), ", expected ", J, "x", D);
    PONY_CHECK(keypoints[s].rows() == K && keypoints[s].cols() == D, what, ": sample ", s, " has keypoints ",
               keypoints[s].rows(), "x", keypoints[s].cols(), ", expected ", K, "x", D);
    PONY_CHECK(joints[s].allFinite() && keypoints[s].allFinite(), what, ": sample ", s, " holds a non-finite value");
    M.noalias() += joints[s] * joints[s].transpose();
    R.noalias() += joints[s] * keypoints[s].transpose();
  }
  PONY_CHECK(ridge >= 0, what, ": ridge ", ridge, " must be >= 0");
  const double lambda = ridge * std::max(M.trace() / double(J), 1e-12);
  // KKT system of min |A w - b|^2 + lambda |w|^2 subject to 1^T w = 1, all K right-hand sides at once.
  Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(J + 1, J + 1);
  kkt.topLeftCorner(J, J) = M + lambda * Eigen::MatrixXd::Identity(J, J);
  kkt.block(0, J, J, 1).setOnes();
  kkt.block(J, 0, 1, J).setOnes();
  Eigen::MatrixXd rhs(J + 1, K);
  rhs.topRows(J) = R;
  rhs.row(J).setOnes();
  const Eigen::MatrixXd sol = kkt.fullPivLu().solve(rhs);
  PONY_CHECK(sol.allFinite(), what, ": the least-squares system is singular");
  KeypointRegressor out;
  out.weights = sol.topRows(J).transpose();
  return out;
}

Eigen::MatrixXd similarity_align(const Eigen::MatrixXd& from, const Eigen::MatrixXd& to) {
  PONY_CHECK(from.rows() == to.rows() && from.cols() == 3 && to.cols() == 3 && from.rows() >= 3,
             "similarity_align: need two [N,3] point sets with N >= 3, got ", from.rows(), "x", from.cols(), " and ",
             to.rows(), "x", to.cols());
  const Eigen::Matrix4d T = Eigen::umeyama(from.transpose(), to.transpose(), true);
  return ((T.topLeftCorner<3, 3>() * from.transpose()).colwise() + T.topRightCorner<3, 1>()).transpose();
}

}  // namespace pony::eval

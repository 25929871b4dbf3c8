// keypoint_regressor.h: the linear map from a prediction's joints to the 17 keypoints that the
// velocity and 3D errors need (the model's skeleton is not the keypoint set), and the similarity
// alignment (Umeyama) of 3D point sets.
//
// The map is one weight matrix W [17, J] shared by the coordinate axes: keypoint k = sum_j
// W[k, j] joint_j, with every row summing to 1 (an affine combination of joints). That makes
// the map commute with any similarity transform of the points (translation, rotation, scale), so
// it can be fitted in crop pixels, camera or world coordinates alike, and needs only J unknowns
// per keypoint. Fit: least squares over all samples and axes, with a ridge of `ridge` times the
// mean diagonal of the normal matrix (it only matters when the samples do not determine W),
// solved with Eigen through the constraint's KKT system.
// Shapes: joints [J,D] and keypoints [17,D] per sample (D = 2 or 3), Eigen row-major meaning
// one point per row.
#pragma once
#include <vector>

#include <Eigen/Core>

namespace pony::eval {

struct KeypointRegressor {
  Eigen::MatrixXd weights;  // [K, J], rows sum to 1
  Eigen::MatrixXd apply(const Eigen::MatrixXd& joints) const;  // [J,D] -> [K,D]; throws on a J mismatch
};

// Throws pony::Error naming `what` when there are no samples, counts or dimensions disagree, or
// values are not finite.
KeypointRegressor fit_keypoint_regressor(const std::vector<Eigen::MatrixXd>& joints,
                                         const std::vector<Eigen::MatrixXd>& keypoints, double ridge = 1e-6,
                                         const char* what = "fit_keypoint_regressor");

// The similarity x -> s R x + t (Eigen::umeyama, with scale) taking points `from` [N,3] onto
// `to` [N,3] in least squares, applied to `from`. Throws for fewer than 3 points or a mismatch.
Eigen::MatrixXd similarity_align(const Eigen::MatrixXd& from, const Eigen::MatrixXd& to);

}  // namespace pony::eval

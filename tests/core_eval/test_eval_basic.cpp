// test_eval_basic.cpp: the metrics on hand-made cases: IoU of small masks, vertex visibility and
// keypoint transfer on a flat grid mesh, the constrained joints-to-keypoints fit, Umeyama
// alignment, azimuth conventions and wrap-around.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "autodiff/error.h"
#include "core/eval/azimuth.h"
#include "core/eval/keypoint_regressor.h"
#include "core/eval/keypoint_transfer.h"
#include "core/eval/mask_iou.h"
#include "core/eval/mesh_camera.h"

using namespace pony::eval;

namespace {

// A 3 x 3 grid of vertices (spacing 1) on the plane z = -5, centred on the optical axis, as 8
// triangles. With fov 90 degrees (f = 1) and 64 px, a point (x, y, -5) lands at u = 32 + 6.4 x,
// v = 32 - 6.4 y, so neighbouring vertices are 6.4 px apart.
void grid_mesh(std::vector<float>& vertices, std::vector<int32_t>& faces, float dx = 0) {
  vertices.clear();
  faces.clear();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) vertices.insert(vertices.end(), {float(c - 1) + dx, float(1 - r), -5.0f});
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c) {
      const int a = 3 * r + c, b = a + 1, d = a + 3, e = a + 4;
      faces.insert(faces.end(), {a, d, b, b, d, e});
    }
}

FramePrediction grid_prediction(const std::string& seq, int64_t frame, float dx) {
  FramePrediction p;
  p.sequence = seq;
  p.frame = frame;
  grid_mesh(p.vertices_cam, p.faces, dx);
  p.fov_y_deg = 90;
  p.image_size = 64;
  return p;
}

std::array<double, 3> pixel_of(const FramePrediction& p, int vertex, double visible) {
  const double q[3] = {p.vertices_cam[size_t(3 * vertex)], p.vertices_cam[size_t(3 * vertex + 1)],
                       p.vertices_cam[size_t(3 * vertex + 2)]};
  const auto uv = project_camera_point(q, p.fov_y_deg, p.image_size, "test");
  return {uv[0], uv[1], visible};
}

}  // namespace

TEST(MaskIou, HandMadeMasks) {
  cv::Mat a = cv::Mat::zeros(4, 4, CV_8UC1), b = cv::Mat::zeros(4, 4, CV_8UC1);
  a(cv::Rect(0, 0, 2, 2)).setTo(255);  // 4 pixels
  b(cv::Rect(1, 0, 2, 2)).setTo(230);  // 4 pixels, 2 shared
  EXPECT_DOUBLE_EQ(mask_iou(a, b), 2.0 / 6.0);
  EXPECT_DOUBLE_EQ(mask_iou(a, a), 1.0);
  // 229 is background (foreground is > 229, DATA.md).
  b(cv::Rect(1, 0, 2, 2)).setTo(229);
  EXPECT_DOUBLE_EQ(mask_iou(a, b), 0.0);
  EXPECT_THROW(mask_iou(b, b), pony::Error);                                  // both empty
  EXPECT_THROW(mask_iou(a, cv::Mat::zeros(4, 5, CV_8UC1)), pony::Error);      // sizes
  EXPECT_THROW(mask_iou(a, cv::Mat::zeros(4, 4, CV_8UC3)), pony::Error);      // channels
  EXPECT_THROW(mask_iou(cv::Mat(), a), pony::Error);                          // missing
}

TEST(MeshCamera, ProjectionVisibilityAndCoverage) {
  std::vector<float> v;
  std::vector<int32_t> f;
  grid_mesh(v, f);
  // An occluder in front of the centre vertex: a small triangle at z = -3 around the optical axis.
  v.insert(v.end(), {-0.2f, -0.2f, -3.0f, 0.2f, -0.2f, -3.0f, 0.0f, 0.3f, -3.0f});
  f.insert(f.end(), {9, 10, 11});
  const MeshCamera mesh(v, f, 90, 64);
  EXPECT_NEAR(mesh.projections()[0], 32 - 6.4, 1e-9);  // vertex 0 at (-1, 1, -5)
  EXPECT_NEAR(mesh.projections()[1], 32 - 6.4, 1e-9);
  const std::vector<uint8_t> vis = mesh.visible_vertices();
  for (int i = 0; i < 12; ++i) EXPECT_EQ(vis[size_t(i)], i == 4 ? 0 : 1) << "vertex " << i;
  // The grid covers u, v in [25.6, 38.4]: pixels 26..37 fully, 25 and 38 partly.
  const cv::Mat cov = MeshCamera(std::vector<float>(v.begin(), v.begin() + 27), std::vector<int32_t>(f.begin(), f.end() - 3),
                                 90, 64).coverage_mask(5);
  EXPECT_EQ(cov.at<uint8_t>(32, 32), 255);
  EXPECT_EQ(cov.at<uint8_t>(26, 37), 255);
  EXPECT_EQ(cov.at<uint8_t>(32, 24), 0);
  EXPECT_EQ(cov.at<uint8_t>(32, 39), 0);
  EXPECT_GT(cov.at<uint8_t>(32, 25), 0);
  EXPECT_LT(cov.at<uint8_t>(32, 25), 255);
  EXPECT_EQ(cv::countNonZero(cov == 255), 12 * 12);
  // Behind the camera: NaN projection, never visible.
  const std::vector<float> behind = {0, 0, 5, 1, 0, 5, 0, 1, 5};
  const MeshCamera back(behind, {0, 1, 2}, 90, 64);
  EXPECT_TRUE(std::isnan(back.projections()[0]));
  EXPECT_EQ(back.visible_vertices()[0], 0);
  EXPECT_THROW(MeshCamera(behind, {0, 1, 3}, 90, 64), pony::Error);
}

TEST(KeypointTransfer, NearestVisibleVertexAndBox) {
  const std::vector<double> uv = {0, 0, 10, 0, 5, 5};
  EXPECT_EQ(nearest_visible_vertex(uv, {1, 1, 1}, 9, 1), 1);
  EXPECT_EQ(nearest_visible_vertex(uv, {1, 0, 1}, 9, 1), 2);
  EXPECT_EQ(nearest_visible_vertex(uv, {0, 0, 0}, 9, 1), -1);
  EXPECT_DOUBLE_EQ(keypoint_box_size({{0, 0, 1}, {4, 10, 0}, {2, 3, 1}}, "t"), 10.0);
  EXPECT_THROW(keypoint_box_size({{1, 1, 1}, {1, 1, 0}}, "t"), pony::Error);
}

TEST(KeypointTransfer, HandMadePairs) {
  // Two frames of the grid, the second moved 1 unit (6.4 px) right. Keypoint 0 sits on the centre
  // vertex in both (transfers exactly); keypoint 1 sits on the top-left vertex in frame a and the
  // bottom-right one in frame b (transfers 18 px off, wrong both ways); keypoints 2..16 are not
  // visible in one of the frames and do not count; they span the 40 px box.
  std::vector<FramePrediction> preds = {grid_prediction("s", 0, 0), grid_prediction("s", 1, 1)};
  std::vector<FrameTruth> truths(2);
  for (int i = 0; i < 2; ++i) {
    truths[size_t(i)].sequence = "s";
    truths[size_t(i)].frame = i;
    truths[size_t(i)].gt.image_size = 64;
    auto& kp = truths[size_t(i)].gt.keypoints_2d;
    kp.push_back(pixel_of(preds[size_t(i)], 4, 1));
    kp.push_back(pixel_of(preds[size_t(i)], i == 0 ? 0 : 8, 1));
    for (int k = 2; k < 17; ++k) kp.push_back({k % 2 ? 12.0 : 52.0, k % 2 ? 12.0 : 52.0, double(i)});
  }
  PckOptions o;
  o.pairs = 100;
  const PckResult r = keypoint_transfer_pck(preds, truths, o);
  EXPECT_EQ(r.keypoint_types, 2);
  EXPECT_EQ(r.counted[0], 100);
  EXPECT_EQ(r.counted[1], 100);
  EXPECT_EQ(r.counted[2], 0);
  EXPECT_TRUE(std::isnan(r.per_keypoint[2]));
  EXPECT_DOUBLE_EQ(r.per_keypoint[0], 1.0);
  EXPECT_DOUBLE_EQ(r.per_keypoint[1], 0.0);
  EXPECT_DOUBLE_EQ(r.pck, 0.5);
  // Keypoint 0 placed 3.2 px (0.08 box) off its vertex in frame b is still right; 4.8 px (0.12) is not.
  truths[1].gt.keypoints_2d[0][0] += 3.2;
  EXPECT_DOUBLE_EQ(keypoint_transfer_pck(preds, truths, o).per_keypoint[0], 1.0);
  truths[1].gt.keypoints_2d[0][0] += 1.6;
  EXPECT_DOUBLE_EQ(keypoint_transfer_pck(preds, truths, o).pck, 0.0);
  // One frame gives no pair; mismatched counts throw.
  EXPECT_THROW(keypoint_transfer_pck({preds[0]}, {truths[0]}), pony::Error);
  EXPECT_THROW(keypoint_transfer_pck({preds[0]}, truths), pony::Error);
}

TEST(KeypointRegressor, RecoversASumToOneMap) {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1);
  const int J = 6, K = 17;
  Eigen::MatrixXd W(K, J);
  for (int k = 0; k < K; ++k) {
    for (int j = 0; j < J; ++j) W(k, j) = n(rng);
    W(k, J - 1) += 1 - W.row(k).sum();
  }
  std::vector<Eigen::MatrixXd> X, Y;
  for (int s = 0; s < 10; ++s) {
    Eigen::MatrixXd x(J, 2);
    for (int j = 0; j < J; ++j) x.row(j) << 100 * n(rng), 100 * n(rng);
    X.push_back(x);
    Y.push_back(W * x);
  }
  const KeypointRegressor map = fit_keypoint_regressor(X, Y, 0.0);
  EXPECT_LT((map.weights - W).cwiseAbs().maxCoeff(), 1e-9);
  // The default ridge barely moves a well-determined fit.
  EXPECT_LT((fit_keypoint_regressor(X, Y).weights - W).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((map.weights.rowwise().sum().array() - 1).abs().maxCoeff(), 1e-9);
  EXPECT_THROW(map.apply(Eigen::MatrixXd::Zero(J + 1, 2)), pony::Error);
  EXPECT_THROW(fit_keypoint_regressor({}, {}), pony::Error);
  EXPECT_THROW(fit_keypoint_regressor(X, std::vector<Eigen::MatrixXd>(Y.begin(), Y.end() - 1)), pony::Error);
  X[3](0, 0) = std::nan("");
  EXPECT_THROW(fit_keypoint_regressor(X, Y), pony::Error);
}

TEST(KeypointRegressor, SimilarityAlignUndoesASimilarity) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 1);
  Eigen::MatrixXd a(17, 3);
  for (int i = 0; i < 17; ++i) a.row(i) << n(rng), n(rng), n(rng);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(2.0, Eigen::Vector3d(0.3, -1, 0.2).normalized()).toRotationMatrix();
  const Eigen::MatrixXd b = ((0.3 * R * a.transpose()).colwise() + Eigen::Vector3d(4, 5, -6)).transpose();
  EXPECT_LT((similarity_align(a, b) - b).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_THROW(similarity_align(a.topRows(2), b.topRows(2)), pony::Error);
}

TEST(Azimuth, ConventionsAndWrap) {
  // Object at the origin of a camera 5 units in front of its head (the camera on the object's
  // +z axis, looking back at it): azimuth 0. On its +x side: 90.
  const Eigen::Matrix3d facing = Eigen::AngleAxisd(0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  EXPECT_NEAR(azimuth_from_object_pose(facing, Eigen::Vector3d(0, 0, -5)), 0.0, 1e-9);
  // Rotating the object by -90 degrees about y puts its +x axis toward the camera.
  const Eigen::Matrix3d side = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  EXPECT_NEAR(azimuth_from_object_pose(side, Eigen::Vector3d(0, 0, -5)), 90.0, 1e-9);
  EXPECT_NEAR(azimuth_difference_deg(170, -170), 20.0, 1e-12);
  EXPECT_NEAR(azimuth_difference_deg(10, 370), 0.0, 1e-12);
  EXPECT_NEAR(azimuth_difference_deg(-90, 90), 180.0, 1e-12);
  EXPECT_NEAR(azimuth_difference_deg(0, 725), 5.0, 1e-12);
}

TEST(Azimuth, GroundTruthFromRootBoneAndCamera) {
  // An animal with its torso along world +x (neck at x = 1, tail at x = -1) and a root bone turned
  // so that its local z is world +x. Forward f = +x, up y, lateral l = y x f = -z; a camera at
  // (0, 1, 10) sees it from c = (0, 0, 10), so c . l = -10, c . f = 0: azimuth -90.
  pony::data::GroundTruth gt;
  gt.keypoints_3d.assign(17, {0, 1, 0});
  gt.keypoints_3d[3] = {1, 1.2, 0};  // the neck a little higher: the forward axis is made level
  gt.keypoints_3d[4] = {-1, 0.8, 0};
  pony::data::GroundTruthBone root;
  const Eigen::Matrix3d Rb = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();  // z -> x
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) root.world[size_t(4 * i + j)] = Rb(i, j);
  root.world[7] = 1;
  root.world[15] = 1;
  gt.bones.push_back(root);
  gt.w2c = {1, 0, 0, 0, 0, 1, 0, -1, 0, 0, 1, -10, 0, 0, 0, 1};  // camera at (0, 1, 10) looking down -z
  const BodyAxes axes = root_body_axes({&gt});
  EXPECT_LT((axes.forward - Eigen::Vector3d(0, 0, 1)).norm(), 1e-9);
  EXPECT_LT((axes.up - Eigen::Vector3d(0, 1, 0)).norm(), 1e-9);
  EXPECT_NEAR(ground_truth_azimuth_deg(gt, axes), -90.0, 1e-9);
  // The camera moved to (10, 1, 0), in front of the head: 0.
  gt.w2c = {0, 0, -1, 0, 0, 1, 0, -1, 1, 0, 0, -10, 0, 0, 0, 1};
  EXPECT_NEAR(ground_truth_azimuth_deg(gt, axes), 0.0, 1e-9);
  gt.bones[0].parent = 3;  // no root bone any more
  EXPECT_THROW(root_body_axes({&gt}), pony::Error);
}

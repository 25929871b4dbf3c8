// test_eval_dataset.cpp: the metrics on a tiny procedural dataset (run_synth: 4 train + 2 test
// sequences x 8 frames, 64 px; the training split needs more frames than the 26 joints of the
// procedural skeleton for the joints-to-keypoints map to be determined). Predictions rebuilt from the ground truth itself score perfectly;
// shifted meshes, a 90-degree azimuth error and frames shuffled in time each degrade their
// metric by the amount computed independently from the ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/eval/keypoint_regressor.h"
#include "core/eval/metrics_json.h"
#include "core/synth/synth.h"
#include "eval_test_util.h"

namespace fs = std::filesystem;
using namespace pony::eval;
using eval_test::ScratchDir;

namespace {

class EvalDataset : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new ScratchDir("dataset");
    pony::data::SynthOptions o = pony::data::synth_options_from_strings(
        {{"source", "procedural"}, {"assets", "2"}, {"test-assets", "1"}, {"sequences", "4"},
         {"test-sequences", "2"}, {"frames", "8"}, {"size", "64"}, {"seed", "3"}, {"clips", "walk,trot,canter,gallop"},
         {"out", (dir_->path() / "ds").string()}, {"quiet", "1"}});
    pony::data::run_synth(o);
    train_ = new std::vector<FrameTruth>(load_split_truth(dir_->path() / "ds", "train"));
    test_ = new std::vector<FrameTruth>(load_split_truth(dir_->path() / "ds", "test"));
    train_pred_ = new std::vector<FramePrediction>();
    test_pred_ = new std::vector<FramePrediction>();
    for (const auto& t : *train_) train_pred_->push_back(eval_test::prediction_from_truth(t));
    for (const auto& t : *test_) test_pred_->push_back(eval_test::prediction_from_truth(t));
  }
  static void TearDownTestSuite() {
    delete train_;
    delete test_;
    delete train_pred_;
    delete test_pred_;
    delete dir_;
  }
  static ScratchDir* dir_;
  static std::vector<FrameTruth>*train_, *test_;
  static std::vector<FramePrediction>*train_pred_, *test_pred_;
};
ScratchDir* EvalDataset::dir_ = nullptr;
std::vector<FrameTruth>* EvalDataset::train_ = nullptr;
std::vector<FrameTruth>* EvalDataset::test_ = nullptr;
std::vector<FramePrediction>* EvalDataset::train_pred_ = nullptr;
std::vector<FramePrediction>* EvalDataset::test_pred_ = nullptr;

// Moves a camera-space mesh so that it lands `pixels` to the right in the image (at each vertex's depth).
void shift_right(FramePrediction& p, double pixels) {
  const double f = 1.0 / std::tan(p.fov_y_deg * M_PI / 360.0);
  for (size_t v = 0; v < p.vertices_cam.size(); v += 3)
    p.vertices_cam[v] += float(pixels * 2.0 / p.image_size * -p.vertices_cam[v + 2] / f);
  p.mask = cv::Mat();
}

}  // namespace

TEST_F(EvalDataset, LoadsEveryFrameWithItsTruth) {
  ASSERT_EQ(train_->size(), 32u);
  ASSERT_EQ(test_->size(), 16u);
  for (const auto& t : *test_) {
    EXPECT_EQ(t.mask.rows, 64);
    EXPECT_EQ(t.gt.keypoints_2d.size(), 17u);
    EXPECT_GT(cv::countNonZero(t.mask > 229), 0);
  }
  EXPECT_EQ((*test_)[0].frame, 0);
  EXPECT_EQ((*test_)[7].frame, 7);
  EXPECT_NE((*test_)[7].sequence, (*test_)[8].sequence);
}

TEST_F(EvalDataset, GroundTruthPredictionsScorePerfectly) {
  const MaskIouResult iou = mean_mask_iou(*test_pred_, *test_);
  EXPECT_EQ(iou.rendered, 16);
  EXPECT_GT(iou.mean, 0.98);
  // Not exactly 1: the nearest visible vertex in 2D is sometimes on another body part than the
  // keypoint (an elbow seen against the chest), which then moves differently in the target.
  const PckResult pck = keypoint_transfer_pck(*test_pred_, *test_);
  EXPECT_EQ(pck.pairs, 10000);
  EXPECT_GT(pck.keypoint_types, 10);
  EXPECT_GT(pck.pck, 0.95);
  // Fitted on the frames themselves the maps are nearly exact; fitted on the training animals
  // and applied to the held-out one (other proportions; eyes and nose sit on the head's surface,
  // not at joints) a little less.
  EXPECT_LT(velocity_error(*test_pred_, *test_, *test_pred_, *test_).error, 0.03);
  EXPECT_LT(keypoint_3d_error(*test_pred_, *test_, *test_pred_, *test_).error, 0.002);
  const VelocityResult vel = velocity_error(*train_pred_, *train_, *test_pred_, *test_);
  EXPECT_GT(vel.steps, 8);
  EXPECT_LT(vel.error, 0.1);
  const Kp3dResult kp3d = keypoint_3d_error(*train_pred_, *train_, *test_pred_, *test_);
  EXPECT_LT(kp3d.error, 0.02);
  // The model's canonical frame (the rig's rest bounding box) and the ground truth's body axes
  // (torso axis, root bone) differ by under a degree here.
  const AzimuthResult az = azimuth_error(*test_pred_, *test_);
  EXPECT_LT(az.error_deg, 1.5);
  std::printf("ground-truth predictions: iou %.4f pck %.4f (%lld keypoint pairs) velocity %.4f (%d steps, %d "
              "skipped) kp3d %.5f azimuth %.3f deg\n",
              iou.mean, pck.pck, (long long)pck.keypoint_pairs, vel.error, vel.steps, vel.skipped, kp3d.error,
              az.error_deg);
}

TEST_F(EvalDataset, ShiftedMeshLowersIouByTheMaskOverlap) {
  const int shift = 4;
  std::vector<FramePrediction> shifted = *test_pred_;
  double expected = 0;
  for (size_t i = 0; i < shifted.size(); ++i) {
    shift_right(shifted[i], shift);
    // The ground-truth mask moved by the same pixels, against itself.
    const cv::Mat m = (*test_)[i].mask;
    cv::Mat moved = cv::Mat::zeros(m.size(), m.type());
    m(cv::Rect(0, 0, m.cols - shift, m.rows)).copyTo(moved(cv::Rect(shift, 0, m.cols - shift, m.rows)));
    expected += mask_iou(moved, m);
  }
  expected /= double(shifted.size());
  const MaskIouResult iou = mean_mask_iou(shifted, *test_);
  std::printf("shift %d px: iou %.4f, expected from the shifted ground-truth masks %.4f\n", shift, iou.mean, expected);
  EXPECT_LT(iou.mean, 0.9);
  EXPECT_NEAR(iou.mean, expected, 0.03);
}

TEST_F(EvalDataset, ShiftingHalfTheFramesLowersPck) {
  // Odd frames move right by 0.2 of their keypoint box. A pair with an unmoved source and a moved
  // target finds the right vertex and sees it 0.2 boxes off: wrong. Those are 8 x 8 of the 16 x 15
  // ordered pairs, so PCK falls below 1 - 64/240 (pairs with a moved source find wrong vertices too).
  std::vector<FramePrediction> half = *test_pred_;
  for (size_t i = 1; i < half.size(); i += 2) {
    const std::string what = "box";
    shift_right(half[i], 0.2 * keypoint_box_size((*test_)[i].gt.keypoints_2d, what.c_str()));
  }
  const double base = keypoint_transfer_pck(*test_pred_, *test_).pck;
  const PckResult pck = keypoint_transfer_pck(half, *test_);
  std::printf("half the frames shifted by 0.2 boxes: pck %.4f (at most %.4f)\n", pck.pck, base - 64.0 / 240.0);
  EXPECT_LT(pck.pck, base - 64.0 / 240.0 + 0.03);
}

TEST_F(EvalDataset, ScrambledVertexOrderKeepsIouAndBreaksPck) {
  // The same surfaces with the vertices renumbered per frame: masks are identical, but a vertex
  // index no longer names the same body point in another frame, so transfers land at random.
  std::vector<FramePrediction> scrambled = *test_pred_;
  std::mt19937 rng(11);
  for (auto& p : scrambled) {
    const size_t V = p.vertices_cam.size() / 3;
    std::vector<int32_t> perm(V);
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    std::vector<float> v(p.vertices_cam.size());
    for (size_t i = 0; i < V; ++i)
      for (int d = 0; d < 3; ++d) v[3 * size_t(perm[i]) + size_t(d)] = p.vertices_cam[3 * i + size_t(d)];
    p.vertices_cam = v;
    for (auto& f : p.faces) f = perm[size_t(f)];
  }
  const MaskIouResult a = mean_mask_iou(*test_pred_, *test_), b = mean_mask_iou(scrambled, *test_);
  EXPECT_EQ(a.per_frame, b.per_frame);
  const PckResult pck = keypoint_transfer_pck(scrambled, *test_);
  std::printf("scrambled vertex order: pck %.4f\n", pck.pck);
  EXPECT_LT(pck.pck, 0.2);
}

TEST_F(EvalDataset, AzimuthOffByNinetyDegrees) {
  const double base = azimuth_error(*test_pred_, *test_).error_deg;
  std::vector<FramePrediction> turned = *test_pred_;
  for (auto& p : turned) p.azimuth_deg += 90;
  EXPECT_NEAR(azimuth_error(turned, *test_).error_deg, 90.0, base + 1e-9);
  // 350 degrees off is 10 degrees off.
  for (auto& p : turned) p.azimuth_deg += 260;
  EXPECT_NEAR(azimuth_error(turned, *test_).error_deg, 10.0, base + 1e-9);
}

TEST_F(EvalDataset, ShuffledFramesRaiseVelocityAndKp3dError) {
  // Reversing each test sequence's predictions (n frames): frame t shows the prediction of frame
  // n-1-t, so the predicted displacement at step t is the negated true displacement at step n-t.
  const size_t n = 8;
  std::vector<FramePrediction> reversed = *test_pred_;
  for (size_t s = 0; s < reversed.size(); s += n)
    for (size_t i = 0; i < n; ++i) {
      reversed[s + i] = (*test_pred_)[s + n - 1 - i];
      reversed[s + i].sequence = (*test_pred_)[s + i].sequence;
      reversed[s + i].frame = (*test_pred_)[s + i].frame;
    }
  // The same quantities computed from the ground truth alone.
  double expected_vel = 0, expected_kp3d = 0;
  int steps = 0;
  for (size_t s = 0; s < test_->size(); s += n) {
    std::vector<double> lengths;
    for (size_t t = 0; t < n; ++t) {
      const auto& a = (*test_)[s + t].gt.keypoints_3d[2];
      const auto& b = (*test_)[s + t].gt.keypoints_3d[4];
      lengths.push_back(std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]));
    }
    std::sort(lengths.begin(), lengths.end());
    const double body = 0.5 * (lengths[n / 2 - 1] + lengths[n / 2]);
    for (size_t t = 0; t < n; ++t) {
      const Eigen::MatrixXd k = keypoints_3d_world((*test_)[s + t].gt);
      const Eigen::MatrixXd other = keypoints_3d_world((*test_)[s + n - 1 - t].gt);
      expected_kp3d += (similarity_align(other, k) - k).rowwise().norm().mean() / body;
      if (t == 0) continue;
      const Eigen::MatrixXd d = keypoints_2d_matrix((*test_)[s + t].gt) - keypoints_2d_matrix((*test_)[s + t - 1].gt);
      const Eigen::MatrixXd d_hat =
          keypoints_2d_matrix((*test_)[s + n - 1 - t].gt) - keypoints_2d_matrix((*test_)[s + n - t].gt);
      if (d.norm() / std::sqrt(17.0) < 0.01 * 64) continue;
      expected_vel += (d_hat - d).norm() / d.norm();
      ++steps;
    }
  }
  expected_vel /= steps;
  expected_kp3d /= double(test_->size());
  const VelocityResult vel = velocity_error(*train_pred_, *train_, reversed, *test_);
  const Kp3dResult base = keypoint_3d_error(*train_pred_, *train_, *test_pred_, *test_);
  const Kp3dResult kp3d = keypoint_3d_error(*train_pred_, *train_, reversed, *test_);
  std::printf("reversed sequences: velocity error %.4f, expected from the ground truth %.4f (%d steps); kp3d %.4f, "
              "expected %.4f\n",
              vel.error, expected_vel, steps, kp3d.error, expected_kp3d);
  EXPECT_EQ(vel.steps, steps);
  EXPECT_GT(vel.error, 0.5);
  EXPECT_NEAR(vel.error, expected_vel, 0.1);
  EXPECT_GT(kp3d.error, 2 * base.error);
  EXPECT_NEAR(kp3d.error, expected_kp3d, base.error + 0.01);
}

TEST_F(EvalDataset, Kp3dIgnoresSimilaritiesAndGrowsWithJointNoise) {
  const double base = keypoint_3d_error(*train_pred_, *train_, *test_pred_, *test_).error;
  // A similarity of every test prediction's joints (scale 2, a turn, a shift) changes nothing.
  std::vector<FramePrediction> moved = *test_pred_;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  for (auto& p : moved)
    for (size_t j = 0; j < p.joints_cam.size(); j += 3) {
      const Eigen::Vector3d x(p.joints_cam[j], p.joints_cam[j + 1], p.joints_cam[j + 2]);
      const Eigen::Vector3d y = 2.0 * R * x + Eigen::Vector3d(0.5, -1, 3);
      for (int d = 0; d < 3; ++d) p.joints_cam[j + size_t(d)] = float(y[d]);
    }
  EXPECT_NEAR(keypoint_3d_error(*train_pred_, *train_, moved, *test_).error, base, 1e-4);
  // Noise of 0.05 body lengths on the joints raises it.
  std::vector<FramePrediction> noisy = *test_pred_;
  std::mt19937 rng(1);
  std::normal_distribution<float> n(0, 1);
  for (size_t i = 0; i < noisy.size(); ++i) {
    const auto& a = (*test_)[i].gt.keypoints_3d[2];
    const auto& b = (*test_)[i].gt.keypoints_3d[4];
    const float sigma = 0.05f * float(std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]));
    for (float& x : noisy[i].joints_cam) x += sigma * n(rng);
  }
  const double noisy_error = keypoint_3d_error(*train_pred_, *train_, noisy, *test_).error;
  std::printf("kp3d: ground truth %.5f, with 0.05 body-length joint noise %.4f\n", base, noisy_error);
  EXPECT_GT(noisy_error, base + 0.01);
}

TEST_F(EvalDataset, WritesMetricsJsonAtomically) {
  std::vector<FramePrediction> shuffled(test_pred_->rbegin(), test_pred_->rend());  // any order is fine
  const EvalReport report = evaluate(*train_pred_, *train_, shuffled, *test_);
  const fs::path out = dir_->path() / "metrics.json";
  write_metrics_json(out, report);
  std::ifstream in(out);
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* key : {"mask_iou", "pck", "velocity_error", "kp3d_error", "azimuth_error_deg"})
    ASSERT_TRUE(j.contains(key) && j[key].is_number()) << key;
  EXPECT_DOUBLE_EQ(j["pck"].get<double>(), report.pck->pck);
  EXPECT_EQ(j["counts"]["frames"], 16);
  EXPECT_EQ(j["counts"]["train_frames"], 32);
  EXPECT_EQ(j["counts"]["pck_pairs"], 10000);
  EXPECT_EQ(j["counts"]["velocity_steps"], report.velocity->steps);
  EXPECT_EQ(j["pck_per_keypoint"].size(), 17u);
  // per_sequence: every frame counted once, and the frame-weighted means give the overall ones.
  int per_sequence_frames = 0;
  int velocity_steps = 0;
  double iou_sum = 0, azimuth_sum = 0, velocity_sum = 0;
  for (const auto& [sequence, s] : j["per_sequence"].items()) {
    const int steps = s["velocity_steps"].get<int>();
    velocity_steps += steps;
    if (steps > 0) velocity_sum += steps * s["velocity_error"].get<double>();
    // Predictions in this fixture are made from the truth: they move as much as it does.
    if (steps > 0) EXPECT_NEAR(s["velocity_magnitude_ratio"].get<double>(), 1.0, 0.1) << sequence;
    const int n = s["frames"].get<int>();
    EXPECT_EQ(n, std::count_if(test_->begin(), test_->end(), [&](const FrameTruth& t) { return t.sequence == sequence; }))
        << sequence;
    per_sequence_frames += n;
    iou_sum += n * s["mask_iou"].get<double>();
    azimuth_sum += n * s["azimuth_error_deg"].get<double>();
  }
  EXPECT_GT(j["per_sequence"].size(), 1u);
  EXPECT_EQ(per_sequence_frames, 16);
  EXPECT_NEAR(iou_sum / 16, report.mask->mean, 1e-12);
  EXPECT_NEAR(azimuth_sum / 16, report.azimuth->error_deg, 1e-9);
  EXPECT_EQ(velocity_steps, report.velocity->steps);
  EXPECT_NEAR(velocity_sum / velocity_steps, report.velocity->error, 1e-12);
  for (const auto& e : fs::directory_iterator(dir_->path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  // Without training predictions the fitted metrics are null, the others still there.
  const nlohmann::json k = nlohmann::json::parse(metrics_to_json(evaluate({}, {}, *test_pred_, *test_)));
  EXPECT_TRUE(k["velocity_error"].is_null());
  EXPECT_TRUE(k["kp3d_error"].is_null());
  EXPECT_TRUE(k["mask_iou"].is_number());
}

TEST_F(EvalDataset, BadInputsThrowNamingTheProblem) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const pony::Error& e) {
      return std::string(e.what());
    }
    return std::string("(no throw)");
  };
  // A missing prediction, named by its frame.
  std::vector<FramePrediction> fewer(test_pred_->begin(), test_pred_->end() - 1);
  const FrameTruth& last = test_->back();
  EXPECT_NE(message([&] { align_predictions(fewer, *test_); }).find(frame_key(last.sequence, last.frame)),
            std::string::npos);
  EXPECT_NE(message([&] { mean_mask_iou(fewer, *test_); }).find("15 predictions for 16"), std::string::npos);
  // An empty ground-truth mask.
  std::vector<FrameTruth> blank = *test_;
  blank[2].mask = cv::Mat::zeros(64, 64, CV_8UC1);
  EXPECT_NE(message([&] { mean_mask_iou(*test_pred_, blank); }).find("no foreground"), std::string::npos);
  // A predicted mask of the wrong size.
  std::vector<FramePrediction> small = *test_pred_;
  small[0].mask = cv::Mat::zeros(32, 32, CV_8UC1);
  EXPECT_NE(message([&] { mean_mask_iou(small, *test_); }).find("32x32"), std::string::npos);
  // Joint counts that disagree, and a face index out of range.
  std::vector<FramePrediction> joints = *test_pred_;
  joints[1].joints_cam.resize(joints[1].joints_cam.size() - 3);
  EXPECT_NE(message([&] { velocity_error(*train_pred_, *train_, joints, *test_); }).find("joints but others"),
            std::string::npos);
  std::vector<FramePrediction> faces = *test_pred_;
  faces[0].faces[5] = 1 << 30;
  EXPECT_NE(message([&] { keypoint_transfer_pck(faces, *test_); }).find("faces[5]"), std::string::npos);
  // Vertex counts that disagree (no common indexing for the transfer).
  std::vector<FramePrediction> verts = *test_pred_;
  verts[3].vertices_cam.resize(verts[3].vertices_cam.size() - 3);
  for (auto& f : verts[3].faces) f = std::min<int32_t>(f, int32_t(verts[3].vertices_cam.size() / 3 - 1));
  EXPECT_NE(message([&] { keypoint_transfer_pck(verts, *test_); }).find("vertex indexing"), std::string::npos);
  EXPECT_THROW(velocity_error({}, {}, *test_pred_, *test_), pony::Error);
  EXPECT_THROW(load_split_truth(dir_->path() / "nowhere", "test"), pony::Error);
}

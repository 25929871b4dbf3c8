// motion_eval_test.cpp: the whole `pony eval --motion` evaluation (core/eval/motion_eval.h) with
// a tiny-preset model holding a randomly initialised motion VAE, on a tiny procedural dataset
// (2 + 2 sequences x 6 frames, 32 px): finite values and consistent counts, the windows'
// ground truth in 256-pixel crop units, the static baseline exactly the rest skeleton's joints
// (computed here without the posing code), the motion frames rendered at 256 pixels from the
// model's view, and a model without a VAE refused.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/config/run_config.h"
#include "core/data/dataset_format.h"
#include "core/eval/mesh_camera.h"
#include "core/eval/motion_eval.h"
#include "core/eval/motion_metrics.h"
#include "core/synth/synth.h"
#include "core/train/predict_frames.h"

namespace fs = std::filesystem;
using namespace pony;
using namespace pony::eval;

namespace {

constexpr int64_t kIter = 1000;  // past every gate of the tiny schedule: articulation, legs, deformation

class MotionEval : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("pony_eval_motion_" + std::to_string(getpid())));
    fs::remove_all(*dir_);
    data::run_synth(data::synth_options_from_strings({{"source", "procedural"},
                                                      {"assets", "1"},
                                                      {"sequences", "2"},
                                                      {"test-sequences", "2"},
                                                      {"frames", "6"},
                                                      {"size", "32"},
                                                      {"seed", "5"},
                                                      {"clips", "walk,trot"},
                                                      {"out", (*dir_ / "ds").string()},
                                                      {"quiet", "1"}}));
    const config::RunConfig cfg = config::preset_config("tiny");
    model_ = new train::PonymationModel(cfg, false, true);
    train_truths_ = new std::vector<FrameTruth>(load_split_truth(*dir_ / "ds", "train"));
    train_pred_ = new std::vector<FramePrediction>(train::predict_split(*model_, kIter, *dir_ / "ds", "train"));
    options_.samples = 6;
    options_.strength_samples = 2;
    options_.seed = 11;
  }
  // CTest runs every test in its own process: only the tests that need the evaluation pay for it.
  static const MotionEvalResult& result() {
    if (!result_)
      result_ = new MotionEvalResult(
          evaluate_motion(*model_, kIter, *dir_ / "ds", "test", *train_pred_, *train_truths_, options_, "tiny-vae"));
    return *result_;
  }
  static void TearDownTestSuite() {
    delete result_;
    result_ = nullptr;
    delete train_pred_;
    delete train_truths_;
    delete model_;
    fs::remove_all(*dir_);
    delete dir_;
  }
  static fs::path* dir_;
  static train::PonymationModel* model_;
  static std::vector<FrameTruth>* train_truths_;
  static std::vector<FramePrediction>* train_pred_;
  static MotionEvalOptions options_;
  static MotionEvalResult* result_;
};
fs::path* MotionEval::dir_ = nullptr;
train::PonymationModel* MotionEval::model_ = nullptr;
std::vector<FrameTruth>* MotionEval::train_truths_ = nullptr;
std::vector<FramePrediction>* MotionEval::train_pred_ = nullptr;
MotionEvalOptions MotionEval::options_;
MotionEvalResult* MotionEval::result_ = nullptr;

bool finite_nonnegative(double x) { return std::isfinite(x) && x >= 0; }

}  // namespace

TEST_F(MotionEval, WholePathGivesFiniteValuesAndCounts) {
  const MotionEvalResult& r = result();
  EXPECT_EQ(r.frames, 6);  // the shortest test sequence (6) under the cap of 10
  EXPECT_EQ(r.windows, 2);
  EXPECT_EQ(r.samples, 6);
  EXPECT_EQ(r.train_frames, 12);
  EXPECT_EQ(r.render_size, 256);
  ASSERT_EQ(r.sets.truth.size(), 2u);
  ASSERT_EQ(r.sets.vae.size(), 6u);
  ASSERT_EQ(r.sets.static_pose.size(), 6u);
  ASSERT_EQ(r.sets.random.size(), 6u);
  ASSERT_EQ(r.sets.recon.size(), 2u);
  for (const ChamferResult* c : {&r.mcd, &r.mcd_static, &r.mcd_random, &r.mcd_recon}) {
    EXPECT_TRUE(finite_nonnegative(c->mcd));
    EXPECT_GT(c->mcd, 0);  // a random model matches no ground truth exactly
    EXPECT_EQ(c->reference, 2);
  }
  EXPECT_EQ(r.mcd.generated, 6);
  EXPECT_EQ(r.mcd_recon.generated, 2);
  // The reconstructions' angle statistics cover the same windows.
  EXPECT_EQ(r.recon_angles.sequences, 2);
  EXPECT_EQ(r.recon_angles.frames, 12);
  for (const MotionStrengthResult* s : {&r.strength, &r.strength_static, &r.strength_random, &r.strength_recon}) {
    EXPECT_TRUE(finite_nonnegative(s->strength));
    EXPECT_EQ(s->sequences, 2);
    EXPECT_EQ(s->pairs, 10);
  }
  // The static baseline renders one pose from one camera: identical frames, no flow.
  EXPECT_LT(r.strength_static.strength, 1e-3);
  // Random angles per frame move the legs and body by up to 60 degrees between frames.
  EXPECT_GT(r.strength_random.strength, r.strength_static.strength + 0.1);
  std::printf("mcd %.2f static %.2f random %.2f recon %.2f; strength %.3f static %.4f random %.3f recon %.3f\n",
              r.mcd.mcd, r.mcd_static.mcd, r.mcd_random.mcd, r.mcd_recon.mcd, r.strength.strength,
              r.strength_static.strength, r.strength_random.strength, r.strength_recon.strength);

  // metrics.json gets the keys next to what was there.
  const std::string text = add_motion_metrics(R"({"split": "test", "pck": 0.5, "definitions": {"pck": "x"}})", r, options_);
  const fs::path out = *dir_ / "metrics.json";
  data::write_text_atomic(out, text);
  std::ifstream in(out);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("pck").get<double>(), 0.5);
  EXPECT_EQ(j.at("definitions").at("pck").get<std::string>(), "x");
  for (const char* key : {"mcd", "mcd_static", "mcd_random", "mcd_recon", "motion_strength", "motion_strength_static",
                          "motion_strength_random", "motion_strength_recon"}) {
    ASSERT_TRUE(j.contains(key)) << key;
    EXPECT_TRUE(std::isfinite(j.at(key).get<double>())) << key;
    EXPECT_TRUE(j.at("definitions").contains(key) || std::string(key).rfind("motion_strength_", 0) == 0) << key;
  }
  EXPECT_DOUBLE_EQ(j.at("mcd").get<double>(), r.mcd.mcd);
  ASSERT_TRUE(j.contains("recon_angles") && j.at("definitions").contains("recon_angles"));
  EXPECT_DOUBLE_EQ(j.at("recon_angles").at("leg_top").at("std_deg").at(0).get<double>(), r.recon_angles.leg_top.std_deg[0]);
  EXPECT_EQ(j.at("recon_angles").at("sequences").get<int>(), 2);
  EXPECT_EQ(j.at("motion_counts").at("samples").get<int>(), 6);
  EXPECT_EQ(j.at("motion_counts").at("seed").get<int>(), 11);
}

TEST_F(MotionEval, WindowsHoldTheGroundTruthInCropUnits) {
  const std::vector<MotionWindow> w = motion_windows(*model_, kIter, *dir_ / "ds", "test", 3);
  ASSERT_EQ(w.size(), 4u);  // two windows of 3 in each 6-frame sequence
  const std::vector<FrameTruth> truths = load_split_truth(*dir_ / "ds", "test");
  ASSERT_EQ(truths.size(), 12u);
  for (size_t i = 0; i < w.size(); ++i) {
    EXPECT_EQ(w[i].first_frame, int(i % 2) * 3);
    ASSERT_EQ(w[i].truth.size(), 3u);
    EXPECT_EQ(w[i].w2c.shape(), Shape({3, 4, 4}));
    EXPECT_EQ(w[i].recon_angles.shape(), Shape({3, 20, 3}));
    for (int t = 0; t < 3; ++t) {
      const FrameTruth& ft = truths[(i / 2) * 6 + size_t(w[i].first_frame + t)];
      EXPECT_EQ(ft.sequence, w[i].sequence);
      // 32-pixel crops scaled to 256 pixels: a factor of 8.
      const Eigen::MatrixXd expected = keypoints_2d_matrix(ft.gt) * 8.0;
      EXPECT_LT((w[i].truth[size_t(t)] - expected).cwiseAbs().maxCoeff(), 1e-9);
    }
  }
  EXPECT_THROW(motion_windows(*model_, kIter, *dir_ / "ds", "test", 7), pony::Error);  // no sequence that long
}

TEST_F(MotionEval, WindowsHoldTheGroundTruthInCropUnitsWhenTheModelRendersSmaller) {
  // 64-pixel data for the 32-pixel tiny model: the loader resizes the frames and their
  // keypoints_2d, and the windows must still state the truth in 256-pixel crop units (once they
  // came out halved, which put the test windows' keypoints far from every generator's).
  const fs::path ds = *dir_ / "ds64";
  data::run_synth(data::synth_options_from_strings({{"source", "procedural"},
                                                    {"assets", "1"},
                                                    {"sequences", "1"},
                                                    {"test-sequences", "1"},
                                                    {"frames", "3"},
                                                    {"size", "64"},
                                                    {"seed", "6"},
                                                    {"out", ds.string()},
                                                    {"quiet", "1"}}));
  ASSERT_NE(model_->config().render.image_size, 64);
  const std::vector<MotionWindow> w = motion_windows(*model_, kIter, ds, "test", 3);
  const std::vector<FrameTruth> truths = load_split_truth(ds, "test");
  ASSERT_EQ(w.size(), 1u);
  ASSERT_EQ(truths.size(), 3u);
  for (int t = 0; t < 3; ++t) {
    const Eigen::MatrixXd expected = keypoints_2d_matrix(truths[size_t(t)].gt) * 4.0;  // 64 -> 256
    EXPECT_LT((w[0].truth[size_t(t)] - expected).cwiseAbs().maxCoeff(), 1e-9) << t;
  }
}

TEST_F(MotionEval, StaticBaselineIsTheRestSkeletonsJoints) {
  const MotionEvalResult& r = result();
  const std::vector<MotionWindow> windows = motion_windows(*model_, kIter, *dir_ / "ds", "test", 0);
  const KeypointRegressor map = fit_motion_map(*train_pred_, *train_truths_);
  const int size = model_->config().render.image_size;
  const double fov = model_->perspective().fov_y_deg;
  // Rest bone midpoints -> camera (the window's w2c per frame) -> pixels -> 256 units -> map.
  std::vector<KeypointSequence> expected;
  for (const MotionWindow& w : windows) {
    KeypointSequence seq;
    const Tensor& rest = w.posing.rest_bones;  // [T,20,2,3]
    for (int t = 0; t < r.frames; ++t) {
      Eigen::MatrixXd uv(20, 2);
      for (int j = 0; j < 20; ++j) {
        double cam[3];
        for (int i = 0; i < 3; ++i) {
          cam[i] = w.w2c[t * 16 + i * 4 + 3];
          for (int k = 0; k < 3; ++k)
            cam[i] += w.w2c[t * 16 + i * 4 + k] * 0.5 * (rest[((t * 20 + j) * 2) * 3 + k] + rest[((t * 20 + j) * 2 + 1) * 3 + k]);
        }
        const auto p = project_camera_point(cam, fov, size, "test");
        uv(j, 0) = p[0] * 256.0 / size;
        uv(j, 1) = p[1] * 256.0 / size;
      }
      seq.push_back(map.apply(uv));
    }
    expected.push_back(seq);
  }
  ASSERT_EQ(expected.size(), 2u);
  for (size_t i = 0; i < r.sets.static_pose.size(); ++i)
    for (int t = 0; t < r.frames; ++t)
      EXPECT_LT((r.sets.static_pose[i][size_t(t)] - expected[i % 2][size_t(t)]).cwiseAbs().maxCoeff(), 1e-3)
          << "sequence " << i << " frame " << t;
  std::vector<KeypointSequence> expected_set;
  for (int i = 0; i < r.samples; ++i) expected_set.push_back(expected[size_t(i % 2)]);
  EXPECT_NEAR(motion_chamfer(expected_set, r.sets.truth).mcd, r.mcd_static.mcd, 1e-6 * r.mcd_static.mcd);

  // The check can fail: any posed sequence lands elsewhere, and the VAE's samples differ too.
  Rng rng(3);
  const KeypointSequence moved = window_keypoints(
      windows[0], random_angles(r.frames, model_->shape().options().articulation.constraints, rng), map,
      model_->perspective(), size);
  EXPECT_GT((moved[0] - expected[0][0]).cwiseAbs().maxCoeff(), 0.5);
  EXPECT_GT(sequence_mse(r.sets.vae[0], expected[0]), 0.0);
  EXPECT_GT(sequence_mse(r.sets.random[0], expected[0]), 0.0);
}

TEST_F(MotionEval, MotionIsRenderedAt256FromTheSameView) {
  const std::vector<MotionWindow> windows = motion_windows(*model_, kIter, *dir_ / "ds", "test", 3);
  const MeanShape mean = mean_shape(*model_, kIter, 3);
  EXPECT_EQ(mean.posing.T, 3);
  Rng rng(2);
  const Tensor angles = random_angles(3, model_->shape().options().articulation.constraints, rng);
  auto coverage = [](const cv::Mat& f) {
    cv::Mat grey;
    cv::cvtColor(f, grey, cv::COLOR_RGB2GRAY);
    return double(cv::countNonZero(grey)) / double(grey.total());
  };
  const std::vector<cv::Mat> big = render_motion(*model_, mean, angles, windows[0], 256);
  const std::vector<cv::Mat> small = render_motion(*model_, mean, angles, windows[0], 64);
  ASSERT_EQ(big.size(), 3u);
  for (int t = 0; t < 3; ++t) {
    EXPECT_EQ(big[size_t(t)].cols, 256);  // the model renders 32 pixels; the motion frames 256
    EXPECT_EQ(big[size_t(t)].rows, 256);
    const double a = coverage(big[size_t(t)]), b = coverage(small[size_t(t)]);
    EXPECT_GT(a, 0.002) << t;  // the animal is in view
    EXPECT_LT(a, 0.9) << t;
    EXPECT_NEAR(a, b, 0.25 * b) << t;  // the same view at another resolution
  }
  // Different poses of consecutive frames render differently; the same pose identically.
  EXPECT_GT(cv::norm(big[0], big[1], cv::NORM_L1), 0);
  const std::vector<cv::Mat> still = render_motion(*model_, mean, static_angles(3), windows[0], 256);
  EXPECT_EQ(cv::norm(still[0], still[2], cv::NORM_L1), 0);
  EXPECT_THROW(render_motion(*model_, mean, static_angles(4), windows[0], 256), pony::Error);  // posed for 3 frames
}

TEST(MotionBaselines, RandomAnglesStayWithinTheConstraints) {
  const AngleConstraints c = articulation_options(config::preset_config("tiny")).constraints;
  const Tensor scale = angle_constraint_scale(c);
  Rng rng(7);
  const Tensor a = random_angles(50, c, rng);
  ASSERT_EQ(a.shape(), Shape({50, 20, 3}));
  double largest_x = 0;
  for (int64_t i = 0; i < a.numel(); ++i) {
    EXPECT_LE(std::abs(a[i]), scale[i % 60] + 1e-7) << i;
    if (i % 3 == 0) largest_x = std::max(largest_x, double(std::abs(a[i])));
  }
  EXPECT_GT(largest_x, 0.9 * scale[0]);  // the range is used, not just its centre
  for (int64_t i = 0; i < 60; ++i) EXPECT_EQ(static_angles(4)[i], 0);
}

TEST(MotionBaselines, ModelWithoutVaeIsRefused) {
  // Refused before anything is read: no data is needed.
  train::PonymationModel plain(config::preset_config("tiny"), false, false);
  try {
    evaluate_motion(plain, kIter, "/nonexistent", "test", {}, {}, {}, "run/ckpt-42");
    FAIL() << "expected pony::Error";
  } catch (const pony::Error& e) {
    EXPECT_NE(std::string(e.what()).find("run/ckpt-42"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("VAE"), std::string::npos) << e.what();
  }
}

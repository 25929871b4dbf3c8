// predict_split_test.cpp: predictions are stated at the dataset's resolution. A model that renders
// smaller than its data (the cpu preset's 128 on 256 crops) gives no mask, so that the metrics
// ray-cast its mesh at the ground truth's size; a model at the data's size keeps its rendered mask.
// The articulation-headroom diagnostic (PredictOptions::fit_angle_steps) fits each frame's angles
// and leaves the model as it was; with fit_camera_lr, the camera's correction is fitted too.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "autodiff/error.h"
#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/eval/eval_types.h"
#include "core/eval/mask_iou.h"
#include "core/synth/synth.h"
#include "core/train/predict_frames.h"
#include "core/train/stack_clips.h"
#include "render/skeleton_angles.h"

namespace fs = std::filesystem;
using namespace pony;

namespace {

fs::path make_dataset(const std::string& name, int size) {
  const fs::path data = fs::temp_directory_path() / ("pony_predict_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(data);
  data::run_synth(data::synth_options_from_strings({{"sequences", "1"},
                                                    {"test-sequences", "1"},
                                                    {"assets", "1"},
                                                    {"frames", "3"},
                                                    {"size", std::to_string(size)},
                                                    {"seed", "4"},
                                                    {"out", data.string()},
                                                    {"quiet", "1"}}));
  return data;
}

// The test split's first two-frame window, in order, at the model's render size.
FrameBatch first_test_window(const fs::path& root, const config::RunConfig& cfg) {
  data::ScanOptions so;
  so.features_optional = true;
  const data::DatasetIndex index = data::scan_dataset(root, "test", so);
  data::LoaderOptions lo;
  lo.frames = 2;
  lo.image_size = cfg.render.image_size;
  lo.shuffle = false;
  lo.threads = 0;
  return train::stack_clips({data::load_clip(index, data::Sample{0, 0}, lo, false)});
}

}  // namespace

TEST(PredictSplit, PredictionsAreAtTheDatasetResolution) {
  const config::RunConfig cfg = config::preset_config("tiny");
  const int model_size = cfg.render.image_size;
  const fs::path larger = make_dataset("larger", 2 * model_size);
  train::PonymationModel model(cfg, false);
  const std::vector<eval::FramePrediction> p = train::predict_split(model, 0, larger, "test", {.batch = 2});
  ASSERT_EQ(p.size(), 3u);
  for (const eval::FramePrediction& f : p) {
    EXPECT_EQ(f.image_size, 2 * model_size);
    EXPECT_TRUE(f.mask.empty());  // a 32x32 mask is not a 64x64 one
  }
  // The metric renders the mesh at the truth's size instead of refusing the frames.
  const std::vector<eval::FrameTruth> truths = eval::load_split_truth(larger, "test");
  const eval::MaskIouResult iou = eval::mean_mask_iou(p, truths, {});
  EXPECT_EQ(iou.rendered, 3);
  EXPECT_GE(iou.mean, 0.0);
  EXPECT_LE(iou.mean, 1.0);
  fs::remove_all(larger);

  const fs::path same = make_dataset("same", model_size);
  const std::vector<eval::FramePrediction> q = train::predict_split(model, 0, same, "test", {.batch = 2});
  ASSERT_EQ(q.size(), 3u);
  for (const eval::FramePrediction& f : q) {
    EXPECT_EQ(f.image_size, model_size);
    ASSERT_FALSE(f.mask.empty());
    EXPECT_EQ(f.mask.cols, model_size);
  }
  fs::remove_all(same);
}

TEST(PredictSplit, RawFromAnglesInvertsTheConstraints) {
  const AngleConstraints c{true, false};
  Rng rng(3);
  const Tensor raw = Tensor::uniform(Shape{2, 20, 3}, rng, -8, 8);
  Tape tape;
  const Tensor angles = constrain_bone_angles(tape.constant(raw), c).value();
  const Tensor back = train::raw_from_angles(angles, c);
  const Tensor scale = angle_constraint_scale(c);
  for (int64_t i = 0; i < raw.numel(); ++i) {
    if (scale[i % scale.numel()] == 0) EXPECT_EQ(back[i], 0) << i;
    else EXPECT_NEAR(back[i], raw[i], 1e-3) << i;
  }
}

TEST(PredictSplit, FittingAnglesLowersTheLossAndLeavesTheModelAsItWas) {
  const config::RunConfig cfg = config::preset_config("tiny");
  const fs::path root = make_dataset("fit", cfg.render.image_size);
  train::PonymationModel model(cfg, false);
  model.params().freeze("sdf");  // a frozen prefix must stay frozen, the rest trainable
  const std::vector<real> before(model.params().values().begin(), model.params().values().end());

  const FrameBatch fb = first_test_window(root, cfg);
  Rng rng(5);
  const Tensor start = Tensor::uniform(Shape{fb.frames(), 20, 3}, rng, -2, 2);
  const int64_t iter = cfg.schedule.articulation_iter;

  const train::AngleFit none = train::fit_bone_angles(model, iter, fb, start, 0, 0.3);
  EXPECT_EQ(none.first_loss, none.last_loss);
  EXPECT_EQ(std::vector<real>(none.raw.values().begin(), none.raw.values().end()),
            std::vector<real>(start.values().begin(), start.values().end()));

  const train::AngleFit fit = train::fit_bone_angles(model, iter, fb, start, 15, 0.3);
  EXPECT_EQ(fit.first_loss, none.first_loss);
  EXPECT_LT(fit.last_loss, fit.first_loss);
  double moved = 0;
  for (int64_t i = 0; i < start.numel(); ++i) moved = std::max(moved, double(std::abs(fit.raw[i] - start[i])));
  EXPECT_GT(moved, 0.5);  // Adam's first steps alone move a raw angle by about lr each

  const std::vector<real> after(model.params().values().begin(), model.params().values().end());
  EXPECT_EQ(after, before);
  for (Param* p : model.params().under("")) EXPECT_EQ(p->frozen(), p->name().rfind("sdf.", 0) == 0) << p->name();

  // Through predict_split, the fitted frames differ from the network's.
  const auto plain = train::predict_split(model, iter, root, "test", {.batch = 2});
  const auto fitted = train::predict_split(model, iter, root, "test", {.batch = 2, .fit_angle_steps = 5});
  ASSERT_EQ(plain.size(), fitted.size());
  ASSERT_FALSE(fitted[0].angles.empty());
  EXPECT_NE(plain[0].angles, fitted[0].angles);
  fs::remove_all(root);
}

TEST(PredictSplit, CameraCorrectionRotatesInTheObjectFrameAndTranslates) {
  Tape tape;
  Tensor w(Shape{2, 4, 4});
  for (int64_t n = 0; n < 2; ++n) {  // a rotation about z by n + 0.3, translation (n, 2, -10)
    const double a = double(n) + 0.3;
    real* m = w.data() + 16 * n;
    m[0] = real(std::cos(a)), m[1] = real(-std::sin(a)), m[4] = real(std::sin(a)), m[5] = real(std::cos(a));
    m[10] = 1, m[3] = real(n), m[7] = 2, m[11] = -10, m[15] = 1;
  }
  const Var w2c = tape.constant(w);
  // Zero is the identity, bit for bit.
  const Tensor same = train::correct_camera(w2c, tape.constant(Tensor(Shape{2, 6}))).value();
  for (int64_t i = 0; i < w.numel(); ++i) EXPECT_EQ(same[i], w[i]) << i;
  // A quarter turn about the object's y axis: R' = R Ry(pi/2), and Ry(pi/2) e_z = e_x, so R' e_z
  // = R e_x; and t' = t + c_t.
  Tensor c(Shape{2, 6});
  for (int64_t n = 0; n < 2; ++n) c[6 * n + 1] = real(1.5707963267948966), c[6 * n + 3] = 1, c[6 * n + 4] = -2, c[6 * n + 5] = 3;
  const Tensor out = train::correct_camera(w2c, tape.constant(c)).value();
  for (int64_t n = 0; n < 2; ++n) {
    const real* a = w.data() + 16 * n;
    const real* b = out.data() + 16 * n;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(b[i * 4 + 2], a[i * 4 + 0], 1e-6) << n << " row " << i;  // R' e_z = R e_x
    EXPECT_NEAR(b[3], a[3] + 1, 1e-6);
    EXPECT_NEAR(b[7], a[7] - 2, 1e-6);
    EXPECT_NEAR(b[11], a[11] + 3, 1e-6);
    for (int j = 0; j < 4; ++j) EXPECT_EQ(b[12 + j], a[12 + j]);
  }
  EXPECT_THROW(train::correct_camera(w2c, tape.constant(Tensor(Shape{2, 5}))), Error);
}

TEST(PredictSplit, FittingTheCameraTooLowersTheLossAndMovesTheView) {
  const config::RunConfig cfg = config::preset_config("tiny");
  const fs::path root = make_dataset("fitcam", cfg.render.image_size);
  train::PonymationModel model(cfg, false);
  const int64_t iter = cfg.schedule.articulation_iter;
  const auto angles_only = train::predict_split(model, iter, root, "test", {.batch = 2, .fit_angle_steps = 5});
  const auto with_camera =
      train::predict_split(model, iter, root, "test", {.batch = 2, .fit_angle_steps = 5, .fit_camera_lr = 0.02});
  ASSERT_EQ(angles_only.size(), with_camera.size());
  double moved = 0;
  for (size_t k = 0; k < with_camera.size(); ++k)
    moved = std::max(moved, std::abs(with_camera[k].azimuth_deg - angles_only[k].azimuth_deg));
  EXPECT_GT(moved, 0.1);  // five steps of 0.02 rad can turn the view by up to 5.7 degrees

  const FrameBatch fb = first_test_window(root, cfg);
  const Tensor start(Shape{fb.frames(), 20, 3});
  const train::AngleFit fit = train::fit_bone_angles(model, iter, fb, start, 15, 0.3, 0.02);
  ASSERT_EQ(fit.camera.shape(), Shape({fb.frames(), 6}));
  EXPECT_LT(fit.last_loss, fit.first_loss);
  double step = 0;
  for (int64_t i = 0; i < fit.camera.numel(); ++i) step = std::max(step, double(std::abs(fit.camera[i])));
  EXPECT_GT(step, 0.05);
  EXPECT_THROW(train::fit_bone_angles(model, iter, fb, start, 1, 0.3, -1), Error);
  fs::remove_all(root);
}

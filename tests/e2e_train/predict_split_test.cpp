// predict_split_test.cpp: predictions are stated at the dataset's resolution. A model that renders
// smaller than its data (the cpu preset's 128 on 256 crops) gives no mask, so that the metrics
// ray-cast its mesh at the ground truth's size; a model at the data's size keeps its rendered mask.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "core/config/run_config.h"
#include "core/eval/eval_types.h"
#include "core/eval/mask_iou.h"
#include "core/synth/synth.h"
#include "core/train/predict_frames.h"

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

}  // namespace

TEST(PredictSplit, PredictionsAreAtTheDatasetResolution) {
  const config::RunConfig cfg = config::preset_config("tiny");
  const int model_size = cfg.render.image_size;
  const fs::path larger = make_dataset("larger", 2 * model_size);
  train::PonymationModel model(cfg, false);
  const std::vector<eval::FramePrediction> p = train::predict_split(model, 0, larger, "test", 2);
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
  const std::vector<eval::FramePrediction> q = train::predict_split(model, 0, same, "test", 2);
  ASSERT_EQ(q.size(), 3u);
  for (const eval::FramePrediction& f : q) {
    EXPECT_EQ(f.image_size, model_size);
    ASSERT_FALSE(f.mask.empty());
    EXPECT_EQ(f.mask.cols, model_size);
  }
  fs::remove_all(same);
}

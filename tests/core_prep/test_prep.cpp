// test_prep.cpp: run_prep end to end on the rendered scene of scene.h, and its bad-input errors.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"
#include "core/prep/prep.h"
#include "nn/params.h"
#include "nn/safetensors.h"
#include "nn/vit.h"
#include "scene.h"

namespace fs = std::filesystem;
using namespace pony::data;
using pony::test::Scene;

namespace {

struct OutSequence {
  std::string name;
  int instance = 0;
  std::vector<BoxRecord> boxes;  // in file order
  std::vector<fs::path> rgb, mask;
};

std::vector<OutSequence> read_output(const fs::path& split_dir) {
  std::vector<OutSequence> out;
  for (const auto& e : fs::directory_iterator(split_dir)) {
    OutSequence s;
    s.name = e.path().filename().string();
    // <prefix>_<instance>_<segment>
    const auto last = s.name.rfind('_'), prev = s.name.rfind('_', last - 1);
    s.instance = std::stoi(s.name.substr(prev + 1, last - prev - 1));
    std::vector<fs::path> boxes;
    for (const auto& f : fs::directory_iterator(e.path())) {
      const std::string n = f.path().filename().string();
      if (n.ends_with("_box.txt")) boxes.push_back(f.path());
    }
    std::sort(boxes.begin(), boxes.end());
    for (const auto& b : boxes) {
      const std::string stem = b.filename().string().substr(0, b.filename().string().size() - 8);
      s.boxes.push_back(read_box(b));
      s.rgb.push_back(b.parent_path() / (stem + "_rgb.png"));
      s.mask.push_back(b.parent_path() / (stem + "_mask.png"));
    }
    out.push_back(std::move(s));
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  return out;
}

std::set<int64_t> frames_of(const std::vector<OutSequence>& seqs, int instance) {
  std::set<int64_t> f;
  for (const auto& s : seqs)
    if (s.instance == instance)
      for (const auto& b : s.boxes) f.insert(b.frame_id);
  return f;
}

std::string error_of(const PrepOptions& o) {
  try {
    run_prep(o);
  } catch (const pony::Error& e) {
    return e.what();
  }
  return "";
}

class PrepTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("pony_core_prep_" + std::to_string(getpid()));
    fs::remove_all(root_);
    scene_ = new Scene(pony::test::make_scene(root_ / "scene"));
  }
  static void TearDownTestSuite() {
    delete scene_;
    scene_ = nullptr;
    fs::remove_all(root_);
  }
  PrepOptions options(const std::string& out_name) const {
    PrepOptions o;
    o.video = scene_->video;
    o.masks = scene_->masks;
    o.out = root_ / out_name;
    o.name = "clip";
    o.size = 64;
    o.min_motion = 1.0;
    o.smooth = 5;
    o.min_length = 5;
    o.margin = 0.1;
    o.progress = Progress::Mode::kQuiet;
    return o;
  }
  // A copy of the scene's masks that a test may damage.
  fs::path copy_masks(const std::string& name) const {
    const fs::path dir = root_ / name;
    fs::remove_all(dir);
    fs::copy(scene_->masks, dir);
    return dir;
  }
  // Nothing of a failed run may be left in the dataset folder.
  static void expect_nothing_written(const fs::path& out) {
    if (!fs::exists(out)) return;
    for (const auto& e : fs::recursive_directory_iterator(out)) {
      ADD_FAILURE() << "left behind: " << e.path();
    }
  }
  static inline fs::path root_;
  static inline Scene* scene_ = nullptr;
};

TEST_F(PrepTest, TwoTracksCrossingAndStaticStretchDropped) {
  const PrepOptions o = options("out_main");
  const PrepSummary summary = run_prep(o);
  std::printf("%s", format_summary(summary).c_str());

  EXPECT_EQ(summary.frames, Scene::kFrames);
  EXPECT_EQ(summary.mask_layout, "label");
  ASSERT_EQ(summary.instances.size(), 2u);
  EXPECT_EQ(summary.instances[0].id, 1);
  EXPECT_EQ(summary.instances[1].id, 2);

  const auto seqs = read_output(o.out / "train");
  const auto f1 = frames_of(seqs, 1), f2 = frames_of(seqs, 2);
  // The discs touch in frames 7..13: no crop of either animal there.
  for (int t = 7; t <= 13; ++t) {
    EXPECT_FALSE(f1.count(t)) << "animal 1 kept at crossing frame " << t;
    EXPECT_FALSE(f2.count(t)) << "animal 2 kept at crossing frame " << t;
  }
  // Animal 2 stands still in frames 17..30 (frame 16 still moved from 15): dropped for low motion.
  for (int t = 17; t <= 30; ++t) EXPECT_FALSE(f2.count(t)) << "static frame " << t << " kept";
  EXPECT_GE(summary.instances[1].plan.dropped_motion, 14);
  // The moving stretches far from the crossing are kept.
  for (int t = 31; t <= 39; ++t) EXPECT_TRUE(f2.count(t)) << "animal 2 moving frame " << t << " dropped";
  for (int t = 17; t <= 39; ++t) EXPECT_TRUE(f1.count(t)) << "animal 1 moving frame " << t << " dropped";
  for (int t = 0; t <= 4; ++t) {
    EXPECT_TRUE(f1.count(t)) << "animal 1 frame " << t << " dropped";
    EXPECT_TRUE(f2.count(t)) << "animal 2 frame " << t << " dropped";
  }
  EXPECT_EQ(summary.instances[0].plan.dropped_motion, 0);
  // Animal 1: one segment before and one after the crossing; animal 2: before the crossing and
  // after the static stretch (the two moving frames between crossing and stop are too short).
  EXPECT_EQ(summary.instances[0].sequences.size(), 2u);
  EXPECT_EQ(summary.instances[1].sequences.size(), 2u);
  EXPECT_GT(summary.instances[1].plan.dropped_short, 0);

  int64_t files = 0;
  for (const auto& s : seqs) {
    ASSERT_GE(s.boxes.size(), size_t(o.min_length)) << s.name;
    for (size_t i = 0; i < s.boxes.size(); ++i) {
      const BoxRecord& b = s.boxes[i];
      ++files;
      // Frames within a sequence are consecutive video frames.
      if (i) {
        EXPECT_EQ(b.frame_id, s.boxes[i - 1].frame_id + 1) << s.name;
      }
      EXPECT_EQ(b.full_w, Scene::kWidth);
      EXPECT_EQ(b.full_h, Scene::kHeight);
      EXPECT_EQ(b.crop_w, b.crop_h) << "crop not square in " << s.name;
      EXPECT_GT(b.sharpness, 0);
      const cv::Mat rgb = read_image_rgb(s.rgb[i]), mask = read_image_grey(s.mask[i]);
      EXPECT_EQ(rgb.cols, o.size);
      EXPECT_EQ(rgb.rows, o.size);
      EXPECT_EQ(mask.cols, o.size);
      EXPECT_EQ(mask.rows, o.size);
      // The crop holds the animal's true centre, and the mask is foreground there.
      const auto& c = (s.instance == 1 ? scene_->centre1 : scene_->centre2)[size_t(b.frame_id)];
      EXPECT_GT(c[0], b.crop_x0);
      EXPECT_LT(c[0], b.crop_x0 + b.crop_w);
      EXPECT_GT(c[1], b.crop_y0);
      EXPECT_LT(c[1], b.crop_y0 + b.crop_h);
      const int u = int((c[0] - b.crop_x0) / b.crop_w * o.size), v = int((c[1] - b.crop_y0) / b.crop_h * o.size);
      EXPECT_GT(mask.at<uint8_t>(v, u), kMaskForegroundByte) << s.name << " frame " << b.frame_id;
      // The crop is the box (side = 2 r) plus 10 % margin per side, within the mask jitter.
      EXPECT_NEAR(b.crop_w, 1.2 * (2 * Scene::kRadius + 1), 6) << s.name;
    }
  }
  int64_t kept = 0;
  for (const auto& is : summary.instances) kept += is.plan.kept;
  EXPECT_EQ(files, kept);
  EXPECT_EQ(files, summary.frames_written);

  // No feature files, no staging folder left.
  for (const auto& e : fs::recursive_directory_iterator(o.out)) {
    EXPECT_EQ(e.path().string().find("_feat16"), std::string::npos) << e.path();
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
  }
  std::ifstream in(o.out / "dataset.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["source"], "video");
  EXPECT_EQ(j["image_size"], 64);
  EXPECT_NEAR(j["fps"].get<double>(), Scene::kFps, 1e-6);
  EXPECT_EQ(j["feature"], "none");
}

TEST_F(PrepTest, BoxesAreSmoothedOverTime) {
  PrepOptions o = options("out_smooth");
  o.smooth = 7;
  run_prep(o);
  const auto seqs = read_output(o.out / "train");
  // The raw mask boxes jitter (radius +-2 px per frame): their side's second difference reaches
  // several pixels; the written crops' centre and side must be much steadier.
  double raw_max = 0;
  for (size_t t = 1; t + 1 < scene_->mask_radius1.size(); ++t)
    raw_max = std::max(raw_max, 2.0 * std::abs(scene_->mask_radius1[t - 1] - 2 * scene_->mask_radius1[t] +
                                               scene_->mask_radius1[t + 1]));
  ASSERT_GE(raw_max, 8.0);  // the scene really jitters
  for (const auto& s : seqs) {
    for (size_t i = 1; i + 1 < s.boxes.size(); ++i) {
      const auto& a = s.boxes[i - 1];
      const auto& b = s.boxes[i];
      const auto& c = s.boxes[i + 1];
      const double side2 = a.crop_w - 2 * b.crop_w + c.crop_w;
      const double cx2 = (a.crop_x0 + a.crop_w / 2) - 2 * (b.crop_x0 + b.crop_w / 2) + (c.crop_x0 + c.crop_w / 2);
      const double cy2 = (a.crop_y0 + a.crop_h / 2) - 2 * (b.crop_y0 + b.crop_h / 2) + (c.crop_y0 + c.crop_h / 2);
      // Whole-pixel rounding of the crop alone can give 2 px (4 x 0.5); the Gaussian over 7 frames
      // leaves under 1 px of this scene's jitter (14 px unsmoothed).
      EXPECT_LE(std::abs(side2), 3.0) << s.name << " at " << b.frame_id;
      EXPECT_LE(std::abs(cx2), 3.0) << s.name << " at " << b.frame_id;
      EXPECT_LE(std::abs(cy2), 3.0) << s.name << " at " << b.frame_id;
    }
  }
}

TEST_F(PrepTest, PerInstanceLayoutGivesTheSameSequences) {
  PrepOptions labels = options("out_labels"), per = options("out_per_instance");
  per.masks = root_ / "masks_per_instance";
  pony::test::write_per_instance_masks(*scene_, per.masks);
  const auto a = run_prep(labels), b = run_prep(per);
  EXPECT_EQ(b.mask_layout, "per-instance");
  ASSERT_EQ(a.instances.size(), b.instances.size());
  for (size_t i = 0; i < a.instances.size(); ++i) {
    EXPECT_EQ(a.instances[i].id, b.instances[i].id);
    ASSERT_EQ(a.instances[i].sequences.size(), b.instances[i].sequences.size());
    for (size_t k = 0; k < a.instances[i].sequences.size(); ++k) {
      EXPECT_EQ(a.instances[i].sequences[k].first_frame, b.instances[i].sequences[k].first_frame);
      EXPECT_EQ(a.instances[i].sequences[k].frames, b.instances[i].sequences[k].frames);
    }
  }
}

TEST_F(PrepTest, MinMotionZeroKeepsTheStaticStretch) {
  PrepOptions o = options("out_nomotion");
  o.min_motion = 0;
  const auto s = run_prep(o);
  const auto f2 = frames_of(read_output(o.out / "train"), 2);
  for (int t = 17; t <= 30; ++t) {
    EXPECT_TRUE(f2.count(t)) << t;
  }
  EXPECT_EQ(s.instances[1].plan.dropped_motion, 0);
}

TEST_F(PrepTest, MissingWeightsFileIsAnErrorNamingIt) {
  PrepOptions o = options("out_weights_missing");
  o.weights = root_ / "no_such_vit.safetensors";
  EXPECT_NE(error_of(o).find("no_such_vit.safetensors"), std::string::npos);
  expect_nothing_written(o.out);
}

// A small random ViT (timm names) written the way a converted DINO checkpoint would be.
fs::path write_small_vit(const fs::path& path) {
  pony::ViTOptions vo;
  vo.depth = 1;
  vo.dim = 32;
  vo.heads = 2;
  vo.mlp_hidden = 64;
  vo.pos_grid = 4;
  pony::ParamStore store;
  pony::Rng rng(5);
  pony::ViT vit(store.scope(""), vo, rng);
  store.finalize();
  pony::SafeTensorsWriter w;
  for (const auto& p : store) w.add(p.name(), p.shape(), p.values());
  w.set_metadata("num_heads", "2");
  w.write(path.string());
  return path;
}

TEST_F(PrepTest, WeightsWriteFeat16OfEveryCrop) {
  PrepOptions o = options("out_weights");
  o.size = 64;  // 8x8 tokens
  o.weights = write_small_vit(root_ / "small_vit.safetensors");
  const PrepSummary summary = run_prep(o);
  EXPECT_GT(summary.feature_patches, 0);
  const auto seqs = read_output(o.out / "train");
  ASSERT_FALSE(seqs.empty());
  int frames = 0, foreground = 0, background = 0;
  for (const auto& seq : seqs)
    for (size_t i = 0; i < seq.rgb.size(); ++i) {
      const std::string stem = seq.rgb[i].string().substr(0, seq.rgb[i].string().size() - 8);
      const cv::Mat tiles = read_image_rgb(stem + "_feat16.png");
      ASSERT_EQ(tiles.rows, 8) << stem;
      ASSERT_EQ(tiles.cols, 6 * 8) << stem;
      const std::vector<float> t = decode_feat16_targets(tiles);
      for (int p = 0; p < 64; ++p) {
        double norm2 = 0;
        for (int c = 0; c < 16; ++c) {
          const double f = double(t[size_t(p * 16 + c)]) * 255.0 / 127.0 - 1.0;
          norm2 += f * f;
        }
        // Foreground patches are unit vectors (up to the 1/127 quantisation); background is 0.
        if (norm2 > 0.5) {
          EXPECT_NEAR(std::sqrt(norm2), 1.0, 0.03) << stem << " patch " << p;
          ++foreground;
        } else {
          EXPECT_LT(norm2, 1e-3) << stem << " patch " << p;
          ++background;
        }
      }
      ++frames;
    }
  EXPECT_EQ(frames, summary.frames_written);
  EXPECT_GT(foreground, 0);
  EXPECT_GT(background, 0);
  std::ifstream in(o.out / "dataset.json");
  EXPECT_EQ(nlohmann::json::parse(in).at("feature"), "dino-pca16");
}

TEST_F(PrepTest, MissingInputsNameTheFile) {
  PrepOptions o = options("out_missing");
  o.video = root_ / "no_such_video.avi";
  EXPECT_NE(error_of(o).find("no_such_video.avi"), std::string::npos);
  o = options("out_missing");
  o.masks = root_ / "no_such_masks";
  EXPECT_NE(error_of(o).find("no_such_masks"), std::string::npos);
  expect_nothing_written(o.out);
}

TEST_F(PrepTest, UnreadableVideoNamesTheFile) {
  const fs::path bad = root_ / "garbage.avi";
  std::ofstream(bad) << "this is not a video at all, just text pretending to be one";
  PrepOptions o = options("out_garbage");
  o.video = bad;
  const std::string e = error_of(o);
  EXPECT_NE(e.find("garbage.avi"), std::string::npos) << e;
  expect_nothing_written(o.out);
}

TEST_F(PrepTest, MaskCountMismatchIsAnError) {
  PrepOptions o = options("out_count");
  o.masks = copy_masks("masks_short");
  fs::remove(o.masks / "frame_0039.png");
  std::string e = error_of(o);
  EXPECT_NE(e.find("masks_short"), std::string::npos) << e;
  EXPECT_NE(e.find("39"), std::string::npos) << e;
  EXPECT_NE(e.find("40"), std::string::npos) << e;
  expect_nothing_written(o.out);
  // More masks than frames.
  fs::copy_file(o.masks / "frame_0038.png", o.masks / "frame_0039.png");
  fs::copy_file(o.masks / "frame_0038.png", o.masks / "frame_0040.png");
  e = error_of(o);
  EXPECT_NE(e.find("41"), std::string::npos) << e;
  expect_nothing_written(o.out);
}

TEST_F(PrepTest, WrongMaskSizeNamesTheFile) {
  PrepOptions o = options("out_size");
  o.masks = copy_masks("masks_size");
  cv::imwrite((o.masks / "frame_0030.png").string(), cv::Mat(60, 80, CV_8UC1, cv::Scalar(0)));
  const std::string e = error_of(o);
  EXPECT_NE(e.find("frame_0030.png"), std::string::npos) << e;
  EXPECT_NE(e.find("160x120"), std::string::npos) << e;
  expect_nothing_written(o.out);
}

TEST_F(PrepTest, CorruptMaskNamesTheFile) {
  PrepOptions o = options("out_corrupt");
  o.masks = copy_masks("masks_corrupt");
  // A PNG cut short: the header survives, the image data does not. The last frame, so that the
  // error comes after everything else has been read and measured.
  const fs::path p = o.masks / "frame_0039.png";
  fs::resize_file(p, 40);
  const std::string e = error_of(o);
  EXPECT_NE(e.find("frame_0039.png"), std::string::npos) << e;
  expect_nothing_written(o.out);
}

TEST_F(PrepTest, ColourLabelMaskIsRejected) {
  PrepOptions o = options("out_colour");
  o.masks = copy_masks("masks_colour");
  cv::Mat colour(Scene::kHeight, Scene::kWidth, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::circle(colour, cv::Point(40, 40), 10, cv::Scalar(0, 0, 128), cv::FILLED);
  cv::imwrite((o.masks / "frame_0005.png").string(), colour);
  const std::string e = error_of(o);
  EXPECT_NE(e.find("frame_0005.png"), std::string::npos) << e;
  expect_nothing_written(o.out);
}

TEST_F(PrepTest, ExistingDatasetOfAnotherSizeIsRefused) {
  PrepOptions o = options("out_existing");
  fs::create_directories(o.out);
  std::ofstream(o.out / "dataset.json") << R"({"source": "video", "image_size": 128})";
  const std::string e = error_of(o);
  EXPECT_NE(e.find("image_size"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(o.out / "train"));
  // Same size: accepted, and a second run over the same output replaces its sequences.
  std::ofstream(o.out / "dataset.json") << R"({"source": "video", "image_size": 64})";
  const auto first = run_prep(o);
  const auto second = run_prep(o);
  EXPECT_EQ(read_output(o.out / "train").size(), second.instances[0].sequences.size() + second.instances[1].sequences.size());
  EXPECT_EQ(first.frames_written, second.frames_written);
}

TEST_F(PrepTest, BadOptionsAreErrors) {
  PrepOptions o = options("out_opts");
  o.split = "val";
  EXPECT_NE(error_of(o).find("--split"), std::string::npos);
  o = options("out_opts");
  o.size = 0;
  EXPECT_NE(error_of(o).find("--size"), std::string::npos);
  o = options("out_opts");
  o.name = "../escape";
  EXPECT_NE(error_of(o).find("--name"), std::string::npos);
  expect_nothing_written(o.out);
}

}  // namespace

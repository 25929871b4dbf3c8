// dataset_builder.h: writes tiny datasets in the DATA.md layout into a temporary directory for
// the loader tests (all images are a few pixels wide so that every test runs in milliseconds).
#pragma once
#include <atomic>
#include <filesystem>
#include <random>
#include <string>
#include <unistd.h>
#include <vector>

#include <opencv2/core.hpp>

#include "core/data/dataset_format.h"
#include "tests/common/temp_dir.h"

namespace pony::data::testing {

namespace fs = std::filesystem;

using TempDir = pony::test::TempDir;

struct FrameSpec {
  int size = 8;              // RGB and mask are size x size
  int feat_size = 8;         // feat16 tiles are feat_size x feat_size; 0 = no feat16 file
  std::string rgb_ext = ".png";
  std::string box;           // box file text; empty = no box file
  bool gt = false;           // write a _gt.json
  uint32_t seed = 1;         // pixel contents
};

// The mask all builders use: a rectangle of 255 with a one-pixel ring of 128 around it and 0
// elsewhere, so that the dt tests see all three kinds of pixel.
inline cv::Mat test_mask(int size, uint32_t seed) {
  cv::Mat mask(size, size, CV_8UC1, cv::Scalar(0));
  const int x0 = 1 + int(seed % 2), y0 = 2, x1 = size - 2, y1 = size - 1 - int(seed % 3 == 0);
  for (int y = y0 - 1; y <= y1; ++y)
    for (int x = x0 - 1; x <= x1; ++x) mask.at<uint8_t>(y, x) = 128;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) mask.at<uint8_t>(y, x) = 255;
  return mask;
}

inline cv::Mat test_rgb(int size, uint32_t seed) {
  cv::Mat rgb(size, size, CV_8UC3);
  std::mt19937 rng(seed);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      for (int c = 0; c < 3; ++c) rgb.at<cv::Vec3b>(y, x)[c] = uint8_t((x * 20 + y * 7 + c * 50 + rng() % 9) % 256);
  return rgb;
}

// Features in [-1, 1], [h, w, 16].
inline std::vector<float> test_features(int size, uint32_t seed) {
  std::vector<float> f(size_t(size) * size * kFeatureChannels);
  std::mt19937 rng(seed * 7919u + 3u);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (auto& v : f) v = u(rng);
  return f;
}

inline GroundTruth test_ground_truth(int size, int frame) {
  GroundTruth gt;
  gt.asset = "test";
  gt.species = "horse";
  gt.clip = "walk";
  gt.frame = frame;
  gt.image_size = size;
  gt.w2c = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, -3, 0, 0, 0, 1};
  for (int k = 0; k < kNumKeypoints; ++k) {
    gt.keypoints_2d.push_back({0.5 + k * 0.25, 1.0 + k * 0.125, double(k % 2)});
    gt.keypoints_3d.push_back({double(k), 0, 0});
  }
  return gt;
}

inline void write_frame(const fs::path& dir, const std::string& id, const FrameSpec& spec) {
  fs::create_directories(dir);
  write_image_atomic(dir / (id + "_rgb" + spec.rgb_ext), test_rgb(spec.size, spec.seed));
  write_image_atomic(dir / (id + "_mask.png"), test_mask(spec.size, spec.seed));
  if (spec.feat_size > 0) {
    const auto f = test_features(spec.feat_size, spec.seed);
    write_image_atomic(dir / (id + "_feat16.png"), encode_feat16(f.data(), spec.feat_size, spec.feat_size));
  }
  if (!spec.box.empty()) write_text_atomic(dir / (id + "_box.txt"), spec.box);
  if (spec.gt) write_text_atomic(dir / (id + "_gt.json"), ground_truth_to_json(test_ground_truth(spec.size, 0)));
}

inline std::string frame_id(int i) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", i);
  return buf;
}

// A sequence of n frames with ids 000000.. and seeds base_seed + i.
inline void write_sequence(const fs::path& dir, int n, FrameSpec spec, uint32_t base_seed = 1) {
  for (int i = 0; i < n; ++i) {
    spec.seed = base_seed + uint32_t(i);
    write_frame(dir, frame_id(i), spec);
  }
}

}  // namespace pony::data::testing

// test_frame_tensors.cpp: one frame -> tensors on an AnimalMotion-like layout (JPG RGB, features
// at half the RGB resolution, missing boxes, "12_abc" box tokens): shapes, values against hand
// computations (bilinear features, brute-force distances, the valid mask), and the flip.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgcodecs.hpp>

#include "autodiff/error.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/data/frame_tensors.h"
#include "dataset_builder.h"

namespace pony::data {
namespace {

using testing::FrameSpec;
using testing::TempDir;

ScanOptions quiet() {
  ScanOptions o;
  o.on_warning = [](const std::string&) {};
  return o;
}

// Brute-force distance from (x, y) to the nearest pixel where `other` holds.
float brute_distance(const cv::Mat& mask, int x, int y, bool (*other)(uint8_t)) {
  float best = 1e30f;
  for (int v = 0; v < mask.rows; ++v)
    for (int u = 0; u < mask.cols; ++u)
      if (other(mask.at<uint8_t>(v, u))) best = std::min(best, std::hypot(float(u - x), float(v - y)));
  return best;
}

// torch bilinear, align_corners=false, one axis: the two taps and the weight of the second.
void taps(int dst, int in, int out, int& i0, int& i1, float& w) {
  float src = (dst + 0.5f) * float(in) / float(out) - 0.5f;
  if (src < 0) src = 0;
  i0 = int(src);
  i1 = std::min(i0 + 1, in - 1);
  w = src - float(i0);
}

struct AnimalMotionLike : ::testing::Test {
  TempDir tmp;
  static constexpr int kSize = 32, kFeat = 16;
  void SetUp() override {
    const auto seq = tmp.path() / "train" / "horse_0001";
    FrameSpec spec;
    spec.size = kSize;
    spec.feat_size = kFeat;
    spec.rgb_ext = ".jpg";
    testing::write_sequence(seq, 3, spec, 5);  // no box files
    // Frame 1 gets a box whose first token has a suffix, and whose crop pokes out of the frame.
    write_text_atomic(seq / "000001_box.txt", "12_abc -19 0 100 100 70 480 0.5\n");
  }
};

TEST_F(AnimalMotionLike, ShapesAndValuesMatchHandComputations) {
  const DatasetIndex index = scan_dataset(tmp.path(), "train", quiet());
  ASSERT_EQ(index.sequences.size(), 1u);
  ASSERT_EQ(index.sequences[0].frames.size(), 3u);
  EXPECT_EQ(index.image_size, kSize);
  EXPECT_TRUE(index.problems.empty());

  LoaderOptions options;
  options.frames = 3;
  const Clip clip = load_clip(index, {0, 0}, options, false);
  const size_t p = size_t(kSize) * kSize;
  ASSERT_EQ(clip.frames, 3);
  ASSERT_EQ(clip.size, kSize);
  ASSERT_EQ(clip.rgb.size(), 3 * p * 3);
  ASSERT_EQ(clip.mask.size(), 3 * p);
  ASSERT_EQ(clip.dt.size(), 3 * p * 2);
  ASSERT_EQ(clip.valid.size(), 3 * p);
  ASSERT_EQ(clip.feat.size(), 3 * p * kFeatureChannels);
  EXPECT_EQ(clip.frame_ids, (std::vector<std::string>{"000000", "000001", "000002"}));
  EXPECT_EQ(clip.padded, 0);
  EXPECT_FALSE(clip.flipped);

  for (int t = 0; t < 3; ++t) {
    const uint32_t seed = 5 + t;
    const auto dir = tmp.path() / "train" / "horse_0001";
    // RGB: the JPEG's decoded bytes / 255, in RGB order.
    const cv::Mat bgr = cv::imread((dir / (testing::frame_id(t) + "_rgb.jpg")).string(), cv::IMREAD_COLOR);
    for (int y = 0; y < kSize; y += 7)
      for (int x = 0; x < kSize; x += 5)
        for (int c = 0; c < 3; ++c)
          EXPECT_FLOAT_EQ(clip.rgb[((t * p) + y * kSize + x) * 3 + c], bgr.at<cv::Vec3b>(y, x)[2 - c] / 255.0f);
    // Mask and distances against brute force.
    const cv::Mat mask = testing::test_mask(kSize, seed);
    for (int y = 0; y < kSize; ++y) {
      for (int x = 0; x < kSize; ++x) {
        const uint8_t m = mask.at<uint8_t>(y, x);
        const size_t i = t * p + y * kSize + x;
        ASSERT_FLOAT_EQ(clip.mask[i], m / 255.0f);
        const float din = m == 255 ? brute_distance(mask, x, y, [](uint8_t v) { return v != 255; }) : 0.0f;
        const float dout = m == 0 ? brute_distance(mask, x, y, [](uint8_t v) { return v != 0; }) : 0.0f;
        ASSERT_NEAR(clip.dt[2 * i], din, 1e-3) << "dt_in at " << x << "," << y;
        ASSERT_NEAR(clip.dt[2 * i + 1], dout, 1e-3) << "dt_out at " << x << "," << y;
      }
    }
    // Features: bytes of the written tiles, bilinearly upsampled 16 -> 32 by hand.
    const auto f = testing::test_features(kFeat, seed);
    auto byte = [&](int y, int x, int c) { return feat16_byte(f[(size_t(y) * kFeat + x) * kFeatureChannels + c]) / 255.0f; };
    for (auto [y, x] : {std::pair{0, 0}, {0, 31}, {31, 0}, {13, 17}, {6, 25}, {31, 31}}) {
      int y0, y1, x0, x1;
      float wy, wx;
      taps(y, kFeat, kSize, y0, y1, wy);
      taps(x, kFeat, kSize, x0, x1, wx);
      for (int c = 0; c < kFeatureChannels; ++c) {
        const float expected = (1 - wy) * ((1 - wx) * byte(y0, x0, c) + wx * byte(y0, x1, c)) +
                               wy * ((1 - wx) * byte(y1, x0, c) + wx * byte(y1, x1, c));
        EXPECT_NEAR(clip.feat[(t * p + y * kSize + x) * kFeatureChannels + c], expected, 1e-5)
            << "frame " << t << " pixel " << x << "," << y << " channel " << c;
      }
    }
  }

  // Boxes: frames 0 and 2 have none (the reference default), frame 1 has "12_abc ...".
  EXPECT_EQ(clip.boxes[0].crop_w, 512);
  EXPECT_EQ(clip.boxes[0].full_w, 1920);
  EXPECT_EQ(clip.boxes[1].frame_id, 12);
  EXPECT_EQ(clip.boxes[1].crop_x0, -19);
  // Default box: the crop lies well inside the frame, every pixel is valid.
  for (size_t i = 0; i < p; ++i) ASSERT_EQ(clip.valid[i], 1.0f);
  // Frame 1: a margin of 2 px (2% of the 100 px crop); crop column c is valid when
  // 2 <= -19 + c < 70 - 2 and row r when r >= 2; "nearest" to 32 samples source floor(d * 3.125),
  // so columns 7..27 and rows from 1 (a margin of 0 or 3 px would move a column edge).
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x)
      ASSERT_EQ(clip.valid[p + y * kSize + x], (y >= 1 && x >= 7 && x <= 27) ? 1.0f : 0.0f) << x << "," << y;
}

TEST(FrameTensors, OnlyByte255IsForegroundAndOnlyZeroIsBackground) {
  cv::Mat mask(5, 5, CV_8UC1, cv::Scalar(0));
  mask.at<uint8_t>(2, 2) = 255;
  mask.at<uint8_t>(2, 3) = 254;  // neither foreground nor background for the distances
  std::vector<float> dt(5 * 5 * 2);
  distance_transforms(mask, dt.data());
  auto at = [&](int x, int y, int c) { return dt[(y * 5 + x) * 2 + c]; };
  EXPECT_FLOAT_EQ(at(2, 2, 0), 1.0f);  // next to non-255 pixels
  EXPECT_FLOAT_EQ(at(3, 2, 0), 0.0f);
  EXPECT_FLOAT_EQ(at(3, 2, 1), 0.0f);  // 254 is not background either
  EXPECT_FLOAT_EQ(at(0, 2, 1), 2.0f);  // two pixels from the 255 pixel
  EXPECT_FLOAT_EQ(at(4, 2, 1), 1.0f);  // one pixel from the 254 pixel
  EXPECT_NEAR(at(4, 4, 1), std::sqrt(5.0f), 1e-4);  // to (3, 2)
}

TEST(FrameTensors, MaskNearestUsesPixelCentres) {
  // PIL NEAREST picks floor((d + 0.5) * in / out): downscaling 4 -> 2 takes columns 1 and 3.
  cv::Mat mask(4, 4, CV_8UC1);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) mask.at<uint8_t>(y, x) = uint8_t(10 * y + x);
  const cv::Mat small = resize_mask_nearest(mask, 2);
  EXPECT_EQ(small.at<uint8_t>(0, 0), 11);
  EXPECT_EQ(small.at<uint8_t>(1, 1), 33);
  const cv::Mat big = resize_mask_nearest(mask, 8);
  for (int x = 0; x < 8; ++x) EXPECT_EQ(big.at<uint8_t>(0, x), x / 2);
}

TEST(FrameTensors, FlipMirrorsEveryMapTheBoxAndTheKeypoints) {
  TempDir tmp;
  FrameSpec spec;
  spec.size = 12;
  spec.feat_size = 6;
  spec.gt = true;
  spec.box = "3 -10 5 40 40 200 100 1\n";
  testing::write_sequence(tmp.path() / "train" / "a", 2, spec, 3);
  const DatasetIndex index = scan_dataset(tmp.path(), "train", quiet());
  LoaderOptions options;
  options.frames = 2;
  const Clip plain = load_clip(index, {0, 0}, options, false);
  const Clip flipped = load_clip(index, {0, 0}, options, true);
  EXPECT_TRUE(flipped.flipped);
  const int s = 12;
  auto check = [&](const std::vector<float>& a, const std::vector<float>& b, int channels, const char* what) {
    ASSERT_EQ(a.size(), b.size()) << what;
    ASSERT_EQ(a.size(), size_t(2) * s * s * channels) << what;
    for (int t = 0; t < 2; ++t)
      for (int y = 0; y < s; ++y)
        for (int x = 0; x < s; ++x)
          for (int c = 0; c < channels; ++c)
            ASSERT_EQ(a[((size_t(t) * s + y) * s + x) * channels + c],
                      b[((size_t(t) * s + y) * s + (s - 1 - x)) * channels + c])
                << what << " at " << t << "," << x << "," << y << "," << c;
  };
  check(plain.rgb, flipped.rgb, 3, "rgb");
  check(plain.mask, flipped.mask, 1, "mask");
  check(plain.dt, flipped.dt, 2, "dt");
  check(plain.valid, flipped.valid, 1, "valid");
  check(plain.feat, flipped.feat, kFeatureChannels, "feat");
  // The crop pokes out on the left, so the valid mask is not symmetric: the check above is real.
  EXPECT_EQ(plain.valid[0], 0.0f);
  EXPECT_EQ(plain.valid[s - 1], 1.0f);
  // Box: x0 -> full_w - x0 - w = 200 + 10 - 40.
  EXPECT_EQ(flipped.boxes[0].crop_x0, 170);
  EXPECT_EQ(flipped.boxes[0].crop_y0, plain.boxes[0].crop_y0);
  // Keypoints: u -> S - u, left_* and right_* swapped.
  ASSERT_TRUE(plain.ground_truth[0] && flipped.ground_truth[0]);
  const auto& a = plain.ground_truth[0]->keypoints_2d;
  const auto& b = flipped.ground_truth[0]->keypoints_2d;
  auto index_of = [](const std::string& name) {
    for (int i = 0; i < kNumKeypoints; ++i)
      if (name == kKeypointNames[i]) return i;
    return -1;
  };
  for (int i = 0; i < kNumKeypoints; ++i) {
    std::string name = kKeypointNames[i], partner = name;
    if (name.rfind("left_", 0) == 0) partner = "right_" + name.substr(5);
    if (name.rfind("right_", 0) == 0) partner = "left_" + name.substr(6);
    const int j = index_of(partner);
    ASSERT_GE(j, 0);
    EXPECT_DOUBLE_EQ(b[i][0], s - a[j][0]) << name;
    EXPECT_DOUBLE_EQ(b[i][1], a[j][1]) << name;
    EXPECT_DOUBLE_EQ(b[i][2], a[j][2]) << name;
  }
  EXPECT_NE(index_of("nose"), -1);
  EXPECT_DOUBLE_EQ(b[index_of("nose")][0], s - a[index_of("nose")][0]);
}

TEST(FrameTensors, RgbAndMaskAreResizedToTheLoaderSize) {
  TempDir tmp;
  FrameSpec spec;
  spec.size = 8;
  spec.feat_size = 4;
  spec.gt = true;
  testing::write_sequence(tmp.path() / "train" / "a", 2, spec, 1);
  const DatasetIndex index = scan_dataset(tmp.path(), "train", quiet());
  LoaderOptions options;
  options.frames = 2;
  options.image_size = 16;
  const Clip clip = load_clip(index, {0, 0}, options, false);
  EXPECT_EQ(clip.size, 16);
  EXPECT_EQ(clip.rgb.size(), size_t(2) * 16 * 16 * 3);
  const cv::Mat mask = testing::test_mask(8, 1);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) ASSERT_FLOAT_EQ(clip.mask[y * 16 + x], mask.at<uint8_t>(y / 2, x / 2) / 255.0f);
  // Keypoints follow the image into the new pixel grid.
  const auto gt = testing::test_ground_truth(8, 0);
  EXPECT_DOUBLE_EQ(clip.ground_truth[0]->keypoints_2d[3][0], 2 * gt.keypoints_2d[3][0]);
  // ... and image_size says which grid that is (eval --motion divides by it).
  EXPECT_EQ(gt.image_size, 8);
  EXPECT_EQ(clip.ground_truth[0]->image_size, 16);
}

}  // namespace
}  // namespace pony::data

// test_parts.cpp: the pieces of pony prep on hand-made inputs: box smoothing, natural file order,
// the overlap test, segment planning, crops past the frame border, sharpness.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

#include "core/prep/box_smoother.h"
#include "core/prep/crop.h"
#include "core/prep/mask_reader.h"
#include "core/prep/tracks.h"

using namespace pony::data;

TEST(BoxSmoother, KeepsSteadyMotionUpToTheEnds) {
  std::vector<double> x;
  for (int i = 0; i < 12; ++i) x.push_back(5 + 3.0 * i);
  const auto y = smooth_sequence(x, 5);
  for (size_t i = 0; i < x.size(); ++i) EXPECT_NEAR(y[i], x[i], 1e-9) << i;
}

TEST(BoxSmoother, ReducesJitter) {
  std::mt19937 gen(3);
  std::uniform_real_distribution<double> noise(-2, 2);
  std::vector<double> x;
  for (int i = 0; i < 60; ++i) x.push_back(100 + noise(gen));
  const auto y = smooth_sequence(x, 7);
  auto rough = [](const std::vector<double>& v) {
    double m = 0;
    for (size_t i = 1; i + 1 < v.size(); ++i) m = std::max(m, std::abs(v[i - 1] - 2 * v[i] + v[i + 1]));
    return m;
  };
  EXPECT_LT(rough(y), rough(x) / 4);
  // Window 1 leaves the boxes alone.
  EXPECT_EQ(smooth_sequence(x, 1), x);
  const auto boxes = smooth_boxes({{10, 10, 0.2}, {10, 10, 0.2}, {10, 10, 0.2}}, 5);
  for (const auto& b : boxes) EXPECT_GE(b.side, 1.0);
}

TEST(MaskReader, NaturalOrder) {
  EXPECT_TRUE(natural_less("frame_2.png", "frame_10.png"));
  EXPECT_FALSE(natural_less("frame_10.png", "frame_2.png"));
  EXPECT_TRUE(natural_less("a_009.png", "a_010.png"));
  EXPECT_TRUE(natural_less("a1", "b0"));
  EXPECT_FALSE(natural_less("x", "x"));
}

namespace {
InstanceMask disc(int id, int cx, int cy, int r) {
  InstanceMask m{id, cv::Mat(100, 100, CV_8UC1, cv::Scalar(0))};
  cv::circle(m.mask, cv::Point(cx, cy), r, cv::Scalar(255), cv::FILLED);
  return m;
}
}  // namespace

TEST(Tracks, OverlapNeedsTheOtherMaskInsideTheGrownBox) {
  TrackSet set;
  OverlapRule rule;
  rule.dilate = 0.25;
  set.add_frame(0, {disc(1, 20, 50, 10), disc(2, 80, 50, 10)}, rule);  // far apart
  set.add_frame(1, {disc(1, 20, 50, 10), disc(2, 44, 50, 10)}, rule);  // gap 3 px, inside the grown box
  set.add_frame(2, {disc(1, 20, 50, 10)}, rule);                       // alone
  set.finish(4);
  const Track& t1 = set.tracks().at(1);
  ASSERT_EQ(t1.frames.size(), 4u);
  EXPECT_FALSE(t1.frames[0].overlap);
  EXPECT_TRUE(t1.frames[1].overlap);
  EXPECT_FALSE(t1.frames[2].overlap);
  EXPECT_FALSE(t1.frames[3].present);
  EXPECT_TRUE(set.tracks().at(2).frames[1].overlap);
  EXPECT_EQ(t1.frames[0].box, cv::Rect(10, 40, 21, 21));
}

TEST(Tracks, SegmentsSplitAtDroppedFramesAndShortOnesGo) {
  Track t;
  t.id = 3;
  t.frames.resize(20);
  for (int f = 0; f < 20; ++f) {
    t.frames[size_t(f)].present = f != 9;  // absent at 9
    t.frames[size_t(f)].motion = (f >= 14 && f <= 15) ? 0.1 : 2.0;
    t.frames[size_t(f)].overlap = f == 3;
  }
  // Runs: 0..2 (3), 4..8 (5), 10..13 (4), 16..19 (4).
  const TrackPlan p = plan_track(t, 1.0, 4);
  ASSERT_EQ(p.segments.size(), 3u);
  EXPECT_EQ(p.segments[0].first, 4);
  EXPECT_EQ(p.segments[0].last, 8);
  EXPECT_EQ(p.segments[1].first, 10);
  EXPECT_EQ(p.segments[2].first, 16);
  EXPECT_EQ(p.segments[2].last, 19);
  EXPECT_EQ(p.present, 19);
  EXPECT_EQ(p.dropped_overlap, 1);
  EXPECT_EQ(p.dropped_motion, 2);
  EXPECT_EQ(p.dropped_short, 3);
  EXPECT_EQ(p.kept, 13);
}

TEST(Crop, PastTheBorderIsPaddedAndTheBoxKeepsTheTrueCrop) {
  cv::Mat frame(50, 80, CV_8UC3, cv::Scalar(200, 100, 50));
  cv::Mat mask(50, 80, CV_8UC1, cv::Scalar(0));
  cv::rectangle(mask, cv::Rect(0, 0, 10, 10), cv::Scalar(255), cv::FILLED);
  const cv::Rect crop = crop_rect({4, 5, 20}, 0.25);  // side 30 around (4, 5): starts at (-11, -10)
  EXPECT_EQ(crop, cv::Rect(-11, -10, 30, 30));
  const CropOutput c = make_crop(frame, mask, crop, 60, 7);
  EXPECT_EQ(c.box.frame_id, 7);
  EXPECT_EQ(c.box.crop_x0, -11);
  EXPECT_EQ(c.box.crop_y0, -10);
  EXPECT_EQ(c.box.crop_w, 30);
  EXPECT_EQ(c.box.full_w, 80);
  EXPECT_EQ(c.box.full_h, 50);
  ASSERT_EQ(c.rgb.size(), cv::Size(60, 60));
  // Crop pixel (u, v) covers frame pixel (u / 2 - 11, v / 2 - 10).
  EXPECT_EQ(c.rgb.at<cv::Vec3b>(5, 5), cv::Vec3b(0, 0, 0));         // outside the frame
  EXPECT_EQ(c.rgb.at<cv::Vec3b>(40, 40), cv::Vec3b(200, 100, 50));  // inside
  EXPECT_EQ(c.mask.at<uint8_t>(5, 5), 0);
  EXPECT_EQ(c.mask.at<uint8_t>(25, 26), 255);  // frame (2, 2)
  EXPECT_EQ(c.mask.at<uint8_t>(50, 50), 0);    // frame (14, 15)
  // A flat frame has no detail: the padding edge must not count as sharpness.
  EXPECT_NEAR(c.box.sharpness, 0, 1e-9);
}

TEST(Crop, SharpnessRanksBlur) {
  cv::Mat grey(64, 64, CV_8UC1);
  cv::RNG(5).fill(grey, cv::RNG::UNIFORM, 0, 255);
  cv::Mat blurred;
  cv::GaussianBlur(grey, blurred, cv::Size(0, 0), 2.0);
  EXPECT_GT(laplacian_variance(grey), 10 * laplacian_variance(blurred));
}

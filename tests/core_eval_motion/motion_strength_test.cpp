// motion_strength_test.cpp: DIS motion strength on generated frames: a textured square that
// stands still scores ~0, one that moves d pixels per frame scores ~d (the square covers more
// than 5% of the image, so the top 5% of the flow lies on it), and faster means stronger.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/eval/motion_strength.h"

using namespace pony::eval;

namespace {

// T frames of 256x256: a smooth grey background and a 90x90 random-textured square whose top-left
// corner moves by `step` pixels per frame to the right.
std::vector<cv::Mat> square_sequence(int T, int step, uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat texture(90, 90, CV_8UC3);
  rng.fill(texture, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(texture, texture, cv::Size(5, 5), 1.2);
  std::vector<cv::Mat> frames;
  for (int t = 0; t < T; ++t) {
    cv::Mat f(256, 256, CV_8UC3);
    for (int y = 0; y < 256; ++y)
      for (int x = 0; x < 256; ++x) f.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(60 + y / 4), uint8_t(60 + x / 4), 90);
    texture.copyTo(f(cv::Rect(40 + step * t, 80, 90, 90)));
    frames.push_back(f);
  }
  return frames;
}

}  // namespace

TEST(MotionStrength, TopFlowMeanTakesTheLargestFivePercent) {
  cv::Mat flow(20, 20, CV_32FC2, cv::Scalar(0, 0));  // 400 pixels: the top 5% are 20
  for (int i = 0; i < 20; ++i) flow.at<cv::Vec2f>(0, i) = cv::Vec2f(3, 4);  // magnitude 5
  flow.at<cv::Vec2f>(5, 5) = cv::Vec2f(0, 1);  // the 21st largest: left out
  EXPECT_FLOAT_EQ(float(top_flow_mean(flow, 0.05)), 5.0f);
  flow.at<cv::Vec2f>(0, 0) = cv::Vec2f(0, 25);  // one larger value replaces a 5
  EXPECT_FLOAT_EQ(float(top_flow_mean(flow, 0.05)), (25.0f + 19 * 5.0f) / 20);
}

TEST(MotionStrength, StaticFramesScoreZeroAndMotionGrowsWithSpeed) {
  const MotionStrengthResult still = motion_strength({square_sequence(4, 0, 1), square_sequence(3, 0, 2)});
  EXPECT_EQ(still.pairs, 5);
  EXPECT_EQ(still.sequences, 2);
  EXPECT_LT(still.strength, 0.05);

  const MotionStrengthResult slow = motion_strength({square_sequence(4, 2, 3)});
  const MotionStrengthResult fast = motion_strength({square_sequence(4, 6, 3)});
  std::printf("motion strength: still %.4f, 2 px/frame %.3f, 6 px/frame %.3f\n", still.strength, slow.strength,
              fast.strength);
  EXPECT_NEAR(slow.strength, 2.0, 0.3);
  EXPECT_NEAR(fast.strength, 6.0, 0.6);
  EXPECT_GT(fast.strength, slow.strength + 3);
}

TEST(MotionStrength, RejectsWhatItCannotMeasure) {
  EXPECT_THROW(motion_strength({}), pony::Error);
  EXPECT_THROW(motion_strength({square_sequence(1, 0, 1)}), pony::Error);  // no pair
  std::vector<cv::Mat> mixed = square_sequence(2, 1, 1);
  mixed.push_back(cv::Mat(128, 128, CV_8UC3, cv::Scalar(0, 0, 0)));
  EXPECT_THROW(motion_strength({mixed}), pony::Error);
  EXPECT_THROW(motion_strength({{cv::Mat(64, 64, CV_32FC1), cv::Mat(64, 64, CV_32FC1)}}), pony::Error);
}

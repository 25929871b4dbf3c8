// motion_strength.h: motion strength (Ponymation's comparison with 4D-fy, REFERENCE.md section
// 11): how much rendered animations move, measured by dense optical flow.
//
// For every pair of consecutive frames of a sequence, OpenCV's DIS flow (PRESET_MEDIUM, as
// core/prep's motion filter) from the earlier to the later grey frame; the pair's value is the
// mean of the largest `top_fraction` (5%) of the per-pixel flow magnitudes over the whole image,
// in pixels of the frames as given (motion_eval.h renders them at 256x256). Motion strength is
// the mean over all pairs of all sequences. Taking the top of the distribution, not the mean,
// keeps the value independent of how much of the image the animal covers.
// Frames: CV_8UC3 (RGB or BGR: the grey conversion weighs both alike enough for flow) or CV_8UC1,
// all of one size, at least 32 pixels a side.
#pragma once
#include <vector>

#include <opencv2/core.hpp>

namespace pony::eval {

struct MotionStrengthOptions {
  double top_fraction = 0.05;
};

struct MotionStrengthResult {
  double strength = 0;  // pixels per frame
  int pairs = 0;        // consecutive frame pairs measured
  int sequences = 0;
};

// Mean of the largest ceil(fraction * pixels) magnitudes of a CV_32FC2 flow.
double top_flow_mean(const cv::Mat& flow, double fraction);

// Throws pony::Error when there is no pair to measure (every sequence shorter than 2 frames), or
// a frame has the wrong type or size.
MotionStrengthResult motion_strength(const std::vector<std::vector<cv::Mat>>& sequences,
                                     const MotionStrengthOptions& options = {});

}  // namespace pony::eval

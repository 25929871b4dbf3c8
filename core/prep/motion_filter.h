// motion_filter.h: how much an instance moves between two video frames, from dense optical flow
// (OpenCV DIS, medium preset) on greyscale full frames. Frames whose long side exceeds
// `max_side` are downscaled for the flow (DIS is coarse-to-fine, so this loses little), and the
// magnitudes are scaled back to full-frame pixels. The motion of an instance is the median flow
// magnitude over its mask pixels (the median ignores the few wrong vectors at the silhouette,
// where flow mixes the animal with the background), in full-frame pixels per frame.
#pragma once
#include <opencv2/core.hpp>
#include <opencv2/video/tracking.hpp>

namespace pony::data {

class MotionMeter {
 public:
  explicit MotionMeter(int max_side = 640);
  // Dense flow from `from` to `to` (CV_8UC1 full frames of one size), defined on `from`'s pixels,
  // at the working resolution (CV_32FC2).
  cv::Mat flow(const cv::Mat& from_grey, const cv::Mat& to_grey);
  // Median flow magnitude in full-frame pixels over `mask` (CV_8UC1 full frame, nonzero inside),
  // for a flow returned by flow(). 0 for an empty mask.
  double median_magnitude(const cv::Mat& flow, const cv::Mat& mask) const;

 private:
  cv::Ptr<cv::DISOpticalFlow> dis_;
  int max_side_;
  double scale_ = 1;  // full-frame pixels per working pixel
};

}  // namespace pony::data

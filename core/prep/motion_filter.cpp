// motion_filter.cpp: MotionMeter of motion_filter.h.
#include "core/prep/motion_filter.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"

namespace pony::data {

MotionMeter::MotionMeter(int max_side) : max_side_(max_side) {
  PONY_CHECK(max_side >= 32, "motion filter: max_side must be at least 32, got ", max_side);
  dis_ = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
}

cv::Mat MotionMeter::flow(const cv::Mat& from_grey, const cv::Mat& to_grey) {
  PONY_CHECK(from_grey.type() == CV_8UC1 && to_grey.type() == CV_8UC1 && from_grey.size() == to_grey.size(),
             "motion filter: frames must be 8-bit grey of one size");
  const int side = std::max(from_grey.cols, from_grey.rows);
  cv::Mat a = from_grey, b = to_grey;
  scale_ = 1;
  if (side > max_side_) {
    const double s = double(max_side_) / side;
    const cv::Size work(std::max(1, int(std::lround(from_grey.cols * s))), std::max(1, int(std::lround(from_grey.rows * s))));
    cv::resize(from_grey, a, work, 0, 0, cv::INTER_AREA);
    cv::resize(to_grey, b, work, 0, 0, cv::INTER_AREA);
    scale_ = double(from_grey.cols) / work.width;
  }
  cv::Mat f;
  dis_->calc(a, b, f);
  return f;
}

double MotionMeter::median_magnitude(const cv::Mat& flow, const cv::Mat& mask) const {
  PONY_CHECK(flow.type() == CV_32FC2 && mask.type() == CV_8UC1, "motion filter: expected a CV_32FC2 flow and a grey mask");
  cv::Mat m = mask;
  if (mask.size() != flow.size()) {
    // Area resampling keeps thin or small instances: any covered working pixel counts.
    cv::resize(mask, m, flow.size(), 0, 0, cv::INTER_AREA);
  }
  std::vector<float> mags;
  for (int y = 0; y < flow.rows; ++y) {
    const cv::Vec2f* f = flow.ptr<cv::Vec2f>(y);
    const uint8_t* k = m.ptr<uint8_t>(y);
    for (int x = 0; x < flow.cols; ++x)
      if (k[x]) mags.push_back(std::hypot(f[x][0], f[x][1]));
  }
  if (mags.empty()) return 0;
  auto mid = mags.begin() + mags.size() / 2;
  std::nth_element(mags.begin(), mid, mags.end());
  return double(*mid) * scale_;
}

}  // namespace pony::data

// motion_strength.cpp: DIS-flow motion strength (motion_strength.h).
#include "core/eval/motion_strength.h"

#include <algorithm>
#include <cmath>
#include <functional>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "autodiff/error.h"

namespace pony::eval {

double top_flow_mean(const cv::Mat& flow, double fraction) {
  PONY_CHECK(flow.type() == CV_32FC2 && !flow.empty(), "motion strength: expected a non-empty CV_32FC2 flow");
  PONY_CHECK(fraction > 0 && fraction <= 1, "motion strength: top_fraction ", fraction, ", expected (0, 1]");
  std::vector<float> mags;
  mags.reserve(size_t(flow.total()));
  for (int y = 0; y < flow.rows; ++y) {
    const cv::Vec2f* f = flow.ptr<cv::Vec2f>(y);
    for (int x = 0; x < flow.cols; ++x) mags.push_back(std::hypot(f[x][0], f[x][1]));
  }
  const size_t k = std::max<size_t>(1, size_t(std::ceil(fraction * double(mags.size()))));
  std::nth_element(mags.begin(), mags.begin() + ptrdiff_t(k - 1), mags.end(), std::greater<float>());
  double sum = 0;
  for (size_t i = 0; i < k; ++i) sum += mags[i];
  return sum / double(k);
}

MotionStrengthResult motion_strength(const std::vector<std::vector<cv::Mat>>& sequences,
                                     const MotionStrengthOptions& options) {
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  MotionStrengthResult r;
  double sum = 0;
  cv::Size size;
  for (size_t s = 0; s < sequences.size(); ++s) {
    std::vector<cv::Mat> grey;
    for (size_t t = 0; t < sequences[s].size(); ++t) {
      const cv::Mat& f = sequences[s][t];
      PONY_CHECK(f.type() == CV_8UC3 || f.type() == CV_8UC1, "motion strength: sequence ", s, " frame ", t,
                 " is not an 8-bit grey or colour image");
      PONY_CHECK(f.cols >= 32 && f.rows >= 32, "motion strength: sequence ", s, " frame ", t, " is ", f.cols, "x",
                 f.rows, ", expected at least 32x32");
      if (size.area() == 0) size = f.size();
      PONY_CHECK(f.size() == size, "motion strength: sequence ", s, " frame ", t, " is ", f.cols, "x", f.rows,
                 ", the first frame ", size.width, "x", size.height);
      cv::Mat g;
      if (f.channels() == 3)
        cv::cvtColor(f, g, cv::COLOR_RGB2GRAY);
      else
        g = f;
      grey.push_back(g);
    }
    if (grey.size() >= 2) ++r.sequences;
    for (size_t t = 1; t < grey.size(); ++t) {
      cv::Mat flow;
      dis->calc(grey[t - 1], grey[t], flow);
      sum += top_flow_mean(flow, options.top_fraction);
      ++r.pairs;
    }
  }
  PONY_CHECK(r.pairs > 0, "motion strength: no pair of consecutive frames among ", sequences.size(), " sequences");
  r.strength = sum / r.pairs;
  return r;
}

}  // namespace pony::eval

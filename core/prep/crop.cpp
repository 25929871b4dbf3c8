// crop.cpp: make_crop and friends of crop.h.
#include "core/prep/crop.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"

namespace pony::data {

cv::Rect crop_rect(const SquareBox& box, double margin) {
  const double side = std::max(1.0, box.side * (1 + 2 * margin));
  const int s = std::max(1, int(std::lround(side)));
  const int x0 = int(std::lround(box.cx - s / 2.0)), y0 = int(std::lround(box.cy - s / 2.0));
  return {x0, y0, s, s};
}

namespace {

// The crop of `image`, zero outside the image.
cv::Mat padded_roi(const cv::Mat& image, const cv::Rect& crop) {
  cv::Mat out(crop.size(), image.type(), cv::Scalar::all(0));
  const cv::Rect inside = crop & cv::Rect(0, 0, image.cols, image.rows);
  if (!inside.empty()) image(inside).copyTo(out(inside - crop.tl()));
  return out;
}

cv::Mat resized(const cv::Mat& m, int size) {
  cv::Mat out;
  // Area averaging when shrinking avoids aliasing the texture; bilinear when enlarging.
  cv::resize(m, out, cv::Size(size, size), 0, 0, m.cols > size ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

}  // namespace

double laplacian_variance(const cv::Mat& grey, const cv::Mat& valid) {
  cv::Mat lap;
  cv::Laplacian(grey, lap, CV_64F, 1);
  cv::Scalar mean, stddev;
  if (valid.empty()) {
    cv::meanStdDev(lap, mean, stddev);
  } else {
    if (cv::countNonZero(valid) == 0) return 0;
    cv::meanStdDev(lap, mean, stddev, valid);
  }
  return stddev[0] * stddev[0];
}

CropOutput make_crop(const cv::Mat& frame_rgb, const cv::Mat& instance_mask, const cv::Rect& crop, int size,
                     int64_t frame_id) {
  PONY_CHECK(frame_rgb.type() == CV_8UC3 && instance_mask.type() == CV_8UC1 && frame_rgb.size() == instance_mask.size(),
             "crop: expected an RGB frame and a grey mask of one size");
  PONY_CHECK(size >= 1 && crop.width >= 1 && crop.height >= 1, "crop: empty crop or output size");
  CropOutput out;
  out.rgb = resized(padded_roi(frame_rgb, crop), size);
  cv::Mat m = resized(padded_roi(instance_mask, crop), size);
  cv::compare(m, 127, out.mask, cv::CMP_GT);

  // Valid pixels: resampled from in-frame pixels only (exactly 255 after the same resize), whose
  // 3x3 Laplacian stencil stays valid too.
  const cv::Mat ones(frame_rgb.size(), CV_8UC1, cv::Scalar(255));
  cv::Mat valid;
  cv::compare(resized(padded_roi(ones, crop), size), 255, valid, cv::CMP_EQ);
  cv::erode(valid, valid, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)), cv::Point(-1, -1), 1,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat grey;
  cv::cvtColor(out.rgb, grey, cv::COLOR_RGB2GRAY);
  out.box.frame_id = frame_id;
  out.box.crop_x0 = crop.x;
  out.box.crop_y0 = crop.y;
  out.box.crop_w = crop.width;
  out.box.crop_h = crop.height;
  out.box.full_w = frame_rgb.cols;
  out.box.full_h = frame_rgb.rows;
  out.box.sharpness = laplacian_variance(grey, valid);
  return out;
}

}  // namespace pony::data

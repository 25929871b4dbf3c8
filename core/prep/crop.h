// crop.h: the square crop of one instance in one frame, resized to size x size.
//
// The crop is the smoothed square box grown by `margin` of its side on every side, rounded to
// whole pixels. Parts of it past the frame border are filled with zeros (black RGB, background
// mask), and the box record keeps the true crop (x0/y0 may be negative, x0 + w may exceed the
// frame), so the loader's valid mask tells the padding from real background.
// Sharpness (the box file's last field) is the variance of the Laplacian (3x3 aperture) of the
// grey resized crop, over the pixels whose 3x3 neighbourhood lies inside the frame, so padding
// edges do not count as detail.
#pragma once
#include <cstdint>

#include <opencv2/core.hpp>

#include "core/data/dataset_format.h"
#include "core/prep/box_smoother.h"

namespace pony::data {

// The integer crop rectangle (full-frame pixels) of a smoothed box.
cv::Rect crop_rect(const SquareBox& box, double margin);

struct CropOutput {
  cv::Mat rgb;   // CV_8UC3 size x size, RGB
  cv::Mat mask;  // CV_8UC1 size x size, 255 inside the instance
  BoxRecord box;
};

// `frame_rgb` CV_8UC3 and `instance_mask` CV_8UC1 (nonzero inside) of the full frame.
CropOutput make_crop(const cv::Mat& frame_rgb, const cv::Mat& instance_mask, const cv::Rect& crop, int size,
                     int64_t frame_id);

// Variance of the Laplacian of a grey image over the nonzero pixels of `valid` (whole image when
// empty).
double laplacian_variance(const cv::Mat& grey, const cv::Mat& valid = cv::Mat());

}  // namespace pony::data

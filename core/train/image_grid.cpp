// image_grid.cpp: see image_grid.h.
#include "core/train/image_grid.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "core/data/dataset_format.h"

namespace pony::train {

namespace {
uint8_t to_byte(float v) { return uint8_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)); }
}  // namespace

cv::Mat tile_images(const std::vector<VisImage>& tiles, int columns, int caption_height) {
  PONY_CHECK(!tiles.empty(), "tile_images: no images");
  PONY_CHECK(columns > 0, "tile_images: columns must be positive, got ", columns);
  int cw = 1, ch = 1;
  for (size_t i = 0; i < tiles.size(); ++i) {
    const cv::Mat& m = tiles[i].image;
    PONY_CHECK(!m.empty() && m.depth() == CV_8U && (m.channels() == 1 || m.channels() == 3), "tile_images: tile ", i,
               " ('", tiles[i].caption, "') must be a non-empty 8-bit grey or RGB image");
    cw = std::max(cw, m.cols), ch = std::max(ch, m.rows);
  }
  // Captions need some width to be readable even under small tiles.
  cw = std::max(cw, 64);
  const int cols = std::min<int>(columns, int(tiles.size()));
  const int rows = int((tiles.size() + size_t(cols) - 1) / size_t(cols));
  const int cell_h = ch + caption_height;
  cv::Mat out(rows * cell_h, cols * cw, CV_8UC3, cv::Scalar(0, 0, 0));
  for (size_t i = 0; i < tiles.size(); ++i) {
    const int x = int(i % size_t(cols)) * cw, y = int(i / size_t(cols)) * cell_h;
    cv::Mat rgb;
    if (tiles[i].image.channels() == 1) cv::cvtColor(tiles[i].image, rgb, cv::COLOR_GRAY2RGB);
    else rgb = tiles[i].image;
    const int ox = x + (cw - rgb.cols) / 2, oy = y + caption_height + (ch - rgb.rows) / 2;
    rgb.copyTo(out(cv::Rect(ox, oy, rgb.cols, rgb.rows)));
    if (caption_height > 0 && !tiles[i].caption.empty()) {
      const double scale = std::min(0.4, caption_height / 36.0);
      cv::putText(out, tiles[i].caption, {x + 2, y + caption_height - 4}, cv::FONT_HERSHEY_SIMPLEX, scale,
                  cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    }
  }
  return out;
}

void write_image_grid(const std::vector<VisImage>& tiles, int columns, const std::filesystem::path& path) {
  data::write_image_atomic(path, tile_images(tiles, columns));
}

cv::Mat rgb_to_image(const float* data, int height, int width) {
  cv::Mat m(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c) m.at<cv::Vec3b>(y, x)[c] = to_byte(data[(size_t(y) * width + x) * 3 + c]);
  return m;
}

cv::Mat grey_to_image(const float* data, int height, int width) {
  cv::Mat m(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) m.at<uint8_t>(y, x) = to_byte(data[size_t(y) * width + x]);
  return m;
}

}  // namespace pony::train

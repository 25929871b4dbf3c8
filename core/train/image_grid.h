// image_grid.h: visualisations as image grids: 8-bit RGB (or grey) tiles with a caption strip
// above each, laid out in rows of `columns`; tiles of different sizes are centred in cells of the
// largest size. Used for vis/ (input, rendered RGB, mask, features, side view, ...).
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace pony::train {

struct VisImage {
  cv::Mat image;  // CV_8UC3 in RGB order, or CV_8UC1
  std::string caption;
};

// Throws pony::Error naming the tile when an image is empty or not 8-bit with 1 or 3 channels.
cv::Mat tile_images(const std::vector<VisImage>& tiles, int columns, int caption_height = 16);
void write_image_grid(const std::vector<VisImage>& tiles, int columns, const std::filesystem::path& path);

// Helpers for turning tensors into tiles: [H,W,3] or [H,W] floats in [0,1] (clamped) -> 8-bit.
cv::Mat rgb_to_image(const float* data, int height, int width);
cv::Mat grey_to_image(const float* data, int height, int width);

}  // namespace pony::train

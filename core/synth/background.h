// background.h: the backdrop behind the animal: a solid colour, smooth coloured noise, or a photo.
// The backdrop is a periodic canvas (noise is built periodic; a photo is mirrored into a 2x2
// tile) that scrolls with the camera's yaw and pitch as a scene at infinity would: by the crop's
// focal length in pixels per radian. So an orbiting camera sees the background slide past.
// Images are CV_8UC3 RGB.
#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/synth/scene.h"

namespace pony::data {

class BackgroundCanvas {
 public:
  // `images` are the candidate photos (scene.background_image indexes them); `size` the crop size.
  BackgroundCanvas(const Scene& scene, const std::vector<std::filesystem::path>& images, int size);

  // The size x size backdrop for a camera with this yaw and pitch (radians) and focal length (px).
  cv::Mat view(double yaw, double pitch, double focal_px) const;

 private:
  int size_;
  BackgroundKind kind_;
  std::array<uint8_t, 3> colour_;
  cv::Mat canvas_;  // CV_8UC3, periodic in both directions
};

// Image files (.png, .jpg, .jpeg) directly in `dir`, sorted by name; throws when there are none.
std::vector<std::filesystem::path> list_background_images(const std::filesystem::path& dir);

}  // namespace pony::data

// scene.h: the test video of tests/core_prep: 160x120, 40 frames at 10 fps (MJPG .avi), two
// textured discs ("animals") with label masks. Animal 1 walks right along y = 50 the whole time;
// animal 2 walks left along y = 62, crosses animal 1 around frame 10 (the discs touch in frames
// 7..13), stands still in frames 16..30 and walks right from frame 31. The mask radius jitters by
// up to 2 px per frame (a noisy segmenter), so the raw boxes jitter and smoothing has work to do.
#pragma once
#include <array>
#include <filesystem>
#include <vector>

namespace pony::test {

struct Scene {
  static constexpr int kWidth = 160, kHeight = 120, kFrames = 40, kRadius = 12;
  static constexpr double kFps = 10;
  // True centres per frame of animals 1 and 2 (pixel-centre coordinates: disc centre pixel + 0.5).
  std::vector<std::array<double, 2>> centre1, centre2;
  std::vector<int> mask_radius1, mask_radius2;
  std::filesystem::path dir, video, masks;
};

// Renders the scene into `dir` (video.avi and masks/frame_XXXX.png label masks).
Scene make_scene(const std::filesystem::path& dir);
// The same masks in the per-instance layout: <frame>_<instance>.png under `masks_dir`.
void write_per_instance_masks(const Scene& scene, const std::filesystem::path& masks_dir);

}  // namespace pony::test

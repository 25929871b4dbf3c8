// procedural_texture.h: the procedural coat of the quadrupeds. A coat style (base colour from a
// palette of natural coats, darker points on the lower legs, lighter belly, hooves, an optional
// pattern of spots, stripes or patches, and noise) is a function of the rest-pose surface point;
// paint_coat rasterises every painting triangle of the mesh in uv space and evaluates that
// function at each texel, so patterns run continuously across parts and are left/right symmetric
// (they depend on |x|). Texture: CV_8UC3 RGB, v down from the top row.
#pragma once
#include <array>
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

#include "core/synth/procedural_mesh.h"

namespace pony::data::procedural {

enum class CoatPattern { kPlain, kSpots, kStripes, kPatches };

struct CoatStyle {
  std::string name;                          // palette entry, e.g. "bay"
  std::array<double, 3> base{}, points{}, belly{}, hoof{}, mark{};  // RGB 0..255; mark = pattern colour
  CoatPattern pattern = CoatPattern::kPlain;
  double pattern_frequency = 6;  // pattern features per body length
  double pattern_threshold = 0.7;
  double noise_amount = 0.08;    // relative brightness variation
  bool socks_front = false, socks_back = false;  // white lower legs
  uint64_t noise_seed = 0;
};

// Where the coat changes, in model space.
struct CoatGeometry {
  double body_length = 2;
  double leg_height = 1;      // hip height
  double points_height = 0.4; // legs darken below this height
  double hoof_height = 0.08;  // hooves below this height
  double belly_y = 1;         // the torso lightens below this height
  double belly_band = 0.1;    // width of the belly transition
  Vec3 left_eye{}, nose{};
  double eye_radius = 0.03, muzzle_radius = 0.08;
};

CoatStyle draw_coat(Rng& rng);
cv::Mat paint_coat(const MeshBuilder& mesh, const CoatStyle& style, const CoatGeometry& geometry, int size);

}  // namespace pony::data::procedural

// frame_renderer.h: one synthetic frame from a posed mesh and a crop camera, through the
// project's hard rasterizer (render/rasterize.h, C++ backend: deterministic and parallel over
// tiles in the pool): RGB, mask and the oracle feature map.
//
// - RGB: spp x spp samples per pixel; a covered sample is albedo (bilinear texture at the uvs,
//   or the vertex colour) times (ambient + diffuse * max(0, n . l)) with two-sided smooth
//   normals; an uncovered sample shows the background pixel; the pixel is the samples' mean.
// - Mask: round(255 * covered samples / spp^2).
// - Features [S,S,16]: the oracle (dataset_format.h) of the perspective-correct interpolated
//   canonical rest position at the pixel centre; 0 where the centre is not covered. For odd spp
//   the centre sample of each pixel's sample grid is the pixel centre and is reused (the same
//   point as a spp = 1 pass, up to rounding of its NDC coordinate); even spp renders a spp = 1 pass.
// Shapes: world_vertices and canonical_rest [V,3] float; rig.faces [F,3].
#pragma once
#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "core/data/animal_rig.h"
#include "core/synth/pinhole.h"

namespace pony::data {

struct Light {
  std::array<double, 3> direction{0, 1, 0};  // unit, toward the light, world
  double ambient = 0.5, diffuse = 0.5;
};

struct RenderedFrame {
  cv::Mat rgb;                  // CV_8UC3 RGB, S x S
  cv::Mat mask;                 // CV_8UC1, S x S
  std::vector<float> features;  // [S,S,16]
};

RenderedFrame render_frame(const AnimalRig& rig, const std::vector<float>& world_vertices,
                           const std::vector<float>& canonical_rest, const PinholeCamera& camera, const Light& light,
                           const cv::Mat& background, int spp);

// Canonical rest positions rig.to_canonical(rest vertex) [V,3], the feature pass's attribute.
std::vector<float> canonical_rest_positions(const AnimalRig& rig);

}  // namespace pony::data

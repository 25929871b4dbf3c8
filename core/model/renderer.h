// renderer.h: the deferred renderer of REFERENCE.md section 8: posed meshes -> mask, shaded RGB
// and rendered features for the losses, plus 8-bit visualisations for the trainer.
//
// Shapes: posed [N,V,3] (model frame, after skinning), base.vertices [V,3] (canonical positions,
// the texture and feature fields' query points), w2c [N,4,4] (OpenGL camera, render/camera.h),
// feat_out [N,F]. Outputs follow model_types.h's RenderOutput: [N,S,S], [N,S,S,3], [N,S,S,16] with
// S = RenderConfig.image_size, zero where nothing is covered.
//
// Per view: clip = P w2c [posed; 1]; hard rasterization; on the covered pixels only, canonical
// point = base-mesh positions interpolated with the pixel's barycentrics, albedo = texture(point,
// feat_out of the view), features = psi(point); geometric normals of the posed faces and smooth
// (area-weighted vertex) normals, two-sided and bent as render/shading.h, diffuse light from
// Appearance::light(feat_out); rgb = albedo * shading. The mask is the SoftRas silhouette
// ("soft", sigma = soft_sigma in NDC^2) of the same clip coordinates: it carries the gradient to
// the vertices; rgb and feat reach the vertices only through the barycentrics (no edge
// antialiasing yet, mask "antialias" throws until that op exists).
// spp > 1 is plain supersampling: the G-buffer is rasterized and shaded at (S*spp)^2 and average-
// pooled to S^2 (every sub-sample shaded: spp^2 times the MLP cost, unlike the reference's shade-
// at-the-top-left-sub-sample trick); the mask stays at S^2.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "core/config/run_config.h"
#include "core/model/appearance.h"
#include "core/model/model_types.h"
#include "render/camera.h"

PONY_NS_BEGIN

// Optional overrides: a fixed light [N,5] (direction, ka, kd as shade_diffuse reads) instead of
// Appearance::light(feat_out), and the silhouette's cull threshold (gradient checks use ~1e-15).
struct RenderExtras {
  Var light;
  double silhouette_eps = 1e-3;
};

RenderOutput render(const ParamVars& pv, const Appearance& appearance, Var posed, const BaseMesh& base, Var w2c,
                    Var feat_out, const config::RenderConfig& config, const Perspective& perspective = {},
                    const RenderExtras& extras = {});

// Gray shading of the meshes alone (no MLPs): ka + kd max(0, <l, n>) with a fixed camera-space
// light from the upper front, zero background: [N,S,S]. Used by the side view.
Var render_plain(Var posed, std::span<const int32_t> faces, Var w2c, int image_size, const Perspective& perspective = {});

// The world-to-camera matrices that look at each posed mesh from its side: the object is turned by
// `yaw_deg` about the vertical axis through its vertex centroid before w2c. [N,4,4].
Tensor side_view_w2c(const Tensor& posed, const Tensor& w2c, double yaw_deg = 90);

// 8-bit RGB visualisations, each [N,S,S,3] row-major: the rendered rgb, the mask (grey), feature
// channels 0-2 as RGB, and the side view of the posed mesh with plain shading.
struct RenderVis {
  int frames = 0, size = 0;
  std::vector<uint8_t> rgb, mask, feat, side;
};
// No gradient: runs on its own tape under NoGradGuard; the appearance's store must be finalized.
RenderVis render_vis(const Appearance& appearance, const Tensor& posed, const Tensor& base_vertices,
                     std::span<const int32_t> faces, const Tensor& w2c, const Tensor& feat_out,
                     const config::RenderConfig& config, const Perspective& perspective = {});

PONY_NS_END

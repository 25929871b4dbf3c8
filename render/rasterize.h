// rasterize.h: hard rasterization of triangle meshes into per-pixel face ids, perspective-correct
// barycentrics and depth, for a batch of views (nvdiffrast's rasterize, on CPUs).
//
// clip [N,V,4] (render/camera.h: project_vertices), faces [F,3] int32 (flattened, 3F values).
// Output rast [N,Hs,Ws,4] with Hs = height*spp, Ws = width*spp (supersampling renders the finer
// grid; downsampling is the caller's): per pixel (b0, b1, z/w, face + 1), b2 = 1 - b0 - b1, all
// zeros where no face covers the pixel centre. Face ids are stored as reals (exact below 2^24).
// Visibility: nearest z/w, lower face id on ties, top-left rule on shared edges (watertight).
// Faces with any vertex behind the near plane or beyond the far plane are culled whole (no
// clipping), as are zero-area faces; both windings are drawn (no back-face culling).
// Gradient: to clip through b0, b1 and z/w (the face-id channel and visibility changes have none;
// edge gradients come from antialias or the soft silhouette). The backward scatters into vertices
// serially per view in pixel order: the same bits run to run.
#pragma once
#include <cstdint>
#include <span>

#include "autodiff/tape.h"
#include "render/raster_backend.h"

PONY_NS_BEGIN

struct RasterOptions {
  int width = 256;
  int height = 256;
  int spp = 1;  // supersampling factor per axis
  RasterBackend backend = RasterBackend::kAuto;
};

Var rasterize(Var clip, std::span<const int32_t> faces, const RasterOptions& options);

// Face index at a rast pixel (-1 when empty), from the stored channel 3.
inline int32_t rast_face(const real* rast_pixel) { return int32_t(rast_pixel[3]) - 1; }

PONY_NS_END

// silhouette.h: SoftRas soft silhouette with gradients to vertex positions.
//
// clip [N,V,4], faces [F,3] -> alpha [N,H,W] with
//   alpha = 1 - prod_f (1 - sigmoid(+-d_f^2 / sigma))   (+ when the pixel centre is inside f),
// d_f the NDC distance from the pixel centre to the triangle's boundary (SoftRas units: sigma is
// in NDC^2, so the blur is a fixed fraction of the image; 1e-4 is ~1.6 px^2 at 256x256). Faces
// farther than sqrt(ln(1/eps - 1) sigma) are culled (their coverage D < eps), through tile bins
// grown by that radius; alpha therefore jumps by at most ~eps where a face enters the radius, so
// gradient checks use a tiny eps. Faces with a vertex behind the near plane are culled as in
// rasterize. Backward: per bin entry, a fixed-order sum in the tile, then a serial sum into
// vertices per view: the same bits run to run. Backends: kAuto runs the hand-vectorised C++
// (render/silhouette_simd.h, kCpuSimd) even when OpenCL exists, as it measured faster on this
// machine's PoCL (see resolve_silhouette_backend); kCpu is the scalar reference, kOpenCL the
// kernels in render/kernels/silhouette.cl.
#pragma once
#include <cstdint>
#include <span>

#include "autodiff/tape.h"
#include "render/raster_backend.h"

PONY_NS_BEGIN

struct SilhouetteOptions {
  int width = 256;
  int height = 256;
  double sigma = 1e-4;
  double eps = 1e-3;
  RasterBackend backend = RasterBackend::kAuto;
};

Var soft_silhouette(Var clip, std::span<const int32_t> faces, const SilhouetteOptions& options);

PONY_NS_END

// raster_cpu.h: plain C++ references of the OpenCL kernels in render/kernels/, with the same
// arguments and the same arithmetic in the same order (contraction off), so that the hard
// rasterizer gives identical face ids and the soft silhouette agrees to rounding of exp/log.
// They are the fallback when no OpenCL device exists. Each runs over all tiles of all views in
// the thread pool; a tile is written by one thread only.
#pragma once
#include "render/raster_setup.h"

PONY_NS_BEGIN

struct RasterKernelArgs {
  const real* face_r;
  const int32_t* face_i;
  const int32_t* bin_off;
  const int32_t* bin_faces;
  ClipView cv;
  const int32_t* faces;
  int F;
  TileGrid grid;
  real* out;  // [N,H,W,4]
};

struct SoftKernelArgs {
  const real* face_s;
  const int32_t* face_i;
  const int32_t* bin_off;
  const int32_t* bin_faces;
  int views, F;
  TileGrid grid;
  real inv_sigma, r2;
};

void rasterize_tiles_cpu(const RasterKernelArgs& a);
// alpha, trans (T = 1 - alpha, saved for the backward): [N,H,W].
void silhouette_fwd_cpu(const SoftKernelArgs& a, real* alpha, real* trans);
// entry_grad: [entries, 6], the NDC gradient of each bin entry's three vertices.
void silhouette_bwd_cpu(const SoftKernelArgs& a, const real* grad_alpha, const real* trans, real* entry_grad);

PONY_NS_END

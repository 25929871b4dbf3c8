// raster_setup.h: host-side preparation shared by the hard rasterizer and the soft silhouette,
// for both backends (OpenCL kernels in render/kernels/, C++ references in raster_cpu.h).
//
// Per view and face: a setup record of 16 reals and 8 ints (layout in raster.cl / silhouette.cl),
// then a binning of faces into 16x16 pixel tiles (counting sort, faces in index order within a
// tile, so "lower face id wins ties" is a property of the order). Faces are culled when any
// vertex lies behind the near plane (z < -w, which includes w <= 0) or beyond the far plane
// (z > w): no clipping is done, a triangle crossing the near plane disappears whole. The hard
// rasterizer also culls zero-area triangles and those covering no pixel centre.
// Shapes: clip [N,V,4] (or one [V,4] shared: view stride 0), faces [F,3] int32.
#pragma once
#include <cstdint>

#include "autodiff/scalar.h"
#include "autodiff/tape.h"

PONY_NS_BEGIN

constexpr int kTile = 16;
constexpr int kRasterFaceReals = 16;
constexpr int kFaceInts = 8;  // x0, x1, y0, y1 (inclusive pixel box), flags, valid, 0, 0
constexpr int kSoftFaceReals = 16;

struct TileGrid {
  int width = 0, height = 0;  // pixels
  int tiles_x = 0, tiles_y = 0;
  int tiles() const { return tiles_x * tiles_y; }
  static TileGrid make(int w, int h) { return {w, h, (w + kTile - 1) / kTile, (h + kTile - 1) / kTile}; }
};

struct ClipView {
  const real* clip;     // [N,V,4] or [V,4]
  int64_t view_stride;  // reals between views: V*4, or 0 when shared
  int views, verts;
};

// Bins on the tape's arena: offsets [N*T + 1] into faces (indices within the view).
struct Bins {
  int32_t* offsets = nullptr;
  int32_t* faces = nullptr;
  int64_t entries = 0;
};

// Fills fr [N*F*16] and fi [N*F*8] for the hard rasterizer.
void setup_raster_faces(const ClipView& cv, const int32_t* faces, int F, const TileGrid& g, real* fr, int32_t* fi);
// Fills fs [N*F*16] and fi [N*F*8] for the soft silhouette; boxes grown by `radius` (NDC units).
void setup_soft_faces(const ClipView& cv, const int32_t* faces, int F, const TileGrid& g, double radius, real* fs,
                      int32_t* fi);
// Bins the valid faces of every view by their boxes. Parallel over views; deterministic.
Bins bin_faces(Tape& tape, const int32_t* fi, int views, int F, const TileGrid& g);

// Checks shared by the ops: clip [N,V,4], faces within [0, V), sizes in range. Throws pony::Error.
void check_clip_faces(const char* op, const Shape& clip, const int32_t* faces, int64_t face_count);

PONY_NS_END

// interpolate.h: per-vertex attributes to pixels through a rast buffer (nvdiffrast's interpolate),
// dense or over a compact list of covered pixels (deferred shading: the texture and feature MLPs
// run on covered pixels only), with the gather/scatter between the two layouts.
//
// Shapes: attr [V,C] (one mesh for every view, e.g. canonical base-mesh positions) or [N,V,C];
// rast [N,H,W,4] from rasterize; faces [F,3] int32. A PixelList holds the flat indices
// (n*H*W + y*W + x, ascending) of covered pixels; P = its size.
// Gradients: to attr (sum over pixels of b_k g) and to rast's b0, b1 (g . (A0 - A2), g . (A1 - A2)),
// which rasterize's backward carries to the vertex positions. Vertex scatters run per view in
// pixel order, then over views in order: the same bits run to run.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "autodiff/tape.h"

PONY_NS_BEGIN

struct PixelList {
  int views = 0, height = 0, width = 0;
  std::vector<int32_t> index;         // flat pixel indices, ascending
  std::vector<int64_t> view_offsets;  // [views + 1] into index
  int64_t size() const { return int64_t(index.size()); }
};

// Every pixel of rast whose face channel is set.
PixelList covered_pixels(Var rast);

// Throws pony::Error naming `op` unless pl is what the ops taking a list rely on (their loops
// run in parallel): view offsets from 0 to pl.size(), non-decreasing, and each view's indices
// strictly ascending inside that view's pixels. covered_pixels always gives such a list.
void check_pixel_list(const char* op, const PixelList& pl);

// Dense: [N,H,W,C], zeros where no face covers the pixel.
Var interpolate(Var attr, Var rast, std::span<const int32_t> faces);
// Compact: [P,C] for the pixels of `pixels` (which must be covered).
Var interpolate_pixels(Var attr, Var rast, std::span<const int32_t> faces, const PixelList& pixels);

// image [N,H,W,C] -> [P,C].
Var gather_pixels(Var image, const PixelList& pixels);
// values [P,C] -> [N,H,W,C], zeros elsewhere.
Var scatter_pixels(Var values, const PixelList& pixels);
// Per-face values [F,C] or [N,F,C] at the pixels: [P,C] (e.g. geometric normals).
Var gather_face_values(Var face_values, Var rast, const PixelList& pixels);

PONY_NS_END

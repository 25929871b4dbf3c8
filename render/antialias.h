// antialias.h: analytic silhouette antialiasing with visibility gradients (nvdiffrast's antialias,
// after Laine et al. 2020), for colour, mask and feature images.
//
// Shapes: color [N,H,W,C] (any C), rast [N,H,W,4] from rasterize at the same resolution, clip
// [N,V,4] (the clip coordinates that made rast), faces [F,3] int32. Output [N,H,W,C].
//
// Method. Every pair of horizontally or vertically adjacent pixels whose face ids differ is a
// candidate. Its foreground pixel A is the covered one (the nearer z/w when both are covered;
// ties go to the second pixel, as in nvdiffrast), B the other; T = A's face. The segment from A's
// centre to B's centre leaves T through one of its edges. If that edge is a silhouette (no
// neighbour face across it, a neighbour culled by the rasterizer, or a neighbour folded onto the
// same side of it in screen space) it is the one; otherwise the walk continues into the
// neighbour across it and takes that face's exit, up to 8 faces (nvdiffrast stops at T, which
// misses the silhouette wherever a thin front-facing sliver between T and the background covers
// no pixel centre: about half the silhouette pixels of a 10k-face mesh at 256^2). As in
// nvdiffrast, a horizontal pair only takes edges at least as steep as 45 degrees and a vertical
// pair the others, so that no edge is blended twice. With the crossing at t in [0, 1] pixels
// from A, the pixel footprint is taken as a unit box along the segment and the pixel whose half
// of the segment holds the crossing is blended with the other one:
//   t > 1/2: out[B] += (t - 1/2) (color[A] - color[B])   (T spills into B)
//   t < 1/2: out[A] += (1/2 - t) (color[B] - color[A])   (A is not fully covered)
// with every blend reading the input colours, so a pixel on several edges sums their deltas.
// Gradients: to color (the blend is linear in it) and to clip through t, which is a function
// of the edge's two vertices in screen space; d out / d t = color[A] - color[B] in both cases, so
// moving a silhouette outwards moves the blended pixel towards the foreground colour. Nothing
// flows to rast (face ids and depth order are piecewise constant). The backward runs per view
// (views in parallel, each over its edges in pixel order): the same bits run to run.
// Pairs that are not silhouettes (two faces across a smooth interior edge) are left alone.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "autodiff/tape.h"

PONY_NS_BEGIN

// For face f and its edge k (from vertex k+1 to vertex k+2, opposite vertex k):
// neighbor[3f + k] is the face across that edge and opposite[3f + k] its vertex that is not on
// the edge, both -1 on a boundary. On a non-manifold edge (three or more faces) each face sees
// the next one in face order around the edge.
struct EdgeTopology {
  std::vector<int32_t> neighbor;
  std::vector<int32_t> opposite;
  int64_t faces() const { return int64_t(opposite.size() / 3); }
};
EdgeTopology edge_topology(std::span<const int32_t> faces);

// `topology` may be null (it is then built from faces on every call; pass one to save that).
Var antialias(Var color, Var rast, Var clip, std::span<const int32_t> faces, const EdgeTopology* topology = nullptr);

// The silhouette crossings antialias blends across (for tests and diagnostics).
struct AntialiasEdge {
  int32_t view = 0;
  int32_t ax = 0, ay = 0;  // foreground pixel A
  int32_t axis = 0;        // 0: B is A's neighbour along x, 1: along y
  int32_t sign = 1;        // B = A + sign along the axis
  int32_t face = -1, edge = -1;  // the face owning the silhouette edge (A's face or one beyond)
  int32_t modified = -1, other = -1;  // pixel indices y * W + x within the view: out[modified] changes
  double t = 0;                      // crossing, pixels from A's centre towards B
};
std::vector<AntialiasEdge> antialias_edges(const Tensor& rast, const Tensor& clip, std::span<const int32_t> faces,
                                           const EdgeTopology* topology = nullptr);

PONY_NS_END

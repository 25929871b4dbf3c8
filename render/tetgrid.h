// tetgrid.h: the tetrahedral grid DMTet evaluates the SDF on (REFERENCE.md section 2).
//
// The reference loads Quartet grids (body-centred lattices clipped to a cube); we generate a
// Freudenthal (Kuhn) grid instead: a cube split into cells^3 cubes, each cube into the 6 tets
// along its main diagonal. Every cube is split the same way, so shared faces match across cubes,
// and every tet is negatively oriented (det[v1-v0, v2-v0, v3-v0] < 0): with that orientation the
// reference's marching-tetrahedra tables (SDF > 0 inside) give outward-facing triangles, i.e.
// counter-clockwise seen from outside, normal (v1-v0) x (v2-v0) pointing out. (Positively
// oriented tets would give the same surface wound inward.)
// A grid of nominal resolution `res` (the reference's file name) has res/2 cells per side: the
// reference's vertex spacing is about 1/(res/2) of the cube side, and the counts then agree with
// the Quartet files within a few per cent at 64 and 128 (see tetgrid_counts()).
// Shapes: vertices [V,3] with V = (cells+1)^3, in [-scale/2, scale/2]^3 (scale 7: [-3.5, 3.5]);
// tets [T*4] int32 flattened, T = 6 cells^3. Vertex (i, j, k) has index (i*(n+1) + j)*(n+1) + k
// for n = cells, i along x.
#pragma once
#include <cstdint>
#include <vector>

#include "autodiff/tensor.h"

PONY_NS_BEGIN

struct TetGrid {
  int resolution = 0;  // nominal resolution (0 when built from a cell count)
  int cells = 0;       // cubes per side
  real scale = 0;      // cube side in world units
  Tensor vertices;     // [V,3]
  std::vector<int32_t> tets;  // [T*4]
  int64_t num_vertices() const { return vertices.numel() / 3; }
  int64_t num_tets() const { return int64_t(tets.size() / 4); }
};

// Grid of nominal resolution res (even, 4..512): res/2 cells per side, side `scale`.
TetGrid make_tet_grid(int resolution, real scale = real(7));
// Grid with `cells` cubes per side (1..512).
TetGrid make_tet_grid_cells(int cells, real scale = real(7));

struct TetGridCounts {
  int64_t vertices, tets;
};
// Counts of make_tet_grid(res) without building it.
TetGridCounts tetgrid_counts(int resolution);

// Makes every tet of an external grid (e.g. the reference's Quartet files) negatively oriented,
// as marching_tets expects for outward triangles, by swapping its last two corners where
// det > 0. Returns the number of tets flipped. Degenerate (det == 0) tets are left as they are.
int64_t orient_tets_for_dmtet(const Tensor& vertices, std::vector<int32_t>& tets);

// The training-time jitter: one scalar u ~ U(-1,1) * amount * scale (reference: 0.05 * 7, so
// |u| <= 0.35), drawn from rng.
real sample_grid_jitter(Rng& rng, real amount = real(0.05), real scale = real(7));
// Grid vertices with u added to all three coordinates of every vertex (a diagonal shift).
Tensor jittered_vertices(const TetGrid& grid, real u);

PONY_NS_END

// dmtet.h: marching tetrahedra on an SDF sampled at tet-grid vertices (DMTet, kaolin/nvdiffrec
// version, batch 1), exactly as REFERENCE.md section 2 describes.
//
// Two steps. dmtet_topology() looks only at the signs (occupied: sdf > 0; a tet with 1 to 3
// occupied corners is valid) and builds, without gradient: the surface vertices as the
// sign-changing grid edges (lo, hi) of valid tets, unique and in lexicographic order, and the
// triangles from the reference's case tables, one-triangle tets first (tet order), then
// two-triangle tets (both triangles consecutive). dmtet_interpolate() is then the only tape op:
// the vertex on edge (a, b) with a < b is v = (p_a * (-s_b) + p_b * s_a) / (s_a - s_b), with a
// hand-written backward to the positions and the SDF values.
// With negatively oriented tets (det[v1-v0, v2-v0, v3-v0] < 0, as render/tetgrid.h makes them) a
// closed SDF gives a closed, consistently oriented, manifold mesh whose triangles are
// counter-clockwise seen from outside; the tables themselves are the reference's, unchanged.
// Shapes: positions [V,3]; sdf [V] or [V,1]; tets [T*4] int32; edges [E*2]; faces [F*3];
// surface vertices [E,3].
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "autodiff/tape.h"

PONY_NS_BEGIN

struct DmtetTopology {
  std::vector<int32_t> edges;  // [E*2] grid vertex pairs (lo < hi): surface vertex i lies on edge i
  std::vector<int32_t> faces;  // [F*3] surface vertex indices, the reference's winding
  int64_t num_vertices() const { return int64_t(edges.size() / 2); }
  int64_t num_faces() const { return int64_t(faces.size() / 3); }
};

// The sign pass. sdf has one value per grid vertex (V = sdf.size()); tet indices must be < V.
DmtetTopology dmtet_topology(std::span<const real> sdf, std::span<const int32_t> tets);

// Surface vertices on the given sign-changing edges: [E,3]. Differentiable w.r.t. positions and
// sdf. Each edge must have s_a != s_b (true for the edges of dmtet_topology()).
Var dmtet_interpolate(Var positions, Var sdf, std::span<const int32_t> edges);

struct DmtetMesh {
  Var vertices;           // [E,3]
  DmtetTopology topology;  // faces index `vertices`
};

// Both steps: the mesh of the zero level set, SDF > 0 inside.
DmtetMesh marching_tets(Var positions, Var sdf, std::span<const int32_t> tets);

PONY_NS_END

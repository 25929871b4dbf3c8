// mesh_normals.h: per-vertex normals of a triangle mesh as the reference computes them
// (REFERENCE.md section 2): the area-weighted sum of the incident faces' cross products
// (v1 - v0) x (v2 - v0), normalised; a sum with squared length <= 1e-20 falls back to (0, 0, 1)
// (nvdiffrec's safe_normalize + where). One fused op, recomputed for every posed mesh.
// Determinism: the forward and the backward run in parallel over vertices, each vertex summing
// its incident faces in face order (a CSR built once per call), so the bits do not depend on the
// thread count. render/shading.h's vertex_normals is the rasterizer's variant (zero fallback).
// Shapes: vertices [V,3] or [N,V,3] (N posed copies of one topology); faces [F*3] int32.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "autodiff/tape.h"

PONY_NS_BEGIN

// Unit vertex normals, [V,3] or [N,V,3], differentiable w.r.t. the vertices.
Var mesh_vertex_normals(Var vertices, std::span<const int32_t> faces);

// Incident faces of every vertex in face order: vertex v's entries are
// corners[offsets[v] .. offsets[v+1]), each 3 * face + corner (corner 0, 1 or 2).
struct VertexFaceIndex {
  std::vector<int32_t> offsets;  // [V+1]
  std::vector<int32_t> corners;  // [3F]
};
VertexFaceIndex vertex_face_index(int64_t num_vertices, std::span<const int32_t> faces);

PONY_NS_END

// test_meshes.h: small procedural closed meshes for tests, gradient checks and benchmarks.
// Vertices [V,3] row-major in a Tensor; faces [F,3] int32 flattened, counter-clockwise seen from
// outside.
#pragma once
#include <cstdint>
#include <vector>

#include "autodiff/tensor.h"

PONY_NS_BEGIN

struct TriMesh {
  Tensor vertices;               // [V,3]
  std::vector<int32_t> faces;    // [F*3]
  int64_t num_faces() const { return int64_t(faces.size() / 3); }
};

// Torus around the y axis: nu segments around the ring, nv around the tube (2*nu*nv faces);
// `bumps` > 0 modulates the tube radius (a lumpy, self-occluding shape).
TriMesh make_torus(int nu, int nv, double major = 1.0, double minor = 0.4, double bumps = 0.0);
// Icosphere of radius r subdivided `level` times (20 * 4^level faces).
TriMesh make_icosphere(int level, double r = 1.0);
// Two overlapping quads at different depths and a tilted triangle crossing neither: an open scene
// with occlusion edges (11 vertices, 5 faces), within [-1, 1]^3.
TriMesh make_occluding_quads();
// A closed tetrahedron within [-1, 1]^3: interior edges between visible faces.
TriMesh make_tetrahedron();

PONY_NS_END

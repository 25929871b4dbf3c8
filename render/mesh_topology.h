// mesh_topology.h: combinatorial checks of a triangle mesh (closed, manifold, consistently
// oriented, Euler characteristic), for tests and for validating extracted or imported meshes.
// Shapes: faces [F*3] int32 over V vertices.
#pragma once
#include <cstdint>
#include <span>

#include "autodiff/scalar.h"

PONY_NS_BEGIN

struct MeshTopologyReport {
  int64_t vertices = 0, faces = 0, edges = 0;  // edges: unique undirected
  int64_t boundary_edges = 0;      // used by one face
  int64_t nonmanifold_edges = 0;   // used by more than two faces
  int64_t misoriented_edges = 0;   // used by two faces in the same direction
  int64_t nonmanifold_vertices = 0;  // the incident faces do not form one fan (a single disk)
  int64_t unused_vertices = 0;
  int64_t degenerate_faces = 0;    // a repeated vertex index
  int64_t components = 0;          // connected components of faces (through shared vertices)
  int64_t euler() const { return vertices - unused_vertices - edges + faces; }
  // Closed 2-manifold with consistent orientation (Euler characteristic 2 per sphere-like part).
  bool closed_oriented_manifold() const {
    return boundary_edges == 0 && nonmanifold_edges == 0 && misoriented_edges == 0 && nonmanifold_vertices == 0 &&
           degenerate_faces == 0;
  }
};

MeshTopologyReport mesh_topology(int64_t num_vertices, std::span<const int32_t> faces);

PONY_NS_END

// export_mesh.h: triangle meshes to and from OBJ and PLY files through OpenMesh.
//
// PLY carries per-vertex colours (8-bit RGB, binary little-endian by default) and normals; OBJ
// carries positions and normals. OpenMesh's OBJ writer has no vertex colours, so an OBJ with
// colours is written directly in the widespread "v x y z r g b" form (read by OpenMesh, Blender,
// MeshLab); every other case goes through OpenMesh. Colours are given in [0, 1] and clamped.
// Files are written to a temporary name next to the target and renamed when complete.
// Faces that OpenMesh's half-edge structure rejects (non-manifold edges or vertices) are kept by
// giving them their own copies of their vertices, so every input face reaches the file (the
// direct OBJ path writes faces as they are).
// Shapes: vertices [V,3]; faces [F*3] int32; colours and normals [V,3] or empty (absent).
#pragma once
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "autodiff/tensor.h"

PONY_NS_BEGIN

struct MeshWriteOptions {
  bool binary = true;   // PLY only; OBJ is always text
  int precision = 9;    // significant digits in text files (9 round-trips a float exactly)
};

// Format from the extension (.obj or .ply, case-insensitive). Returns the number of vertices
// that had to be duplicated for non-manifold faces (0 for DMTet meshes).
int64_t write_mesh_file(const std::string& path, const Tensor& vertices, std::span<const int32_t> faces,
                        const Tensor& colors = Tensor(), const Tensor& normals = Tensor(),
                        const MeshWriteOptions& options = {});

struct MeshFile {
  Tensor vertices;             // [V,3]
  std::vector<int32_t> faces;  // [F*3], polygons triangulated
  Tensor colors;               // [V,3] in [0,1], empty when the file has none
  Tensor normals;              // [V,3], empty when the file has none
};

// Reads any format OpenMesh knows (OBJ, PLY, OFF, STL, OM).
MeshFile read_mesh_file(const std::string& path);

PONY_NS_END

// pmd.h: 0 A.D.'s skinned-mesh format PMD ("PSMD", version 4, little endian; layout in DATA.md).
// Positions and normals are model space in the bind pose (y up); bones are model-space rest
// states in the order of the skeleton file's <standard_skeleton> (depth-first, parents first).
// Shapes: positions/normals [V,3], uvs [V, 2 * num_uv_sets] (set-major per vertex, v as stored),
// bone_ids [V,4] (255 = none), weights [V,4], faces [F,3].
#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/data/animal_rig.h"

namespace pony::data {

struct PmdPropPoint {
  std::string name;
  RigidTransform transform;  // relative to the bone
  int bone = -1;             // 255 in the file = none -> -1
};

struct PmdMesh {
  uint32_t version = 4;
  int num_uv_sets = 0;
  std::vector<float> positions;
  std::vector<float> normals;
  std::vector<float> uvs;
  std::vector<std::array<uint8_t, 4>> bone_ids;
  std::vector<std::array<float, 4>> weights;
  std::vector<int32_t> faces;
  std::vector<RigidTransform> bones;
  std::vector<PmdPropPoint> prop_points;

  int64_t num_vertices() const { return int64_t(positions.size() / 3); }
  int64_t num_faces() const { return int64_t(faces.size() / 3); }
};

// Throws pony::Error naming `label` and the byte offset for a bad magic or version, a data size
// that disagrees with the file size, counts larger than the bytes left, face indices >= V, bone
// ids >= bone count (other than 255), or non-finite values.
PmdMesh parse_pmd(const uint8_t* data, size_t size, const std::string& label);
PmdMesh read_pmd(const std::filesystem::path& path);

}  // namespace pony::data

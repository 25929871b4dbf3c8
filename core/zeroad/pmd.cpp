// pmd.cpp: the PMD reader of pmd.h.
#include "core/zeroad/pmd.h"

#include <cmath>

#include "autodiff/error.h"
#include "core/zeroad/byte_reader.h"

namespace pony::data {
namespace {

std::string item(const char* kind, uint64_t index, const char* field) {
  return std::string(kind) + " " + std::to_string(index) + " " + field;
}

// A rotation must be a unit quaternion; artists' exports drift a little, so renormalise within 1%.
std::array<float, 4> read_quaternion(ByteReader& in, const std::string& what) {
  const size_t at = in.offset();
  std::array<float, 4> q;
  for (float& c : q) c = in.finite_f32(what);
  const float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(std::fabs(n - 1.0f) < 0.01f)) in.fail_at(at, what + " is not a unit quaternion (norm " + std::to_string(n) + ")");
  for (float& c : q) c /= n;
  return q;
}

}  // namespace

PmdMesh parse_pmd(const uint8_t* data, size_t size, const std::string& label) {
  ByteReader in(data, size, label);
  PmdMesh mesh;
  const std::string magic = in.bytes(4, "magic");
  if (magic != "PSMD") in.fail_at(0, "bad magic (expected \"PSMD\")");
  mesh.version = in.u32("version");
  if (mesh.version != 4) in.fail_at(4, "unsupported version " + std::to_string(mesh.version) + " (expected 4)");
  const uint32_t data_size = in.u32("data size");
  if (uint64_t(data_size) != uint64_t(in.remaining()))
    in.fail_at(8, "data size " + std::to_string(data_size) + " disagrees with the " + std::to_string(in.remaining()) +
                      " bytes after the header");

  const uint32_t num_vertices = in.u32("vertex count");
  const uint32_t num_uv_sets = in.u32("UV set count");
  if (num_uv_sets > 16) in.fail_at(in.offset() - 4, "UV set count " + std::to_string(num_uv_sets) + " is implausible (at most 16)");
  mesh.num_uv_sets = int(num_uv_sets);
  const uint64_t vertex_bytes = 3 * 4 + 3 * 4 + uint64_t(num_uv_sets) * 8 + 4 + 4 * 4;
  in.need(uint64_t(num_vertices) * vertex_bytes, std::to_string(num_vertices) + " vertices");
  mesh.positions.resize(size_t(num_vertices) * 3);
  mesh.normals.resize(size_t(num_vertices) * 3);
  mesh.uvs.resize(size_t(num_vertices) * 2 * num_uv_sets);
  mesh.bone_ids.resize(num_vertices);
  mesh.weights.resize(num_vertices);
  for (uint32_t v = 0; v < num_vertices; ++v) {
    for (int k = 0; k < 3; ++k) mesh.positions[3 * v + k] = in.finite_f32(item("vertex", v, "position"));
    for (int k = 0; k < 3; ++k) mesh.normals[3 * v + k] = in.finite_f32(item("vertex", v, "normal"));
    for (uint32_t k = 0; k < 2 * num_uv_sets; ++k) mesh.uvs[size_t(v) * 2 * num_uv_sets + k] = in.finite_f32(item("vertex", v, "uv"));
    for (int k = 0; k < 4; ++k) mesh.bone_ids[v][k] = in.u8(item("vertex", v, "bone ids"));
    for (int k = 0; k < 4; ++k) mesh.weights[v][k] = in.finite_f32(item("vertex", v, "weights"));
  }

  const uint32_t num_faces = in.u32("face count");
  in.need(uint64_t(num_faces) * 6, std::to_string(num_faces) + " faces");
  mesh.faces.resize(size_t(num_faces) * 3);
  for (uint32_t f = 0; f < num_faces; ++f) {
    for (int k = 0; k < 3; ++k) {
      const size_t at = in.offset();
      const uint16_t index = in.u16(item("face", f, "indices"));
      if (index >= num_vertices)
        in.fail_at(at, item("face", f, "index ") + std::to_string(index) + " >= vertex count " + std::to_string(num_vertices));
      mesh.faces[3 * f + k] = index;
    }
  }

  const size_t bone_count_at = in.offset();
  const uint32_t num_bones = in.u32("bone count");
  if (num_bones > 254) in.fail_at(bone_count_at, "bone count " + std::to_string(num_bones) + " exceeds 254 (ids are bytes, 255 = none)");
  in.need(uint64_t(num_bones) * 28, std::to_string(num_bones) + " bones");
  mesh.bones.resize(num_bones);
  for (uint32_t b = 0; b < num_bones; ++b) {
    for (int k = 0; k < 3; ++k) mesh.bones[b].t[k] = in.finite_f32(item("bone", b, "translation"));
    mesh.bones[b].q = read_quaternion(in, item("bone", b, "rotation"));
  }
  // Bone ids are checked once the bone count is known; the message points at the vertex's bytes.
  for (uint32_t v = 0; v < num_vertices; ++v)
    for (int k = 0; k < 4; ++k) {
      const uint8_t id = mesh.bone_ids[v][k];
      if (id != 255 && id >= num_bones) {
        const size_t at = 8 + 4 + 8 + size_t(v) * vertex_bytes + 24 + 8 * num_uv_sets + k;
        in.fail_at(at, item("vertex", v, "bone id ") + std::to_string(id) + " >= bone count " + std::to_string(num_bones));
      }
    }

  const uint32_t num_props = in.u32("prop point count");
  in.need(uint64_t(num_props) * (4 + 28 + 1), std::to_string(num_props) + " prop points");
  mesh.prop_points.resize(num_props);
  for (uint32_t p = 0; p < num_props; ++p) {
    PmdPropPoint& prop = mesh.prop_points[p];
    const uint32_t name_length = in.u32(item("prop point", p, "name length"));
    prop.name = in.bytes(name_length, item("prop point", p, "name"));
    for (int k = 0; k < 3; ++k) prop.transform.t[k] = in.finite_f32(item("prop point", p, "translation"));
    prop.transform.q = read_quaternion(in, item("prop point", p, "rotation"));
    const size_t at = in.offset();
    const uint8_t bone = in.u8(item("prop point", p, "bone"));
    if (bone != 255 && bone >= num_bones)
      in.fail_at(at, item("prop point", p, "bone ") + std::to_string(bone) + " >= bone count " + std::to_string(num_bones));
    prop.bone = bone == 255 ? -1 : bone;
  }
  if (in.remaining() != 0) in.fail(std::to_string(in.remaining()) + " unexpected bytes after the prop points");
  return mesh;
}

PmdMesh read_pmd(const std::filesystem::path& path) {
  const std::vector<uint8_t> bytes = read_file_bytes(path);
  return parse_pmd(bytes.data(), bytes.size(), path.string());
}

}  // namespace pony::data

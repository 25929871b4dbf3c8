// export_mesh.cpp: OBJ / PLY through OpenMesh; see export_mesh.h.
#include "render/export_mesh.h"

// OpenMesh's property containers push default-constructed colours, which GCC 12 flags when it
// inlines them here; the values are always assigned before use.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "autodiff/error.h"

PONY_NS_BEGIN

namespace {

struct PonyTraits : public OpenMesh::DefaultTraits {
  VertexAttributes(OpenMesh::Attributes::Normal | OpenMesh::Attributes::Color);
};
using OMesh = OpenMesh::TriMesh_ArrayKernelT<PonyTraits>;

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}

void check_per_vertex(const char* what, const Tensor& t, int64_t V) {
  PONY_CHECK(t.numel() == 0 || (t.ndim() == 2 && t.shape()[0] == V && t.shape()[1] == 3), "write_mesh_file: ", what, " ",
             t.shape().str(), " vs ", V, " vertices: expected [V,3] or empty");
}

// OpenMesh's OBJ writer has no vertex colours, so an OBJ with colours is written here, in the
// "v x y z r g b" form (colours as floats in [0, 1]) that OpenMesh, Blender and MeshLab read.
void write_obj_with_colors(std::ostream& os, const Tensor& v, std::span<const int32_t> faces, const Tensor& colors,
                           const Tensor& normals, int precision) {
  os.precision(precision);
  os << "# Ponymation-C++ mesh: " << v.shape()[0] << " vertices, " << faces.size() / 3 << " faces\n";
  const int64_t V = v.shape()[0];
  for (int64_t i = 0; i < V; ++i) {
    const real* p = v.data() + 3 * i;
    const real* c = colors.data() + 3 * i;
    os << "v " << float(p[0]) << ' ' << float(p[1]) << ' ' << float(p[2]) << ' '
       << std::clamp(float(c[0]), 0.0f, 1.0f) << ' ' << std::clamp(float(c[1]), 0.0f, 1.0f) << ' '
       << std::clamp(float(c[2]), 0.0f, 1.0f) << '\n';
  }
  const bool has_n = normals.numel() > 0;
  for (int64_t i = 0; has_n && i < V; ++i) {
    const real* n = normals.data() + 3 * i;
    os << "vn " << float(n[0]) << ' ' << float(n[1]) << ' ' << float(n[2]) << '\n';
  }
  for (size_t f = 0; f < faces.size(); f += 3) {
    os << 'f';
    for (int k = 0; k < 3; ++k) {
      const int64_t idx = int64_t(faces[f + size_t(k)]) + 1;
      os << ' ' << idx;
      if (has_n) os << "//" << idx;
    }
    os << '\n';
  }
}

unsigned char to_byte(real c) {
  const double x = std::clamp(double(c), 0.0, 1.0);
  return static_cast<unsigned char>(std::lround(x * 255.0));
}

}  // namespace

int64_t write_mesh_file(const std::string& path, const Tensor& vertices, std::span<const int32_t> faces,
                        const Tensor& colors, const Tensor& normals, const MeshWriteOptions& options) {
  const std::string ext = lower_extension(path);
  PONY_CHECK(ext == ".obj" || ext == ".ply", "write_mesh_file: ", path, ": unsupported extension '", ext,
             "', expected .obj or .ply");
  PONY_CHECK(vertices.ndim() == 2 && vertices.shape()[1] == 3, "write_mesh_file: vertices ", vertices.shape().str(),
             ", expected [V,3]");
  const int64_t V = vertices.shape()[0];
  check_per_vertex("colors", colors, V);
  check_per_vertex("normals", normals, V);
  PONY_CHECK(faces.size() % 3 == 0, "write_mesh_file: faces has ", faces.size(), " indices, not a multiple of 3");
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, "write_mesh_file: face ", i / 3, " has vertex ", faces[i], " outside [0, ",
               V, ")");
  const bool has_c = colors.numel() > 0, has_n = normals.numel() > 0;
  const std::filesystem::path target(path);
  const std::filesystem::path tmp = target.string() + ".tmp";
  auto finish = [&](std::ofstream& os, bool ok) {
    os.flush();
    ok = ok && os.good();
    os.close();
    if (!ok) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw_error("write_mesh_file: failed to write ", path);
    }
    std::filesystem::rename(tmp, target);
  };
  if (ext == ".obj" && has_c) {
    std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
    PONY_CHECK(os.good(), "write_mesh_file: cannot open ", tmp.string(), " for writing");
    write_obj_with_colors(os, vertices, faces, colors, normals, options.precision);
    finish(os, true);
    return 0;
  }

  OMesh mesh;
  mesh.request_vertex_colors();
  mesh.request_vertex_normals();
  std::vector<OMesh::VertexHandle> vh(static_cast<size_t>(V));
  auto add_vertex = [&](int64_t i) {
    const real* p = vertices.data() + 3 * i;
    OMesh::VertexHandle h = mesh.add_vertex(OMesh::Point(float(p[0]), float(p[1]), float(p[2])));
    if (has_c) {
      const real* c = colors.data() + 3 * i;
      mesh.set_color(h, OMesh::Color(to_byte(c[0]), to_byte(c[1]), to_byte(c[2])));
    }
    if (has_n) {
      const real* n = normals.data() + 3 * i;
      mesh.set_normal(h, OMesh::Normal(float(n[0]), float(n[1]), float(n[2])));
    }
    return h;
  };
  for (int64_t i = 0; i < V; ++i) vh[size_t(i)] = add_vertex(i);
  int64_t duplicated = 0;
  for (size_t f = 0; f < faces.size(); f += 3) {
    const int32_t a = faces[f], b = faces[f + 1], c = faces[f + 2];
    if (a == b || b == c || a == c) {  // OpenMesh cannot hold it: keep it on private copies
      mesh.add_face(add_vertex(a), add_vertex(b), add_vertex(c));
      duplicated += 3;
      continue;
    }
    if (!mesh.add_face(vh[size_t(a)], vh[size_t(b)], vh[size_t(c)]).is_valid()) {
      mesh.add_face(add_vertex(a), add_vertex(b), add_vertex(c));
      duplicated += 3;
    }
  }

  OpenMesh::IO::Options opt;
  if (has_c) opt += OpenMesh::IO::Options::VertexColor;
  if (has_n) opt += OpenMesh::IO::Options::VertexNormal;
  if (ext == ".ply" && options.binary) {
    opt += OpenMesh::IO::Options::Binary;
    opt += OpenMesh::IO::Options::LSB;
  }
  std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
  PONY_CHECK(os.good(), "write_mesh_file: cannot open ", tmp.string(), " for writing");
  finish(os, OpenMesh::IO::write_mesh(mesh, os, ext, opt, options.precision));
  return duplicated;
}

MeshFile read_mesh_file(const std::string& path) {
  PONY_CHECK(std::filesystem::exists(path), "read_mesh_file: ", path, ": no such file");
  OMesh mesh;
  mesh.request_vertex_colors();
  mesh.request_vertex_normals();
  mesh.request_face_status();
  mesh.request_edge_status();
  mesh.request_vertex_status();
  OpenMesh::IO::Options opt;
  opt += OpenMesh::IO::Options::VertexColor;
  opt += OpenMesh::IO::Options::VertexNormal;
  PONY_CHECK(OpenMesh::IO::read_mesh(mesh, path, opt), "read_mesh_file: OpenMesh could not read ", path);
  mesh.triangulate();
  MeshFile out;
  const int64_t V = int64_t(mesh.n_vertices());
  out.vertices = Tensor(Shape{V, 3});
  const bool has_c = opt.check(OpenMesh::IO::Options::VertexColor);
  const bool has_n = opt.check(OpenMesh::IO::Options::VertexNormal);
  if (has_c) out.colors = Tensor(Shape{V, 3});
  if (has_n) out.normals = Tensor(Shape{V, 3});
  for (const auto& v : mesh.vertices()) {
    const int64_t i = v.idx();
    const auto& p = mesh.point(v);
    for (int k = 0; k < 3; ++k) out.vertices[3 * i + k] = real(p[k]);
    if (has_c) {
      const auto& c = mesh.color(v);
      for (int k = 0; k < 3; ++k) out.colors[3 * i + k] = real(c[k]) / real(255);
    }
    if (has_n) {
      const auto& n = mesh.normal(v);
      for (int k = 0; k < 3; ++k) out.normals[3 * i + k] = real(n[k]);
    }
  }
  out.faces.reserve(mesh.n_faces() * 3);
  for (const auto& f : mesh.faces())
    for (auto it = mesh.cfv_ccwiter(f); it.is_valid(); ++it) out.faces.push_back(int32_t(it->idx()));
  return out;
}

PONY_NS_END

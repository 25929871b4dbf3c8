// test_meshes.cpp: procedural torus and icosphere; see test_meshes.h.
#include "render/test_meshes.h"

#include <cmath>
#include <algorithm>
#include <map>
#include <utility>

PONY_NS_BEGIN

TriMesh make_torus(int nu, int nv, double major, double minor, double bumps) {
  TriMesh m;
  m.vertices = Tensor(Shape{int64_t(nu) * nv, 3});
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv;
      const double r = minor * (1 + bumps * std::sin(5 * u) * std::cos(3 * v));
      const double x = (major + r * std::cos(v)) * std::cos(u);
      const double z = (major + r * std::cos(v)) * std::sin(u);
      const double y = r * std::sin(v);
      real* p = m.vertices.data() + (int64_t(i) * nv + j) * 3;
      p[0] = real(x);
      p[1] = real(y);
      p[2] = real(z);
    }
  auto id = [&](int i, int j) { return int32_t(((i + nu) % nu) * nv + (j + nv) % nv); };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const int32_t a = id(i, j), b = id(i + 1, j), c = id(i + 1, j + 1), d = id(i, j + 1);
      m.faces.insert(m.faces.end(), {a, c, b, a, d, c});
    }
  return m;
}

TriMesh make_icosphere(int level, double r) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<double> v = {-1, t, 0, 1, t, 0, -1, -t, 0, 1, -t, 0, 0, -1, t, 0, 1, t,
                           0, -1, -t, 0, 1, -t, t, 0, -1, t, 0, 1, -t, 0, -1, -t, 0, 1};
  std::vector<int32_t> f = {0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11, 1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6, 7, 1, 8,
                            3, 9, 4, 3, 4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9, 4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1};
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<int32_t, int32_t>, int32_t> mid;
    auto midpoint = [&](int32_t a, int32_t b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      const int32_t id = int32_t(v.size() / 3);
      for (int k = 0; k < 3; ++k) v.push_back(0.5 * (v[size_t(a) * 3 + k] + v[size_t(b) * 3 + k]));
      mid[key] = id;
      return id;
    };
    std::vector<int32_t> nf;
    for (size_t i = 0; i < f.size(); i += 3) {
      const int32_t a = f[i], b = f[i + 1], c = f[i + 2];
      const int32_t ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      nf.insert(nf.end(), {a, ab, ca, b, bc, ab, c, ca, bc, ab, bc, ca});
    }
    f.swap(nf);
  }
  TriMesh m;
  const int64_t V = int64_t(v.size() / 3);
  m.vertices = Tensor(Shape{V, 3});
  for (int64_t i = 0; i < V; ++i) {
    const double* p = &v[size_t(i) * 3];
    const double n = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    for (int k = 0; k < 3; ++k) m.vertices[i * 3 + k] = real(r * p[k] / n);
  }
  m.faces = f;
  return m;
}

TriMesh make_occluding_quads() {
  TriMesh m;
  m.vertices = Tensor(Shape{11, 3}, {-0.8f, -0.6f, 0.3f, 0.4f, -0.7f, 0.35f, 0.5f, 0.5f, 0.25f, -0.7f, 0.6f, 0.3f,
                                     -0.2f, -0.9f, -0.3f, 0.9f, -0.8f, -0.35f, 0.8f, 0.2f, -0.3f, -0.3f, 0.3f, -0.25f,
                                     -0.9f, 0.7f, 0.6f, -0.5f, 0.95f, 0.65f, -0.95f, 0.95f, 0.9f});
  m.faces = {0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7, 8, 9, 10};
  return m;
}

TriMesh make_tetrahedron() {
  TriMesh m;
  m.vertices = Tensor(Shape{4, 3}, {0.0f, 0.9f, 0.0f, -0.8f, -0.5f, -0.5f, 0.8f, -0.5f, -0.5f, 0.0f, -0.4f, 0.9f});
  m.faces = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};
  return m;
}

PONY_NS_END

// mesh_topology.cpp: see mesh_topology.h. Serial; meant for checks, not for the training loop.
#include "render/mesh_topology.h"

#include <algorithm>
#include <numeric>
#include <utility>
#include <vector>

#include "autodiff/error.h"

PONY_NS_BEGIN

namespace {

int64_t find_root(std::vector<int64_t>& parent, int64_t x) {
  while (parent[size_t(x)] != x) {
    parent[size_t(x)] = parent[size_t(parent[size_t(x)])];
    x = parent[size_t(x)];
  }
  return x;
}

}  // namespace

MeshTopologyReport mesh_topology(int64_t V, std::span<const int32_t> faces) {
  PONY_CHECK(faces.size() % 3 == 0, "mesh_topology: faces has ", faces.size(), " indices, not a multiple of 3");
  const int64_t F = int64_t(faces.size() / 3);
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, "mesh_topology: face ", i / 3, " has vertex ", faces[i],
               " outside [0, ", V, ")");
  MeshTopologyReport r;
  r.vertices = V;
  r.faces = F;

  // Undirected edge key (lo, hi) with the direction as the lowest bit: 1 when the face runs hi -> lo.
  std::vector<uint64_t> keys;
  keys.reserve(size_t(3 * F));
  std::vector<char> used(size_t(V), 0);
  for (int64_t f = 0; f < F; ++f) {
    const int32_t* q = faces.data() + 3 * f;
    if (q[0] == q[1] || q[1] == q[2] || q[0] == q[2]) ++r.degenerate_faces;
    for (int k = 0; k < 3; ++k) {
      used[size_t(q[k])] = 1;
      const uint64_t a = uint32_t(q[k]), b = uint32_t(q[(k + 1) % 3]);
      keys.push_back(a < b ? ((a << 32 | b) << 1) : (((b << 32 | a) << 1) | 1));
    }
  }
  std::sort(keys.begin(), keys.end());
  for (size_t i = 0; i < keys.size();) {
    size_t j = i;
    int forward = 0, backward = 0;
    while (j < keys.size() && (keys[j] >> 1) == (keys[i] >> 1)) {
      ((keys[j] & 1) ? backward : forward) += 1;
      ++j;
    }
    ++r.edges;
    const int count = forward + backward;
    if (count == 1) ++r.boundary_edges;
    else if (count > 2) ++r.nonmanifold_edges;
    else if (forward != 1) ++r.misoriented_edges;
    i = j;
  }
  for (int64_t v = 0; v < V; ++v) r.unused_vertices += used[size_t(v)] ? 0 : 1;

  // Vertex fans: the link edges (x -> y for each incident face (v, x, y)) must form one chain.
  std::vector<int32_t> off(size_t(V + 1), 0);
  for (int32_t v : faces) ++off[size_t(v) + 1];
  for (int64_t v = 0; v < V; ++v) off[size_t(v + 1)] += off[size_t(v)];
  std::vector<int32_t> inc(faces.size()), fill(off.begin(), off.end() - 1);
  for (size_t i = 0; i < faces.size(); ++i) inc[size_t(fill[size_t(faces[i])]++)] = int32_t(i);
  std::vector<std::pair<int32_t, int32_t>> link;
  for (int64_t v = 0; v < V; ++v) {
    link.clear();
    for (int32_t j = off[size_t(v)]; j < off[size_t(v + 1)]; ++j) {
      const int32_t fc = inc[size_t(j)], f = fc / 3, c = fc % 3;
      const int32_t* q = faces.data() + 3 * f;
      link.emplace_back(q[(c + 1) % 3], q[(c + 2) % 3]);
    }
    if (link.empty()) continue;
    std::sort(link.begin(), link.end());
    bool ok = true;
    for (size_t i = 1; i < link.size(); ++i) ok &= link[i].first != link[i - 1].first;
    std::vector<int32_t> ends;
    for (auto& e : link) ends.push_back(e.second);
    std::sort(ends.begin(), ends.end());
    for (size_t i = 1; i < ends.size(); ++i) ok &= ends[i] != ends[i - 1];
    if (ok) {
      // Start at a link vertex with no predecessor (an open fan) or anywhere (a closed one).
      int32_t start = link[0].first;
      for (auto& e : link)
        if (!std::binary_search(ends.begin(), ends.end(), e.first)) start = e.first;
      size_t visited = 0;
      int32_t x = start;
      while (visited <= link.size()) {
        auto it = std::lower_bound(link.begin(), link.end(), std::make_pair(x, INT32_MIN));
        if (it == link.end() || it->first != x) break;
        ++visited;
        x = it->second;
        if (x == start) break;
      }
      ok = visited == link.size();
    }
    if (!ok) ++r.nonmanifold_vertices;
  }

  std::vector<int64_t> parent(static_cast<size_t>(V));
  std::iota(parent.begin(), parent.end(), int64_t(0));
  for (int64_t f = 0; f < F; ++f) {
    const int32_t* q = faces.data() + 3 * f;
    for (int k = 1; k < 3; ++k) {
      const int64_t a = find_root(parent, q[0]), b = find_root(parent, q[k]);
      if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
    }
  }
  for (int64_t v = 0; v < V; ++v)
    if (used[size_t(v)] && find_root(parent, v) == v) ++r.components;
  return r;
}

PONY_NS_END

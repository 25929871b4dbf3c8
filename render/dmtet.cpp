// dmtet.cpp: the marching-tetrahedra sign pass and the fused edge-interpolation op; see dmtet.h.
//
// The sign pass splits the tets into fixed chunks (independent of the thread count, so the output
// is the same bits on any machine). Each chunk lists its valid tets and the sign-changing edge
// keys (lo << 32 | hi) it touches, sorted and unique; the keys of all chunks are merged into the
// global sorted set, whose order is the reference's lexicographic vertex order. Triangles then
// find their vertices by binary search in that set.
#include "render/dmtet.h"

#include <algorithm>
#include <cstring>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kTetChunk = 1 << 16;
constexpr int64_t kGrain = 1 << 14;

constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
constexpr int kNumTriangles[16] = {0, 1, 1, 2, 1, 2, 2, 1, 1, 2, 2, 1, 2, 1, 1, 0};
constexpr int kTriangles[16][6] = {
    {-1, -1, -1, -1, -1, -1}, {1, 0, 2, -1, -1, -1}, {4, 0, 3, -1, -1, -1}, {1, 4, 2, 1, 3, 4},
    {3, 1, 5, -1, -1, -1},    {2, 3, 0, 2, 5, 3},    {1, 4, 0, 1, 5, 4},    {4, 2, 5, -1, -1, -1},
    {4, 5, 2, -1, -1, -1},    {4, 1, 0, 4, 5, 1},    {3, 2, 0, 3, 5, 2},    {1, 3, 5, -1, -1, -1},
    {4, 1, 2, 4, 3, 1},       {3, 0, 4, -1, -1, -1}, {2, 0, 1, -1, -1, -1}, {-1, -1, -1, -1, -1, -1}};

inline uint64_t edge_key(int32_t a, int32_t b) {
  if (a > b) std::swap(a, b);
  return (uint64_t(uint32_t(a)) << 32) | uint64_t(uint32_t(b));
}

struct ValidTet {
  int64_t tet;
  int32_t code;
};

struct Chunk {
  std::vector<ValidTet> valid;
  std::vector<uint64_t> keys;
  int64_t ones = 0, twos = 0;
  bool bad_index = false;
};

struct InterpAttrs {
  const int32_t* edges;
  int64_t E;
};

// v = (p_b s_a - p_a s_b) / d with d = s_a - s_b:
//   dv/dp_a = -s_b / d, dv/dp_b = s_a / d, dv/ds_a = s_b (p_a - p_b) / d^2, dv/ds_b = s_a (p_b - p_a) / d^2.
void interp_backward(Tape& t, const Node& n) {
  real* gp = t.input_grad(n, 0);
  real* gs = t.input_grad(n, 1);
  if (!gp && !gs) return;
  const InterpAttrs at = Tape::attrs<InterpAttrs>(n);
  const real* p = t.input(n, 0).value;
  const real* s = t.input(n, 1).value;
  const real* g = n.grad;
  // Serial in edge order: several edges share a grid vertex, and a fixed order keeps the bits.
  for (int64_t e = 0; e < at.E; ++e) {
    const int32_t a = at.edges[2 * e], b = at.edges[2 * e + 1];
    const real sa = s[a], sb = s[b], inv = real(1) / (sa - sb);
    const real* ge = g + 3 * e;
    if (gp) {
      const real ca = -sb * inv, cb = sa * inv;
      for (int k = 0; k < 3; ++k) {
        gp[3 * a + k] += ca * ge[k];
        gp[3 * b + k] += cb * ge[k];
      }
    }
    if (gs) {
      real dot = 0;  // g . (p_a - p_b)
      for (int k = 0; k < 3; ++k) dot += ge[k] * (p[3 * a + k] - p[3 * b + k]);
      const real inv2 = inv * inv;
      gs[a] += sb * dot * inv2;
      gs[b] -= sa * dot * inv2;
    }
  }
}

void check_sdf_shape(const char* op, const Shape& s, int64_t V) {
  PONY_CHECK((s.ndim == 1 && s[0] == V) || (s.ndim == 2 && s[0] == V && s[1] == 1), op, ": sdf ", s.str(),
             " vs ", V, " grid vertices: expected [V] or [V,1]");
}

}  // namespace

DmtetTopology dmtet_topology(std::span<const real> sdf, std::span<const int32_t> tets) {
  const int64_t V = int64_t(sdf.size());
  PONY_CHECK(tets.size() % 4 == 0, "dmtet_topology: tets has ", tets.size(), " indices, not a multiple of 4");
  PONY_CHECK(V > 0 && V <= INT32_MAX, "dmtet_topology: ", V, " grid vertices");
  const int64_t T = int64_t(tets.size() / 4);
  const int64_t K = (T + kTetChunk - 1) / kTetChunk;
  std::vector<uint8_t> occ(static_cast<size_t>(V));
  ThreadPool::global().parallel_for(0, V, kGrain * 4, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) occ[size_t(i)] = sdf[size_t(i)] > 0 ? 1 : 0;
  });
  std::vector<Chunk> chunks(static_cast<size_t>(K));
  const int32_t* tv = tets.data();
  ThreadPool::global().parallel_for(0, K, 1, [&](int64_t c0, int64_t c1) {
    for (int64_t c = c0; c < c1; ++c) {
      Chunk& ch = chunks[size_t(c)];
      const int64_t t0 = c * kTetChunk, t1 = std::min(T, t0 + kTetChunk);
      for (int64_t t = t0; t < t1; ++t) {
        const int32_t* q = tv + 4 * t;
        if (uint32_t(q[0]) >= uint64_t(V) || uint32_t(q[1]) >= uint64_t(V) || uint32_t(q[2]) >= uint64_t(V) ||
            uint32_t(q[3]) >= uint64_t(V)) {
          ch.bad_index = true;
          continue;
        }
        const int code = occ[size_t(q[0])] | (occ[size_t(q[1])] << 1) | (occ[size_t(q[2])] << 2) | (occ[size_t(q[3])] << 3);
        if (code == 0 || code == 15) continue;
        ch.valid.push_back({t, int32_t(code)});
        (kNumTriangles[code] == 1 ? ch.ones : ch.twos) += 1;
        for (int e = 0; e < 6; ++e) {
          const int32_t a = q[kEdge[e][0]], b = q[kEdge[e][1]];
          if (occ[size_t(a)] != occ[size_t(b)]) ch.keys.push_back(edge_key(a, b));
        }
      }
      std::sort(ch.keys.begin(), ch.keys.end());
      ch.keys.erase(std::unique(ch.keys.begin(), ch.keys.end()), ch.keys.end());
    }
  });
  int64_t nkeys = 0, ones = 0, twos = 0;
  for (const Chunk& ch : chunks) {
    PONY_CHECK(!ch.bad_index, "dmtet_topology: a tet index is outside [0, ", V, ")");
    nkeys += int64_t(ch.keys.size());
    ones += ch.ones;
    twos += ch.twos;
  }
  std::vector<uint64_t> keys;
  keys.reserve(size_t(nkeys));
  for (const Chunk& ch : chunks) keys.insert(keys.end(), ch.keys.begin(), ch.keys.end());
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());

  DmtetTopology topo;
  const int64_t E = int64_t(keys.size());
  topo.edges.resize(size_t(2 * E));
  for (int64_t i = 0; i < E; ++i) {
    topo.edges[size_t(2 * i)] = int32_t(keys[size_t(i)] >> 32);
    topo.edges[size_t(2 * i + 1)] = int32_t(keys[size_t(i)] & 0xffffffffu);
  }
  // Face offsets: one-triangle tets first, then two-triangle tets, each in tet (= chunk) order.
  std::vector<int64_t> off1(static_cast<size_t>(K)), off2(static_cast<size_t>(K));
  int64_t a1 = 0, a2 = ones;
  for (int64_t c = 0; c < K; ++c) {
    off1[size_t(c)] = a1;
    off2[size_t(c)] = a2;
    a1 += chunks[size_t(c)].ones;
    a2 += 2 * chunks[size_t(c)].twos;
  }
  topo.faces.resize(size_t(3 * (ones + 2 * twos)));
  int32_t* f = topo.faces.data();
  ThreadPool::global().parallel_for(0, K, 1, [&](int64_t c0, int64_t c1) {
    for (int64_t c = c0; c < c1; ++c) {
      int64_t o1 = off1[size_t(c)], o2 = off2[size_t(c)];
      for (const ValidTet& vt : chunks[size_t(c)].valid) {
        const int32_t* q = tv + 4 * vt.tet;
        const int nt = kNumTriangles[vt.code];
        int32_t* dst = f + 3 * (nt == 1 ? o1 : o2);
        (nt == 1 ? o1 : o2) += nt;
        for (int k = 0; k < 3 * nt; ++k) {
          const int e = kTriangles[vt.code][k];
          const uint64_t key = edge_key(q[kEdge[e][0]], q[kEdge[e][1]]);
          dst[k] = int32_t(std::lower_bound(keys.begin(), keys.end(), key) - keys.begin());
        }
      }
    }
  });
  return topo;
}

Var dmtet_interpolate(Var positions, Var sdf, std::span<const int32_t> edges) {
  const char* op = "dmtet_interpolate";
  PONY_CHECK(positions.valid() && sdf.valid() && positions.tape == sdf.tape, op, ": operands on different tapes (or empty)");
  const Shape& ps = positions.shape();
  PONY_CHECK(ps.ndim == 2 && ps[1] == 3, op, ": positions ", ps.str(), ", expected [V,3]");
  const int64_t V = ps[0];
  check_sdf_shape(op, sdf.shape(), V);
  PONY_CHECK(edges.size() % 2 == 0, op, ": edges has ", edges.size(), " indices, not a multiple of 2");
  const int64_t E = int64_t(edges.size() / 2);
  const real* s = sdf.data();
  for (int64_t e = 0; e < E; ++e) {
    const int32_t a = edges[size_t(2 * e)], b = edges[size_t(2 * e + 1)];
    PONY_CHECK(a >= 0 && a < V && b >= 0 && b < V, op, ": edge ", e, " = (", a, ", ", b, ") outside [0, ", V, ")");
    PONY_CHECK(s[a] != s[b], op, ": edge ", e, " = (", a, ", ", b, ") has equal SDF values ", s[a]);
  }
  Tape& t = *positions.tape;
  Var out = t.record(op, Shape{E, 3}, {positions, sdf}, &interp_backward);
  int32_t* ed = t.alloc_as<int32_t>(std::max<int64_t>(2 * E, 1));
  if (E) std::memcpy(ed, edges.data(), sizeof(int32_t) * size_t(2 * E));
  t.attrs<InterpAttrs>(out) = {ed, E};
  const real* p = positions.data();
  real* v = out.data();
  ThreadPool::global().parallel_for(0, E, kGrain, [&](int64_t b0, int64_t b1) {
    for (int64_t e = b0; e < b1; ++e) {
      const int32_t a = ed[2 * e], b = ed[2 * e + 1];
      const real sa = s[a], sb = s[b], d = sa - sb;
      for (int k = 0; k < 3; ++k) v[3 * e + k] = (p[3 * a + k] * (-sb) + p[3 * b + k] * sa) / d;
    }
  });
  return out;
}

DmtetMesh marching_tets(Var positions, Var sdf, std::span<const int32_t> tets) {
  PONY_CHECK(positions.valid() && sdf.valid(), "marching_tets: empty operand");
  const Shape& ps = positions.shape();
  PONY_CHECK(ps.ndim == 2 && ps[1] == 3, "marching_tets: positions ", ps.str(), ", expected [V,3]");
  check_sdf_shape("marching_tets", sdf.shape(), ps[0]);
  DmtetMesh m;
  m.topology = dmtet_topology(std::span<const real>(sdf.data(), size_t(ps[0])), tets);
  m.vertices = dmtet_interpolate(positions, sdf, m.topology.edges);
  return m;
}

PONY_NS_END

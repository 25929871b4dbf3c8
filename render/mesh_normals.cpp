// mesh_normals.cpp: the fused vertex-normal op; see mesh_normals.h.
//
// Backward, for one vertex with sum s and unit normal n = s / |s|: g_s = (g - n (n . g)) / |s|.
// Each face's cross c = e1 x e2 (e1 = p1 - p0, e2 = p2 - p0) gets g_c = sum of g_s over its three
// corners, and g_e1 = e2 x g_c, g_e2 = g_c x e1 (one pass over faces), so p1 += g_e1, p2 += g_e2,
// p0 -= g_e1 + g_e2 (a pass over vertices gathering their faces in order).
#include "render/mesh_normals.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 4096;
constexpr real kMinSquaredLength = real(1e-20);

struct NormalAttrs {
  const int32_t* faces;
  const int32_t* offsets;
  const int32_t* corners;
  const real* length;  // [N,V] |s|, 0 where the fallback applies
  int32_t F, V, N;
};

inline void face_edges(const real* p, const int32_t* f, real* e1, real* e2) {
  const real* p0 = p + 3 * int64_t(f[0]);
  const real* p1 = p + 3 * int64_t(f[1]);
  const real* p2 = p + 3 * int64_t(f[2]);
  for (int k = 0; k < 3; ++k) {
    e1[k] = p1[k] - p0[k];
    e2[k] = p2[k] - p0[k];
  }
}

inline void cross3(const real* a, const real* b, real* c) {
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

void normals_backward(Tape& t, const Node& n) {
  real* gp = t.input_grad(n, 0);
  if (!gp) return;
  const NormalAttrs a = Tape::attrs<NormalAttrs>(n);
  const real* p = t.input(n, 0).value;
  const real* g = n.grad;
  const int64_t NV = int64_t(a.N) * a.V, NF = int64_t(a.N) * a.F;
  real* gs = t.alloc(std::max<int64_t>(NV * 3, 1));
  real* ge = t.alloc(std::max<int64_t>(NF * 6, 1));  // per face: g_e1, g_e2
  ThreadPool::global().parallel_for(0, NV, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const real len = a.length[i];
      real* o = gs + 3 * i;
      if (len == 0) {
        o[0] = o[1] = o[2] = 0;
        continue;
      }
      const real* u = n.value + 3 * i;
      const real* gi = g + 3 * i;
      const real d = u[0] * gi[0] + u[1] * gi[1] + u[2] * gi[2];
      for (int k = 0; k < 3; ++k) o[k] = (gi[k] - u[k] * d) / len;
    }
  });
  ThreadPool::global().parallel_for(0, NF, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t view = i / a.F;
      const int32_t* f = a.faces + 3 * (i % a.F);
      const real* s = gs + view * int64_t(a.V) * 3;
      real gc[3], e1[3], e2[3];
      for (int k = 0; k < 3; ++k) gc[k] = s[3 * f[0] + k] + s[3 * f[1] + k] + s[3 * f[2] + k];
      face_edges(p + view * int64_t(a.V) * 3, f, e1, e2);
      cross3(e2, gc, ge + 6 * i);
      cross3(gc, e1, ge + 6 * i + 3);
    }
  });
  ThreadPool::global().parallel_for(0, NV, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t view = i / a.V, v = i % a.V;
      real acc[3] = {0, 0, 0};
      for (int32_t j = a.offsets[v]; j < a.offsets[v + 1]; ++j) {
        const int32_t fc = a.corners[j], corner = fc % 3;
        const real* gf = ge + 6 * (view * int64_t(a.F) + fc / 3);
        for (int k = 0; k < 3; ++k) acc[k] += corner == 1 ? gf[k] : (corner == 2 ? gf[3 + k] : -(gf[k] + gf[3 + k]));
      }
      for (int k = 0; k < 3; ++k) gp[3 * i + k] += acc[k];
    }
  });
}

}  // namespace

VertexFaceIndex vertex_face_index(int64_t V, std::span<const int32_t> faces) {
  PONY_CHECK(faces.size() % 3 == 0, "vertex_face_index: faces has ", faces.size(), " indices, not a multiple of 3");
  PONY_CHECK(faces.size() < size_t(INT32_MAX), "vertex_face_index: ", faces.size() / 3, " faces, too many");
  VertexFaceIndex idx;
  idx.offsets.assign(size_t(V + 1), 0);
  for (size_t i = 0; i < faces.size(); ++i) {
    const int32_t v = faces[i];
    PONY_CHECK(v >= 0 && v < V, "vertex_face_index: face ", i / 3, " has vertex ", v, " outside [0, ", V, ")");
    ++idx.offsets[size_t(v) + 1];
  }
  for (int64_t v = 0; v < V; ++v) idx.offsets[size_t(v + 1)] += idx.offsets[size_t(v)];
  idx.corners.resize(faces.size());
  std::vector<int32_t> fill(idx.offsets.begin(), idx.offsets.end() - 1);
  for (size_t i = 0; i < faces.size(); ++i) idx.corners[size_t(fill[size_t(faces[i])]++)] = int32_t(i);
  return idx;
}

Var mesh_vertex_normals(Var vertices, std::span<const int32_t> faces) {
  const char* op = "mesh_vertex_normals";
  PONY_CHECK(vertices.valid(), op, ": empty operand");
  const Shape& s = vertices.shape();
  PONY_CHECK((s.ndim == 2 || s.ndim == 3) && s[-1] == 3, op, ": vertices ", s.str(), ", expected [V,3] or [N,V,3]");
  const int64_t V = s[-2], N = s.ndim == 3 ? s[0] : 1;
  const int64_t F = int64_t(faces.size() / 3);
  PONY_CHECK(N * V < INT32_MAX && N * F < INT32_MAX, op, ": ", N, " x ", V, " vertices, ", F, " faces: too many");
  const VertexFaceIndex idx = vertex_face_index(V, faces);  // validates the faces

  Tape& t = *vertices.tape;
  Var out = t.record(op, s, {vertices}, &normals_backward);
  int32_t* fc = t.alloc_as<int32_t>(std::max<int64_t>(3 * F, 1));
  int32_t* off = t.alloc_as<int32_t>(V + 1);
  int32_t* cor = t.alloc_as<int32_t>(std::max<int64_t>(3 * F, 1));
  real* len = t.alloc(std::max<int64_t>(N * V, 1));
  if (F) {
    std::memcpy(fc, faces.data(), sizeof(int32_t) * size_t(3 * F));
    std::memcpy(cor, idx.corners.data(), sizeof(int32_t) * size_t(3 * F));
  }
  std::memcpy(off, idx.offsets.data(), sizeof(int32_t) * size_t(V + 1));
  t.attrs<NormalAttrs>(out) = {fc, off, cor, len, int32_t(F), int32_t(V), int32_t(N)};

  const real* p = vertices.data();
  real* o = out.data();
  real* cr = t.alloc(std::max<int64_t>(N * F * 3, 1));  // face crosses, forward only
  ThreadPool::global().parallel_for(0, N * F, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      real e1[3], e2[3];
      face_edges(p + (i / F) * V * 3, fc + 3 * (i % F), e1, e2);
      cross3(e1, e2, cr + 3 * i);
    }
  });
  ThreadPool::global().parallel_for(0, N * V, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t view = i / V, v = i % V;
      real sum[3] = {0, 0, 0};
      for (int32_t j = off[v]; j < off[v + 1]; ++j) {
        const real* c = cr + 3 * (view * F + cor[j] / 3);
        for (int k = 0; k < 3; ++k) sum[k] += c[k];
      }
      const real sq = sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2];
      real* ov = o + 3 * i;
      if (sq > kMinSquaredLength) {
        const real l = std::sqrt(sq);
        len[i] = l;
        for (int k = 0; k < 3; ++k) ov[k] = sum[k] / l;
      } else {
        len[i] = 0;
        ov[0] = 0;
        ov[1] = 0;
        ov[2] = 1;
      }
    }
  });
  return out;
}

PONY_NS_END

// shading.cpp: face and vertex normals and shade_diffuse; see shading.h. Backward passes that
// scatter (faces into vertices, pixels into views) run serially in a fixed order per destination
// block (per view), so gradients are the same bits run to run.
#include "render/shading.h"

#include <cmath>
#include <cstring>

#include "autodiff/thread_pool.h"
#include "render/raster_backend.h"

PONY_NS_BEGIN

namespace {

struct NormalAttrs {
  const int32_t* faces;
  int32_t F, V, N;
};

inline void cross3(const real* a, const real* b, real* o) {
  o[0] = a[1] * b[2] - a[2] * b[1];
  o[1] = a[2] * b[0] - a[0] * b[2];
  o[2] = a[0] * b[1] - a[1] * b[0];
}
inline real dot3(const real* a, const real* b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// Unnormalised face normal c = (v1 - v0) x (v2 - v0), and the vjp of c onto the three vertices.
inline void face_cross(const real* p, const int32_t* f, real* e1, real* e2, real* c) {
  for (int k = 0; k < 3; ++k) {
    e1[k] = p[f[1] * 3 + k] - p[f[0] * 3 + k];
    e2[k] = p[f[2] * 3 + k] - p[f[0] * 3 + k];
  }
  cross3(e1, e2, c);
}
inline void cross_vjp(const real* e1, const real* e2, const real* gc, const int32_t* f, real* gp) {
  // c = e1 x e2: g_e1 = e2 x gc, g_e2 = gc x e1.
  real g1[3], g2[3];
  cross3(e2, gc, g1);
  cross3(gc, e1, g2);
  for (int k = 0; k < 3; ++k) {
    gp[f[1] * 3 + k] += g1[k];
    gp[f[2] * 3 + k] += g2[k];
    gp[f[0] * 3 + k] -= g1[k] + g2[k];
  }
}
// y = x / |x|: g_x = (g - y <y, g>) / |x|, with 1 / |x| given (one divide per vector).
inline void normalize_vjp(const real* y, real inv_len, const real* g, real* gx) {
  const real d = dot3(y, g);
  for (int k = 0; k < 3; ++k) gx[k] = (g[k] - y[k] * d) * inv_len;
}

void check_mesh(const char* op, Var v, std::span<const int32_t> faces, int64_t& N, int64_t& V) {
  PONY_CHECK(v.valid(), op, ": empty variable");
  const Shape& s = v.shape();
  PONY_CHECK((s.ndim == 2 && s[1] == 3) || (s.ndim == 3 && s[2] == 3), op, ": vertices must be [V,3] or [N,V,3], got ",
             s.str());
  PONY_CHECK(faces.size() % 3 == 0, op, ": faces has ", faces.size(), " indices, not a multiple of 3");
  N = s.ndim == 3 ? s[0] : 1;
  V = s.ndim == 3 ? s[1] : s[0];
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, op, ": face ", i / 3, " has vertex ", faces[i], ", vertices ", s.str());
}

const int32_t* copy_faces(Tape& t, std::span<const int32_t> faces) {
  int32_t* f = t.alloc_as<int32_t>(std::max<int64_t>(int64_t(faces.size()), 1));
  std::memcpy(f, faces.data(), sizeof(int32_t) * faces.size());
  return f;
}

void face_normals_backward(Tape& t, const Node& n) {
  real* gp = t.input_grad(n, 0);
  if (!gp) return;
  ProfileScope ps(render_profile().backward);
  const NormalAttrs a = Tape::attrs<NormalAttrs>(n);
  const real* p = t.input(n, 0).value;
  ThreadPool::global().parallel_for(0, a.N, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t view = v0; view < v1; ++view) {
      const real* pv = p + view * a.V * 3;
      real* gv = gp + view * a.V * 3;
      for (int64_t f = 0; f < a.F; ++f) {
        const int32_t* fv = a.faces + f * 3;
        real e1[3], e2[3], c[3], gc[3];
        face_cross(pv, fv, e1, e2, c);
        const real len = std::sqrt(dot3(c, c));
        if (!(len > 0)) continue;
        const real* y = n.value + (view * a.F + f) * 3;
        normalize_vjp(y, real(1) / len, n.grad + (view * a.F + f) * 3, gc);
        cross_vjp(e1, e2, gc, fv, gv);
      }
    }
  });
}

struct VNormalAttrs {
  const int32_t* faces;
  const real* sums;
  int32_t F, V, N;
};

void vertex_normals_backward(Tape& t, const Node& n) {
  real* gp = t.input_grad(n, 0);
  if (!gp) return;
  ProfileScope ps(render_profile().backward);
  const VNormalAttrs a = Tape::attrs<VNormalAttrs>(n);
  const real* p = t.input(n, 0).value;
  ThreadPool::global().parallel_for(0, a.N, 1, [&](int64_t v0, int64_t v1) {
    std::vector<real> gs(size_t(a.V) * 3);
    for (int64_t view = v0; view < v1; ++view) {
      const real* pv = p + view * a.V * 3;
      real* gv = gp + view * a.V * 3;
      for (int64_t i = 0; i < a.V; ++i) {
        const real* s = a.sums + (view * a.V + i) * 3;
        const real len = std::sqrt(dot3(s, s));
        if (len > 0)
          normalize_vjp(n.value + (view * a.V + i) * 3, real(1) / len, n.grad + (view * a.V + i) * 3, &gs[size_t(i) * 3]);
        else
          gs[size_t(i) * 3] = gs[size_t(i) * 3 + 1] = gs[size_t(i) * 3 + 2] = 0;
      }
      for (int64_t f = 0; f < a.F; ++f) {
        const int32_t* fv = a.faces + f * 3;
        real e1[3], e2[3], c[3], gc[3] = {0, 0, 0};
        face_cross(pv, fv, e1, e2, c);
        for (int k = 0; k < 3; ++k)
          for (int j = 0; j < 3; ++j) gc[j] += gs[size_t(fv[k]) * 3 + j];
        cross_vjp(e1, e2, gc, fv, gv);
      }
    }
  });
}

struct ShadeAttrs {
  const int32_t* pix;
  const int64_t* view_off;  // [N+1] rows per view
  int64_t P;
  int32_t N, HW;
};

constexpr real kBendThreshold = real(0.1);

// Forward of one pixel, with what the backward needs.
// Lengths are kept as their inverses: a divide per vector rather than per component.
struct ShadeEval {
  real v[3], v_inv;            // unit view vector and 1 / |campos - pos|
  real ng[3], ng_inv;          // unit geometric normal (before the flip) and 1 / the input's length
  real ns[3], ns_inv;          // unit smooth normal (before the flip)
  real s;                      // flip sign
  real dp, t;
  real m[3], mc[3], mc_inv, nc[3];
  real l, out;
};

inline void shade_eval(const real* pos, const real* ngi, const real* nsi, const real* cam, const real* R,
                       const real* light, ShadeEval& e) {
  for (int k = 0; k < 3; ++k) e.v[k] = cam[k] - pos[k];
  e.v_inv = real(1) / std::sqrt(dot3(e.v, e.v));
  e.ng_inv = real(1) / std::sqrt(dot3(ngi, ngi));
  e.ns_inv = real(1) / std::sqrt(dot3(nsi, nsi));
  for (int k = 0; k < 3; ++k) {
    e.v[k] *= e.v_inv;
    e.ng[k] = ngi[k] * e.ng_inv;
    e.ns[k] = nsi[k] * e.ns_inv;
  }
  e.s = dot3(e.v, e.ng) < 0 ? real(-1) : real(1);
  e.dp = e.s * dot3(e.v, e.ns);
  e.t = std::min(std::max(e.dp / kBendThreshold, real(0)), real(1));
  for (int k = 0; k < 3; ++k) e.m[k] = e.s * (e.ng[k] + e.t * (e.ns[k] - e.ng[k]));
  for (int i = 0; i < 3; ++i) e.mc[i] = R[i * 3] * e.m[0] + R[i * 3 + 1] * e.m[1] + R[i * 3 + 2] * e.m[2];
  e.mc_inv = real(1) / std::sqrt(dot3(e.mc, e.mc));
  for (int k = 0; k < 3; ++k) e.nc[k] = e.mc[k] * e.mc_inv;
  e.l = dot3(light, e.nc);
  e.out = light[3] + light[4] * std::max(e.l, real(0));
}

void shade_backward(Tape& t, const Node& n) {
  real* g_pos = t.input_grad(n, 0);
  real* g_ng = t.input_grad(n, 1);
  real* g_ns = t.input_grad(n, 2);
  real* g_cam = t.input_grad(n, 3);
  real* g_R = t.input_grad(n, 4);
  real* g_light = t.input_grad(n, 5);
  ProfileScope ps(render_profile().backward);
  const ShadeAttrs a = Tape::attrs<ShadeAttrs>(n);
  const real* pos = t.input(n, 0).value;
  const real* ngi = t.input(n, 1).value;
  const real* nsi = t.input(n, 2).value;
  const real* cam = t.input(n, 3).value;
  const real* Rm = t.input(n, 4).value;
  const real* light = t.input(n, 5).value;
  // Per-pixel outputs are disjoint; the per-view sums run serially per view in pixel order.
  ThreadPool::global().parallel_for(0, a.N, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t view = v0; view < v1; ++view) {
      const real* R = Rm + view * 9;
      const real* L = light + view * 5;
      for (int64_t i = a.view_off[view]; i < a.view_off[view + 1]; ++i) {
        const real g = n.grad[i];
        ShadeEval e;
        shade_eval(pos + i * 3, ngi + i * 3, nsi + i * 3, cam + view * 3, R, L, e);
        if (g_light) {
          g_light[view * 5 + 3] += g;
          g_light[view * 5 + 4] += g * std::max(e.l, real(0));
        }
        if (!(e.l > 0)) continue;
        const real gl = g * L[4];
        if (g_light)
          for (int k = 0; k < 3; ++k) g_light[view * 5 + k] += gl * e.nc[k];
        real gnc[3] = {gl * L[0], gl * L[1], gl * L[2]}, gmc[3];
        normalize_vjp(e.nc, e.mc_inv, gnc, gmc);
        if (g_R)
          for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) g_R[view * 9 + r * 3 + c] += gmc[r] * e.m[c];
        real gm[3];
        for (int c = 0; c < 3; ++c) gm[c] = R[c] * gmc[0] + R[3 + c] * gmc[1] + R[6 + c] * gmc[2];
        // m = s (ng + t (ns - ng)); dp = s <v, ns>.
        real gng[3], gns[3], gt = 0;
        for (int k = 0; k < 3; ++k) {
          gng[k] = e.s * gm[k] * (1 - e.t);
          gns[k] = e.s * gm[k] * e.t;
          gt += gm[k] * e.s * (e.ns[k] - e.ng[k]);
        }
        const real gdp = (e.dp > 0 && e.dp < kBendThreshold) ? gt / kBendThreshold : real(0);
        real gv[3];
        for (int k = 0; k < 3; ++k) {
          gv[k] = gdp * e.s * e.ns[k];
          gns[k] += gdp * e.s * e.v[k];
        }
        real tmp[3];
        if (g_ng) {
          normalize_vjp(e.ng, e.ng_inv, gng, tmp);
          for (int k = 0; k < 3; ++k) g_ng[i * 3 + k] += tmp[k];
        }
        if (g_ns) {
          normalize_vjp(e.ns, e.ns_inv, gns, tmp);
          for (int k = 0; k < 3; ++k) g_ns[i * 3 + k] += tmp[k];
        }
        normalize_vjp(e.v, e.v_inv, gv, tmp);
        for (int k = 0; k < 3; ++k) {
          if (g_pos) g_pos[i * 3 + k] -= tmp[k];
          if (g_cam) g_cam[view * 3 + k] += tmp[k];
        }
      }
    }
  });
}

}  // namespace

Var face_normals(Var vertices, std::span<const int32_t> faces) {
  int64_t N, V;
  check_mesh("face_normals", vertices, faces, N, V);
  const int64_t F = int64_t(faces.size() / 3);
  Tape& t = *vertices.tape;
  ProfileScope ps(render_profile().shading);
  const Shape os = vertices.ndim() == 3 ? Shape{N, F, 3} : Shape{F, 3};
  Var out = t.record("face_normals", os, {vertices}, &face_normals_backward);
  const int32_t* fc = copy_faces(t, faces);
  t.attrs<NormalAttrs>(out) = {fc, int32_t(F), int32_t(V), int32_t(N)};
  const real* p = vertices.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, N * F, 4096, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t view = i / F, f = i % F;
      real e1[3], e2[3], c[3];
      face_cross(p + view * V * 3, fc + f * 3, e1, e2, c);
      const real len = std::sqrt(dot3(c, c));
      for (int k = 0; k < 3; ++k) o[i * 3 + k] = len > 0 ? c[k] / len : real(0);
    }
  });
  return out;
}

Var vertex_normals(Var vertices, std::span<const int32_t> faces) {
  int64_t N, V;
  check_mesh("vertex_normals", vertices, faces, N, V);
  const int64_t F = int64_t(faces.size() / 3);
  Tape& t = *vertices.tape;
  ProfileScope ps(render_profile().shading);
  Var out = t.record("vertex_normals", vertices.shape(), {vertices}, &vertex_normals_backward);
  const int32_t* fc = copy_faces(t, faces);
  real* sums = t.alloc(std::max<int64_t>(N * V * 3, 1));
  std::memset(sums, 0, sizeof(real) * size_t(N * V * 3));
  t.attrs<VNormalAttrs>(out) = {fc, sums, int32_t(F), int32_t(V), int32_t(N)};
  const real* p = vertices.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, N, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t view = v0; view < v1; ++view) {
      real* s = sums + view * V * 3;
      for (int64_t f = 0; f < F; ++f) {
        real e1[3], e2[3], c[3];
        face_cross(p + view * V * 3, fc + f * 3, e1, e2, c);
        for (int k = 0; k < 3; ++k)
          for (int j = 0; j < 3; ++j) s[fc[f * 3 + k] * 3 + j] += c[j];
      }
      for (int64_t i = 0; i < V; ++i) {
        const real len = std::sqrt(dot3(s + i * 3, s + i * 3));
        for (int k = 0; k < 3; ++k) o[(view * V + i) * 3 + k] = len > 0 ? s[i * 3 + k] / len : real(0);
      }
    }
  });
  return out;
}

Var shade_diffuse(Var pos, Var n_geom, Var n_smooth, Var campos, Var rotation, Var light, const PixelList& pl) {
  const char* op = "shade_diffuse";
  for (Var v : {pos, n_geom, n_smooth, campos, rotation, light})
    PONY_CHECK(v.valid() && v.tape == pos.tape, op, ": operands on different tapes (or empty)");
  const int64_t P = pl.size(), N = pl.views;
  check_pixel_list(op, pl);
  for (Var v : {pos, n_geom, n_smooth})
    PONY_CHECK(v.shape() == Shape({P, 3}), op, ": per-pixel input ", v.shape().str(), " vs ", P,
               " pixels: expected [P,3]");
  PONY_CHECK(campos.shape() == Shape({N, 3}), op, ": campos ", campos.shape().str(), " vs ", N, " views: expected [N,3]");
  PONY_CHECK(rotation.shape() == Shape({N, 3, 3}), op, ": rotation ", rotation.shape().str(), " vs ", N,
             " views: expected [N,3,3]");
  PONY_CHECK(light.shape() == Shape({N, 5}), op, ": light ", light.shape().str(), " vs ", N,
             " views: expected [N,5] (dir xyz, ka, kd)");
  Tape& t = *pos.tape;
  ProfileScope ps(render_profile().shading);
  Var out = t.record(op, Shape{P, 1}, {pos, n_geom, n_smooth, campos, rotation, light}, &shade_backward);
  int32_t* pix = t.alloc_as<int32_t>(std::max<int64_t>(P, 1));
  std::memcpy(pix, pl.index.data(), sizeof(int32_t) * size_t(P));
  int64_t* off = t.alloc_as<int64_t>(N + 1);
  std::memcpy(off, pl.view_offsets.data(), sizeof(int64_t) * size_t(N + 1));
  const int32_t HW = pl.height * pl.width;
  t.attrs<ShadeAttrs>(out) = {pix, off, P, int32_t(N), HW};
  const real* pp = pos.data();
  const real* ng = n_geom.data();
  const real* ns = n_smooth.data();
  const real* cam = campos.data();
  const real* R = rotation.data();
  const real* L = light.data();
  real* o = out.data();
  ThreadPool::global().parallel_for(0, P, 4096, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t view = pix[i] / HW;
      ShadeEval ev;
      shade_eval(pp + i * 3, ng + i * 3, ns + i * 3, cam + view * 3, R + view * 9, L + view * 5, ev);
      o[i] = ev.out;
    }
  });
  return out;
}

PONY_NS_END

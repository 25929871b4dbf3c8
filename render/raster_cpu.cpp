// raster_cpu.cpp: C++ references of raster.cl and silhouette.cl; see raster_cpu.h. The loops over
// the 16 lanes of a tile row mirror the kernels' real16 operations one for one.
#include "render/raster_cpu.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int L = kTile;

inline real hsum16(const real* v) {
  real a[8], b[4], c[2];
  for (int i = 0; i < 8; ++i) a[i] = v[i] + v[i + 8];
  for (int i = 0; i < 4; ++i) b[i] = a[i] + a[i + 4];
  for (int i = 0; i < 2; ++i) c[i] = b[i] + b[i + 2];
  return c[0] + c[1];
}

void raster_tile(const RasterKernelArgs& a, int view, int tile) {
  const TileGrid& g = a.grid;
  const int tx0 = (tile % g.tiles_x) * kTile, ty0 = (tile / g.tiles_x) * kTile;
  alignas(64) real zb[kTile][L], ib[kTile][L];
  for (int r = 0; r < kTile; ++r)
    for (int l = 0; l < L; ++l) {
      zb[r][l] = std::numeric_limits<real>::infinity();
      ib[r][l] = -1;
    }
  alignas(64) real X[L];
  for (int l = 0; l < L; ++l) X[l] = real(l) + (real(tx0) + real(0.5));
  const int64_t gid = int64_t(view) * g.tiles() + tile;
  for (int e = a.bin_off[gid]; e < a.bin_off[gid + 1]; ++e) {
    const int f = a.bin_faces[e];
    const int32_t* fi = a.face_i + (int64_t(view) * a.F + f) * kFaceInts;
    const int c0 = std::max(fi[0], tx0) - tx0, c1 = std::min(fi[1], tx0 + kTile - 1) - tx0;
    const int r0 = std::max(fi[2], ty0) - ty0, r1 = std::min(fi[3], ty0 + kTile - 1) - ty0;
    if (c0 > c1 || r0 > r1) continue;
    const int flags = fi[4];
    const real* fr = a.face_r + (int64_t(view) * a.F + f) * kRasterFaceReals;
    const real ax0 = fr[0], ay0 = fr[1], dx0 = fr[2], dy0 = fr[3];
    const real ax1 = fr[4], ay1 = fr[5], dx1 = fr[6], dy1 = fr[7];
    const real ax2 = fr[8], ay2 = fr[9], dx2 = fr[10], dy2 = fr[11];
    const real zw0 = fr[12], zw1 = fr[13], zw2 = fr[14], inv = fr[15];
    const bool t0 = flags & 1, t1 = flags & 2, t2 = flags & 4;
    const real fid = real(f);
    for (int r = r0; r <= r1; ++r) {
      const real Y = real(ty0 + r) + real(0.5);
      const real h0 = dx0 * (Y - ay0), h1 = dx1 * (Y - ay1), h2 = dx2 * (Y - ay2);
      real* zr = zb[r];
      real* ir = ib[r];
      for (int l = c0; l <= c1; ++l) {
        const real E0 = h0 - dy0 * (X[l] - ax0);
        const real E1 = h1 - dy1 * (X[l] - ax1);
        const real E2 = h2 - dy2 * (X[l] - ax2);
        const bool in = (t0 ? E0 >= 0 : E0 > 0) && (t1 ? E1 >= 0 : E1 > 0) && (t2 ? E2 >= 0 : E2 > 0);
        const real z = (E0 * zw0 + E1 * zw1 + E2 * zw2) * inv;
        if (in && z < zr[l]) {
          zr[l] = z;
          ir[l] = fid;
        }
      }
    }
  }
  const real* cv = a.cv.clip + int64_t(view) * a.cv.view_stride;
  for (int r = 0; r < kTile; ++r) {
    const int y = ty0 + r;
    if (y >= g.height) break;
    const real py = real(2 * y + 1) / real(g.height) - real(1);
    for (int l = 0; l < L; ++l) {
      const int x = tx0 + l;
      if (x >= g.width) break;
      real* o = a.out + ((int64_t(view) * g.height + y) * g.width + x) * 4;
      const int f = int(ib[r][l]);
      if (f < 0) {
        o[0] = o[1] = o[2] = o[3] = 0;
        continue;
      }
      const real px = real(2 * x + 1) / real(g.width) - real(1);
      const real* q0 = cv + int64_t(a.faces[f * 3 + 0]) * 4;
      const real* q1 = cv + int64_t(a.faces[f * 3 + 1]) * 4;
      const real* q2 = cv + int64_t(a.faces[f * 3 + 2]) * 4;
      const real a0 = q0[0] - px * q0[3], a1 = q1[0] - px * q1[3], a2 = q2[0] - px * q2[3];
      const real d0 = q0[1] - py * q0[3], d1 = q1[1] - py * q1[3], d2 = q2[1] - py * q2[3];
      const real u0 = a1 * d2 - a2 * d1, u1 = a2 * d0 - a0 * d2, u2 = a0 * d1 - a1 * d0;
      const real S = u0 + u1 + u2;
      real b0 = real(1) / real(3), b1 = b0, b2 = b0;
      if (S != real(0)) {
        b0 = u0 / S;
        b1 = u1 / S;
        b2 = u2 / S;
      }
      o[0] = b0;
      o[1] = b1;
      o[2] = (b0 * q0[2] + b1 * q1[2] + b2 * q2[2]) / (b0 * q0[3] + b1 * q1[3] + b2 * q2[3]);
      o[3] = real(f + 1);
    }
  }
}

// One pixel-face evaluation of the soft silhouette, shared by forward and backward.
struct SoftEval {
  real x;        // +-d^2 / sigma
  bool inside, use;
  int k;         // nearest edge
  real t, qx, qy;  // closest point parameter, offset p - q
};

inline SoftEval soft_eval(const real* fr, real Xn, real Yn, real inv_sigma, real r2) {
  real d2[3], tt[3], qx[3], qy[3], cr[3];
  for (int k = 0; k < 3; ++k) {
    const real px = Xn - fr[5 * k], py = Yn - fr[5 * k + 1];
    const real ex = fr[5 * k + 2], ey = fr[5 * k + 3], il = fr[5 * k + 4];
    tt[k] = std::min(std::max((px * ex + py * ey) * il, real(0)), real(1));
    qx[k] = px - tt[k] * ex;
    qy[k] = py - tt[k] * ey;
    d2[k] = qx[k] * qx[k] + qy[k] * qy[k];
    cr[k] = ex * py - ey * px;
  }
  const real o = fr[15];
  SoftEval s;
  s.inside = o * cr[0] > 0 && o * cr[1] > 0 && o * cr[2] > 0;
  int k = 0;
  if (d2[1] < d2[0]) k = 1;
  if (d2[2] < d2[k]) k = 2;
  const real d = d2[k];
  s.x = (s.inside ? d : -d) * inv_sigma;
  s.use = s.inside || d <= r2;
  s.k = k;
  s.t = tt[k];
  s.qx = qx[k];
  s.qy = qy[k];
  return s;
}


// The conservative pre-test of silhouette.cl: false only when the pixel lies more than the cull
// radius outside one of the face's edge lines (so soft_eval would not use it either).
struct NearTest {
  real po, pb[3], pc[3], pt[3];
  NearTest(const real* fr, real rr) : po(fr[15]) {
    for (int k = 0; k < 3; ++k) {
      const real ey = fr[5 * k + 3], il = fr[5 * k + 4];
      pb[k] = -po * ey;
      pc[k] = po * ey * fr[5 * k + 0];
      pt[k] = il > real(0) ? -(rr * real(1.01) / std::sqrt(il) + real(1e-7)) : -std::numeric_limits<real>::infinity();
    }
  }
  // Per row: the parts that do not depend on x.
  void row(const real* fr, real Yn, real pa[3]) const {
    for (int k = 0; k < 3; ++k) pa[k] = po * fr[5 * k + 2] * (Yn - fr[5 * k + 1]) + pc[k];
  }
  bool near(const real pa[3], real Xn) const {
    return pa[0] + pb[0] * Xn >= pt[0] && pa[1] + pb[1] * Xn >= pt[1] && pa[2] + pb[2] * Xn >= pt[2];
  }
};

template <class Body>
void for_tiles(int views, const TileGrid& g, Body&& body) {
  ThreadPool::global().parallel_for(0, int64_t(views) * g.tiles(), 4, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) body(int(i / g.tiles()), int(i % g.tiles()));
  });
}

}  // namespace

void rasterize_tiles_cpu(const RasterKernelArgs& a) {
  for_tiles(a.cv.views, a.grid, [&](int view, int tile) { raster_tile(a, view, tile); });
}

void silhouette_fwd_cpu(const SoftKernelArgs& a, real* alpha, real* trans) {
  const TileGrid& g = a.grid;
  const real rr = std::sqrt(a.r2);
  for_tiles(a.views, g, [&](int view, int tile) {
    const int tx0 = (tile % g.tiles_x) * kTile, ty0 = (tile / g.tiles_x) * kTile;
    real acc[kTile][L];
    for (int r = 0; r < kTile; ++r)
      for (int l = 0; l < L; ++l) acc[r][l] = 1;
    real Xn[L];
    for (int l = 0; l < L; ++l) Xn[l] = real(2 * tx0 + 1 + 2 * l) / real(g.width) - real(1);
    const int64_t gid = int64_t(view) * g.tiles() + tile;
    for (int e = a.bin_off[gid]; e < a.bin_off[gid + 1]; ++e) {
      const int f = a.bin_faces[e];
      const int32_t* fi = a.face_i + (int64_t(view) * a.F + f) * kFaceInts;
      const int c0 = std::max(fi[0], tx0) - tx0, c1 = std::min(fi[1], tx0 + kTile - 1) - tx0;
      const int r0 = std::max(fi[2], ty0) - ty0, r1 = std::min(fi[3], ty0 + kTile - 1) - ty0;
      const real* fr = a.face_s + (int64_t(view) * a.F + f) * kSoftFaceReals;
      const NearTest nt(fr, rr);
      for (int r = r0; r <= r1; ++r) {
        const real Yn = real(2 * (ty0 + r) + 1) / real(g.height) - real(1);
        real pa[3];
        nt.row(fr, Yn, pa);
        for (int l = c0; l <= c1; ++l) {
          if (!nt.near(pa, Xn[l])) continue;
          const SoftEval s = soft_eval(fr, Xn[l], Yn, a.inv_sigma, a.r2);
          if (!s.use) continue;
          // sigmoid(-x) from one exp(-|x|), which never overflows.
          const real e = std::exp(-std::abs(s.x)), inv = real(1) / (real(1) + e);
          acc[r][l] *= s.inside ? e * inv : inv;
        }
      }
    }
    for (int r = 0; r < kTile && ty0 + r < g.height; ++r)
      for (int l = 0; l < L && tx0 + l < g.width; ++l) {
        const int64_t p = (int64_t(view) * g.height + ty0 + r) * g.width + tx0 + l;
        trans[p] = acc[r][l];
        alpha[p] = real(1) - acc[r][l];
      }
  });
}

void silhouette_bwd_cpu(const SoftKernelArgs& a, const real* grad_alpha, const real* trans, real* entry_grad) {
  const TileGrid& g = a.grid;
  const real rr = std::sqrt(a.r2);
  for_tiles(a.views, g, [&](int view, int tile) {
    const int tx0 = (tile % g.tiles_x) * kTile, ty0 = (tile / g.tiles_x) * kTile;
    real G[kTile][L];
    for (int r = 0; r < kTile; ++r)
      for (int l = 0; l < L; ++l) {
        G[r][l] = 0;
        if (ty0 + r < g.height && tx0 + l < g.width) {
          const int64_t p = (int64_t(view) * g.height + ty0 + r) * g.width + tx0 + l;
          G[r][l] = grad_alpha[p] * trans[p];
        }
      }
    real Xn[L];
    for (int l = 0; l < L; ++l) Xn[l] = real(2 * tx0 + 1 + 2 * l) / real(g.width) - real(1);
    const int64_t gid = int64_t(view) * g.tiles() + tile;
    for (int e = a.bin_off[gid]; e < a.bin_off[gid + 1]; ++e) {
      const int f = a.bin_faces[e];
      const int32_t* fi = a.face_i + (int64_t(view) * a.F + f) * kFaceInts;
      const int c0 = std::max(fi[0], tx0) - tx0, c1 = std::min(fi[1], tx0 + kTile - 1) - tx0;
      const int r0 = std::max(fi[2], ty0) - ty0, r1 = std::min(fi[3], ty0 + kTile - 1) - ty0;
      const real* fr = a.face_s + (int64_t(view) * a.F + f) * kSoftFaceReals;
      const NearTest nt(fr, rr);
      real acc[6][L] = {};
      for (int r = r0; r <= r1; ++r) {
        const real Yn = real(2 * (ty0 + r) + 1) / real(g.height) - real(1);
        real pa[3];
        nt.row(fr, Yn, pa);
        for (int l = c0; l <= c1; ++l) {
          if (G[r][l] == 0 || !nt.near(pa, Xn[l])) continue;
          const SoftEval s = soft_eval(fr, Xn[l], Yn, a.inv_sigma, a.r2);
          if (!s.use || G[r][l] == 0) continue;
          const real e = std::exp(-std::abs(s.x)), inv = real(1) / (real(1) + e);
          const real D = s.inside ? inv : e * inv;
          const real c = G[r][l] * D * (s.inside ? a.inv_sigma : -a.inv_sigma) * real(-2);
          const real cx = c * s.qx, cy = c * s.qy;
          const int v0 = s.k, v1 = (s.k + 1) % 3;
          acc[2 * v0][l] += cx * (real(1) - s.t);
          acc[2 * v0 + 1][l] += cy * (real(1) - s.t);
          acc[2 * v1][l] += cx * s.t;
          acc[2 * v1 + 1][l] += cy * s.t;
        }
      }
      for (int j = 0; j < 6; ++j) entry_grad[int64_t(e) * 6 + j] = hsum16(acc[j]);
    }
  });
}

PONY_NS_END

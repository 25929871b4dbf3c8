// silhouette_simd.cpp: the vectorised soft silhouette; see silhouette_simd.h. The per-pixel
// arithmetic follows soft_eval in raster_cpu.cpp in the same order, but this file is compiled
// with contraction on (fused multiply-adds: ~15% faster), so the distances may differ from the
// reference by an ulp; a pixel centre on an edge line can then flip inside/outside, which moves
// alpha by ~nothing there since d^2 ~ 0. The near pre-test is used by the backward only (in the
// forward the exact test is as cheap as the branch it would save).
#include "render/silhouette_simd.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "autodiff/thread_pool.h"

// Without AVX-512 the 64-byte vectors are passed differently; they never cross this file.
#pragma GCC diagnostic ignored "-Wpsabi"

PONY_NS_BEGIN

namespace {

constexpr int NL = 64 / int(sizeof(real));  // lanes per vector
#ifdef PONY_DOUBLE
using lane_int = int64_t;
#else
using lane_int = int32_t;
#endif
typedef real V __attribute__((vector_size(64)));
typedef lane_int M __attribute__((vector_size(64)));  // comparison results: -1 or 0 per lane
typedef real VH __attribute__((vector_size(32)));
typedef real VQ __attribute__((vector_size(16)));

// Block shapes: S = 0, 1, 2 is NL >> S columns by 1 << S rows.
constexpr int kShapes = 3;
// Per-tile pixel buffers, padded so that a block anchored anywhere in the tile stays inside.
constexpr int kBufRows = kTile + 4, kBufCols = 2 * kTile;
constexpr int kPrefetch = 6;  // bin entries

inline V splat(real x) { return V{} + x; }
inline V vmin(V a, V b) { return a < b ? a : b; }
inline V vmax(V a, V b) { return a > b ? a : b; }
inline V sel(M m, V a, V b) { return m ? a : b; }

inline bool any(M m) {
#if defined(__AVX512F__)
  const __m512i x = (__m512i)m;
  return _mm512_test_epi32_mask(x, x) != 0;
#else
  lane_int r = 0;
  for (int i = 0; i < NL; ++i) r |= m[i];
  return r != 0;
#endif
}

template <class H, size_t... I>
inline auto concat_impl(H a, H b, std::index_sequence<I...>) {
  return __builtin_shufflevector(a, b, I...);
}
template <class H>
inline auto concat(H a, H b) {
  return concat_impl(a, b, std::make_index_sequence<2 * sizeof(H) / sizeof(real)>{});
}
template <int Off, class H, size_t... I>
inline H part_impl(V v, std::index_sequence<I...>) {
  return __builtin_shufflevector(v, v, (Off + I)...);
}
template <class H, int Off>
inline H part(V v) {
  return part_impl<Off, H>(v, std::make_index_sequence<sizeof(H) / sizeof(real)>{});
}

// Loads / stores one block whose top-left pixel is p (row stride kBufCols).
template <int S>
inline V load_block(const real* p) {
  if constexpr (S == 0) {
    V v;
    std::memcpy(&v, p, sizeof v);
    return v;
  } else if constexpr (S == 1) {
    VH a, b;
    std::memcpy(&a, p, sizeof a);
    std::memcpy(&b, p + kBufCols, sizeof b);
    return concat(a, b);
  } else {
    VQ q[4];
    for (int j = 0; j < 4; ++j) std::memcpy(&q[j], p + j * kBufCols, sizeof(VQ));
    return concat(concat(q[0], q[1]), concat(q[2], q[3]));
  }
}
template <int S>
inline void store_block(real* p, V v) {
  if constexpr (S == 0) {
    std::memcpy(p, &v, sizeof v);
  } else if constexpr (S == 1) {
    const VH a = part<VH, 0>(v), b = part<VH, NL / 2>(v);
    std::memcpy(p, &a, sizeof a);
    std::memcpy(p + kBufCols, &b, sizeof b);
  } else {
    const VQ q0 = part<VQ, 0>(v), q1 = part<VQ, NL / 4>(v), q2 = part<VQ, NL / 2>(v), q3 = part<VQ, 3 * NL / 4>(v);
    std::memcpy(p, &q0, sizeof q0);
    std::memcpy(p + kBufCols, &q1, sizeof q1);
    std::memcpy(p + 2 * kBufCols, &q2, sizeof q2);
    std::memcpy(p + 3 * kBufCols, &q3, sizeof q3);
  }
}

// exp(x) for x <= 0. Float: Cephes expf (round-to-nearest range reduction by 2^n, degree-6
// polynomial on |r| <= ln2/2; ~2 ulp), 0 below the smallest normal. Double: std::exp.
inline V exp_nonpos(V x) {
#ifdef PONY_DOUBLE
  V r;
  for (int i = 0; i < NL; ++i) r[i] = std::exp(x[i]);
  return r;
#else
  const M under = x < real(-87.33f);
  x = vmax(x, splat(-87.33f));
  const V magic = splat(12582912.0f);  // 1.5 * 2^23: adding it rounds to an integer
  const V n = (x * real(1.44269504088896341f) + magic) - magic;
  V r = x - n * real(0.693359375f);
  r = r - n * real(-2.12194440e-4f);
  V p = splat(1.9875691500e-4f);
  p = p * r + real(1.3981999507e-3f);
  p = p * r + real(8.3334519073e-3f);
  p = p * r + real(4.1665795894e-2f);
  p = p * r + real(1.6666665459e-1f);
  p = p * r + real(5.0000001201e-1f);
  const V y = p * (r * r) + r + real(1);
  const M bits = (__builtin_convertvector(n, M) + 127) << 23;
  return sel(under, V{}, y * (V)bits);
#endif
}

// 1 / x for x in [1, 2] (x = 1 + e): AVX-512 float uses rcp14 and one Newton step (~1 ulp) in
// place of a divide, which sat on the critical path of every block; otherwise a divide.
inline V recip_1_2(V x) {
#if defined(__AVX512F__) && !defined(PONY_DOUBLE)
  const V r = (V)_mm512_maskz_rcp14_ps(__mmask16(0xFFFF), (__m512)x);
  return r * (real(2) - x * r);
#else
  return real(1) / x;
#endif
}

// Lane sum by halving (a fixed tree), in registers.
inline real hsum(V v) {
  const VH h = part<VH, 0>(v) + part<VH, NL / 2>(v);
  VQ q;
  {
    VQ a, b;
    std::memcpy(&a, &h, sizeof a);
    std::memcpy(&b, reinterpret_cast<const char*>(&h) + sizeof a, sizeof b);
    q = a + b;
  }
  real r[sizeof(VQ) / sizeof(real)];
  std::memcpy(r, &q, sizeof q);
  if constexpr (sizeof(VQ) / sizeof(real) == 4) return (r[0] + r[2]) + (r[1] + r[3]);
  else return r[0] + r[1];
}

// Pixel-centre NDC coordinates per lane for every tile column / row, block shape and anchor,
// computed as the reference does (real(2 i + 1) / size - 1), and the lanes' offsets in a block.
struct Layout {
  M dc[kShapes], dr[kShapes];
  std::vector<V> X, Y;  // [tiles_x][kShapes][kTile], [tiles_y][kShapes][kTile]
  explicit Layout(const TileGrid& g) : X(size_t(g.tiles_x) * kShapes * kTile), Y(size_t(g.tiles_y) * kShapes * kTile) {
    for (int s = 0; s < kShapes; ++s)
      for (int l = 0; l < NL; ++l) {
        dc[s][l] = lane_int(l % (NL >> s));
        dr[s][l] = lane_int(l / (NL >> s));
      }
    for (int t = 0; t < g.tiles_x; ++t)
      for (int s = 0; s < kShapes; ++s)
        for (int c = 0; c < kTile; ++c)
          for (int l = 0; l < NL; ++l)
            X[(size_t(t) * kShapes + s) * kTile + c][l] =
                real(2 * (t * kTile + c + int(dc[s][l])) + 1) / real(g.width) - real(1);
    for (int t = 0; t < g.tiles_y; ++t)
      for (int s = 0; s < kShapes; ++s)
        for (int r = 0; r < kTile; ++r)
          for (int l = 0; l < NL; ++l)
            Y[(size_t(t) * kShapes + s) * kTile + r][l] =
                real(2 * (t * kTile + r + int(dr[s][l])) + 1) / real(g.height) - real(1);
  }
};

// One bin entry's face (silhouette.cl layout) and the cull radius of the conservative pre-test.
struct Face {
  real ax[3], ay[3], ex[3], ey[3], il[3], oex[3], oey[3], pt[3];
  // The pre-test bounds are only needed by the backward (the forward tests every lane exactly).
  Face(const real* fr, real rr, bool pretest) {
    const real o = fr[15];
    for (int k = 0; k < 3; ++k) {
      ax[k] = fr[5 * k];
      ay[k] = fr[5 * k + 1];
      ex[k] = fr[5 * k + 2];
      ey[k] = fr[5 * k + 3];
      il[k] = fr[5 * k + 4];
      oex[k] = o * ex[k];
      oey[k] = o * ey[k];
      pt[k] = -std::numeric_limits<real>::infinity();
      if (pretest && il[k] > real(0)) pt[k] = -(rr * real(1.01) / std::sqrt(il[k]) + real(1e-7));
    }
  }
};

// What the forward and backward need of one block against one face.
struct BlockEval {
  M use, inside;
  V d2[3], t[3], qx[3], qy[3];
  V d2min;
};

// Returns false when no lane of `valid` is within the cull radius. The pre-test o cr_k >= pt_k
// (pixel no more than the radius outside edge line k, with 1% slack) is the reference's NearTest
// written with the cross products that the inside test needs anyway.
// Early: return at the pre-test and use tests (branches pay off only when they skip often).
template <bool Early>
inline bool eval_block(const Face& f, V X, V Y, M valid, real r2, BlockEval& b) {
  V px[3], py[3], ocr[3];
  M near = valid;
  for (int k = 0; k < 3; ++k) {
    px[k] = X - f.ax[k];
    py[k] = Y - f.ay[k];
    ocr[k] = f.oex[k] * py[k] - f.oey[k] * px[k];
    if constexpr (Early) near &= ocr[k] >= f.pt[k];
  }
  if (Early && !any(near)) return false;
  for (int k = 0; k < 3; ++k) {
    b.t[k] = vmin(vmax((px[k] * f.ex[k] + py[k] * f.ey[k]) * f.il[k], V{}), splat(1));
    b.qx[k] = px[k] - b.t[k] * f.ex[k];
    b.qy[k] = py[k] - b.t[k] * f.ey[k];
    b.d2[k] = b.qx[k] * b.qx[k] + b.qy[k] * b.qy[k];
  }
  b.inside = (ocr[0] > real(0)) & (ocr[1] > real(0)) & (ocr[2] > real(0));
  // The reference's nearest edge: 1 if d1 < d0, then 2 if d2 < d[k].
  b.d2min = sel(b.d2[1] < b.d2[0], b.d2[1], b.d2[0]);
  b.d2min = sel(b.d2[2] < b.d2min, b.d2[2], b.d2min);
  b.use = near & (b.inside | (b.d2min <= r2));
  return !Early || any(b.use);
}

// Shape with the fewest blocks for a w x h box (ties: the wider one, fewer loads).
inline int pick_shape(int w, int h) {
  int best = 0, cost = 1 << 30;
  for (int s = 0; s < kShapes; ++s) {
    const int bw = NL >> s, bh = 1 << s;
    const int c = ((w + bw - 1) / bw) * ((h + bh - 1) / bh);
    if (c < cost) {
      cost = c;
      best = s;
    }
  }
  return best;
}

struct TileCtx {
  const SoftKernelArgs* a;
  const Layout* lay;
  int tx, ty;  // tile column and row
  real rr;
  bool pretest;
};

template <int S>
void fwd_entry(const TileCtx& t, const Face& f, int c0, int c1, int r0, int r1, real (*acc)[kBufCols]) {
  constexpr int BW = NL >> S, BH = 1 << S;
  const Layout& L = *t.lay;
  const real inv_sigma = t.a->inv_sigma, r2 = t.a->r2;
  const V* Xs = &L.X[(size_t(t.tx) * kShapes + S) * kTile];
  const V* Ys = &L.Y[(size_t(t.ty) * kShapes + S) * kTile];
  for (int r = r0; r <= r1; r += BH) {
    const M rowok = L.dr[S] <= lane_int(r1 - r);
    for (int c = c0; c <= c1; c += BW) {
      real* p = &acc[r][c];
      V A = load_block<S>(p);
      // A pixel whose product is already 0 stays 0 (every factor lies in [0, 1]).
      const M valid = rowok & (L.dc[S] <= lane_int(c1 - c)) & (A != real(0));
      BlockEval b;
      eval_block<false>(f, Xs[c], Ys[r], valid, r2, b);
      const V e = exp_nonpos(-(b.d2min * inv_sigma)), inv = recip_1_2(real(1) + e);
      A = sel(b.use, A * sel(b.inside, e * inv, inv), A);
      store_block<S>(p, A);
    }
  }
}

template <int S>
void bwd_entry(const TileCtx& t, const Face& f, int c0, int c1, int r0, int r1, const real (*G)[kBufCols],
               real* out) {
  constexpr int BW = NL >> S, BH = 1 << S;
  const Layout& L = *t.lay;
  const real inv_sigma = t.a->inv_sigma, r2 = t.a->r2;
  const V* Xs = &L.X[(size_t(t.tx) * kShapes + S) * kTile];
  const V* Ys = &L.Y[(size_t(t.ty) * kShapes + S) * kTile];
  V g0x = V{}, g0y = V{}, g1x = V{}, g1y = V{}, g2x = V{}, g2y = V{};
  for (int r = r0; r <= r1; r += BH) {
    const M rowok = L.dr[S] <= lane_int(r1 - r);
    for (int c = c0; c <= c1; c += BW) {
      const V Gb = load_block<S>(&G[r][c]);
      const M valid = rowok & (L.dc[S] <= lane_int(c1 - c)) & (Gb != real(0));
      BlockEval b;
      if (!any(valid) || !eval_block<true>(f, Xs[c], Ys[r], valid, r2, b)) continue;
      const V e = exp_nonpos(-(b.d2min * inv_sigma)), inv = recip_1_2(real(1) + e);
      const V D = sel(b.inside, inv, e * inv);
      // dL/d(d^2) = G D (+-1) / sigma, times -2 for the gradient of d^2 to the closest point.
      const V cc = sel(b.use, Gb * D * sel(b.inside, splat(inv_sigma), splat(-inv_sigma)) * real(-2), V{});
      const M k1 = b.d2[1] < b.d2[0];
      const V d01 = sel(k1, b.d2[1], b.d2[0]);
      const M k2 = b.d2[2] < d01;
      const M is0 = ~k1 & ~k2, is1 = k1 & ~k2;
      const V tt = sel(k2, b.t[2], sel(k1, b.t[1], b.t[0]));
      const V cx = cc * sel(k2, b.qx[2], sel(k1, b.qx[1], b.qx[0]));
      const V cy = cc * sel(k2, b.qy[2], sel(k1, b.qy[1], b.qy[0]));
      const V omt = real(1) - tt;
      // Edge k runs from vertex k (weight 1 - t) to vertex k+1 (weight t).
      const V w0 = sel(is0, omt, sel(k2, tt, V{}));
      const V w1 = sel(is0, tt, sel(is1, omt, V{}));
      const V w2 = sel(k2, omt, sel(is1, tt, V{}));
      g0x += cx * w0;
      g0y += cy * w0;
      g1x += cx * w1;
      g1y += cy * w1;
      g2x += cx * w2;
      g2y += cy * w2;
    }
  }
  out[0] = hsum(g0x);
  out[1] = hsum(g0y);
  out[2] = hsum(g1x);
  out[3] = hsum(g1y);
  out[4] = hsum(g2x);
  out[5] = hsum(g2y);
}

// Runs body(ctx, tile_x0, tile_y0, entry, c0, c1, r0, r1, face) over the entries of one tile
// whose box meets it (box clipped to the tile, tile-local).
template <class Body>
void for_entries(const TileCtx& t, int view, int tile, Body&& body) {
  const SoftKernelArgs& a = *t.a;
  const int tx0 = t.tx * kTile, ty0 = t.ty * kTile;
  const int64_t gid = int64_t(view) * a.grid.tiles() + tile;
  const int e0 = a.bin_off[gid], e1 = a.bin_off[gid + 1];
  for (int e = e0; e < e1; ++e) {
    // A view's face records (~100 bytes per face) do not stay in cache across a tile's entries;
    // fetching a few entries ahead hides most of the misses.
    if (e + kPrefetch < e1) {
      const int64_t pf = int64_t(view) * a.F + a.bin_faces[e + kPrefetch];
      __builtin_prefetch(a.face_i + pf * kFaceInts);
      __builtin_prefetch(a.face_s + pf * kSoftFaceReals);
      if constexpr (sizeof(real) == 8) __builtin_prefetch(a.face_s + pf * kSoftFaceReals + 8);
    }
    const int fidx = a.bin_faces[e];
    const int32_t* fi = a.face_i + (int64_t(view) * a.F + fidx) * kFaceInts;
    const int c0 = std::max(fi[0], tx0) - tx0, c1 = std::min(fi[1], tx0 + kTile - 1) - tx0;
    const int r0 = std::max(fi[2], ty0) - ty0, r1 = std::min(fi[3], ty0 + kTile - 1) - ty0;
    if (c0 > c1 || r0 > r1) {
      body(e, nullptr, 0, -1, 0, -1);
      continue;
    }
    const Face f(a.face_s + (int64_t(view) * a.F + fidx) * kSoftFaceReals, t.rr, t.pretest);
    body(e, &f, c0, c1, r0, r1);
  }
}

template <class Body>
void for_tiles(const SoftKernelArgs& a, Body&& body) {
  const TileGrid& g = a.grid;
  ThreadPool::global().parallel_for(0, int64_t(a.views) * g.tiles(), 4, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) body(int(i / g.tiles()), int(i % g.tiles()));
  });
}

}  // namespace

void silhouette_fwd_simd(const SoftKernelArgs& a, real* alpha, real* trans) {
  const TileGrid& g = a.grid;
  const Layout lay(g);
  const real rr = std::sqrt(a.r2);
  for_tiles(a, [&](int view, int tile) {
    const TileCtx t{&a, &lay, tile % g.tiles_x, tile / g.tiles_x, rr, false};
    alignas(64) real acc[kBufRows][kBufCols];
    for (auto& row : acc) std::fill(row, row + kBufCols, real(1));
    for_entries(t, view, tile, [&](int, const Face* f, int c0, int c1, int r0, int r1) {
      if (!f) return;
      switch (pick_shape(c1 - c0 + 1, r1 - r0 + 1)) {
        case 0: fwd_entry<0>(t, *f, c0, c1, r0, r1, acc); break;
        case 1: fwd_entry<1>(t, *f, c0, c1, r0, r1, acc); break;
        default: fwd_entry<2>(t, *f, c0, c1, r0, r1, acc); break;
      }
    });
    const int tx0 = t.tx * kTile, ty0 = t.ty * kTile;
    for (int r = 0; r < kTile && ty0 + r < g.height; ++r)
      for (int l = 0; l < kTile && tx0 + l < g.width; ++l) {
        const int64_t p = (int64_t(view) * g.height + ty0 + r) * g.width + tx0 + l;
        trans[p] = acc[r][l];
        alpha[p] = real(1) - acc[r][l];
      }
  });
}

void silhouette_bwd_simd(const SoftKernelArgs& a, const real* grad_alpha, const real* trans, real* entry_grad) {
  const TileGrid& g = a.grid;
  const Layout lay(g);
  const real rr = std::sqrt(a.r2);
  for_tiles(a, [&](int view, int tile) {
    const TileCtx t{&a, &lay, tile % g.tiles_x, tile / g.tiles_x, rr, true};
    const int tx0 = t.tx * kTile, ty0 = t.ty * kTile;
    // G = dL/dalpha * T per pixel, zero outside the image and in the padding.
    alignas(64) real G[kBufRows][kBufCols] = {};
    for (int r = 0; r < kTile && ty0 + r < g.height; ++r)
      for (int l = 0; l < kTile && tx0 + l < g.width; ++l) {
        const int64_t p = (int64_t(view) * g.height + ty0 + r) * g.width + tx0 + l;
        G[r][l] = grad_alpha[p] * trans[p];
      }
    for_entries(t, view, tile, [&](int e, const Face* f, int c0, int c1, int r0, int r1) {
      real* out = entry_grad + int64_t(e) * 6;
      if (!f) {
        std::fill(out, out + 6, real(0));
        return;
      }
      switch (pick_shape(c1 - c0 + 1, r1 - r0 + 1)) {
        case 0: bwd_entry<0>(t, *f, c0, c1, r0, r1, G, out); break;
        case 1: bwd_entry<1>(t, *f, c0, c1, r0, r1, G, out); break;
        default: bwd_entry<2>(t, *f, c0, c1, r0, r1, G, out); break;
      }
    });
  });
}

PONY_NS_END

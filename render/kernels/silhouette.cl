// silhouette.cl: SoftRas soft silhouette, forward and backward, one work-item per 16x16 tile.
//
// Per face (host setup, render/raster_setup.cpp) 16 reals in NDC: for each edge k (from vertex k
// to vertex k+1) its start (ax, ay), direction (ex, ey) and 1/|e|^2 (0 for a zero-length edge),
// then the orientation o = +-1 (0 for a zero-area triangle, which is never "inside"). For a pixel
// centre p, d^2 is the squared distance to the nearest edge, x = +-d^2 / sigma (+ inside), and
//   alpha = 1 - T,  T = prod_f (1 - D_f),  1 - D_f = sigmoid(-x_f),
// over faces whose grown box holds the pixel and that are inside or within the cull radius
// (d^2 <= r2 = ln(1/eps - 1) sigma). One exp per pixel-face pair: with e = exp(-|x|),
// sigmoid(-x) = e / (1 + e) for x > 0 and 1 / (1 + e) otherwise (never overflows).
// Backward: dalpha/dx_f = T D_f; the gradient of d^2 to the nearest edge's endpoints is
// -2 (p - q)(1 - t) and -2 (p - q) t (q = a + t e, the closest point). Each bin entry (tile, face)
// gets its 6 NDC gradient sums, in a fixed order; the host adds the entries into vertices
// serially, so the result is the same bits run to run.
// Rows are processed as two halves of 8 lanes, skipping halves outside the face's box and rows
// where no lane is in range: faces are a few pixels wide, so this halves the wasted lanes.
// Before the distances, a half-row is also skipped when every lane lies farther than the cull
// radius outside one of the face's edge lines (signed distance o cr_k / |e_k| < -r, tested with
// 1% slack): the distance to the triangle is at least that, so those lanes fail the exact test
// anyway and the results are unchanged; it drops the corners of the bounding box (a fifth of
// the half-rows of raster_fwd_bwd_256).

// Squared distance to edge k and what the backward needs: the offset p - q and t.
#define EDGE(k)                                                                              \
  const real8 px##k = Xn - fr[5 * k + 0];                                                    \
  const real py##k = Yn - fr[5 * k + 1];                                                     \
  const real ex##k = fr[5 * k + 2], ey##k = fr[5 * k + 3], il##k = fr[5 * k + 4];            \
  const real8 t##k = clamp((px##k * ex##k + py##k * ey##k) * il##k, (real)0, (real)1);      \
  const real8 qx##k = px##k - t##k * ex##k;                                                  \
  const real8 qy##k = (real8)(py##k) - t##k * ey##k;                                         \
  const real8 d2##k = qx##k * qx##k + qy##k * qy##k;                                         \
  const real8 cr##k = (real8)(ex##k * py##k) - ey##k * px##k;

#define SOFT_COMMON                                                                          \
  EDGE(0) EDGE(1) EDGE(2)                                                                    \
  const real o = fr[15];                                                                     \
  const mask8 inside = (o * cr0 > (real)0) & (o * cr1 > (real)0) & (o * cr2 > (real)0);     \
  const real8 d2 = fmin(fmin(d20, d21), d22);                                                \
  const mask8 m = colm & (inside | (d2 <= r2));

// Loop header shared by both kernels: entry -> face box -> halves -> rows.
#define FOR_ENTRY_HALVES_ROWS(...)                                                          \
  const int f = bin_faces[e];                                                                \
  __global const int* fi = face_i + (view * F + f) * FACE_INTS;                              \
  const int c0 = max(fi[0], tx0) - tx0, c1 = min(fi[1], tx0 + TILE - 1) - tx0;               \
  const int r0 = max(fi[2], ty0) - ty0, r1 = min(fi[3], ty0 + TILE - 1) - ty0;               \
  __global const real* fr = face_s + (view * F + f) * SOFT_FACE_REALS;                       \
  const real po = fr[15];                                                                    \
  real pb[3], pc[3], pt[3];                                                                  \
  for (int k = 0; k < 3; ++k) {                                                              \
    const real ex = fr[5 * k + 2], ey = fr[5 * k + 3], il = fr[5 * k + 4];                   \
    pb[k] = -po * ey;                                                                        \
    pc[k] = po * ey * fr[5 * k + 0];                                                         \
    pt[k] = il > (real)0 ? -(rr * (real)1.01 / sqrt(il) + (real)1e-7) : -INFINITY;           \
  }                                                                                          \
  for (int h = 0; h < 2; ++h) {                                                              \
    if (c0 > c1 || r0 > r1 || c1 < 8 * h || c0 > 8 * h + 7) continue;                        \
    const real8 lane = lane8 + (real)(8 * h);                                                \
    const real8 Xn = ((real8)((real)(2 * tx0 + 1)) + (real)2 * lane) / (real)W - (real)1;   \
    const mask8 colm = (lane >= (real)c0) & (lane <= (real)c1);                              \
    for (int r = r0; r <= r1; ++r) {                                                         \
      const real Yn = (real)(2 * (ty0 + r) + 1) / (real)H - (real)1;                         \
      const real pa0 = po * fr[2] * (Yn - fr[1]) + pc[0];                                    \
      const real pa1 = po * fr[7] * (Yn - fr[6]) + pc[1];                                    \
      const real pa2 = po * fr[12] * (Yn - fr[11]) + pc[2];                                  \
      const mask8 nearm = colm & (pa0 + pb[0] * Xn >= pt[0]) & (pa1 + pb[1] * Xn >= pt[1]) &   \
                         (pa2 + pb[2] * Xn >= pt[2]);                                        \
      if (!any(nearm)) continue;                                                             \
      SOFT_COMMON                                                                            \
      if (!any(m)) continue;                                                                 \
      const real8 x = select(-d2, d2, inside) * inv_sigma;                                   \
      const real8 ee = exp(-fabs(x));                                                        \
      const real8 inv = (real)1 / ((real)1 + ee);                                            \
      __VA_ARGS__                                                                            \
    }                                                                                        \
  }

__kernel void silhouette_fwd(__global const real* face_s, __global const int* face_i,
                             __global const int* bin_off, __global const int* bin_faces, const int F,
                             const int W, const int H, const int tiles_x, const int tiles_per_view,
                             const real inv_sigma, const real r2, __global real* alpha,
                             __global real* trans) {
  const int gid = get_global_id(0);
  const int view = gid / tiles_per_view, tile = gid % tiles_per_view;
  const int tx0 = (tile % tiles_x) * TILE, ty0 = (tile / tiles_x) * TILE;
  const real8 lane8 = (real8)(0, 1, 2, 3, 4, 5, 6, 7);
  const real rr = sqrt(r2);
  real8 acc[2 * TILE];
  for (int r = 0; r < 2 * TILE; ++r) acc[r] = (real8)(1);
  const int e0 = bin_off[gid], e1 = bin_off[gid + 1];
  for (int e = e0; e < e1; ++e) {
    FOR_ENTRY_HALVES_ROWS(
      const real8 s = select(inv, ee * inv, inside);
      acc[2 * r + h] *= select((real8)(1), s, m);
    )
  }
  for (int r = 0; r < TILE; ++r) {
    const int y = ty0 + r;
    if (y >= H) break;
    real a[TILE];
    vstore8(acc[2 * r], 0, a);
    vstore8(acc[2 * r + 1], 1, a);
    for (int l = 0; l < TILE; ++l) {
      const int xi = tx0 + l;
      if (xi >= W) break;
      const long p = ((long)view * H + y) * W + xi;
      trans[p] = a[l];
      alpha[p] = (real)1 - a[l];
    }
  }
}

__kernel void silhouette_bwd(__global const real* face_s, __global const int* face_i,
                             __global const int* bin_off, __global const int* bin_faces, const int F,
                             const int W, const int H, const int tiles_x, const int tiles_per_view,
                             const real inv_sigma, const real r2, __global const real* grad_alpha,
                             __global const real* trans, __global real* entry_grad) {
  const int gid = get_global_id(0);
  const int view = gid / tiles_per_view, tile = gid % tiles_per_view;
  const int tx0 = (tile % tiles_x) * TILE, ty0 = (tile / tiles_x) * TILE;
  const real8 lane8 = (real8)(0, 1, 2, 3, 4, 5, 6, 7);
  const real rr = sqrt(r2);
  // G = dL/dalpha * T per pixel, zero outside the image.
  real8 G[2 * TILE];
  for (int r = 0; r < TILE; ++r) {
    real g[TILE];
    const int y = ty0 + r;
    for (int l = 0; l < TILE; ++l) {
      const int xi = tx0 + l;
      g[l] = 0;
      if (y < H && xi < W) {
        const long p = ((long)view * H + y) * W + xi;
        g[l] = grad_alpha[p] * trans[p];
      }
    }
    G[2 * r] = vload8(0, g);
    G[2 * r + 1] = vload8(1, g);
  }
  const int e0 = bin_off[gid], e1 = bin_off[gid + 1];
  for (int e = e0; e < e1; ++e) {
    real8 g0x = (real8)(0), g0y = g0x, g1x = g0x, g1y = g0x, g2x = g0x, g2y = g0x;
    FOR_ENTRY_HALVES_ROWS(
      const real8 D = select(ee * inv, inv, inside);
      // dL/d(d^2) = G D (+-1) / sigma, times -2 for the gradient of d^2 to the closest point.
      const real8 c = select((real8)(0), G[2 * r + h] * D * select((real8)(-inv_sigma), (real8)(inv_sigma), inside) * (real)(-2), m);
      const mask8 k1 = d21 < d20;
      const real8 t01 = select(t0, t1, k1), qx01 = select(qx0, qx1, k1), qy01 = select(qy0, qy1, k1);
      const real8 d01 = fmin(d20, d21);
      const mask8 k2 = d22 < d01;
      const mask8 is0 = ~k1 & ~k2, is1 = k1 & ~k2;
      const real8 t = select(t01, t2, k2);
      const real8 cx = c * select(qx01, qx2, k2), cy = c * select(qy01, qy2, k2);
      const real8 omt = (real)1 - t;
      /* edge k goes from vertex k (weight 1 - t) to vertex k+1 (weight t). */
      const real8 w0 = select(select((real8)(0), t, k2), omt, is0);
      const real8 w1 = select(select((real8)(0), omt, is1), t, is0);
      const real8 w2 = select(select((real8)(0), t, is1), omt, k2);
      g0x += cx * w0; g0y += cy * w0;
      g1x += cx * w1; g1y += cy * w1;
      g2x += cx * w2; g2y += cy * w2;
    )
    __global real* eg = entry_grad + (long)e * 6;
    eg[0] = hsum8(g0x); eg[1] = hsum8(g0y);
    eg[2] = hsum8(g1x); eg[3] = hsum8(g1y);
    eg[4] = hsum8(g2x); eg[5] = hsum8(g2y);
  }
}

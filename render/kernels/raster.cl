// raster.cl: hard rasterization of binned faces, one work-item per 16x16 screen tile of one view.
//
// Inputs are prepared on the host (render/raster_setup.cpp): per face 16 reals (three edge
// functions E_k(x, y) = dx*(y - ay) - dy*(x - ax), positive inside, in a canonical vertex order
// so that a shared edge gives exactly opposite values in its two triangles; z/w at the vertices;
// 1 / (2 * area)) and 8 ints (pixel box x0, x1, y0, y1, top-left flags, valid). A pixel is inside
// when every E_k > 0, or E_k == 0 on a top-left edge: a shared edge's pixel goes to exactly one
// triangle, so closed meshes are watertight. The nearest face wins (lower face id on equal depth,
// as the bins are in face order). Rows of 16 pixels are one real16 (PoCL does not vectorise
// across work-items). The resolve pass computes perspective-correct barycentrics from clip
// coordinates: b is proportional to a x c with a_k = x_k - px w_k, c_k = y_k - py w_k.
// Output per pixel: (b0, b1, z/w, face + 1), zeros where nothing is covered.

__kernel void rasterize_tiles(__global const real* face_r, __global const int* face_i,
                              __global const int* bin_off, __global const int* bin_faces,
                              __global const real* clip, const int clip_view_stride,
                              __global const int* faces, const int F, const int W, const int H,
                              const int tiles_x, const int tiles_per_view, __global real* out) {
  const int gid = get_global_id(0);
  const int view = gid / tiles_per_view, tile = gid % tiles_per_view;
  const int tx0 = (tile % tiles_x) * TILE, ty0 = (tile / tiles_x) * TILE;
  real16 zb[TILE], ib[TILE];
  for (int r = 0; r < TILE; ++r) {
    zb[r] = (real16)(INFINITY);
    ib[r] = (real16)(-1);
  }
  const real16 lane = (real16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const real16 X = lane + (real)((real)tx0 + (real)0.5);
  const int e0 = bin_off[gid], e1 = bin_off[gid + 1];
  for (int e = e0; e < e1; ++e) {
    const int f = bin_faces[e];
    __global const int* fi = face_i + (view * F + f) * FACE_INTS;
    const int c0 = max(fi[0], tx0) - tx0, c1 = min(fi[1], tx0 + TILE - 1) - tx0;
    const int r0 = max(fi[2], ty0) - ty0, r1 = min(fi[3], ty0 + TILE - 1) - ty0;
    if (c0 > c1 || r0 > r1) continue;
    const int flags = fi[4];
    __global const real* fr = face_r + (view * F + f) * RASTER_FACE_REALS;
    const real ax0 = fr[0], ay0 = fr[1], dx0 = fr[2], dy0 = fr[3];
    const real ax1 = fr[4], ay1 = fr[5], dx1 = fr[6], dy1 = fr[7];
    const real ax2 = fr[8], ay2 = fr[9], dx2 = fr[10], dy2 = fr[11];
    const real zw0 = fr[12], zw1 = fr[13], zw2 = fr[14], inv = fr[15];
    const mask16 colm = (lane >= (real)c0) & (lane <= (real)c1);
    const real16 px0 = X - ax0, px1 = X - ax1, px2 = X - ax2;
    const real fid = (real)f;
    for (int r = r0; r <= r1; ++r) {
      const real Y = (real)(ty0 + r) + (real)0.5;
      const real16 E0 = (real16)(dx0 * (Y - ay0)) - dy0 * px0;
      const real16 E1 = (real16)(dx1 * (Y - ay1)) - dy1 * px1;
      const real16 E2 = (real16)(dx2 * (Y - ay2)) - dy2 * px2;
      const mask16 in0 = (flags & 1) ? (E0 >= (real)0) : (E0 > (real)0);
      const mask16 in1 = (flags & 2) ? (E1 >= (real)0) : (E1 > (real)0);
      const mask16 in2 = (flags & 4) ? (E2 >= (real)0) : (E2 > (real)0);
      const real16 z = (E0 * zw0 + E1 * zw1 + E2 * zw2) * inv;
      const mask16 upd = colm & in0 & in1 & in2 & (z < zb[r]);
      zb[r] = select(zb[r], z, upd);
      ib[r] = select(ib[r], (real16)(fid), upd);
    }
  }
  // Resolve: barycentrics and depth of the winner, from clip coordinates.
  __global const real* cv = clip + (long)view * clip_view_stride;
  for (int r = 0; r < TILE; ++r) {
    const int y = ty0 + r;
    if (y >= H) break;
    real idv[TILE];
    vstore16(ib[r], 0, idv);
    const real py = (real)(2 * y + 1) / (real)H - (real)1;
    for (int l = 0; l < TILE; ++l) {
      const int x = tx0 + l;
      if (x >= W) break;
      __global real* o = out + (((long)view * H + y) * W + x) * 4;
      const int f = (int)idv[l];
      if (f < 0) {
        o[0] = 0; o[1] = 0; o[2] = 0; o[3] = 0;
        continue;
      }
      const real px = (real)(2 * x + 1) / (real)W - (real)1;
      __global const real* q0 = cv + faces[f * 3 + 0] * 4;
      __global const real* q1 = cv + faces[f * 3 + 1] * 4;
      __global const real* q2 = cv + faces[f * 3 + 2] * 4;
      const real a0 = q0[0] - px * q0[3], a1 = q1[0] - px * q1[3], a2 = q2[0] - px * q2[3];
      const real d0 = q0[1] - py * q0[3], d1 = q1[1] - py * q1[3], d2 = q2[1] - py * q2[3];
      const real u0 = a1 * d2 - a2 * d1, u1 = a2 * d0 - a0 * d2, u2 = a0 * d1 - a1 * d0;
      const real S = u0 + u1 + u2;
      real b0 = (real)1 / (real)3, b1 = b0, b2 = b0;
      if (S != (real)0) {
        b0 = u0 / S;
        b1 = u1 / S;
        b2 = u2 / S;
      }
      o[0] = b0;
      o[1] = b1;
      o[2] = (b0 * q0[2] + b1 * q1[2] + b2 * q2[2]) / (b0 * q0[3] + b1 * q1[3] + b2 * q2[3]);
      o[3] = (real)(f + 1);
    }
  }
}

// raster_setup.cpp: face setup records and tile binning; see raster_setup.h.
#include "render/raster_setup.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

bool behind_or_beyond(const real* q) { return !(q[3] > 0) || q[2] < -q[3] || q[2] > q[3]; }

// Pixel index range [lo, hi] of the centres (i + 0.5) inside [a, b] (pixel units), clamped.
void centre_range(double a, double b, int n, int& lo, int& hi) {
  lo = std::max(0, int(std::ceil(a - 0.5)));
  hi = std::min(n - 1, int(std::floor(b - 0.5)));
}

}  // namespace

void check_clip_faces(const char* op, const Shape& clip, const int32_t* faces, int64_t face_count) {
  PONY_CHECK(clip.ndim == 3 && clip[2] == 4, op, ": clip must be [N,V,4], got ", clip.str());
  PONY_CHECK(face_count >= 0 && face_count < (int64_t(1) << 24), op, ": ", face_count,
             " faces; at most 2^24 (face ids are stored as reals)");
  const int64_t V = clip[1];
  for (int64_t i = 0; i < face_count * 3; ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, op, ": face ", i / 3, " has vertex index ", faces[i], ", clip ",
               clip.str(), " has ", V, " vertices");
}

void setup_raster_faces(const ClipView& cv, const int32_t* faces, int F, const TileGrid& g, real* fr, int32_t* fi) {
  const real hw = real(0.5) * real(g.width), hh = real(0.5) * real(g.height);
  ThreadPool::global().parallel_for(0, int64_t(cv.views) * F, 2048, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t view = i / F, f = i % F;
      real* r = fr + i * kRasterFaceReals;
      int32_t* n = fi + i * kFaceInts;
      std::memset(n, 0, sizeof(int32_t) * kFaceInts);
      std::memset(r, 0, sizeof(real) * kRasterFaceReals);
      n[0] = n[2] = 1;  // empty box
      const real* q[3];
      bool cull = false;
      for (int k = 0; k < 3; ++k) {
        q[k] = cv.clip + view * cv.view_stride + int64_t(faces[f * 3 + k]) * 4;
        cull = cull || behind_or_beyond(q[k]);
      }
      if (cull) continue;
      real sx[3], sy[3], zw[3];
      for (int k = 0; k < 3; ++k) {
        sx[k] = (q[k][0] / q[k][3] + real(1)) * hw;
        sy[k] = (q[k][1] / q[k][3] + real(1)) * hh;
        zw[k] = q[k][2] / q[k][3];
      }
      // Edge k is opposite vertex k: from vertex k+1 to k+2, evaluated from its lexicographically
      // smaller endpoint, so the two triangles sharing it compute exactly opposite values.
      real ax[3], ay[3], dx[3], dy[3], sgn[3];
      for (int k = 0; k < 3; ++k) {
        int p = (k + 1) % 3, s = (k + 2) % 3;
        sgn[k] = 1;
        if (sx[p] > sx[s] || (sx[p] == sx[s] && sy[p] > sy[s])) {
          std::swap(p, s);
          sgn[k] = -1;
        }
        ax[k] = sx[p];
        ay[k] = sy[p];
        dx[k] = sx[s] - sx[p];
        dy[k] = sy[s] - sy[p];
      }
      auto edge = [&](int k, real x, real y) { return sgn[k] * (dx[k] * (y - ay[k]) - dy[k] * (x - ax[k])); };
      const real a0 = edge(0, sx[0], sy[0]), a1 = edge(1, sx[1], sy[1]), a2 = edge(2, sx[2], sy[2]);
      const real o = a0 > 0 ? real(1) : real(-1);
      if (a0 == 0 || !(a0 * o > 0 && a1 * o > 0 && a2 * o > 0)) continue;  // zero or inconsistent area
      int flags = 0;
      for (int k = 0; k < 3; ++k) {
        const real s = sgn[k] * o;
        r[4 * k + 0] = ax[k];
        r[4 * k + 1] = ay[k];
        r[4 * k + 2] = s * dx[k];
        r[4 * k + 3] = s * dy[k];
        const real ddx = s * dx[k], ddy = s * dy[k];
        if (ddy > 0 || (ddy == 0 && ddx < 0)) flags |= 1 << k;
      }
      r[12] = zw[0];
      r[13] = zw[1];
      r[14] = zw[2];
      r[15] = real(1) / (a0 * o);
      const real minx = std::min({sx[0], sx[1], sx[2]}), maxx = std::max({sx[0], sx[1], sx[2]});
      const real miny = std::min({sy[0], sy[1], sy[2]}), maxy = std::max({sy[0], sy[1], sy[2]});
      int x0, x1, y0, y1;
      centre_range(minx, maxx, g.width, x0, x1);
      centre_range(miny, maxy, g.height, y0, y1);
      if (x0 > x1 || y0 > y1) continue;
      n[0] = x0; n[1] = x1; n[2] = y0; n[3] = y1; n[4] = flags; n[5] = 1;
    }
  });
}

void setup_soft_faces(const ClipView& cv, const int32_t* faces, int F, const TileGrid& g, double radius, real* fs,
                      int32_t* fi) {
  ThreadPool::global().parallel_for(0, int64_t(cv.views) * F, 2048, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const int64_t view = i / F, f = i % F;
      real* r = fs + i * kSoftFaceReals;
      int32_t* n = fi + i * kFaceInts;
      std::memset(n, 0, sizeof(int32_t) * kFaceInts);
      std::memset(r, 0, sizeof(real) * kSoftFaceReals);
      n[0] = n[2] = 1;
      const real* q[3];
      bool cull = false;
      for (int k = 0; k < 3; ++k) {
        q[k] = cv.clip + view * cv.view_stride + int64_t(faces[f * 3 + k]) * 4;
        cull = cull || behind_or_beyond(q[k]);
      }
      if (cull) continue;
      real X[3], Y[3];
      for (int k = 0; k < 3; ++k) {
        X[k] = q[k][0] / q[k][3];
        Y[k] = q[k][1] / q[k][3];
      }
      for (int k = 0; k < 3; ++k) {
        const int k1 = (k + 1) % 3;
        const real ex = X[k1] - X[k], ey = Y[k1] - Y[k];
        const real l2 = ex * ex + ey * ey;
        r[5 * k + 0] = X[k];
        r[5 * k + 1] = Y[k];
        r[5 * k + 2] = ex;
        r[5 * k + 3] = ey;
        r[5 * k + 4] = l2 > 0 ? real(1) / l2 : real(0);
      }
      const real area = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0]);
      r[15] = area > 0 ? real(1) : (area < 0 ? real(-1) : real(0));
      // Box of NDC [min - radius, max + radius] in pixel units.
      const double sx = 0.5 * g.width, sy = 0.5 * g.height;
      const double minx = std::min({X[0], X[1], X[2]}) - radius, maxx = std::max({X[0], X[1], X[2]}) + radius;
      const double miny = std::min({Y[0], Y[1], Y[2]}) - radius, maxy = std::max({Y[0], Y[1], Y[2]}) + radius;
      int x0, x1, y0, y1;
      centre_range((minx + 1) * sx, (maxx + 1) * sx, g.width, x0, x1);
      centre_range((miny + 1) * sy, (maxy + 1) * sy, g.height, y0, y1);
      if (x0 > x1 || y0 > y1) continue;
      n[0] = x0; n[1] = x1; n[2] = y0; n[3] = y1; n[5] = 1;
    }
  });
}

Bins bin_faces(Tape& tape, const int32_t* fi, int views, int F, const TileGrid& g) {
  const int T = g.tiles();
  Bins b;
  b.offsets = tape.alloc_as<int32_t>(int64_t(views) * T + 1);
  int64_t* view_total = tape.alloc_as<int64_t>(views);
  // Pass 1: counts per tile (parallel over views; each view owns its slice of offsets).
  ThreadPool::global().parallel_for(0, views, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v) {
      int32_t* cnt = b.offsets + v * T;
      std::fill(cnt, cnt + T, 0);
      for (int f = 0; f < F; ++f) {
        const int32_t* n = fi + (v * F + f) * kFaceInts;
        if (!n[5]) continue;
        for (int ty = n[2] / kTile; ty <= n[3] / kTile; ++ty)
          for (int tx = n[0] / kTile; tx <= n[1] / kTile; ++tx) ++cnt[ty * g.tiles_x + tx];
      }
      int64_t s = 0;
      for (int t = 0; t < T; ++t) s += cnt[t];
      view_total[v] = s;
    }
  });
  int64_t total = 0;
  for (int v = 0; v < views; ++v) total += view_total[v];
  PONY_CHECK(total < (int64_t(1) << 31), "rasterize: ", total, " bin entries overflow 32-bit offsets");
  b.entries = total;
  b.faces = tape.alloc_as<int32_t>(std::max<int64_t>(total, 1));
  // Exclusive prefix sums, then pass 2: fill in face order.
  int64_t* view_start = tape.alloc_as<int64_t>(views);
  int64_t run = 0;
  for (int v = 0; v < views; ++v) {
    view_start[v] = run;
    run += view_total[v];
  }
  // A fill cursor per tile, from the arena (a step allocates nothing on the heap once warm).
  int32_t* cursors = tape.alloc_as<int32_t>(int64_t(views) * T);
  ThreadPool::global().parallel_for(0, views, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t v = v0; v < v1; ++v) {
      int32_t* off = b.offsets + v * T;
      int64_t s = view_start[v];
      for (int t = 0; t < T; ++t) {
        const int32_t c = off[t];
        off[t] = int32_t(s);
        s += c;
      }
      int32_t* cur = cursors + v * T;
      std::copy(off, off + T, cur);
      for (int f = 0; f < F; ++f) {
        const int32_t* n = fi + (v * F + f) * kFaceInts;
        if (!n[5]) continue;
        for (int ty = n[2] / kTile; ty <= n[3] / kTile; ++ty)
          for (int tx = n[0] / kTile; tx <= n[1] / kTile; ++tx) b.faces[cur[ty * g.tiles_x + tx]++] = f;
      }
    }
  });
  b.offsets[int64_t(views) * T] = int32_t(total);
  return b;
}

PONY_NS_END

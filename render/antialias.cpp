// antialias.cpp: the antialias op (see antialias.h): edge topology, the per-view search for
// silhouette crossings between neighbouring pixels, the blend, and its backward.
//
// Geometry of one crossing, in pixel units relative to A's centre, with u along the pair's axis
// and v across it: the edge from (u_i, v_i) to (u_j, v_j) meets v = 0 at
//   u* = (u_i v_j - u_j v_i) / (v_j - v_i),   t = sign u*,
// and screen coordinates come from clip by s = (x / w + 1) W / 2 - (A + 1/2).
#include "render/antialias.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "autodiff/thread_pool.h"
#include "render/raster_backend.h"
#include "render/rasterize.h"

PONY_NS_BEGIN

namespace {

struct Rec {
  int32_t m, o;        // modified and other pixel, within the view
  int32_t face;
  int32_t ax, ay;      // foreground pixel A
  int8_t k, axis, sign, pad;
};

struct AAAttrs {
  const Rec* recs;
  const int64_t* view_off;  // [N + 1] into recs
  const int32_t* faces;
  int32_t N, H, W, C, V;
};

bool culled_vertex(const real* q) { return !(q[3] > 0) || q[2] < -q[3] || q[2] > q[3]; }

// Screen position of a clip vertex relative to pixel (ax, ay)'s centre.
inline void screen_rel(const real* q, int W, int H, int ax, int ay, real& sx, real& sy) {
  sx = (q[0] / q[3] + real(1)) * (real(0.5) * real(W)) - (real(ax) + real(0.5));
  sy = (q[1] / q[3] + real(1)) * (real(0.5) * real(H)) - (real(ay) + real(0.5));
}

struct Found {
  bool ok = false;
  int k = -1;
  real t = 0;
};

constexpr int kMaxWalk = 8;

// The silhouette crossing of the segment A -> B, starting in A's face and walking across
// interior edges (see antialias.h). face is updated to the face that owns the edge.
Found find_crossing(const real* cv, const int32_t* faces, const EdgeTopology& topo, int W, int H, int ax, int ay,
                    int axis, int sign, int& face) {
  for (int step = 0; step < kMaxWalk; ++step) {
    const int32_t* fv = faces + int64_t(face) * 3;
    real sx[3], sy[3], u[3], v[3];
    for (int c = 0; c < 3; ++c) {
      screen_rel(cv + int64_t(fv[c]) * 4, W, H, ax, ay, sx[c], sy[c]);
      u[c] = axis == 0 ? sx[c] : sy[c];
      v[c] = axis == 0 ? sy[c] : sx[c];
    }
    Found best;
    for (int k = 0; k < 3; ++k) {
      const int i = (k + 1) % 3, j = (k + 2) % 3;
      if ((v[i] < 0) == (v[j] < 0)) continue;
      const real us = (u[i] * v[j] - u[j] * v[i]) / (v[j] - v[i]);
      const real t = real(sign) * us;
      if (!best.ok || t > best.t) best = {true, k, t};
    }
    if (!best.ok || !(best.t >= 0) || !(best.t <= 1)) return {};
    const int k = best.k, i = (k + 1) % 3, j = (k + 2) % 3;
    const int32_t d = topo.opposite[size_t(face) * 3 + size_t(k)];
    bool silhouette = d < 0;
    if (!silhouette) {
      const real* qd = cv + int64_t(d) * 4;
      silhouette = culled_vertex(qd);
      if (!silhouette) {
        real dx, dy;
        screen_rel(qd, W, H, ax, ay, dx, dy);
        const real ex = sx[j] - sx[i], ey = sy[j] - sy[i];
        const real cc = ex * (sy[k] - sy[i]) - ey * (sx[k] - sx[i]);
        const real cd = ex * (dy - sy[i]) - ey * (dx - sx[i]);
        silhouette = !(cc * cd < 0);  // both faces on one side: a fold
      }
    }
    if (silhouette) {
      // Steep edges (|dv| >= |du|) belong to this axis, the others to the other one.
      if (!(std::abs(v[j] - v[i]) >= std::abs(u[j] - u[i]))) return {};
      return best;
    }
    face = topo.neighbor[size_t(face) * 3 + size_t(k)];
  }
  return {};
}

// Every crossing of one view, in pixel order (right neighbour before the one below).
template <class Out>
void scan_view(const real* rast, const real* cv, const int32_t* faces, const EdgeTopology& topo, int W, int H,
               Out&& out) {
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const int p0 = y * W + x;
      const real* r0 = rast + int64_t(p0) * 4;
      for (int axis = 0; axis < 2; ++axis) {
        if (axis == 0 ? x + 1 >= W : y + 1 >= H) continue;
        const int p1 = axis == 0 ? p0 + 1 : p0 + W;
        const real* r1 = rast + int64_t(p1) * 4;
        if (r0[3] == r1[3]) continue;
        const int f0 = rast_face(r0), f1 = rast_face(r1);
        bool fg0 = f1 < 0 || (f0 >= 0 && r0[2] < r1[2]);
        const int pa = fg0 ? p0 : p1, pb = fg0 ? p1 : p0;
        const int ax = pa % W, ay = pa / W, sign = fg0 ? 1 : -1;
        int face = fg0 ? f0 : f1;
        const Found c = find_crossing(cv, faces, topo, W, H, ax, ay, axis, sign, face);
        if (!c.ok) continue;
        Rec r;
        r.face = face;
        r.ax = ax;
        r.ay = ay;
        r.k = int8_t(c.k);
        r.axis = int8_t(axis);
        r.sign = int8_t(sign);
        r.pad = 0;
        r.m = c.t > real(0.5) ? pb : pa;
        r.o = c.t > real(0.5) ? pa : pb;
        out(r, c.t);
      }
    }
}

void check_inputs(const Shape& cs, const Shape& rs, const Shape& ps, std::span<const int32_t> faces) {
  PONY_CHECK(rs.ndim == 4 && rs[3] == 4, "antialias: rast must be [N,H,W,4], got ", rs.str());
  PONY_CHECK(cs.ndim == 4 && cs[0] == rs[0] && cs[1] == rs[1] && cs[2] == rs[2], "antialias: color ", cs.str(),
             " must be [N,H,W,C] with N,H,W of rast ", rs.str());
  PONY_CHECK(ps.ndim == 3 && ps[2] == 4 && ps[0] == rs[0], "antialias: clip must be [N,V,4] with N = ", rs[0],
             ", got ", ps.str());
  PONY_CHECK(faces.size() % 3 == 0, "antialias: faces has ", faces.size(), " indices, not a multiple of 3");
  const int64_t V = ps[1];
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, "antialias: face ", i / 3, " has vertex index ", faces[i], ", clip ",
               ps.str(), " has ", V, " vertices");
}

// Face ids in rast must name faces (rast from another mesh would index out of range).
void check_rast_faces(const real* rast, int64_t pixels, int64_t F) {
  for (int64_t p = 0; p < pixels; ++p) {
    const real id = rast[p * 4 + 3];
    PONY_CHECK(id >= 0 && id <= real(F) && id == std::floor(id), "antialias: rast pixel ", p, " has face id ", id,
               ", expected 0 (empty) or 1..", F);
  }
}

void antialias_backward(Tape& t, const Node& n) {
  real* gcol = t.input_grad(n, 0);
  real* gclip = t.input_grad(n, 2);
  if (!gcol && !gclip) return;
  ProfileScope ps(render_profile().backward);
  const AAAttrs a = Tape::attrs<AAAttrs>(n);
  const real* col = t.input(n, 0).value;
  const real* clip = t.input(n, 2).value;
  const real* g = n.grad;
  const int64_t HW = int64_t(a.H) * a.W, C = a.C;
  ThreadPool::global().parallel_for(0, a.N, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t view = v0; view < v1; ++view) {
      const real* cimg = col + view * HW * C;
      const real* gimg = g + view * HW * C;
      if (gcol) {
        real* gc = gcol + view * HW * C;
        for (int64_t i = 0; i < HW * C; ++i) gc[i] += gimg[i];
      }
      const real* cv = clip + view * a.V * 4;
      real* gv = gclip ? gclip + view * a.V * 4 : nullptr;
      for (int64_t e = a.view_off[view]; e < a.view_off[view + 1]; ++e) {
        const Rec& r = a.recs[e];
        const int32_t* fv = a.faces + int64_t(r.face) * 3;
        const int i = (r.k + 1) % 3, j = (r.k + 2) % 3;
        const real* qi = cv + int64_t(fv[i]) * 4;
        const real* qj = cv + int64_t(fv[j]) * 4;
        real sxi, syi, sxj, syj;
        screen_rel(qi, a.W, a.H, r.ax, r.ay, sxi, syi);
        screen_rel(qj, a.W, a.H, r.ax, r.ay, sxj, syj);
        const real ui = r.axis == 0 ? sxi : syi, vi = r.axis == 0 ? syi : sxi;
        const real uj = r.axis == 0 ? sxj : syj, vj = r.axis == 0 ? syj : sxj;
        const real D = vj - vi;
        const real tt = real(r.sign) * (ui * vj - uj * vi) / D;
        const bool into_b = tt > real(0.5);
        const real w = into_b ? tt - real(0.5) : real(0.5) - tt;
        const int pa = into_b ? r.o : r.m, pb = into_b ? r.m : r.o;
        const real* gm = gimg + int64_t(r.m) * C;
        if (gcol) {
          real* gc = gcol + view * HW * C;
          for (int64_t c = 0; c < C; ++c) {
            gc[int64_t(r.m) * C + c] -= w * gm[c];
            gc[int64_t(r.o) * C + c] += w * gm[c];
          }
        }
        if (!gv) continue;
        real gt = 0;
        for (int64_t c = 0; c < C; ++c) gt += gm[c] * (cimg[int64_t(pa) * C + c] - cimg[int64_t(pb) * C + c]);
        if (gt == 0) continue;
        const real s = real(r.sign) * gt;
        const real gui = s * vj / D, guj = -s * vi / D;
        const real gvi = s * vj * (ui - uj) / (D * D), gvj = s * vi * (uj - ui) / (D * D);
        const real gsx[2] = {r.axis == 0 ? gui : gvi, r.axis == 0 ? guj : gvj};
        const real gsy[2] = {r.axis == 0 ? gvi : gui, r.axis == 0 ? gvj : guj};
        const real* q[2] = {qi, qj};
        const int32_t vid[2] = {fv[i], fv[j]};
        const real hw = real(0.5) * real(a.W), hh = real(0.5) * real(a.H);
        for (int c = 0; c < 2; ++c) {
          real* o = gv + int64_t(vid[c]) * 4;
          const real iw = real(1) / q[c][3];
          const real gx = gsx[c] * hw * iw, gy = gsy[c] * hh * iw;
          o[0] += gx;
          o[1] += gy;
          o[3] -= (gx * q[c][0] + gy * q[c][1]) * iw;
        }
      }
    }
  });
}

const EdgeTopology& topology_or(const EdgeTopology* topo, std::span<const int32_t> faces, EdgeTopology& local) {
  if (topo) {
    PONY_CHECK(topo->faces() * 3 == int64_t(faces.size()) && topo->neighbor.size() == topo->opposite.size(),
               "antialias: topology of ", topo->faces(),
               " faces for a mesh of ", faces.size() / 3);
    return *topo;
  }
  local = edge_topology(faces);
  return local;
}

}  // namespace

EdgeTopology edge_topology(std::span<const int32_t> faces) {
  PONY_CHECK(faces.size() % 3 == 0, "edge_topology: faces has ", faces.size(), " indices, not a multiple of 3");
  const int64_t F = int64_t(faces.size() / 3);
  EdgeTopology topo;
  topo.opposite.assign(size_t(F * 3), -1);
  topo.neighbor.assign(size_t(F * 3), -1);
  // (edge key, slot 3f + k), sorted: faces sharing an edge are adjacent and in face order.
  std::vector<std::pair<uint64_t, int64_t>> keys;
  keys.reserve(size_t(F * 3));
  for (int64_t f = 0; f < F; ++f)
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = uint32_t(faces[size_t(f * 3 + (k + 1) % 3)]), b = uint32_t(faces[size_t(f * 3 + (k + 2) % 3)]);
      if (a == b) continue;
      keys.push_back({(uint64_t(std::min(a, b)) << 32) | std::max(a, b), f * 3 + k});
    }
  std::sort(keys.begin(), keys.end());
  for (size_t s = 0; s < keys.size();) {
    size_t e = s + 1;
    while (e < keys.size() && keys[e].first == keys[s].first) ++e;
    if (e - s >= 2)
      for (size_t i = s; i < e; ++i) {
        const int64_t next = keys[i + 1 < e ? i + 1 : s].second;
        topo.opposite[size_t(keys[i].second)] = faces[size_t(next)];  // slot 3f + k holds vertex k of f
        topo.neighbor[size_t(keys[i].second)] = int32_t(next / 3);
      }
    s = e;
  }
  return topo;
}

Var antialias(Var color, Var rast, Var clip, std::span<const int32_t> faces, const EdgeTopology* topology) {
  PONY_CHECK(color.valid() && rast.valid() && clip.valid(), "antialias: empty input variable");
  check_inputs(color.shape(), rast.shape(), clip.shape(), faces);
  const int N = int(rast.shape()[0]), H = int(rast.shape()[1]), W = int(rast.shape()[2]);
  const int C = int(color.shape()[3]), V = int(clip.shape()[1]);
  const int64_t F = int64_t(faces.size() / 3), HW = int64_t(H) * W;
  check_rast_faces(rast.data(), N * HW, F);
  EdgeTopology local;
  const EdgeTopology& topo = topology_or(topology, faces, local);
  Tape& t = *color.tape;
  Var out = t.record("antialias", color.shape(), {color, rast, clip}, &antialias_backward);
  const real* col = color.data();
  real* o = out.data();
  std::copy_n(col, out.numel(), o);  // no memcpy: both are null for an empty batch
  std::vector<std::vector<Rec>> per_view(static_cast<size_t>(N));
  ThreadPool::global().parallel_for(0, N, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t view = v0; view < v1; ++view) {
      const real* img = col + view * HW * C;
      real* oimg = o + view * HW * C;
      std::vector<Rec>& recs = per_view[size_t(view)];
      scan_view(rast.data() + view * HW * 4, clip.data() + view * V * 4, faces.data(), topo, W, H,
                [&](const Rec& r, real tt) {
                  const real w = tt > real(0.5) ? tt - real(0.5) : real(0.5) - tt;
                  for (int c = 0; c < C; ++c)
                    oimg[int64_t(r.m) * C + c] += w * (img[int64_t(r.o) * C + c] - img[int64_t(r.m) * C + c]);
                  recs.push_back(r);
                });
    }
  });
  if (out.node().backward) {
    int64_t total = 0;
    int64_t* off = t.alloc_as<int64_t>(N + 1);
    for (int v = 0; v < N; ++v) {
      off[v] = total;
      total += int64_t(per_view[size_t(v)].size());
    }
    off[N] = total;
    Rec* recs = t.alloc_as<Rec>(std::max<int64_t>(total, 1));
    for (int v = 0; v < N; ++v)
      if (!per_view[size_t(v)].empty())
        std::memcpy(recs + off[v], per_view[size_t(v)].data(), sizeof(Rec) * per_view[size_t(v)].size());
    int32_t* fcopy = t.alloc_as<int32_t>(std::max<int64_t>(F * 3, 1));
    std::copy(faces.begin(), faces.end(), fcopy);
    t.attrs<AAAttrs>(out) = {recs, off, fcopy, N, H, W, C, V};
  }
  return out;
}

std::vector<AntialiasEdge> antialias_edges(const Tensor& rast, const Tensor& clip, std::span<const int32_t> faces,
                                           const EdgeTopology* topology) {
  check_inputs(Shape{rast.shape()[0], rast.shape()[1], rast.shape()[2], 1}, rast.shape(), clip.shape(), faces);
  const int N = int(rast.shape()[0]), H = int(rast.shape()[1]), W = int(rast.shape()[2]), V = int(clip.shape()[1]);
  check_rast_faces(rast.data(), int64_t(N) * H * W, int64_t(faces.size() / 3));
  EdgeTopology local;
  const EdgeTopology& topo = topology_or(topology, faces, local);
  std::vector<AntialiasEdge> out;
  for (int view = 0; view < N; ++view)
    scan_view(rast.data() + int64_t(view) * H * W * 4, clip.data() + int64_t(view) * V * 4, faces.data(),
              topo, W, H, [&](const Rec& r, real tt) {
                AntialiasEdge e;
                e.view = view;
                e.ax = r.ax;
                e.ay = r.ay;
                e.axis = r.axis;
                e.sign = r.sign;
                e.face = r.face;
                e.edge = r.k;
                e.modified = r.m;
                e.other = r.o;
                e.t = double(tt);
                out.push_back(e);
              });
  return out;
}

PONY_NS_END

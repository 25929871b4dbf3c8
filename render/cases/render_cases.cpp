// render_cases.cpp: gradient checks of the render ops on small meshes and images.
//
// Rasterization is piecewise constant in the face ids, so every raster case is built on a scene
// (mesh + poses) whose pixel centres all lie at least kMargin pixels from every visible edge and
// whose overlapping faces differ clearly in depth: the finite-difference steps (1e-4 in world
// units, ~1e-3 px here) never flip a pixel, and the checks see only the continuous parts
// (barycentrics, depth, interpolated attributes). Poses are jittered with a seeded generator until
// the margin holds. Soft silhouettes use a tiny eps so that the cull radius adds no jump.
#include "render/cases/cases.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <limits>

#include "autodiff/cases/cases.h"
#include "autodiff/ops_elementwise.h"
#include "render/camera.h"
#include "render/interpolate.h"
#include "render/rasterize.h"
#include "render/shading.h"
#include "render/silhouette.h"
#include "render/test_meshes.h"

PONY_NS_BEGIN

namespace {

constexpr double kMargin = 0.01;       // pixels
constexpr double kSoftMargin = 1e-3;   // NDC

struct Pose {
  double yaw, pitch, dist, tx, ty;
};

Tensor w2c_of(const Pose& p) {
  const double cy = std::cos(p.yaw), sy = std::sin(p.yaw), cp = std::cos(p.pitch), sp = std::sin(p.pitch);
  // R = Rx(pitch) Ry(yaw)
  const double R[9] = {cy, 0, sy, sp * sy, cp, -sp * cy, -cp * sy, sp, cp * cy};
  Tensor m(Shape{4, 4});
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[i * 4 + j] = real(R[i * 3 + j]);
  m[3] = real(p.tx);
  m[7] = real(p.ty);
  m[11] = real(-p.dist);
  m[15] = 1;
  return m;
}

Tensor mvps_of(const std::vector<Pose>& poses, const Perspective& persp = {}) {
  const Tensor P = perspective_matrix(persp);
  Tensor out(Shape{int64_t(poses.size()), 4, 4});
  for (size_t v = 0; v < poses.size(); ++v) {
    const Tensor w = w2c_of(poses[v]);
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        double s = 0;
        for (int k = 0; k < 4; ++k) s += double(P[i * 4 + k]) * double(w[k * 4 + j]);
        out[int64_t(v) * 16 + i * 4 + j] = real(s);
      }
  }
  return out;
}

// Smallest distance (pixels) from a pixel centre to a visible face's edge, or a depth near-tie.
double raster_margin(const Tensor& verts, const std::vector<int32_t>& faces, const Tensor& mvp, int W, int H) {
  const int64_t N = mvp.shape()[0];
  const bool shared = verts.ndim() == 2;
  const int64_t V = shared ? verts.shape()[0] : verts.shape()[1];
  const int64_t F = int64_t(faces.size() / 3);
  double margin = std::numeric_limits<double>::infinity();
  for (int64_t n = 0; n < N; ++n) {
    const size_t nv = static_cast<size_t>(V);
    std::vector<double> sx(nv), sy(nv), zw(nv);
    std::vector<bool> bad(nv);
    for (int64_t i = 0; i < V; ++i) {
      const real* p = verts.data() + (shared ? i : n * V + i) * 3;
      double c[4];
      for (int r = 0; r < 4; ++r) {
        const real* M = mvp.data() + n * 16 + r * 4;
        c[r] = double(M[0]) * p[0] + double(M[1]) * p[1] + double(M[2]) * p[2] + double(M[3]);
      }
      bad[size_t(i)] = !(c[3] > 0) || c[2] < -c[3] || c[2] > c[3];
      sx[size_t(i)] = (c[0] / c[3] + 1) * 0.5 * W;
      sy[size_t(i)] = (c[1] / c[3] + 1) * 0.5 * H;
      zw[size_t(i)] = c[2] / c[3];
    }
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        double z1 = 1e9, z2 = 1e9;
        for (int64_t f = 0; f < F; ++f) {
          const int32_t* fv = &faces[size_t(f) * 3];
          if (bad[size_t(fv[0])] || bad[size_t(fv[1])] || bad[size_t(fv[2])]) continue;
          double e[3], len[3];
          for (int k = 0; k < 3; ++k) {
            const int a = fv[(k + 1) % 3], b = fv[(k + 2) % 3];
            const double dx = sx[size_t(b)] - sx[size_t(a)], dy = sy[size_t(b)] - sy[size_t(a)];
            len[k] = std::sqrt(dx * dx + dy * dy);
            e[k] = dx * (py - sy[size_t(a)]) - dy * (px - sx[size_t(a)]);
            // distance to the segment
            const double t = std::clamp(((px - sx[size_t(a)]) * dx + (py - sy[size_t(a)]) * dy) / (len[k] * len[k]), 0.0, 1.0);
            const double qx = sx[size_t(a)] + t * dx - px, qy = sy[size_t(a)] + t * dy - py;
            margin = std::min(margin, std::sqrt(qx * qx + qy * qy));
          }
          const double area = e[0] + e[1] + e[2];
          if (std::abs(area) < 1e-9) continue;
          const double l0 = e[0] / area, l1 = e[1] / area, l2 = e[2] / area;
          if (l0 < 0 || l1 < 0 || l2 < 0) continue;
          const double z = l0 * zw[size_t(fv[0])] + l1 * zw[size_t(fv[1])] + l2 * zw[size_t(fv[2])];
          if (z < z1) {
            z2 = z1;
            z1 = z;
          } else if (z < z2) {
            z2 = z;
          }
        }
        if (z2 < 1e9 && z2 - z1 < 1e-4) margin = 0;
      }
  }
  return margin;
}

// Soft silhouette seams: d^2 is smooth except where the nearest edge of an inside pixel changes
// (the medial axis, a kink) and where it is only C1: on the edges (the sign of x flips) and where
// the closest point reaches a vertex (the clamp of t). Every pixel centre must keep kSoftMargin
// (NDC) from all three for every face within the cull radius. Returns the smallest clearance.
double soft_margin(const Tensor& verts, const std::vector<int32_t>& faces, const Tensor& mvp, int W, int H,
                   double sigma) {
  const int64_t N = mvp.shape()[0], V = verts.shape()[0], F = int64_t(faces.size() / 3);
  double margin = std::numeric_limits<double>::infinity();
  for (int64_t n = 0; n < N; ++n) {
    std::vector<double> X(static_cast<size_t>(V)), Y(static_cast<size_t>(V));
    for (int64_t i = 0; i < V; ++i) {
      const real* p = verts.data() + i * 3;
      double c[4];
      for (int r = 0; r < 4; ++r) {
        const real* M = mvp.data() + n * 16 + r * 4;
        c[r] = double(M[0]) * p[0] + double(M[1]) * p[1] + double(M[2]) * p[2] + double(M[3]);
      }
      X[size_t(i)] = c[0] / c[3];
      Y[size_t(i)] = c[1] / c[3];
    }
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const double px = pixel_center_ndc(x, W), py = pixel_center_ndc(y, H);
        for (int64_t f = 0; f < F; ++f) {
          double d[3], cr[3], along[3];
          for (int k = 0; k < 3; ++k) {
            const size_t a = size_t(faces[size_t(f * 3 + k)]), b = size_t(faces[size_t(f * 3 + (k + 1) % 3)]);
            const double ex = X[b] - X[a], ey = Y[b] - Y[a], ax = px - X[a], ay = py - Y[a];
            const double len = std::hypot(ex, ey);
            const double tu = (ax * ex + ay * ey) / (len * len);
            const double t = std::clamp(tu, 0.0, 1.0);
            d[k] = std::hypot(ax - t * ex, ay - t * ey);
            cr[k] = ex * ay - ey * ax;
            along[k] = std::min(std::abs(tu), std::abs(tu - 1)) * len;  // distance to the clamp seams
          }
          const int k0 = int(std::min_element(d, d + 3) - d);
          const bool inside = (cr[0] > 0 && cr[1] > 0 && cr[2] > 0) || (cr[0] < 0 && cr[1] < 0 && cr[2] < 0);
          if (!inside && d[k0] * d[k0] / sigma > 9) continue;  // coverage below 1e-4: seams negligible
          margin = std::min(margin, d[k0]);
          if (!inside) margin = std::min(margin, along[k0]);
          if (!inside) continue;
          double s[3] = {d[0], d[1], d[2]};
          std::sort(s, s + 3);
          margin = std::min(margin, s[1] - s[0]);
        }
      }
  }
  return margin;
}

// Jitters the poses until the scene has the margin (seeded, so cases are reproducible).
std::vector<Pose> with_margin(const std::string& name, const Tensor& verts, const std::vector<int32_t>& faces,
                              std::vector<Pose> poses, int W, int H, int spp = 1, double soft_sigma = 0) {
  Rng rng(std::hash<std::string>{}(name));
  for (int attempt = 0; attempt < 500; ++attempt) {
    const bool ok = soft_sigma > 0 ? soft_margin(verts, faces, mvps_of(poses), W, H, soft_sigma) >= kSoftMargin
                         : raster_margin(verts, faces, mvps_of(poses), W * spp, H * spp) >= kMargin;
    if (ok) return poses;
    for (Pose& p : poses) {
      p.yaw += rng.uniform(-0.05, 0.05);
      p.pitch += rng.uniform(-0.05, 0.05);
      p.tx += rng.uniform(-0.02, 0.02);
    }
  }
  throw Error("render cases: no pose with a raster margin for " + name);
}

struct Scene {
  std::string name;
  Tensor verts;
  std::vector<int32_t> faces;
};

Scene quads_scene() {
  const TriMesh t = make_occluding_quads();
  return {"quads", t.vertices, t.faces};
}

Scene tetra_scene() {
  const TriMesh t = make_tetrahedron();
  return {"tetra", t.vertices, t.faces};
}

Scene ico_scene() {
  TriMesh m = make_icosphere(0, 0.9);
  return {"ico20", m.vertices, m.faces};
}

using Fn = std::function<Var(Tape&, std::span<const Var>)>;

void add_camera_cases(GradcheckRegistry& r) {
  {
    const std::string n = "camera/project_shared[5, 3]x[2, 4, 4]";
    r.push_back({n, {case_randn(n, 0, Shape{5, 3}), case_randn(n, 1, Shape{2, 4, 4})}, {},
                 [](Tape&, std::span<const Var> in) { return project_vertices(in[0], in[1]); }});
  }
  {
    const std::string n = "camera/project_per_view[3, 4, 3]x[3, 4, 4]";
    r.push_back({n, {case_randn(n, 0, Shape{3, 4, 3}), case_randn(n, 1, Shape{3, 4, 4})}, {},
                 [](Tape&, std::span<const Var> in) { return project_vertices(in[0], in[1]); }});
  }
  {
    const std::string n = "camera/mvp[2, 4, 4]";
    r.push_back({n, {case_randn(n, 0, Shape{2, 4, 4})}, {}, [](Tape&, std::span<const Var> in) {
                   return camera_mvp(in[0], Perspective{30, 1.25, 0.5, 50});
                 }});
  }
  {
    const std::string n = "camera/w2c_from_rt[2, 3, 3]x[2, 3]";
    r.push_back({n, {case_randn(n, 0, Shape{2, 3, 3}), case_randn(n, 1, Shape{2, 3})}, {},
                 [](Tape&, std::span<const Var> in) { return w2c_from_rt(in[0], in[1]); }});
  }
  {
    // The whole camera chain on a real pose.
    const std::string n = "camera/chain[4, 3]";
    Tensor w2c = w2c_of({0.4, 0.2, 5, 0.1, -0.1}).reshaped(Shape{1, 4, 4});
    r.push_back({n, {case_randn(n, 0, Shape{4, 3}), w2c}, {}, [](Tape&, std::span<const Var> in) {
                   return project_vertices(in[0], camera_mvp(in[1], Perspective{}));
                 }});
  }
}

void add_raster_scene(GradcheckRegistry& r, const Scene& s, const std::vector<Pose>& poses0, int W, int H,
                      RasterBackend backend, int spp = 1) {
  const std::string base = s.name + "/" + std::to_string(poses0.size()) + "v" + std::to_string(W) + "x" +
                           std::to_string(H) + (spp > 1 ? "spp" + std::to_string(spp) : "") + "/" +
                           backend_name(backend);
  const std::vector<Pose> poses = with_margin(base, s.verts, s.faces, poses0, W, H, spp);
  const Tensor mvp = mvps_of(poses);
  const auto faces = std::make_shared<std::vector<int32_t>>(s.faces);
  const RasterOptions ro{W, H, spp, backend};
  const int64_t V = s.verts.shape()[0];
  // rast channels b0, b1, z/w to vertices and to the mvp.
  r.push_back({"raster/rasterize/" + base, {s.verts, mvp}, {}, [faces, ro](Tape&, std::span<const Var> in) {
                 return rasterize(project_vertices(in[0], in[1]), *faces, ro);
               }});
  // interpolate: gradient to a random attribute and through the barycentrics.
  const Tensor attr = case_randn("raster/interpolate/" + base, 0, Shape{V, 3});
  r.push_back({"raster/interpolate/" + base, {s.verts, attr}, {}, [faces, ro, mvp](Tape& t, std::span<const Var> in) {
                 Var rast = rasterize(project_vertices(in[0], t.constant(mvp)), *faces, ro);
                 return interpolate(in[1], rast, *faces);
               }});
  // the vertices themselves interpolated (world positions: one input used on both paths).
  r.push_back({"raster/interp_self/" + base, {s.verts}, {}, [faces, ro, mvp](Tape& t, std::span<const Var> in) {
                 Var rast = rasterize(project_vertices(in[0], t.constant(mvp)), *faces, ro);
                 return interpolate(in[0], rast, *faces);
               }});
}

void add_raster_cases(GradcheckRegistry& r) {
  const std::vector<Pose> one = {{0.3, 0.2, 4.0, 0.05, -0.05}};
  const std::vector<Pose> three = {{0.3, 0.2, 4.0, 0.05, -0.05}, {2.0, -0.3, 3.5, -0.1, 0.1}, {-1.2, 0.5, 4.5, 0.0, 0.2}};
  for (RasterBackend b : {RasterBackend::kAuto, RasterBackend::kCpu}) {
    add_raster_scene(r, quads_scene(), one, 12, 10, b);
    add_raster_scene(r, tetra_scene(), three, 10, 10, b);
  }
  add_raster_scene(r, ico_scene(), three, 10, 10, RasterBackend::kAuto);
  add_raster_scene(r, quads_scene(), one, 6, 5, RasterBackend::kAuto, 2);
  {
    // One posed mesh per view ([N,V,3]), through interpolate of a per-view attribute.
    const Scene s = tetra_scene();
    const std::string n = "raster/per_view_verts/tetra/2v10x10";
    Tensor verts(Shape{2, 4, 3});
    Tensor jit = case_uniform(n, 0, Shape{2, 4, 3}, -0.1, 0.1);
    for (int64_t i = 0; i < 24; ++i) verts[i] = s.verts[i % 12] + jit[i];
    std::vector<Pose> poses = {{0.3, 0.2, 4.0, 0.05, -0.05}, {2.0, -0.3, 3.5, -0.1, 0.1}};
    poses = with_margin(n, verts, s.faces, poses, 10, 10);
    const Tensor mvp = mvps_of(poses);
    const auto faces = std::make_shared<std::vector<int32_t>>(s.faces);
    const Tensor attr = case_randn(n, 1, Shape{2, 4, 2});
    r.push_back({n, {verts, attr}, {}, [faces, mvp](Tape& t, std::span<const Var> in) {
                   Var rast = rasterize(project_vertices(in[0], t.constant(mvp)), *faces, {10, 10, 1});
                   return interpolate(in[1], rast, *faces);
                 }});
  }
}

void add_silhouette_cases(GradcheckRegistry& r) {
  struct Item {
    Scene s;
    std::vector<Pose> poses;
    int W, H;
    double sigma;
  };
  const std::vector<Item> items = {
      {quads_scene(), {{0.3, 0.2, 4.0, 0.05, -0.05}}, 12, 10, 1e-2},
      {tetra_scene(), {{0.3, 0.2, 4.0, 0.05, -0.05}, {2.0, -0.3, 3.5, -0.1, 0.1}}, 10, 10, 2e-2},
      {ico_scene(), {{-1.2, 0.5, 4.5, 0.0, 0.2}}, 9, 9, 5e-3},
  };
  for (RasterBackend b : {RasterBackend::kAuto, RasterBackend::kCpu})
    for (const Item& it : items) {
      const std::string n = "silhouette/" + it.s.name + "/" + std::to_string(it.poses.size()) + "v" +
                            std::to_string(it.W) + "x" + std::to_string(it.H) + "/" + backend_name(b);
      const Tensor mvp = mvps_of(with_margin(n, it.s.verts, it.s.faces, it.poses, it.W, it.H, 1, it.sigma));
      const auto faces = std::make_shared<std::vector<int32_t>>(it.s.faces);
      const SilhouetteOptions so{it.W, it.H, it.sigma, 1e-15, b};
      r.push_back({n, {it.s.verts, mvp}, {}, [faces, so](Tape&, std::span<const Var> in) {
                     return soft_silhouette(project_vertices(in[0], in[1]), *faces, so);
                   }});
    }
}

// A synthetic pixel list: `count` pixels spread over the views of an N x H x W image.
PixelList synthetic_list(int N, int H, int W, int per_view) {
  PixelList pl;
  pl.views = N;
  pl.height = H;
  pl.width = W;
  for (int v = 0; v < N; ++v) {
    pl.view_offsets.push_back(pl.size());
    for (int i = 0; i < per_view; ++i) pl.index.push_back(v * H * W + (i * 7 + 3) % (H * W));
  }
  pl.view_offsets.push_back(pl.size());
  std::sort(pl.index.begin(), pl.index.end());
  pl.index.erase(std::unique(pl.index.begin(), pl.index.end()), pl.index.end());
  // recompute offsets after dedup
  for (int v = 0; v <= N; ++v)
    pl.view_offsets[size_t(v)] =
        std::lower_bound(pl.index.begin(), pl.index.end(), v * H * W) - pl.index.begin();
  return pl;
}

void add_deferred_cases(GradcheckRegistry& r) {
  // Pixel-list interpolation, gathers and scatters on a rendered scene.
  const Scene s = tetra_scene();
  const std::string base = "deferred/tetra/2v10x10";
  std::vector<Pose> poses = {{0.3, 0.2, 4.0, 0.05, -0.05}, {2.0, -0.3, 3.5, -0.1, 0.1}};
  poses = with_margin(base, s.verts, s.faces, poses, 10, 10);
  const Tensor mvp = mvps_of(poses);
  const auto faces = std::make_shared<std::vector<int32_t>>(s.faces);
  const RasterOptions ro{10, 10, 1};
  const Tensor canon = case_randn(base, 0, Shape{4, 3});
  r.push_back({"deferred/interpolate_pixels/tetra", {s.verts, canon}, {}, [faces, ro, mvp](Tape& t, std::span<const Var> in) {
                 Var rast = rasterize(project_vertices(in[0], t.constant(mvp)), *faces, ro);
                 const PixelList pl = covered_pixels(rast);
                 return interpolate_pixels(in[1], rast, *faces, pl);
               }});
  r.push_back({"deferred/scatter_gather/tetra", {s.verts, canon}, {}, [faces, ro, mvp](Tape& t, std::span<const Var> in) {
                 Var rast = rasterize(project_vertices(in[0], t.constant(mvp)), *faces, ro);
                 const PixelList pl = covered_pixels(rast);
                 Var c = interpolate_pixels(in[1], rast, *faces, pl);
                 Var img = scatter_pixels(c * c, pl);
                 return gather_pixels(img * real(0.5), pl) + c;
               }});
  r.push_back({"deferred/face_normals_at_pixels/tetra", {s.verts}, {}, [faces, ro, mvp](Tape& t, std::span<const Var> in) {
                 Var rast = rasterize(project_vertices(in[0], t.constant(mvp)), *faces, ro);
                 const PixelList pl = covered_pixels(rast);
                 return gather_face_values(face_normals(in[0], *faces), rast, pl);
               }});
  {
    const TriMesh m = make_icosphere(1, 1.0);
    Tensor v = m.vertices;
    Tensor jit = case_uniform("deferred/normals", 0, v.shape(), -0.1, 0.1);
    for (int64_t i = 0; i < v.numel(); ++i) v[i] += jit[i];
    const auto f = std::make_shared<std::vector<int32_t>>(m.faces);
    r.push_back({"deferred/face_normals/ico80", {v}, {}, [f](Tape&, std::span<const Var> in) { return face_normals(in[0], *f); }});
    r.push_back({"deferred/vertex_normals/ico80", {v}, {}, [f](Tape&, std::span<const Var> in) { return vertex_normals(in[0], *f); }});
    Tensor v2(Shape{2, v.shape()[0], 3});
    for (int64_t i = 0; i < v2.numel(); ++i) v2[i] = v[i % v.numel()] * real(i < v.numel() ? 1.0 : 1.3);
    r.push_back({"deferred/vertex_normals_batched/ico80", {v2}, {}, [f](Tape&, std::span<const Var> in) { return vertex_normals(in[0], *f); }});
  }
  {
    // shade_diffuse on random per-pixel inputs, redrawn away from its kinks: the flip (<v, n_geom> = 0),
    // the bend clamp (<v, n_smooth> = 0 or 0.1 after the flip) and max(0, <dir, n>).
    const int N = 2, H = 4, W = 4;
    const PixelList pl = synthetic_list(N, H, W, 6);
    const int64_t P = pl.size();
    const std::string n = "deferred/shade_diffuse";
    Rng rng(7);
    Tensor pos(Shape{P, 3}), ng(Shape{P, 3}), ns(Shape{P, 3}), cam(Shape{N, 3}), R(Shape{N, 3, 3}), light(Shape{N, 5});
    for (int v = 0; v < N; ++v) {
      const Tensor w = w2c_of({0.4 + v, 0.1, 4, 0, 0});
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R[v * 9 + i * 3 + j] = w[i * 4 + j];
      for (int k = 0; k < 3; ++k) {
        double s = 0;  // campos = -R^T t
        for (int i = 0; i < 3; ++i) s -= double(w[i * 4 + k]) * double(w[i * 4 + 3]);
        cam[v * 3 + k] = real(s);
      }
      const double dx = rng.uniform(-0.5, 0.5), dz = rng.uniform(-0.5, 0.5);
      const double dn = std::sqrt(dx * dx + 0.25 + dz * dz);
      light[v * 5 + 0] = real(dx / dn);
      light[v * 5 + 1] = real(0.5 / dn);
      light[v * 5 + 2] = real(dz / dn);
      light[v * 5 + 3] = real(rng.uniform(0.1, 0.5));
      light[v * 5 + 4] = real(rng.uniform(0.5, 1.0));
    }
    for (int64_t i = 0; i < P; ++i) {
      const int v = int(pl.index[size_t(i)] / (H * W));
      for (int attempt = 0;; ++attempt) {
        double p[3], a[3], b[3];
        for (int k = 0; k < 3; ++k) {
          p[k] = rng.uniform(-1, 1);
          a[k] = rng.normal();
          b[k] = a[k] + 0.4 * rng.normal();
        }
        double vv[3], vl = 0, al = 0, bl = 0;
        for (int k = 0; k < 3; ++k) {
          vv[k] = double(cam[v * 3 + k]) - p[k];
          vl += vv[k] * vv[k];
          al += a[k] * a[k];
          bl += b[k] * b[k];
        }
        vl = std::sqrt(vl);
        al = std::sqrt(al);
        bl = std::sqrt(bl);
        double va = 0, vb = 0;
        for (int k = 0; k < 3; ++k) {
          va += vv[k] * a[k] / (vl * al);
          vb += vv[k] * b[k] / (vl * bl);
        }
        const double sgn = va < 0 ? -1 : 1, dp = sgn * vb;
        // The lit side must hold for most pixels, and some pixels must sit inside the bend ramp.
        bool ok = std::abs(va) > 0.02 && std::abs(dp) > 0.01 && std::abs(dp - 0.1) > 0.01;
        if (ok) {
          for (int k = 0; k < 3; ++k) {
            pos[i * 3 + k] = real(p[k]);
            ng[i * 3 + k] = real(a[k]);
            ns[i * 3 + k] = real(b[k]);
          }
          // check max(0, l) kink with the real op
          Tape t;
          Var sh = shade_diffuse(t.constant(pos), t.constant(ng), t.constant(ns), t.constant(cam), t.constant(R),
                                 t.constant(light), pl);
          const double l = (double(sh.data()[i]) - double(light[v * 5 + 3])) / double(light[v * 5 + 4]);
          if (std::abs(l) > 0.01 || attempt > 200) break;
        }
      }
    }
    r.push_back({n, {pos, ng, ns, cam, R, light}, {}, [pl](Tape&, std::span<const Var> in) {
                   return shade_diffuse(in[0], in[1], in[2], in[3], in[4], in[5], pl);
                 }});
  }
}

void add_pipeline_cases(GradcheckRegistry& r) {
  // Stage-1 path in miniature: world vertices and w2c -> clip -> rasterize -> canonical points on
  // covered pixels -> a colour, plus the soft silhouette of the same clip coordinates.
  const Scene s = ico_scene();
  const std::string n = "pipeline/ico20/2v9x9";
  std::vector<Pose> poses = {{0.3, 0.2, 4.0, 0.05, -0.05}, {2.0, -0.3, 3.5, -0.1, 0.1}};
  poses = with_margin(n, s.verts, s.faces, poses, 9, 9);
  Tensor w2c(Shape{2, 4, 4});
  for (int v = 0; v < 2; ++v) {
    const Tensor w = w2c_of(poses[size_t(v)]);
    for (int i = 0; i < 16; ++i) w2c[v * 16 + i] = w[i];
  }
  const auto faces = std::make_shared<std::vector<int32_t>>(s.faces);
  const Tensor canon = case_randn(n, 0, s.verts.shape());
  r.push_back({n, {s.verts, w2c, canon}, {}, [faces](Tape&, std::span<const Var> in) {
                 Var clip = project_vertices(in[0], camera_mvp(in[1], Perspective{}));
                 Var rast = rasterize(clip, *faces, {9, 9, 1});
                 const PixelList pl = covered_pixels(rast);
                 Var c = interpolate_pixels(in[2], rast, *faces, pl);
                 return scatter_pixels(sin(c), pl);
               }});
  std::vector<Pose> sposes = with_margin(n + "/silhouette", s.verts, s.faces, poses, 9, 9, 1, 1e-2);
  Tensor sw2c(Shape{2, 4, 4});
  for (int v = 0; v < 2; ++v) {
    const Tensor w = w2c_of(sposes[size_t(v)]);
    for (int i = 0; i < 16; ++i) sw2c[v * 16 + i] = w[i];
  }
  r.push_back({n + "/silhouette", {s.verts, sw2c}, {}, [faces](Tape&, std::span<const Var> in) {
                 Var clip = project_vertices(in[0], camera_mvp(in[1], Perspective{}));
                 return soft_silhouette(clip, *faces, {9, 9, 1e-2, 1e-15});
               }});
}

}  // namespace

void register_render_cases(GradcheckRegistry& r) {
  add_camera_cases(r);
  add_raster_cases(r);
  add_silhouette_cases(r);
  add_deferred_cases(r);
  add_pipeline_cases(r);
  register_antialias_cases(r);
}

PONY_NS_END

// antialias_cases.cpp: gradient checks of antialias and of the MSAA resampling ops.
//
// antialias is smooth only while the set of blended pixel pairs is fixed: the face ids of rast,
// the chosen edges, and which side of the pair's midpoint the crossing is on (t = 1/2 is a kink).
// Each case's clip coordinates are therefore jittered (seeded) until evaluating at every
// finite-difference point (each clip coordinate moved by +-h and +-2h) gives the same face ids
// and the same edge records as at the centre, and every crossing keeps 0.02 px from 0, 1/2 and 1.
// The cases differentiate with respect to the clip coordinates directly (the camera chain has its
// own cases), so the check sees exactly the points it evaluates.
#include <algorithm>
#include <cmath>
#include <memory>

#include "autodiff/cases/cases.h"
#include "autodiff/ops_elementwise.h"
#include "render/antialias.h"
#include "render/camera.h"
#include "render/cases/cases.h"
#include "render/downsample.h"
#include "render/interpolate.h"
#include "render/rasterize.h"
#include "render/test_meshes.h"

PONY_NS_BEGIN

namespace {

struct Pose {
  double yaw, pitch, dist, tx, ty;
};

struct Mesh {
  std::string name;
  Tensor verts;
  std::vector<int32_t> faces;
};

Mesh quads() {
  const TriMesh t = make_occluding_quads();  // occlusion edges
  return {"quads", t.vertices, t.faces};
}

Mesh tetra() {
  const TriMesh t = make_tetrahedron();  // closed: interior edges between visible faces must be left alone
  return {"tetra", t.vertices, t.faces};
}

Mesh ico() {
  TriMesh t = make_icosphere(0, 0.9);
  return {"ico20", t.vertices, t.faces};
}

Tensor clip_of(const Tensor& verts, const std::vector<Pose>& poses) {
  const Tensor P = perspective_matrix(Perspective{});
  const int64_t N = int64_t(poses.size()), V = verts.shape()[0];
  Tensor clip(Shape{N, V, 4});
  for (int64_t n = 0; n < N; ++n) {
    const Pose& p = poses[size_t(n)];
    const double cy = std::cos(p.yaw), sy = std::sin(p.yaw), cp = std::cos(p.pitch), sp = std::sin(p.pitch);
    const double R[9] = {cy, 0, sy, sp * sy, cp, -sp * cy, -cp * sy, sp, cp * cy};
    const double tr[3] = {p.tx, p.ty, -p.dist};
    for (int64_t i = 0; i < V; ++i) {
      double cam[4] = {0, 0, 0, 1};
      for (int r = 0; r < 3; ++r) {
        cam[r] = tr[r];
        for (int k = 0; k < 3; ++k) cam[r] += R[r * 3 + k] * double(verts[i * 3 + k]);
      }
      for (int r = 0; r < 4; ++r) {
        double s = 0;
        for (int k = 0; k < 4; ++k) s += double(P[r * 4 + k]) * cam[k];
        clip[(n * V + i) * 4 + r] = real(s);
      }
    }
  }
  return clip;
}

// Face ids and edge records of a clip tensor at size (W, H): what must not change under FD.
struct Branch {
  std::vector<real> ids;
  std::vector<int64_t> edges;
  double min_clear = 1e9;  // smallest distance of a crossing t from 0, 1/2, 1
};

Branch branch_of(const Tensor& clip, const std::vector<int32_t>& faces, int W, int H) {
  NoGradGuard ng;
  Tape t;
  const Tensor rast = rasterize(t.constant(clip), faces, {W, H, 1, RasterBackend::kCpu}).value();
  Branch b;
  for (int64_t p = 0; p < rast.numel() / 4; ++p) b.ids.push_back(rast[p * 4 + 3]);
  for (const AntialiasEdge& e : antialias_edges(rast, clip, faces)) {
    for (int64_t v : {int64_t(e.view), int64_t(e.modified), int64_t(e.other), int64_t(e.face), int64_t(e.edge)})
      b.edges.push_back(v);
    b.min_clear = std::min({b.min_clear, std::abs(e.t), std::abs(e.t - 0.5), std::abs(e.t - 1)});
  }
  return b;
}

bool stable(const Tensor& clip, const std::vector<int32_t>& faces, int W, int H, double h) {
  const Branch c = branch_of(clip, faces, W, H);
  if (c.edges.empty() || c.min_clear < 0.02) return false;
  Tensor x = clip;
  for (int64_t i = 0; i < x.numel(); ++i) {
    const real x0 = x[i];
    for (double d : {-2 * h, -h, h, 2 * h}) {
      x[i] = real(double(x0) + d);
      const Branch b = branch_of(x, faces, W, H);
      if (b.ids != c.ids || b.edges != c.edges) {
        x[i] = x0;
        return false;
      }
    }
    x[i] = x0;
  }
  return true;
}

Tensor stable_clip(const std::string& name, const Mesh& m, std::vector<Pose> poses, int W, int H) {
  Rng rng(std::hash<std::string>{}(name));
  for (int attempt = 0; attempt < 300; ++attempt) {
    const Tensor clip = clip_of(m.verts, poses);
    if (stable(clip, m.faces, W, H, GradcheckOptions{}.step)) return clip;
    for (Pose& p : poses) {
      p.yaw += rng.uniform(-0.05, 0.05);
      p.pitch += rng.uniform(-0.05, 0.05);
      p.tx += rng.uniform(-0.02, 0.02);
    }
  }
  throw Error("antialias cases: no stable pose for " + name);
}

void add_antialias_scene(GradcheckRegistry& r, const Mesh& m, const std::vector<Pose>& poses, int W, int H) {
  const std::string base = m.name + "/" + std::to_string(poses.size()) + "v" + std::to_string(W) + "x" +
                           std::to_string(H);
  const Tensor clip = stable_clip("antialias/" + base, m, poses, W, H);
  const auto faces = std::make_shared<std::vector<int32_t>>(m.faces);
  const auto topo = std::make_shared<EdgeTopology>(edge_topology(m.faces));
  const int64_t N = clip.shape()[0], V = clip.shape()[1];
  const RasterOptions ro{W, H, 1, RasterBackend::kCpu};
  // A free colour image (gradients to colour and through the crossings to clip).
  const Tensor color = case_randn("antialias/color/" + base, 0, Shape{N, H, W, 3});
  r.push_back({"antialias/color/" + base, {color, clip}, {}, [faces, topo, ro](Tape&, std::span<const Var> in) {
                 Var rast = rasterize(in[1], *faces, ro);
                 return antialias(in[0], rast, in[1], *faces, topo.get());
               }});
  // Interpolated attributes (clip reaches the output through both the barycentrics and the edges).
  const Tensor attr = case_randn("antialias/interp/" + base, 0, Shape{V, 2});
  r.push_back({"antialias/interp/" + base, {attr, clip}, {}, [faces, ro](Tape&, std::span<const Var> in) {
                 Var rast = rasterize(in[1], *faces, ro);
                 return antialias(interpolate(in[0], rast, *faces), rast, in[1], *faces);
               }});
}

// The supersampled path of REFERENCE.md section 8 in miniature, at spp = 2.
void add_msaa_pipeline(GradcheckRegistry& r) {
  const Mesh m = quads();
  constexpr int W = 6, H = 5, s = 2;
  const std::string n = "antialias/msaa_pipeline/quads/1v6x5spp2";
  const Tensor clip = stable_clip(n, m, {{0.3, 0.2, 4.0, 0.05, -0.05}}, W * s, H * s);
  const auto faces = std::make_shared<std::vector<int32_t>>(m.faces);
  const Tensor attr = case_randn(n, 0, Shape{m.verts.shape()[0], 3});
  r.push_back({n, {attr, clip}, {}, [faces](Tape&, std::span<const Var> in) {
                 Var rast = rasterize(in[1], *faces, {W, H, s, RasterBackend::kCpu});
                 Var shaded = sin(interpolate(in[0], downsample_nearest(rast, s), *faces));
                 return avg_pool(antialias(upsample_nearest(shaded, s), rast, in[1], *faces), s);
               }});
}

void add_resample_cases(GradcheckRegistry& r) {
  for (int s : {1, 2, 3}) {
    const std::string tag = "s" + std::to_string(s);
    {
      const std::string n = "msaa/downsample_nearest/" + tag;
      r.push_back({n, {case_randn(n, 0, Shape{2, 3 * s, 2 * s, 3})}, {},
                   [s](Tape&, std::span<const Var> in) { return downsample_nearest(in[0], s); }});
    }
    {
      const std::string n = "msaa/upsample_nearest/" + tag;
      r.push_back({n, {case_randn(n, 0, Shape{2, 3, 2, 3})}, {},
                   [s](Tape&, std::span<const Var> in) { return upsample_nearest(in[0], s); }});
    }
    {
      const std::string n = "msaa/avg_pool/" + tag;
      r.push_back({n, {case_randn(n, 0, Shape{2, 3 * s, 2 * s, 3})}, {},
                   [s](Tape&, std::span<const Var> in) { return avg_pool(in[0], s); }});
    }
  }
  {
    // Rank 3 (masks) and a chain that uses one input twice.
    const std::string n = "msaa/chain_rank3";
    r.push_back({n, {case_randn(n, 0, Shape{1, 4, 6})}, {}, [](Tape&, std::span<const Var> in) {
                   return avg_pool(upsample_nearest(downsample_nearest(in[0], 2), 2) * in[0], 2);
                 }});
  }
}

}  // namespace

void register_antialias_cases(GradcheckRegistry& r) {
  const std::vector<Pose> one = {{0.3, 0.2, 4.0, 0.05, -0.05}};
  const std::vector<Pose> two = {{0.3, 0.2, 4.0, 0.05, -0.05}, {2.0, -0.3, 3.5, -0.1, 0.1}};
  add_antialias_scene(r, quads(), one, 12, 10);
  add_antialias_scene(r, tetra(), two, 10, 10);
  add_antialias_scene(r, ico(), two, 9, 9);
  add_msaa_pipeline(r);
  add_resample_cases(r);
}

PONY_NS_END

// geometry_cases.cpp: gradient checks of the geometry ops of render/.
//
// DMTet: the surface topology is a function of the SDF signs only, so the SDF values are drawn
// at least 0.05 away from zero; finite-difference steps (1e-4) then never change the topology and
// the checks see the interpolation alone. Normals: small closed meshes with random vertex
// perturbations (well away from zero-area faces), one batch of posed copies, and an unused
// vertex that takes the (0, 0, 1) fallback. Skinning: the skeleton of the analytic quadruped
// (extracted on the 32 grid), a few dozen of its vertices, angles up to 1 rad; the weights
// are detached in the reference, but the op also differentiates them, and one case checks that.
#include "render/cases/geometry_cases.h"

#include <cmath>

#include "autodiff/cases/cases.h"
#include "autodiff/ops.h"
#include "render/dmtet.h"
#include "render/mesh_normals.h"
#include "render/sdf_field.h"
#include "render/skeleton.h"
#include "render/skeleton_angles.h"
#include "render/skeleton_shapes.h"
#include "render/skinning.h"
#include "render/tetgrid.h"

PONY_NS_BEGIN

namespace {

// A small grid with an SDF that crosses zero inside it: a sphere of radius `radius` plus noise,
// pushed at least `margin` away from zero.
Tensor grid_sdf(const std::string& name, const Tensor& pos, double radius, double noise, double margin) {
  const int64_t V = pos.numel() / 3;
  Tensor n = case_randn(name, 100, Shape{V}, noise);
  Tensor s(Shape{V});
  for (int64_t i = 0; i < V; ++i) {
    const double r = std::sqrt(double(pos[3 * i]) * pos[3 * i] + double(pos[3 * i + 1]) * pos[3 * i + 1] +
                               double(pos[3 * i + 2]) * pos[3 * i + 2]);
    double v = radius - r + double(n[i]);
    if (std::abs(v) < margin) v = v < 0 ? -margin : margin;
    s[i] = real(v);
  }
  return s;
}

// Octahedron (6 vertices, 8 outward faces) with a seventh, unused vertex.
const std::vector<int32_t>& octahedron_faces() {
  static const std::vector<int32_t> f = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
  return f;
}

Tensor octahedron_vertices(const std::string& name, int64_t copies) {
  const double base[7][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}, {0.3, 0.2, 0.1}};
  Tensor noise = case_uniform(name, 7, Shape{copies, 7, 3}, -0.2, 0.2);
  Tensor v(copies == 1 ? Shape{7, 3} : Shape{copies, 7, 3});
  for (int64_t c = 0; c < copies; ++c)
    for (int i = 0; i < 7; ++i)
      for (int k = 0; k < 3; ++k) v[(c * 7 + i) * 3 + k] = real(base[i][k] * (1 + 0.3 * c)) + noise[(c * 7 + i) * 3 + k];
  return v;
}

void add_dmtet_cases(GradcheckRegistry& r) {
  struct Cfg {
    const char* name;
    int cells;
    bool sdf_column, grad_pos, grad_sdf, jitter;
  };
  const Cfg cfgs[] = {
      {"dmtet/interp_sdf/cells2", 2, false, false, true, false},
      {"dmtet/interp_sdf/cells3_col", 3, true, false, true, true},
      {"dmtet/interp_positions/cells2", 2, false, true, false, true},
      {"dmtet/interp_both/cells3", 3, true, true, true, true},
  };
  for (const Cfg& c : cfgs) {
    const TetGrid g = make_tet_grid_cells(c.cells, real(2));
    Tensor pos = g.vertices;
    if (c.jitter) {
      const Tensor j = case_uniform(c.name, 1, pos.shape(), -0.1, 0.1);
      for (int64_t i = 0; i < pos.numel(); ++i) pos[i] += j[i];
    }
    Tensor sdf = grid_sdf(c.name, pos, 0.7, 0.15, 0.05);
    if (c.sdf_column) sdf = sdf.reshaped(Shape{sdf.numel(), 1});
    auto tets = std::make_shared<std::vector<int32_t>>(g.tets);
    r.push_back({c.name, {pos, sdf}, {c.grad_pos, c.grad_sdf}, [tets](Tape&, std::span<const Var> in) {
                   return marching_tets(in[0], in[1], *tets).vertices;
                 }});
  }
  {
    // Through the normals of the extracted mesh: the chain a training step differentiates.
    const std::string name = "dmtet/normals_chain/cells3";
    const TetGrid g = make_tet_grid_cells(3, real(2));
    Tensor sdf = grid_sdf(name, g.vertices, 0.7, 0.1, 0.05);
    auto tets = std::make_shared<std::vector<int32_t>>(g.tets);
    r.push_back({name, {g.vertices, sdf}, {true, true}, [tets](Tape&, std::span<const Var> in) {
                   DmtetMesh m = marching_tets(in[0], in[1], *tets);
                   return mesh_vertex_normals(m.vertices, m.topology.faces);
                 }});
  }
}

void add_normal_cases(GradcheckRegistry& r) {
  for (int64_t copies : {1, 3}) {
    const std::string name = "mesh_vertex_normals/octahedron/x" + std::to_string(copies);
    Tensor v = octahedron_vertices(name, copies);
    r.push_back({name, {v}, {}, [](Tape&, std::span<const Var> in) {
                   return mesh_vertex_normals(in[0], octahedron_faces());
                 }});
  }
  {
    // An open strip (boundary vertices, a vertex used by one face only).
    const std::string name = "mesh_vertex_normals/strip";
    static const std::vector<int32_t> f = {0, 1, 2, 2, 1, 3, 2, 3, 4};
    Tensor v = case_uniform(name, 0, Shape{5, 3}, -1, 1);
    for (int i = 0; i < 5; ++i) v[3 * i] += real(i);  // spread along x: no degenerate faces
    r.push_back({name, {v}, {}, [](Tape&, std::span<const Var> in) { return mesh_vertex_normals(in[0], f); }});
  }
}

struct SkinFixture {
  Skeleton skeleton, detached;
  Tensor vertices;  // [V,3], a subset of the mesh
  SkinFixture() {
    const TetGrid g = make_tet_grid(32);
    Tape t;
    DmtetMesh m = marching_tets(t.constant(g.vertices), t.constant(quadruped_sdf(g.vertices)), g.tets);
    const Tensor all = m.vertices.value();
    skeleton = estimate_skeletons(all)[0];
    SkeletonOptions o;
    o.attach_legs = false;
    detached = estimate_skeletons(all, o)[0];
    const int64_t V = all.numel() / 3, n = 24;
    vertices = Tensor(Shape{n, 3});
    for (int64_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) vertices[3 * i + k] = all[3 * ((i * 7919) % V) + k];
  }
};

const SkinFixture& skin_fixture() {
  static const SkinFixture f;
  return f;
}

void add_skinning_cases(GradcheckRegistry& r) {
  const SkinFixture& f = skin_fixture();
  const int64_t V = f.vertices.numel() / 3;
  auto rest1 = std::make_shared<RestPose>(rest_pose(std::span<const Skeleton>(&f.skeleton, 1)));
  const Skeleton pair[2] = {f.skeleton, f.detached};
  auto rest2 = std::make_shared<RestPose>(rest_pose(pair));
  const Tensor w1 = skinning_weights(f.vertices.data(), V, f.skeleton);
  Tensor w2(Shape{2, V, kNumBones});
  {
    const Tensor wd = skinning_weights(f.vertices.data(), V, f.detached);
    for (int64_t i = 0; i < w1.numel(); ++i) w2[i] = w1[i], w2[w1.numel() + i] = wd[i];
  }
  {
    const std::string n = "skinning/bone_transforms/b2";
    Tensor ang = case_uniform(n, 0, Shape{2, kNumBones, 3}, -1, 1);
    r.push_back({n, {ang}, {}, [rest2](Tape&, std::span<const Var> in) { return bone_transforms(in[0], *rest2); }});
  }
  {
    const std::string n = "skinning/posed_bones/b2";
    Tensor ang = case_uniform(n, 0, Shape{2, kNumBones, 3}, -1, 1);
    r.push_back({n, {ang}, {}, [rest2](Tape&, std::span<const Var> in) {
                   return pose_bones(bone_transforms(in[0], *rest2), *rest2);
                 }});
  }
  {
    const std::string n = "skinning/lbs/angles";
    Tensor ang = case_uniform(n, 0, Shape{1, kNumBones, 3}, -1, 1);
    r.push_back({n, {ang, f.vertices, w1}, {true, false, false}, [rest1](Tape&, std::span<const Var> in) {
                   return linear_blend_skinning(in[0], in[1], in[2], *rest1);
                 }});
  }
  {
    const std::string n = "skinning/lbs/vertices_per_batch";
    Tensor ang = case_uniform(n, 0, Shape{2, kNumBones, 3}, -1, 1);
    Tensor v(Shape{2, V, 3});
    const Tensor noise = case_uniform(n, 1, v.shape(), -0.05, 0.05);
    for (int64_t i = 0; i < v.numel(); ++i) v[i] = f.vertices[i % f.vertices.numel()] + noise[i];
    r.push_back({n, {ang, v, w2}, {false, true, false}, [rest2](Tape&, std::span<const Var> in) {
                   return linear_blend_skinning(in[0], in[1], in[2], *rest2);
                 }});
  }
  {
    const std::string n = "skinning/lbs/all_shared_b2";
    Tensor ang = case_uniform(n, 0, Shape{2, kNumBones, 3}, -1, 1);
    r.push_back({n, {ang, f.vertices, w1}, {true, true, true}, [rest2](Tape&, std::span<const Var> in) {
                   return linear_blend_skinning(in[0], in[1], in[2], *rest2);
                 }});
  }
  {
    // The whole articulation path: raw network output -> constraints -> LBS -> rigid pose.
    const std::string n = "skinning/constrained_lbs_rigid";
    Tensor raw = case_randn(n, 0, Shape{2, kNumBones, 3}, 4.0);
    Tensor rot = case_randn(n, 1, Shape{2, 3, 3}, 0.5), tr = case_randn(n, 2, Shape{2, 3});
    r.push_back({n, {raw, f.vertices, rot, tr}, {true, true, true, true},
                 [rest2, w1](Tape& t, std::span<const Var> in) {
                   AngleConstraints c;
                   c.extra_constraints = false;
                   Var ang = constrain_bone_angles(in[0], c);
                   Var posed = linear_blend_skinning(ang, in[1], t.constant(w1), *rest2);
                   return apply_rigid_pose(posed, in[2], in[3]);
                 }});
  }
}

void add_sdf_field_cases(GradcheckRegistry& r) {
  // Points away from x = 0 (the mirror's kink) and from the origin (the norm's).
  auto points = [](const std::string& n, int64_t N) {
    Tensor x = case_uniform(n, 0, Shape{N, 3}, -3, 3);
    nudge_from(x, {0.0}, 0.1);
    return x;
  };
  {
    const std::string n = "sdf_field/mirror_prior";
    r.push_back({n, {points(n, 9)}, {}, [](Tape&, std::span<const Var> in) { return ellipsoid_prior(mirror_x(in[0])); }});
  }
  {
    const std::string n = "sdf_field/prior_gradient";
    r.push_back({n, {points(n, 9)}, {}, [](Tape&, std::span<const Var> in) { return ellipsoid_prior_gradient(in[0]); }});
  }
  {
    const std::string n = "sdf_field/dual_prior_tangent";
    r.push_back({n, {points(n, 7)}, {}, [](Tape&, std::span<const Var> in) {
                   return dual_ellipsoid_prior(dual_mirror_x(dual_seed(in[0]))).tangent;
                 }});
  }
  {
    // The Eikonal regulariser of the reference's field on a small ReLU MLP (raw mirrored point
    // input, as the embedding lives in nn/): gradients to the points and every weight.
    const std::string n = "sdf_field/eikonal_mlp_plus_prior";
    Tensor w1 = case_randn(n, 1, Shape{8, 3}, 0.6), b1 = case_randn(n, 2, Shape{8}, 0.3);
    Tensor w2 = case_randn(n, 3, Shape{1, 8}, 0.4);
    r.push_back({n, {points(n, 6), w1, b1, w2}, {}, [](Tape&, std::span<const Var> in) {
                   Dual q = dual_mirror_x(dual_seed(in[0]));
                   Dual h = dual_relu(dual_linear(q, in[1], in[2]));
                   Dual f = dual_add(dual_linear(h, in[3]), dual_ellipsoid_prior(q));
                   return eikonal_loss(f);
                 }});
  }
}

}  // namespace

void register_render_geometry_cases(GradcheckRegistry& r) {
  add_sdf_field_cases(r);
  add_dmtet_cases(r);
  add_normal_cases(r);
  add_skinning_cases(r);
}

PONY_NS_END

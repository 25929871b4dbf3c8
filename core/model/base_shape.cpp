// base_shape.cpp: the SDF MLP on the tet grid, DMTet and the Eikonal term (see base_shape.h).
#include "core/model/base_shape.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "autodiff/dual.h"
#include "autodiff/ops.h"
#include "core/model/sdf_exact.h"
#include "render/dmtet.h"

PONY_NS_BEGIN

namespace {
constexpr double kPi = 3.14159265358979323846;
}

BaseShapeOptions base_shape_options(const config::SdfConfig& c) {
  BaseShapeOptions o;
  o.width = c.width;
  o.hidden_layers = c.hidden_layers;
  o.frequencies = c.frequencies;
  o.symmetric = c.symmetric;
  o.ellipsoid_prior = c.ellipsoid_prior;
  o.spatial_scale = c.spatial_scale;
  o.jitter = c.jitter;
  return o;
}

BaseShape::BaseShape(ParamScope scope, const BaseShapeOptions& o, Rng& rng) : o_(o) {
  PONY_CHECK(o.width >= 1 && o.hidden_layers >= 0 && o.frequencies >= 0 && o.spatial_scale > 0,
             "BaseShape: sdf width ", o.width, ", hidden_layers ", o.hidden_layers, ", frequencies ", o.frequencies,
             ", spatial_scale ", o.spatial_scale, ": expected width >= 1, counts >= 0, scale > 0");
  CoordMLPOptions m;
  m.in = 3;
  m.out = 1;
  m.num_layers = o.hidden_layers + 1;  // hidden layers plus the output layer
  m.hidden = o.width;
  m.harmonics = o.frequencies;
  m.base_freq = real(0.9 * 2 * kPi / o.spatial_scale);
  m.concat_input = true;
  m.symmetrize = o.symmetric;
  mlp_ = CoordMLP(scope, m, rng);
  // The prior's radius is 0.15 * s (1.05 at s = 7).
  prior_.radius = real(0.15 * o.spatial_scale);
}

Var BaseShape::sdf(const ParamVars& pv, Var points) const {
  PONY_CHECK(points.valid() && points.ndim() == 2 && points.shape()[1] == 3, "BaseShape::sdf: points ",
             points.valid() ? points.shape().str() : std::string("(empty)"), ", expected [P,3]");
  Var s = mlp_.forward(pv, points);
  if (o_.ellipsoid_prior) s = add(s, ellipsoid_prior(o_.symmetric ? mirror_x(points) : points, prior_));
  return s;
}

Dual BaseShape::sdf(const ParamVars& pv, const Dual& points) const {
  Dual s = mlp_.forward(pv, points);
  if (o_.ellipsoid_prior) s = dual_add(s, dual_ellipsoid_prior(o_.symmetric ? dual_mirror_x(points) : points, prior_));
  return s;
}

const TetGrid& BaseShape::grid(int res) const {
  auto it = grids_->find(res);
  if (it == grids_->end()) it = grids_->emplace(res, make_tet_grid(res, real(o_.spatial_scale))).first;
  return it->second;
}

double BaseShape::sample_jitter(Rng& rng) const {
  return double(sample_grid_jitter(rng, real(o_.jitter), real(o_.spatial_scale)));
}

void BaseShape::sdf_values(const ParamVars& pv, const Tensor& positions, std::span<real> out) const {
  NoGradGuard no_grad;
  const int64_t V = positions.shape()[0];
  if (!pv.binds_from_store()) {
    // Explicit parameter Vars (gradient checks perturb them): evaluate on their tape in one go.
    Var s = sdf(pv, pv.tape().constant(positions));
    std::copy(s.data(), s.data() + V, out.begin());
    return;
  }
  // The paper's 256 grid has 2.2M vertices: one pass would keep every layer's [V,256] output
  // on the tape (GBs). Chunks on a scratch tape, cleared after each, bound it to one chunk's worth.
  constexpr int64_t kChunk = 32768;
  Tape& scratch = *scratch_;
  Tensor chunk;
  for (int64_t b = 0; b < V; b += kChunk) {
    const int64_t n = std::min(kChunk, V - b);
    if (chunk.numel() != n * 3) chunk = Tensor(Shape{n, 3});
    std::copy(positions.data() + 3 * b, positions.data() + 3 * (b + n), chunk.data());
    scratch.clear();
    const ParamVars spv(scratch);
    Var s = sdf(spv, scratch.constant(chunk));
    std::copy(s.data(), s.data() + n, out.begin() + b);
  }
  scratch.clear();
}

BaseMesh BaseShape::extract(const ParamVars& pv, int grid_res, double jitter_u) const {
  Tape& tape = pv.tape();
  const TetGrid& g = grid(grid_res);
  const Tensor positions = jitter_u != 0 ? jittered_vertices(g, real(jitter_u)) : g.vertices;
  const int64_t V = g.num_vertices();
  BaseMesh mesh;
  // Without gradient (inference, evaluation) the two-pass path is also the cheap one: its first
  // pass runs in chunks on a scratch tape, so memory does not grow with the grid.
  const bool sparse = o_.sparse_gradient || !Tape::grad_enabled();
  if (!sparse) {
    Var P = tape.constant(positions);
    Var s = reshape(sdf(pv, P), {V});
    DmtetTopology topo = dmtet_topology(std::span<const real>(s.data(), size_t(V)), g.tets);
    PONY_CHECK(topo.num_vertices() > 0, "BaseShape::extract: the SDF has no zero crossing on the ", grid_res,
               " grid (every vertex ", s.data()[0] > 0 ? "inside" : "outside", "), so there is no surface");
    mesh.vertices = dmtet_interpolate(P, s, topo.edges);
    mesh.faces = std::move(topo.faces);
    return mesh;
  }
  // Pass 1: signs and values everywhere, no gradient.
  std::vector<real> values(static_cast<size_t>(V));
  sdf_values(pv, positions, values);
  DmtetTopology topo = dmtet_topology(values, g.tets);
  PONY_CHECK(topo.num_vertices() > 0, "BaseShape::extract: the SDF has no zero crossing on the ", grid_res,
             " grid (every vertex ", values[0] > 0 ? "inside" : "outside", "), so there is no surface");
  // Pass 2: with gradient, at the end points of the surface edges only.
  std::vector<int32_t> ends(topo.edges);
  std::sort(ends.begin(), ends.end());
  ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
  std::vector<int32_t> local(static_cast<size_t>(V), -1);
  const int64_t U = int64_t(ends.size());
  Tensor sub(Shape{U, 3});
  std::vector<real> sub_values(static_cast<size_t>(U));
  for (int64_t i = 0; i < U; ++i) {
    const int32_t v = ends[size_t(i)];
    local[size_t(v)] = int32_t(i);
    for (int k = 0; k < 3; ++k) sub[3 * i + k] = positions[3 * int64_t(v) + k];
    sub_values[size_t(i)] = values[size_t(v)];
  }
  std::vector<int32_t> edges(topo.edges.size());
  for (size_t i = 0; i < edges.size(); ++i) edges[i] = local[size_t(topo.edges[i])];
  Var P = tape.constant(sub);
  Var s = with_exact_values(reshape(sdf(pv, P), {U}), sub_values.data());
  mesh.vertices = dmtet_interpolate(P, s, edges);
  mesh.faces = std::move(topo.faces);
  return mesh;
}

Var BaseShape::eikonal(const ParamVars& pv, const BaseMesh& mesh, Rng& rng, int uniform_points, int mesh_points) const {
  PONY_CHECK(uniform_points >= 0 && mesh_points >= 0 && uniform_points + mesh_points > 0,
             "BaseShape::eikonal: point counts ", uniform_points, " + ", mesh_points, ", expected >= 0 and not both 0");
  EikonalSampling sampling;
  sampling.random_points = uniform_points;
  sampling.surface_points = mesh.num_vertices() > 0 ? mesh_points : 0;
  sampling.extent = real(o_.spatial_scale / 2);
  sampling.jitter = real(o_.jitter * o_.spatial_scale);
  const Tensor verts = mesh.num_vertices() > 0 ? mesh.vertices.value() : Tensor();
  const Tensor points = eikonal_points(rng, verts, sampling);
  PONY_CHECK(points.numel() > 0, "BaseShape::eikonal: no sample points (empty mesh and no uniform points)");
  return eikonal_loss(sdf(pv, dual_seed(pv.tape().constant(points))));
}

PONY_NS_END

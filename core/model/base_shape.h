// base_shape.h: the category shape of REFERENCE.md section 2: an SDF coordinate MLP evaluated on a
// tet grid and turned into a surface mesh by DMTet, and its Eikonal regulariser.
//
//   sdf(p) = MLP(harmonic(m(p))) + (1.05 - ||(m_x, m_y, m_z / 2)||),  m(x, y, z) = (|x|, y, z)
// with 51-d harmonic input (raw point, then sin, then cos blocks, w_k = c 2^k, c = 0.9 2pi / s for
// spatial scale s = 7), a biased in_layer, `hidden_layers` bias-free hidden layers and a bias-free
// output (CoordMLP, parameters under the scope given, normally "sdf"). SDF > 0 is inside.
// Grids are made once per resolution (render/tetgrid.h, side s) and cached.
//
// extract(): the training-time jitter u (one scalar added to all three coordinates of every grid
// vertex; 0 at test) is the caller's draw (sample_grid_jitter), so the same u can be logged.
// With sparse_gradient (the default) the SDF is first evaluated at every grid vertex without
// gradient, only to find the surface; it is then re-evaluated with gradient at the end points of
// the sign-changing edges only and carries the first pass's exact values (sdf_exact.h), so the
// mesh is bit-identical to the dense path and the gradient equal (only those end points reach
// the surface), at a fraction of the tape memory and backward cost. Without gradient the same
// two passes run (whatever sparse_gradient says), and the first one goes in chunks on a scratch
// tape, so that extracting the paper's 256 grid needs one chunk's activations, not 2.2M vertices'.
// An SDF with no zero crossing on the grid (all inside or all outside) throws pony::Error: there
// is no mesh to render, and continuing would silently train nothing.
// Shapes: points [P,3] -> sdf [P,1]; BaseMesh vertices [V,3], faces [F*3].
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <span>

#include "core/config/run_config.h"
#include "core/model/model_types.h"
#include "nn/mlp.h"
#include "render/sdf_field.h"
#include "render/tetgrid.h"

PONY_NS_BEGIN

struct BaseShapeOptions {
  int width = 256;
  int hidden_layers = 4;       // bias-free width->width layers between in_layer and the output
  int frequencies = 8;
  bool symmetric = true;       // mirror x before the MLP and the prior
  bool ellipsoid_prior = true;
  double spatial_scale = 7;    // grid side; the harmonic base frequency is 0.9 * 2 pi / scale
  double jitter = 0.05;        // training jitter amplitude, times spatial_scale
  bool sparse_gradient = true; // see the header comment
};

BaseShapeOptions base_shape_options(const config::SdfConfig& c);

class BaseShape {
 public:
  BaseShape() = default;
  BaseShape(ParamScope scope, const BaseShapeOptions& o, Rng& rng);

  // SDF at points [P,3] -> [P,1].
  Var sdf(const ParamVars& pv, Var points) const;
  // SDF values at positions [P,3] without gradient, into out (P values); see extract().
  void sdf_values(const ParamVars& pv, const Tensor& positions, std::span<real> out) const;
  // Forward-mode version for the Eikonal term: value [P,1], tangent [P,3,1].
  Dual sdf(const ParamVars& pv, const Dual& points) const;

  // The tet grid of nominal resolution `res`, made on first use (not thread-safe).
  const TetGrid& grid(int res) const;

  // The surface mesh of the SDF on grid `grid_res`, shifted by jitter_u on every axis.
  BaseMesh extract(const ParamVars& pv, int grid_res, double jitter_u = 0) const;

  // Eikonal regulariser: mean over uniform points in the grid cube plus up to `mesh_points`
  // jittered (U(-jitter*s, jitter*s) per axis) mesh vertices of (||grad sdf|| - 1)^2; a scalar.
  Var eikonal(const ParamVars& pv, const BaseMesh& mesh, Rng& rng, int uniform_points = 5000,
              int mesh_points = 5000) const;

  // The training jitter draw: U(-1, 1) * jitter * spatial_scale.
  double sample_jitter(Rng& rng) const;

  const BaseShapeOptions& options() const { return o_; }
  const CoordMLP& mlp() const { return mlp_; }

 private:
  BaseShapeOptions o_;
  CoordMLP mlp_;
  EllipsoidPrior prior_;
  // Shared so that copies of a BaseShape share the cache.
  std::shared_ptr<std::map<int, TetGrid>> grids_ = std::make_shared<std::map<int, TetGrid>>();
  // The chunked first pass's tape, kept so that its arena is reused from step to step.
  std::shared_ptr<Tape> scratch_ = std::make_shared<Tape>();
};

PONY_NS_END

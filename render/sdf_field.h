// sdf_field.h: the analytic pieces of the reference's SDF field (REFERENCE.md section 2); the MLP
// and the harmonic embedding live in nn/ and core/, which compose them with these:
//   sdf(p) = MLP(embed(m(p))) + prior(m(p)),  m(x, y, z) = (|x|, y, z)  (symmetrize),
//   prior(q) = 1.05 - ||(q_x, q_y, q_z / 2)||  (an ellipsoid with semi-axes 1.05, 1.05, 2.1;
//   SDF > 0 inside), and the Eikonal regulariser's sample points.
// Each piece also has a forward-mode (Dual, autodiff/dual.h) version so that the Eikonal term
// mean (||grad_p sdf|| - 1)^2 can be differentiated with respect to the weights: the prior's
// tangent is built from a fused op for its spatial gradient whose backward is the Hessian.
// At q = 0 (where the norm has no derivative) the gradient is taken as 0, like torch's norm.
// Shapes: points [N,3]; prior [N,1]; Dual values [N,D] with tangents [N,K,D], K = 3.
#pragma once
#include <array>

#include "autodiff/dual.h"
#include "autodiff/tape.h"

PONY_NS_BEGIN

struct EllipsoidPrior {
  real radius = real(1.05);                                // 0.15 * 7
  std::array<real, 3> scale{real(1), real(1), real(0.5)};  // the norm of (x, y, z / 2)
};

// (|x|, y, z): [N,3]; the derivative of |x| is sign(x) (0 at 0).
Var mirror_x(Var points);
Dual dual_mirror_x(const Dual& points);

// radius - ||scale * q||: [N,1], one fused op.
Var ellipsoid_prior(Var q, const EllipsoidPrior& prior = {});
// Its spatial gradient -scale^2 q / ||scale q||: [N,3], one fused op whose backward is the Hessian.
Var ellipsoid_prior_gradient(Var q, const EllipsoidPrior& prior = {});
// The prior with its tangent: value [N,1], tangent [N,K,1].
Dual dual_ellipsoid_prior(const Dual& q, const EllipsoidPrior& prior = {});

struct EikonalSampling {
  int random_points = 5000;   // uniform in [-extent, extent]^3
  int surface_points = 5000;  // at most this many current mesh vertices, drawn without replacement
  real extent = real(3.5);
  real jitter = real(0.35);   // each surface point moves by U(-jitter, jitter) per coordinate
  bool jitter_random_points = false;  // also jitter the uniform points (the reference text is ambiguous)
};

// Sample points of the Eikonal regulariser: [random + min(surface, V), 3]. mesh_vertices [V,3]
// (may be empty).
Tensor eikonal_points(Rng& rng, const Tensor& mesh_vertices, const EikonalSampling& sampling = {});

PONY_NS_END

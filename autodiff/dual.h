// dual.h: forward-mode derivatives built from tape ops, for spatial gradients inside a loss.
//
// The Eikonal regulariser needs grad_x SDF(x) inside the loss and then the loss's gradient with
// respect to the network's weights: a second derivative. We do not implement double backward.
// Instead a Dual carries, beside each value v [..., D], its tangent t [..., K, D]: the derivatives
// of v along K input directions (K = 3 for a point). Each dual_* function computes the tangent
// with ordinary tape ops (linear on the tangent, multiplication by a detached activation
// derivative, ...), so the tangent is itself a Var on the tape and tape.backward() differentiates
// it with respect to the weights and the inputs exactly, with no extra machinery.
// Why this rather than double backward or central differences: it is exact (no step size to tune,
// unlike differences), costs K extra passes through each linear layer (3 for points), and reuses
// the checked first-order ops, so its correctness follows from theirs and gradcheck verifies the
// whole composition (cases/dual_cases.cpp); a test checks the tangents against reverse mode.
// For ReLU networks (the reference's SDF MLP) the derivative of relu is a step whose own
// derivative is zero almost everywhere, so multiplying by a detached step is exact.
//
// Shapes: value [N, D], tangent [N, K, D]; dual_seed(x [N, K]) starts with the identity.
#pragma once
#include <initializer_list>

#include "autodiff/tape.h"

PONY_NS_BEGIN

struct Dual {
  Var value;    // [N, D]
  Var tangent;  // [N, K, D]
};

// x [N, K] with the identity tangent (d x_i / d x_j = delta_ij).
Dual dual_seed(Var x);
// linear layer: value = x W^T + b, tangent = t W^T (b is optional: pass an empty Var).
Dual dual_linear(const Dual& x, Var w, Var b = Var{});
Dual dual_relu(const Dual& x);
Dual dual_abs(const Dual& x);  // d|x| = sign(x) dx, sign taken as 0 at 0
Dual dual_sin(const Dual& x);
Dual dual_cos(const Dual& x);
Dual dual_scale(const Dual& x, real s);
Dual dual_add(const Dual& a, const Dual& b);
Dual dual_add(const Dual& a, Var constant);  // adds a constant (its tangent is zero)
Dual dual_mul(const Dual& a, const Dual& b);
Dual dual_concat(std::initializer_list<Dual> parts);  // along the last (feature) dim
// Gradient of a scalar field: f [N, 1] with tangent [N, K, 1] -> [N, K].
Var dual_gradient(const Dual& f);

// mean over points of (||grad f|| - 1)^2, the Eikonal regulariser.
Var eikonal_loss(const Dual& f);

PONY_NS_END

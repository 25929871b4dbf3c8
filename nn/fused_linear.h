// fused_linear.h: y = act(x W^T + b) as ONE tape node, and the activation enum the layers share.
//
// Shapes: x [..., in], w [out, in] (PyTorch layout), b [out] or an empty Var -> y [..., out].
// The GEMM writes the pre-activation; its epilogue adds the bias and applies the activation to
// each block of y as it completes, while it is in cache. Backward forms dz = dy * act'(.) once
// (summing db on the way) and runs the two products dx = dz W and dW = dz^T x. With at most 16
// inputs (a coordinate MLP's first layer) there is no GEMM: y is formed row by row, and the
// backward sums dW, db and dx from each row of dz without storing dz. Only GELU keeps the
// pre-activation z (in the tape's arena); the other activations take their derivative from the
// output y (ReLU/LeakyReLU from its sign, sigmoid and tanh from y itself), so they save nothing.
// In float, GELU evaluates erf and exp with the vectorisable fused_math.h functions (within 2 ulp
// of libm).
#pragma once
#include <string_view>

#include "autodiff/tape.h"

PONY_NS_BEGIN

enum class Activation : int8_t {
  kNone,
  kRelu,
  kLeakyRelu,  // slope given separately (PyTorch's negative_slope), must be >= 0
  kGelu,       // exact (erf), PyTorch's default
  kGeluTanh,   // PyTorch's approximate='tanh'
  kSigmoid,
  kTanh,
};

const char* activation_name(Activation a);
// "none", "relu", "leaky_relu", "gelu", "gelu_tanh", "sigmoid", "tanh"; throws on anything else.
Activation parse_activation(std::string_view name);

// The activation by ordinary (unfused) tape ops; kNone returns x itself.
Var activate(Var x, Activation a, real slope = real(0.01));

// The fused layer. b may be an empty Var (no bias).
Var linear_act(Var x, Var w, Var b, Activation act, real slope = real(0.01));

// The activation of a recorded "linear_act" node (for tools that look for kinks, e.g. gradient
// check cases keeping pre-activations away from 0).
Activation linear_act_activation(const Node& n);

PONY_NS_END

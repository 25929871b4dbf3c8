// fused_norm.h: residual add + LayerNorm as ONE tape node: y = layer_norm(x + residual).
//
// Shapes: x and residual [..., C] (the same shape; residual may be an empty Var: plain
// LayerNorm), weight and bias [C] or empty. The post-LN transformer blocks normalise
// x + block(x) after every sub-block; one node saves the sum's pass and its gradient buffers,
// and splits small inputs (tens of token rows) across the pool, which the generic layer_norm
// leaves to one thread. Forward keeps x + residual, the row means and 1/std in the arena.
// Backward: with g = dy * weight and xhat the normalised row,
//   d(x + residual) = rstd * (g - mean(g) - xhat * mean(g * xhat)),
//   dweight = sum over rows of dy * xhat, dbias = sum over rows of dy.
// Threads own rows (input gradients) or columns (weight and bias gradients), each summed in row
// order, so the bits do not depend on the thread count.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

Var add_layer_norm(Var x, Var residual, Var weight, Var bias, real eps = real(1e-5));

PONY_NS_END

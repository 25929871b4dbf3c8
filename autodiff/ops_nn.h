// ops_nn.h: normalisation, convolution and sampling ops with PyTorch's semantics.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

// layer_norm over the last dim: x [..., C], weight and bias [C] (either may be an empty Var).
Var layer_norm(Var x, Var weight, Var bias, real eps = real(1e-5));
// group_norm: x [N, C, *spatial], C divisible by groups; weight, bias [C] or empty.
Var group_norm(Var x, int groups, Var weight, Var bias, real eps = real(1e-5));
// conv2d: x [N, Cin, H, W], w [Cout, Cin, kh, kw], b [Cout] or empty; stride, zero padding.
Var conv2d(Var x, Var w, Var b, int stride = 1, int padding = 0);
// Bilinear grid_sample, align_corners=false, zero padding (torch.nn.functional.grid_sample):
// x [N, C, H, W], grid [N, Ho, Wo, 2] with (x, y) in [-1, 1] -> [N, C, Ho, Wo].
// Gradients to x and to grid.
Var grid_sample(Var x, Var grid);

PONY_NS_END

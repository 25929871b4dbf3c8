// fused_harmonic.h: the harmonic (Fourier feature) embedding as ONE tape node.
//
// x [..., C] -> [..., C*include_input + 2*C*F] laid out as REFERENCE.md section 2 says:
// [x (if include_input), sin block, cos block], inside each block index c*F + k holds
// sin(w_k x_c) (resp. cos), with w_k = base * 2^k computed in `real` as PyTorch does in float.
// The backward reads sin and cos back from the output (d sin(w x) = w cos(w x) dx), so nothing
// is saved.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

Var harmonic_embedding(Var x, int freqs, real base, bool include_input = true);

PONY_NS_END

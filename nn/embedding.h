// embedding.h: input encodings of the coordinate networks and the transformers.
//
// - HarmonicEmbedding (REFERENCE.md section 2): x [..., C] -> [..., C + 2*C*F] (or 2*C*F without
//   the raw input) = [x, sin(w_k x_c) at c*F + k, cos(w_k x_c) at c*F + k], w_k = base * 2^k.
//   The Var forward is one fused node (fused_harmonic.h); the Dual forward composes checked ops
//   (a constant frequency matrix, sin, cos, concat) for the Eikonal term.
// - mirror(x, axis): x[..., axis] -> |x[..., axis]| (symmetric fields: (|x|, y, z)); the
//   derivative at 0 is taken as 0.
// - sinusoidal_encoding(L, d): [L, d] with pe[pos, 2i] = sin(pos / 10000^(2i/d)) and
//   pe[pos, 2i+1] = cos(pos / 10000^(2i/d)) (interleaved, ACTOR / "Attention is all you need"),
//   computed in double and rounded once.
#pragma once
#include "autodiff/dual.h"
#include "autodiff/tape.h"
#include "autodiff/tensor.h"
#include "nn/fused_harmonic.h"

PONY_NS_BEGIN

struct HarmonicEmbedding {
  int freqs = 10;
  real base = 1;          // w_0; the reference uses 0.9 * 2 * pi / 7 for coordinates
  bool include_input = true;

  int64_t out_dim(int64_t in_dim) const { return (include_input ? in_dim : 0) + 2 * in_dim * freqs; }
  Var forward(Var x) const { return harmonic_embedding(x, freqs, base, include_input); }
  // x: value [N, C], tangent [N, K, C].
  Dual forward(const Dual& x) const;
};

Var mirror(Var x, int axis = 0);
Dual mirror(const Dual& x, int axis = 0);

Tensor sinusoidal_encoding(int64_t length, int64_t dim);

PONY_NS_END

// mlp.h: the reference's MLP and CoordMLP (MagicPony networks.py), PyTorch state_dict names.
//
// MLP(in, out, layers, hidden): `layers` bias-free linears in -> hidden, (layers-2) x
// hidden -> hidden, hidden -> out, ReLU between them, optional output activation. Names follow
// its nn.Sequential: "network.<i>.weight" with i the position in the Sequential (0, 2, 4, ...;
// with dropout > 0 a Dropout follows each middle linear, shifting the indices as in PyTorch).
// x [..., in] -> [..., out].
//
// CoordMLP: optional mirroring (|x| of coordinate 0), harmonic embedding (raw point first), a
// biased "in_layer" to hidden, then ReLU applied to [in_layer(emb), feat] (the feature is
// ReLU'd too, as in the reference), then "mlp" = MLP(hidden + feat_dim, out, layers, hidden).
// x [..., in]; feat [B, F] with B the leading dim of x, broadcast over the middle dims (unsqueezed
// at dim 1 as the reference does), or [..., F] matching x, or empty.
// The Dual forwards (points [N, in] with tangents [N, K, in]) give exact spatial gradients for
// the Eikonal term; they support output activations none and relu.
#pragma once
#include <vector>

#include "nn/embedding.h"
#include "nn/linear.h"

PONY_NS_BEGIN

struct MLPOptions {
  int64_t in = 0, out = 0;
  int num_layers = 1;
  int64_t hidden = 256;
  real dropout = 0;
  Activation out_act = Activation::kNone;
};

class MLP {
 public:
  MLP() = default;
  MLP(ParamScope scope, const MLPOptions& o, Rng& rng);
  // rng: dropout masks (training); null = evaluation.
  Var forward(const ParamVars& pv, Var x, Rng* rng = nullptr) const;
  Dual forward(const ParamVars& pv, const Dual& x) const;
  const MLPOptions& options() const { return o_; }
  const std::vector<Linear>& layers() const { return layers_; }

 private:
  MLPOptions o_;
  std::vector<Linear> layers_;
};

struct CoordMLPOptions {
  int64_t in = 3, out = 1;
  int num_layers = 5;        // of the inner MLP (after in_layer)
  int64_t hidden = 256;
  int harmonics = 10;        // 0: no embedding, the raw point feeds in_layer
  real base_freq = 1;        // w_0 of the embedding
  bool concat_input = true;  // raw point before the sin/cos blocks
  int64_t feat_dim = 0;      // extra conditioning feature, concatenated after in_layer
  bool symmetrize = false;   // mirror coordinate 0 first
  real dropout = 0;
  Activation out_act = Activation::kNone;
};

class CoordMLP {
 public:
  CoordMLP() = default;
  CoordMLP(ParamScope scope, const CoordMLPOptions& o, Rng& rng);
  Var forward(const ParamVars& pv, Var x, Var feat = Var{}, Rng* rng = nullptr) const;
  // feat, if any, is [N, feat_dim] (one row per point) and has no tangent.
  Dual forward(const ParamVars& pv, const Dual& x, Var feat = Var{}) const;
  const CoordMLPOptions& options() const { return o_; }
  HarmonicEmbedding embedding() const { return {o_.harmonics, o_.base_freq, o_.concat_input}; }

 private:
  CoordMLPOptions o_;
  Linear in_layer_;
  MLP mlp_;
};

PONY_NS_END

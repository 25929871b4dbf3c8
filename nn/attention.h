// attention.h: MultiheadAttention with PyTorch's semantics and state_dict names.
//
// Parameters: "in_proj_weight" [3E, E] (xavier_uniform), "in_proj_bias" [3E] (zeros),
// "out_proj.weight" [E, E] (U(+-1/sqrt(E))), "out_proj.bias" [E] (zeros); bias=false drops both
// biases, as PyTorch's bias flag does. kdim = vdim = E; no add_bias_kv / add_zero_attn.
// Tokens: [B, L, E] with batch_first, else [L, B, E] (PyTorch's default). query is [.., Lq, ..],
// key and value [.., Lk, ..]. key_padding_mask [B, Lk]: nonzero = padded key, ignored. causal:
// query i attends to keys j <= i (is_causal). need_weights=False semantics: only the output.
// As in PyTorch, query, key and value that are one Var use one packed [3E] projection; key and
// value that are one Var share a [2E] projection; otherwise three projections by row blocks of
// in_proj_weight. The attention itself is the fused node of fused_attention.h; dropout on the
// probabilities applies when an Rng is given (training).
#pragma once
#include "nn/fused_attention.h"
#include "nn/linear.h"

PONY_NS_BEGIN

struct MultiheadAttentionOptions {
  int64_t embed_dim = 0;
  int64_t heads = 1;
  bool bias = true;
  bool batch_first = false;
  real dropout = 0;
};

class MultiheadAttention {
 public:
  MultiheadAttention() = default;
  MultiheadAttention(ParamScope scope, const MultiheadAttentionOptions& o, Rng& rng);
  Var forward(const ParamVars& pv, Var query, Var key, Var value, Var key_padding_mask = Var{}, bool causal = false,
              Rng* rng = nullptr) const;
  const MultiheadAttentionOptions& options() const { return o_; }

 private:
  MultiheadAttentionOptions o_;
  ParamStore* store_ = nullptr;
  Param* in_w_ = nullptr;
  Param* in_b_ = nullptr;
  Param* out_w_ = nullptr;
  Param* out_b_ = nullptr;
};

PONY_NS_END

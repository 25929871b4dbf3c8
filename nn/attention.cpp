// attention.cpp: MultiheadAttention; see attention.h.
#include "nn/attention.h"

#include <cmath>
#include <string>

#include "autodiff/ops.h"

PONY_NS_BEGIN

MultiheadAttention::MultiheadAttention(ParamScope scope, const MultiheadAttentionOptions& o, Rng& rng)
    : o_(o), store_(&scope.store()) {
  const int64_t E = o.embed_dim;
  PONY_CHECK(E >= 1 && o.heads >= 1 && E % o.heads == 0, "MultiheadAttention '", scope.prefix(), "': embed_dim ", E,
             " must be a positive multiple of heads ", o.heads);
  PONY_CHECK(o.dropout >= 0 && o.dropout < 1, "MultiheadAttention '", scope.prefix(), "': dropout ", o.dropout);
  const real xavier = std::sqrt(real(6) / real(E + 3 * E));
  in_w_ = &scope.add("in_proj_weight", Shape{3 * E, E}, init::uniform(rng, -xavier, xavier));
  if (o.bias) in_b_ = &scope.add("in_proj_bias", Shape{3 * E}, init::zeros());
  const real bound = real(1) / std::sqrt(real(E));
  out_w_ = &scope.add("out_proj.weight", Shape{E, E}, init::uniform(rng, -bound, bound));
  if (o.bias) out_b_ = &scope.add("out_proj.bias", Shape{E}, init::zeros());
}

Var MultiheadAttention::forward(const ParamVars& pv, Var query, Var key, Var value, Var key_padding_mask, bool causal,
                                Rng* rng) const {
  const int64_t E = o_.embed_dim;
  for (const Var* v : {&query, &key, &value})
    PONY_CHECK(v->valid() && v->ndim() == 3 && v->shape()[2] == E, "MultiheadAttention: inputs must be ",
               o_.batch_first ? "[B, L, " : "[L, B, ", E, "], got query ", query.valid() ? query.shape().str() : "-",
               " key ", key.valid() ? key.shape().str() : "-", " value ", value.valid() ? value.shape().str() : "-");
  const Var W = pv(*store_, *in_w_);
  const Var b = pv(*store_, in_b_);
  auto rows = [&](Var p, int64_t r0, int64_t r1) { return p.valid() ? slice(p, 0, r0, r1) : Var{}; };

  AttentionOptions ao;
  ao.heads = o_.heads;
  ao.embed_dim = E;
  ao.batch_first = o_.batch_first;
  ao.key_padding_mask = key_padding_mask;
  ao.causal = causal;
  ao.dropout_p = rng ? o_.dropout : real(0);
  ao.rng = rng;
  Var attn;
  if (query.id == key.id && key.id == value.id) {
    const Var qkv = linear_act(query, W, b, Activation::kNone);
    ao.q_offset = 0, ao.k_offset = E, ao.v_offset = 2 * E;
    attn = scaled_dot_product_attention(qkv, qkv, qkv, ao);
  } else if (key.id == value.id) {
    const Var q = linear_act(query, rows(W, 0, E), rows(b, 0, E), Activation::kNone);
    const Var kv = linear_act(key, rows(W, E, 3 * E), rows(b, E, 3 * E), Activation::kNone);
    ao.k_offset = 0, ao.v_offset = E;
    attn = scaled_dot_product_attention(q, kv, kv, ao);
  } else {
    const Var q = linear_act(query, rows(W, 0, E), rows(b, 0, E), Activation::kNone);
    const Var k = linear_act(key, rows(W, E, 2 * E), rows(b, E, 2 * E), Activation::kNone);
    const Var v = linear_act(value, rows(W, 2 * E, 3 * E), rows(b, 2 * E, 3 * E), Activation::kNone);
    attn = scaled_dot_product_attention(q, k, v, ao);
  }
  return linear_act(attn, pv(*store_, *out_w_), pv(*store_, out_b_), Activation::kNone);
}

PONY_NS_END

// transformer.cpp: encoder / decoder layers and the ViT block; see transformer.h.
#include "nn/transformer.h"

#include <string>

#include "autodiff/ops.h"

PONY_NS_BEGIN

namespace {

void check_layer(const TransformerLayerOptions& o, const ParamScope& s) {
  PONY_CHECK(o.d_model >= 1 && o.heads >= 1 && o.d_model % o.heads == 0 && o.dim_feedforward >= 1, "transformer layer '",
             s.prefix(), "': d_model ", o.d_model, ", heads ", o.heads, ", dim_feedforward ", o.dim_feedforward);
  PONY_CHECK(o.dropout >= 0 && o.dropout < 1, "transformer layer '", s.prefix(), "': dropout ", o.dropout);
}

MultiheadAttentionOptions mha_options(const TransformerLayerOptions& o) {
  return {o.d_model, o.heads, o.bias, o.batch_first, o.dropout};
}

void check_tokens(const char* what, Var x, int64_t d) {
  PONY_CHECK(x.valid() && x.ndim() == 3 && x.shape()[2] == d, what, ": tokens ",
             x.valid() ? x.shape().str() : std::string("(empty)"), ", expected 3-D with last dim ", d);
}

}  // namespace

// ---- encoder ----

TransformerEncoderLayer::TransformerEncoderLayer(ParamScope scope, const TransformerLayerOptions& o, Rng& rng) : o_(o) {
  check_layer(o, scope);
  self_attn_ = MultiheadAttention(scope.scope("self_attn"), mha_options(o), rng);
  linear1_ = Linear(scope.scope("linear1"), o.d_model, o.dim_feedforward, o.bias, rng);
  linear2_ = Linear(scope.scope("linear2"), o.dim_feedforward, o.d_model, o.bias, rng);
  norm1_ = LayerNorm(scope.scope("norm1"), o.d_model, o.layer_norm_eps, true, o.bias);
  norm2_ = LayerNorm(scope.scope("norm2"), o.d_model, o.layer_norm_eps, true, o.bias);
}

Var TransformerEncoderLayer::ff_block(const ParamVars& pv, Var x, Rng* rng) const {
  Var h = dropout(linear1_.forward(pv, x, o_.activation), o_.dropout, rng);
  return dropout(linear2_.forward(pv, h), o_.dropout, rng);
}

Var TransformerEncoderLayer::forward(const ParamVars& pv, Var src, const AttentionMasks& m, Rng* rng) const {
  check_tokens("TransformerEncoderLayer", src, o_.d_model);
  auto sa = [&](Var x) {
    return dropout(self_attn_.forward(pv, x, x, x, m.key_padding_mask, m.causal, rng), o_.dropout, rng);
  };
  Var x = src;
  if (o_.norm_first) {
    x = add(x, sa(norm1_.forward(pv, x)));
    return add(x, ff_block(pv, norm2_.forward(pv, x), rng));
  }
  x = norm1_.forward(pv, x, sa(x));
  return norm2_.forward(pv, x, ff_block(pv, x, rng));
}

// ---- decoder ----

TransformerDecoderLayer::TransformerDecoderLayer(ParamScope scope, const TransformerLayerOptions& o, Rng& rng) : o_(o) {
  check_layer(o, scope);
  self_attn_ = MultiheadAttention(scope.scope("self_attn"), mha_options(o), rng);
  cross_attn_ = MultiheadAttention(scope.scope("multihead_attn"), mha_options(o), rng);
  linear1_ = Linear(scope.scope("linear1"), o.d_model, o.dim_feedforward, o.bias, rng);
  linear2_ = Linear(scope.scope("linear2"), o.dim_feedforward, o.d_model, o.bias, rng);
  norm1_ = LayerNorm(scope.scope("norm1"), o.d_model, o.layer_norm_eps, true, o.bias);
  norm2_ = LayerNorm(scope.scope("norm2"), o.d_model, o.layer_norm_eps, true, o.bias);
  norm3_ = LayerNorm(scope.scope("norm3"), o.d_model, o.layer_norm_eps, true, o.bias);
}

Var TransformerDecoderLayer::forward(const ParamVars& pv, Var tgt, Var memory, const AttentionMasks& tm,
                                     const AttentionMasks& mm, Rng* rng) const {
  check_tokens("TransformerDecoderLayer (tgt)", tgt, o_.d_model);
  check_tokens("TransformerDecoderLayer (memory)", memory, o_.d_model);
  auto sa = [&](Var x) {
    return dropout(self_attn_.forward(pv, x, x, x, tm.key_padding_mask, tm.causal, rng), o_.dropout, rng);
  };
  auto mha = [&](Var x) {
    return dropout(cross_attn_.forward(pv, x, memory, memory, mm.key_padding_mask, mm.causal, rng), o_.dropout, rng);
  };
  auto ff = [&](Var x) {
    Var h = dropout(linear1_.forward(pv, x, o_.activation), o_.dropout, rng);
    return dropout(linear2_.forward(pv, h), o_.dropout, rng);
  };
  Var x = tgt;
  if (o_.norm_first) {
    x = add(x, sa(norm1_.forward(pv, x)));
    x = add(x, mha(norm2_.forward(pv, x)));
    return add(x, ff(norm3_.forward(pv, x)));
  }
  x = norm1_.forward(pv, x, sa(x));
  x = norm2_.forward(pv, x, mha(x));
  return norm3_.forward(pv, x, ff(x));
}

// ---- ViT block ----

ViTBlock::ViTBlock(ParamScope scope, const ViTBlockOptions& o, Rng& rng) : o_(o) {
  if (o_.mlp_hidden == 0) o_.mlp_hidden = 4 * o.dim;
  PONY_CHECK(o.dim >= 1 && o.heads >= 1 && o.dim % o.heads == 0 && o_.mlp_hidden >= 1, "ViTBlock '", scope.prefix(),
             "': dim ", o.dim, ", heads ", o.heads, ", mlp_hidden ", o_.mlp_hidden);
  const ParamInit w = init::normal(rng, real(0.02)), z = init::zeros();
  norm1_ = LayerNorm(scope.scope("norm1"), o.dim, o.eps);
  qkv_ = Linear(scope.scope("attn.qkv"), o.dim, 3 * o.dim, o.qkv_bias, w, z);
  proj_ = Linear(scope.scope("attn.proj"), o.dim, o.dim, o.proj_bias, w, z);
  norm2_ = LayerNorm(scope.scope("norm2"), o.dim, o.eps);
  fc1_ = Linear(scope.scope("mlp.fc1"), o.dim, o_.mlp_hidden, true, w, z);
  fc2_ = Linear(scope.scope("mlp.fc2"), o_.mlp_hidden, o.dim, true, w, z);
}

Var ViTBlock::forward(const ParamVars& pv, Var x, const AttentionMasks& m, Rng* rng) const {
  check_tokens("ViTBlock", x, o_.dim);
  const int64_t E = o_.dim;
  AttentionOptions ao;
  ao.heads = o_.heads;
  ao.embed_dim = E;
  ao.batch_first = true;
  ao.q_offset = 0, ao.k_offset = E, ao.v_offset = 2 * E;
  ao.key_padding_mask = m.key_padding_mask;
  ao.causal = m.causal;
  ao.dropout_p = rng ? o_.attn_drop : real(0);
  ao.rng = rng;
  const Var qkv = qkv_.forward(pv, norm1_.forward(pv, x));
  const Var a = proj_.forward(pv, scaled_dot_product_attention(qkv, qkv, qkv, ao));
  Var h = add(x, dropout(a, o_.proj_drop, rng));
  const Var f = fc2_.forward(pv, dropout(fc1_.forward(pv, norm2_.forward(pv, h), o_.activation), o_.proj_drop, rng));
  return add(h, dropout(f, o_.proj_drop, rng));
}

PONY_NS_END

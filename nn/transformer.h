// transformer.h: PyTorch's TransformerEncoderLayer / TransformerDecoderLayer and timm's ViT block,
// with their state_dict names.
//
// Encoder layer (norm_first = false, PyTorch's default, "post-LN"):
//   x = norm1(x + dropout1(self_attn(x, x, x)))
//   x = norm2(x + dropout2(linear2(dropout(act(linear1(x))))))
// Decoder layer (post-LN):
//   x = norm1(x + dropout1(self_attn(x, x, x)))
//   x = norm2(x + dropout2(multihead_attn(x, memory, memory)))
//   x = norm3(x + dropout3(ff(x)))
// norm_first = true moves each norm onto the branch input (x = x + block(norm(x))).
// Names: self_attn.{in_proj_weight, in_proj_bias, out_proj.weight, out_proj.bias},
// multihead_attn.* (decoder), linear1.*, linear2.*, norm1.*, norm2.*, norm3.* (decoder).
// Defaults are PyTorch's (dim_feedforward 2048, dropout 0.1, ReLU, eps 1e-5, sequence first);
// the reference's VAE uses GELU, dropout 0, d 256, ff 1024, 4 heads. Dropout only applies when
// the forward gets an Rng (training); the reference's configs train with 0.
//
// ViT block (timm Block, pre-LN):
//   x = x + attn.proj(attention(attn.qkv(norm1(x))));  x = x + mlp.fc2(act(mlp.fc1(norm2(x))))
// Names: norm1.*, attn.qkv.weight, attn.qkv.bias (qkv_bias), attn.proj.*, norm2.*, mlp.fc1.*,
// mlp.fc2.*. Tokens [B, N, dim] (batch first). timm's defaults: qkv_bias true, eps 1e-6 (its
// VisionTransformer norm), GELU (erf); the reference's articulation blocks use qkv_bias false and
// eps 1e-5. Init as timm: normal(0, 0.02) linear weights, zero biases, unit norms.
//
// Linear layers with an activation are fused nodes (fused_linear.h), attention is the fused node
// of fused_attention.h.
#pragma once
#include "nn/attention.h"
#include "nn/linear.h"
#include "nn/norm.h"

PONY_NS_BEGIN

struct TransformerLayerOptions {
  int64_t d_model = 0;
  int64_t heads = 1;
  int64_t dim_feedforward = 2048;
  real dropout = real(0.1);
  Activation activation = Activation::kRelu;
  real layer_norm_eps = real(1e-5);
  bool batch_first = false;
  bool norm_first = false;
  bool bias = true;
};

// Masks of one attention: key padding [B, Lk] (nonzero = ignore) and causal (attn_mask = the
// strictly upper triangle, as nn.Transformer.generate_square_subsequent_mask).
struct AttentionMasks {
  Var key_padding_mask;
  bool causal = false;
};

class TransformerEncoderLayer {
 public:
  TransformerEncoderLayer() = default;
  TransformerEncoderLayer(ParamScope scope, const TransformerLayerOptions& o, Rng& rng);
  Var forward(const ParamVars& pv, Var src, const AttentionMasks& src_mask = {}, Rng* rng = nullptr) const;
  const TransformerLayerOptions& options() const { return o_; }

 private:
  Var ff_block(const ParamVars& pv, Var x, Rng* rng) const;
  TransformerLayerOptions o_;
  MultiheadAttention self_attn_;
  Linear linear1_, linear2_;
  LayerNorm norm1_, norm2_;
};

class TransformerDecoderLayer {
 public:
  TransformerDecoderLayer() = default;
  TransformerDecoderLayer(ParamScope scope, const TransformerLayerOptions& o, Rng& rng);
  Var forward(const ParamVars& pv, Var tgt, Var memory, const AttentionMasks& tgt_mask = {},
              const AttentionMasks& memory_mask = {}, Rng* rng = nullptr) const;
  const TransformerLayerOptions& options() const { return o_; }

 private:
  TransformerLayerOptions o_;
  MultiheadAttention self_attn_, cross_attn_;
  Linear linear1_, linear2_;
  LayerNorm norm1_, norm2_, norm3_;
};

struct ViTBlockOptions {
  int64_t dim = 0;
  int64_t heads = 1;
  int64_t mlp_hidden = 0;  // 0: 4 * dim
  bool qkv_bias = true;
  bool proj_bias = true;
  real eps = real(1e-6);
  Activation activation = Activation::kGelu;
  real attn_drop = 0, proj_drop = 0;
};

class ViTBlock {
 public:
  ViTBlock() = default;
  ViTBlock(ParamScope scope, const ViTBlockOptions& o, Rng& rng);
  Var forward(const ParamVars& pv, Var x, const AttentionMasks& mask = {}, Rng* rng = nullptr) const;
  const ViTBlockOptions& options() const { return o_; }

 private:
  ViTBlockOptions o_;
  LayerNorm norm1_, norm2_;
  Linear qkv_, proj_, fc1_, fc2_;
};

PONY_NS_END

// golden_attention_test.cpp: MultiheadAttention (packed self-attention, padding and causal
// masks, cross-attention with key = value, distinct q/k/v without bias), the post-LN and pre-LN
// TransformerEncoderLayer, the TransformerDecoderLayer (plain and masked) and timm's ViT Block
// against PyTorch (golden.h: metric and tolerances). Masks are stored as float 0/1 (1 = padded).
#include <gtest/gtest.h>

#include <string>

#include "golden.h"
#include "nn/attention.h"
#include "nn/transformer.h"

namespace pony::golden {
namespace {

using Json = nlohmann::json;

MultiheadAttention make_mha(const Json& c, ParamScope s, Rng& rng) {
  MultiheadAttentionOptions o;
  o.embed_dim = c["embed_dim"], o.heads = c["heads"], o.bias = c["bias"], o.batch_first = c["batch_first"];
  return MultiheadAttention(s, o, rng);
}

// The fixture's key padding mask (in.<name>) when it has one.
AttentionMasks padding(const Inputs& in, const std::string& name = "key_padding_mask") {
  AttentionMasks m;
  m.key_padding_mask = in.optional(name);
  return m;
}

TEST(GoldenAttention, SelfAttentionPacked) {
  for (const char* name : {"mha_self", "mha_self_padded", "mha_self_causal"}) {
    bool causal = false;
    check_module(
        name,
        [&](const Json& c, ParamScope s, Rng& rng) {
          causal = c["causal"];
          return make_mha(c, s, rng);
        },
        [&](Tape& t, const MultiheadAttention& mha, const Inputs& in) {
          const Var x = in["x"];
          return mha.forward(t, x, x, x, in.optional("key_padding_mask"), causal);
        });
  }
}

TEST(GoldenAttention, CrossAttentionBatchFirst) {
  check_module("mha_cross", make_mha, [](Tape& t, const MultiheadAttention& mha, const Inputs& in) {
    return mha.forward(t, in["q"], in["mem"], in["mem"], in["key_padding_mask"]);
  });
}

TEST(GoldenAttention, DistinctQueryKeyValueNoBias) {
  check_module("mha_qkv", make_mha, [](Tape& t, const MultiheadAttention& mha, const Inputs& in) {
    return mha.forward(t, in["q"], in["k"], in["v"]);
  });
}

TransformerLayerOptions layer_options(const Json& c) {
  TransformerLayerOptions o;
  o.d_model = c["d_model"], o.heads = c["heads"], o.dim_feedforward = c["dim_feedforward"];
  o.dropout = real(c["dropout"].get<double>());
  o.activation = parse_activation(c["activation"].get<std::string>());
  o.layer_norm_eps = real(c["layer_norm_eps"].get<double>());
  o.batch_first = c["batch_first"], o.norm_first = c["norm_first"];
  return o;
}

TEST(GoldenAttention, TransformerEncoderLayer) {
  for (const char* name : {"encoder_layer_gelu", "encoder_layer_relu", "encoder_layer_prenorm"})
    check_module(
        name,
        [](const Json& c, ParamScope s, Rng& rng) { return TransformerEncoderLayer(s, layer_options(c), rng); },
        [](Tape& t, const TransformerEncoderLayer& layer, const Inputs& in) {
          return layer.forward(t, in["src"], padding(in));
        });
}

TEST(GoldenAttention, TransformerDecoderLayer) {
  for (const char* name : {"decoder_layer_gelu", "decoder_layer_masked"}) {
    AttentionMasks tgt_masks;
    check_module(
        name,
        [&](const Json& c, ParamScope s, Rng& rng) {
          tgt_masks.causal = c.value("tgt_causal", false);
          return TransformerDecoderLayer(s, layer_options(c), rng);
        },
        [&](Tape& t, const TransformerDecoderLayer& layer, const Inputs& in) {
          return layer.forward(t, in["tgt"], in["memory"], tgt_masks, padding(in, "memory_key_padding_mask"));
        });
  }
}

TEST(GoldenAttention, TimmViTBlock) {
  for (const char* name : {"vit_block", "vit_block_artic", "vit_block_padded"})
    check_module(
        name,
        [](const Json& c, ParamScope s, Rng& rng) {
          ViTBlockOptions o;
          o.dim = c["dim"], o.heads = c["heads"], o.mlp_hidden = c["mlp_hidden"], o.qkv_bias = c["qkv_bias"];
          o.proj_bias = c["proj_bias"], o.eps = real(c["eps"].get<double>());
          o.activation = parse_activation(c["activation"].get<std::string>());
          return ViTBlock(s, o, rng);
        },
        [](Tape& t, const ViTBlock& block, const Inputs& in) { return block.forward(t, in["x"], padding(in)); });
}

}  // namespace
}  // namespace pony::golden

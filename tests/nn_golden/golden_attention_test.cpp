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

MultiheadAttentionOptions mha_options(const nlohmann::json& c) {
  MultiheadAttentionOptions o;
  o.embed_dim = c["embed_dim"], o.heads = c["heads"], o.bias = c["bias"], o.batch_first = c["batch_first"];
  return o;
}

TEST(GoldenAttention, SelfAttentionPacked) {
  for (const char* name : {"mha_self", "mha_self_padded", "mha_self_causal"}) {
    SCOPED_TRACE(name);
    Fixture f(name);
    ParamStore s;
    Rng rng(1);
    MultiheadAttention mha(s.scope(""), mha_options(f.config()), rng);
    s.finalize();
    f.load_params(s);
    Tape t;
    const Var x = f.input(t, "x");
    const Var mask = f.has("in.key_padding_mask") ? f.input(t, "key_padding_mask") : Var{};
    f.check_layer(t, mha.forward(t, x, x, x, mask, f.config()["causal"]), s, {{"x", x}});
  }
}

TEST(GoldenAttention, CrossAttentionBatchFirst) {
  Fixture f("mha_cross");
  ParamStore s;
  Rng rng(1);
  MultiheadAttention mha(s.scope(""), mha_options(f.config()), rng);
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var q = f.input(t, "q"), mem = f.input(t, "mem"), mask = f.input(t, "key_padding_mask");
  f.check_layer(t, mha.forward(t, q, mem, mem, mask), s, {{"q", q}, {"mem", mem}});
}

TEST(GoldenAttention, DistinctQueryKeyValueNoBias) {
  Fixture f("mha_qkv");
  ParamStore s;
  Rng rng(1);
  MultiheadAttention mha(s.scope(""), mha_options(f.config()), rng);
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var q = f.input(t, "q"), k = f.input(t, "k"), v = f.input(t, "v");
  f.check_layer(t, mha.forward(t, q, k, v), s, {{"q", q}, {"k", k}, {"v", v}});
}

TransformerLayerOptions layer_options(const nlohmann::json& c) {
  TransformerLayerOptions o;
  o.d_model = c["d_model"], o.heads = c["heads"], o.dim_feedforward = c["dim_feedforward"];
  o.dropout = real(c["dropout"].get<double>());
  o.activation = parse_activation(c["activation"].get<std::string>());
  o.layer_norm_eps = real(c["layer_norm_eps"].get<double>());
  o.batch_first = c["batch_first"], o.norm_first = c["norm_first"];
  return o;
}

TEST(GoldenAttention, TransformerEncoderLayer) {
  for (const char* name : {"encoder_layer_gelu", "encoder_layer_relu", "encoder_layer_prenorm"}) {
    SCOPED_TRACE(name);
    Fixture f(name);
    ParamStore s;
    Rng rng(1);
    TransformerEncoderLayer layer(s.scope(""), layer_options(f.config()), rng);
    s.finalize();
    f.load_params(s);
    Tape t;
    const Var src = f.input(t, "src");
    AttentionMasks m;
    if (f.has("in.key_padding_mask")) m.key_padding_mask = f.input(t, "key_padding_mask");
    f.check_layer(t, layer.forward(t, src, m), s, {{"src", src}});
  }
}

TEST(GoldenAttention, TransformerDecoderLayer) {
  for (const char* name : {"decoder_layer_gelu", "decoder_layer_masked"}) {
    SCOPED_TRACE(name);
    Fixture f(name);
    ParamStore s;
    Rng rng(1);
    TransformerDecoderLayer layer(s.scope(""), layer_options(f.config()), rng);
    s.finalize();
    f.load_params(s);
    Tape t;
    const Var tgt = f.input(t, "tgt"), memory = f.input(t, "memory");
    AttentionMasks tm, mm;
    tm.causal = f.config().value("tgt_causal", false);
    if (f.has("in.memory_key_padding_mask")) mm.key_padding_mask = f.input(t, "memory_key_padding_mask");
    f.check_layer(t, layer.forward(t, tgt, memory, tm, mm), s, {{"tgt", tgt}, {"memory", memory}});
  }
}

TEST(GoldenAttention, TimmViTBlock) {
  for (const char* name : {"vit_block", "vit_block_artic", "vit_block_padded"}) {
    SCOPED_TRACE(name);
    Fixture f(name);
    const auto& c = f.config();
    ViTBlockOptions o;
    o.dim = c["dim"], o.heads = c["heads"], o.mlp_hidden = c["mlp_hidden"], o.qkv_bias = c["qkv_bias"];
    o.proj_bias = c["proj_bias"], o.eps = real(c["eps"].get<double>());
    o.activation = parse_activation(c["activation"].get<std::string>());
    ParamStore s;
    Rng rng(1);
    ViTBlock block(s.scope(""), o, rng);
    s.finalize();
    f.load_params(s);
    Tape t;
    const Var x = f.input(t, "x");
    AttentionMasks m;
    if (f.has("in.key_padding_mask")) m.key_padding_mask = f.input(t, "key_padding_mask");
    f.check_layer(t, block.forward(t, x, m), s, {{"x", x}});
  }
}

}  // namespace
}  // namespace pony::golden

// encoder.h: the image encoder (REFERENCE.md section 4), parameters under the scope "encoder".
//
// Two kinds (EncoderConfig.kind; "auto" picks "dino" when DINO token maps are available, i.e. the
// data came with cached ViT outputs, else "conv"):
// - "dino": FrameBatch.tokens [N,G,G,2C] are the frozen ViT-S/8's cached outputs, channel-last:
//   channels [0,C) = patch_out (final-LayerNorm tokens, no CLS), [C,2C) = patch_key (block 11's
//   keys, channel head*64 + d), C = token_dim, G = token_grid. Three heads:
//   feat_out = head(patch_out), feat_key = head(patch_key), pose_raw = head_pose(patch_key).
//   EncoderOutput.tokens is the patch_key half (the key token map Phi_t).
// - "conv": a learned stem over [rgb*2-1, feat16] ([N,H,W,19], the feat16 targets standing in for
//   DINO features, which are an input as well as a target in the reference too), log2(H/G)
//   stages of Conv4x4 s2 p1 + GroupNorm + LeakyReLU(0.2), widths conv_width * 2^i and token_dim
//   for the last, giving the token map [N,G,G,C]; the three heads all read it.
// Mirror-equivariant pose (mirror_pose, the config's pose.mirror_equivariant; not in the
// reference): pose_raw = (head(x) + mirror_pose_raw(head(flip_w x))) / 2, the pose head run on the
// image and on its horizontal mirror (for conv, the stem runs on the mirrored input too; for dino,
// the cached token map is mirrored, which is exact only as far as the ViT is flip-equivariant).
// Then the mirrored image gets exactly the mirrored pose: without it the pose head can explain
// every image from one side of the animal (the other side's images fitted with head and tail
// swapped, legal for a front/back-ambiguous silhouette), the collapse seen in docs/accept_cpu_horse.md.
// Heads: Encoder32 generalised to a G x G input (G a power of two >= 4): log2(G/4) stages of
// bias-free Conv4x4 s2 p1 + GroupNorm(nf/4) + LeakyReLU(0.2), then a bias-free Conv4x4 s1 p0 to
// cout, nf = feature_dim, same parameter names as nn/conv.h's Encoder32 ("network.<i>"); at G = 32
// it is Encoder32 exactly. Names: encoder.{stem.<i>,feat_out,feat_key,pose}.network.*.
#pragma once
#include <string>
#include <vector>

#include "core/config/run_config.h"
#include "core/model/model_types.h"
#include "nn/conv.h"

PONY_NS_BEGIN

// "dino" or "conv" for a configured kind; dino_tokens says whether the data carries ViT tokens.
// Throws for an unknown kind.
std::string resolve_encoder_kind(const std::string& kind, bool dino_tokens);

// Encoder32 for a G x G token map (see above).
class TokenHead {
 public:
  TokenHead() = default;
  TokenHead(ParamScope scope, int64_t cin, int64_t cout, int64_t nf, int grid, Rng& rng);
  Var forward(const ParamVars& pv, Var x) const;  // [N,cin,G,G] -> [N,cout]

 private:
  std::vector<Conv2d> conv_;
  std::vector<GroupNorm> norm_;
  int64_t cin_ = 0;
  int grid_ = 0;
};

class Encoder {
 public:
  static constexpr int kPoseOutputs = 19;
  // image_size: the frames' side (conv kind); dino_tokens: for kind "auto".
  Encoder(ParamStore& store, const config::EncoderConfig& config, int image_size, bool dino_tokens, Rng& rng,
          bool mirror_pose = false);
  EncoderOutput forward(const ParamVars& pv, const FrameBatch& batch) const;
  const std::string& kind() const { return kind_; }
  const config::EncoderConfig& config() const { return config_; }
  bool mirror_pose() const { return mirror_pose_; }

 private:
  Var stem(const ParamVars& pv, Var rgb, Var feat) const;  // [N,S,S,3], [N,S,S,16] -> [N,C,G,G]

  config::EncoderConfig config_;
  std::string kind_;
  int image_size_ = 0;
  bool mirror_pose_ = false;
  std::vector<Conv2d> stem_conv_;
  std::vector<GroupNorm> stem_norm_;
  TokenHead feat_out_, feat_key_, pose_;
};

inline EncoderOutput encode(const ParamVars& pv, const Encoder& encoder, const FrameBatch& batch) {
  return encoder.forward(pv, batch);
}

PONY_NS_END

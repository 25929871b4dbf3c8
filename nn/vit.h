// vit.h: DINO's VisionTransformer (ViT-S/8 by default: 12 blocks, dim 384, 6 heads, MLP 1536,
// patch 8, a CLS token), with timm/DINO state_dict names, and the bicubic resampling of its
// position embedding (REFERENCE.md section 4).
//
// Shapes: images [N, 3, H, W] (PyTorch's layout) with RGB in [0, 1]; the model maps them to
// [-1, 1] with x*2-1 (the training encoder's preprocessing, no ImageNet normalisation). H and W
// are cut down to multiples of the patch, as the stride-p convolution does. Outputs are channel
// last: tokens and keys [N, h, w, dim] with h = H / patch, w = W / patch; cls [N, dim].
//
// Parameters (names under the scope): cls_token [1,1,dim], pos_embed [1, 1+G*G, dim] (G = the
// pretraining grid, 28 for 224/8), patch_embed.proj.weight [dim,3,p,p] and .bias [dim],
// blocks.{i}.* (ViTBlock, transformer.h), norm.weight/bias [dim].
//
// Forward (DINO's vision_transformer.py): x = [cls; patchify(2x-1) W^T + b] + pos, the blocks,
// final LayerNorm. keys = the key third of block k's qkv = W_qkv norm1(x_k) + b_qkv, recomputed
// from that block's input (the reference hooks the same tensor), channel head*head_dim + d.
//
// Position embedding: the G x G patch part is resampled to h x w with PyTorch's bicubic
// (F.interpolate mode='bicubic', align_corners=false, A = -0.75, indices clamped at the border).
// DINO passes scale_factor = (h + 0.1) / G rather than a size, and PyTorch then maps
// src = (dst + 0.5) / scale - 0.5, i.e. uses G / (h + 0.1) instead of G / h: kDinoScaleFactor
// reproduces that; kTargetSize is the plain size= mapping (src = (dst + 0.5) * G / h - 0.5).
// As in DINO, a grid equal to G x G uses the embedding unchanged.
#pragma once
#include <cstdint>
#include <vector>

#include "nn/transformer.h"

PONY_NS_BEGIN

// ---- bicubic resampling (PyTorch upsample_bicubic2d, align_corners = false) ----

// The [out, in] matrix of 1-D weights: out = M in. scale_factor > 0 is F.interpolate's
// scale_factor (out / in, used as given in the source mapping); 0 means size= (scale in / out).
std::vector<double> bicubic_weights(int64_t in, int64_t out, double scale_factor = 0);
// F.interpolate's output size for a scale factor: floor(in * scale_factor).
int64_t bicubic_output_size(int64_t in, double scale_factor);
// x [H, W, C] (channel last) -> [out_h, out_w, C]; scale factors as for bicubic_weights.
Tensor resize_bicubic(const Tensor& x, int64_t out_h, int64_t out_w, double scale_h = 0, double scale_w = 0);
// The same on the tape (two matmuls with the weight matrices; gradient to x).
Var resize_bicubic(Var x, int64_t out_h, int64_t out_w, double scale_h = 0, double scale_w = 0);

// ---- the model ----

enum class PosEmbedResize { kDinoScaleFactor, kTargetSize };

struct ViTOptions {
  int64_t depth = 12;
  int64_t dim = 384;
  int64_t heads = 6;
  int64_t mlp_hidden = 1536;
  int64_t patch = 8;
  int64_t in_channels = 3;
  int64_t pos_grid = 28;  // pos_embed holds pos_grid^2 patch entries plus the CLS entry
  real eps = real(1e-6);
  bool map_to_pm1 = true;  // x*2-1 on the input
  PosEmbedResize resize = PosEmbedResize::kDinoScaleFactor;
  int64_t key_block = -1;  // block whose keys are returned; -1: the last
};

struct ViTOutputs {
  Var tokens;  // [N, h, w, dim] final-norm patch tokens (patch_out)
  Var keys;    // [N, h, w, dim] keys of block key_block (patch_key)
  Var cls;     // [N, dim] final-norm CLS token
};

class ViT {
 public:
  ViT() = default;
  // Initialised as DINO: cls_token and pos_embed N(0, 0.02^2) (DINO truncates at 2 sigma; not
  // needed for random benchmarks), the patch projection with PyTorch's conv default, the blocks
  // as timm, unit norms.
  ViT(ParamScope scope, const ViTOptions& o, Rng& rng);
  ViTOutputs forward(const ParamVars& pv, Var images) const;
  // [1, 1 + gh*gw, dim]: the CLS entry, then the resampled patch entries in row-major order.
  Var position_embedding(const ParamVars& pv, int64_t gh, int64_t gw) const;
  const ViTOptions& options() const { return o_; }
  const std::string& prefix() const { return prefix_; }

 private:
  ViTOptions o_;
  std::string prefix_;
  ParamStore* store_ = nullptr;
  Param *cls_ = nullptr, *pos_ = nullptr, *patch_w_ = nullptr, *patch_b_ = nullptr;
  std::vector<ViTBlock> blocks_;
  Param *key_norm_w_ = nullptr, *key_norm_b_ = nullptr, *key_qkv_w_ = nullptr, *key_qkv_b_ = nullptr;
  LayerNorm norm_;
};

PONY_NS_END

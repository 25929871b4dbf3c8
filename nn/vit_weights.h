// vit_weights.h: DINO / timm ViT weights from a safetensors file into a ViT (vit.h).
//
// Names (no prefix, as DINO's and timm's state_dicts): cls_token, pos_embed,
// patch_embed.proj.weight/bias, blocks.{i}.norm1.weight/bias, blocks.{i}.attn.qkv.weight/bias,
// blocks.{i}.attn.proj.weight/bias, blocks.{i}.norm2.*, blocks.{i}.mlp.fc1.*, blocks.{i}.mlp.fc2.*,
// norm.weight/bias. Any float dtype the safetensors reader decodes (F32, F16, BF16, F64) is accepted.
// The file must match the model exactly: a missing tensor, an unknown one or a wrong shape is an
// error naming the tensor and the file, raised before any parameter is changed.
//
// The architecture is read from the shapes (depth = number of blocks, dim, MLP width, patch,
// channels, position grid = sqrt(pos_embed entries - 1)); the head count is not visible in the
// shapes and comes from the metadata key "num_heads" when present, else dim / 64 (DINO's and
// timm's head width for ViT-S and ViT-B). A .pth checkpoint must first be converted, e.g.
// safetensors.torch.save_file(torch.load(pth), out) with the tensors made contiguous.
#pragma once
#include <memory>
#include <string>

#include "nn/safetensors.h"
#include "nn/vit.h"

PONY_NS_BEGIN

// The architecture of the weights in `st` (defaults of ViTOptions for what shapes do not say).
ViTOptions vit_options_from(const SafeTensors& st);

// Copies the file's tensors into the parameters of `vit` (registered in `store`, finalized).
void load_vit_weights(const SafeTensors& st, const ViT& vit, ParamStore& store);

// A ViT built from a weights file with its own parameter store.
struct PretrainedViT {
  ParamStore store;
  ViT vit;
};
// Reads `path`, infers the options (overriding only resize and map_to_pm1 from `base`), builds and
// loads the model.
std::unique_ptr<PretrainedViT> load_pretrained_vit(const std::string& path, const ViTOptions& base = {});

PONY_NS_END

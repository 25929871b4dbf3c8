// vit_features.h: DINO ViT features of images, and the PCA-16 feat16 maps of DATA.md made from
// them, shared by `pony features` and `pony prep --weights`.
//
// PCA as the reference's extractor (REFERENCE.md 1.3): descriptors are L2-normalised; with masks
// the PCA is fitted on foreground patches only and background patches are zeroed before the
// per-pixel normalisation (so they stay 0, byte 127); without masks it is fitted on every patch.
// A patch is foreground when the fraction of its mask pixels that are foreground (> 229, DATA.md),
// i.e. the binary mask area-averaged onto the token grid, exceeds 0.5. Projections are
// L2-normalised per pixel; fewer than 16 components leave the remaining channels at 0. The fit
// needs only sums over patches; maps are kept for the writing pass up to 1 GiB, later ones are
// recomputed. Input images are resized (bicubic) to size x size and mapped by the ViT to [-1, 1]
// (x*2-1, the training encoder's preprocessing; the reference extractor's stride-4 patches and
// ImageNet normalisation are not reproduced, so the features match the encoder's Phi_t).
// Maps are channel last, [h * w, dim] row-major, as the ViT returns them.
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "nn/vit_weights.h"

namespace pony::features {

struct FeatureMaps {
  int h = 0, w = 0;
  std::vector<float> tokens, keys;  // [h * w, dim] each: final-norm tokens, last block's keys
};

// The ViT on one RGB image file (8-bit RGB or grey), resized to size x size first.
FeatureMaps run_vit(PretrainedViT& model, const std::filesystem::path& image, int size);

// Per patch of the h x w grid: 1 where more than half the mask's pixels are foreground. The mask
// must have the image's size; it is resized to size x size with it.
std::vector<uint8_t> foreground_patches(const std::filesystem::path& mask, const std::filesystem::path& image,
                                        int size, int patch, int h, int w);

struct Pca {
  std::vector<float> mean, components, eigenvalues;  // [D], [K, D] row-major, [K]
  int64_t fitted_patches = 0, patches = 0;
};

// One image of a feat16 run: its mask (empty path: every patch is fitted, none zeroed) and the
// PNG to write.
struct Feat16Job {
  std::filesystem::path image, mask, out;
};

struct Feat16Options {
  int size = 256;
  int components = 16;  // K <= 16
  bool keys = true;     // fit on the keys (true) or the final-norm tokens
  // Called after each image's ViT pass (index, count, first pass?), e.g. for progress output.
  std::function<void(size_t, size_t, bool)> on_image;
};

// Two passes over the jobs: statistics and the fit, then projection and atomic PNG writes.
// Jobs must all have masks or none. Returns the fitted PCA (for pca.safetensors).
Pca write_feat16(PretrainedViT& model, const std::vector<Feat16Job>& jobs, const Feat16Options& options);

// NumPy .npy (version 1.0) bytes of a float32 array.
std::string npy_float32(const std::vector<float>& data, const std::vector<int64_t>& shape);
// [h * w, dim] -> [dim, h, w].
std::vector<float> channel_first(const std::vector<float>& values, int h, int w, int64_t dim);

}  // namespace pony::features

// features_command.cpp: `pony features`: the DINO ViT (nn/vit.h) on images, writing per image
// either both maps as NumPy files, <name>_tokens.npy (final-norm patch tokens) and <name>_keys.npy
// (the last block's keys), float32 channel first [dim, h, w] (384x32x32 for ViT-S/8 at 256, the
// encoder's patch_out / patch_key layout of REFERENCE.md section 4, channel = head*64 + d), or,
// with --pca K, PCA-K features of one map (--facet) as <name>_feat16.png (DATA.md encoding) plus
// the fitted pca.safetensors.
//
// Image names: the file stem, without a trailing "_rgb", so a dataset sequence's 0001_rgb.png
// gives 0001_feat16.png beside the layout of DATA.md. A directory contributes its .png/.jpg
// files (not recursively), skipping *_mask and *_feat16 images.
//
// The ViT pass, the PCA and the feat16 writing live in core/features/vit_features.h (shared with
// pony prep --weights); this file parses options, finds images and masks, and writes the files.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "autodiff/tape.h"
#include "autodiff/thread_pool.h"
#include "cli.h"
#include "core/data/dataset_format.h"
#include "nn/safetensors.h"
#include "core/features/vit_features.h"
#include "nn/vit_weights.h"

namespace pony::cli {

namespace {

namespace fs = std::filesystem;

void print_help() {
  std::printf(
      "usage: pony features --weights W.safetensors --images DIR|FILE [FILE...] --out DIR\n"
      "                     [--size 256] [--pca K [--facet key|token] [--masks DIR]]\n"
      "Runs the DINO ViT encoder on images and writes per image either <name>_tokens.npy\n"
      "(final-norm patch tokens) and <name>_keys.npy (the last block's keys), float32, channel\n"
      "first [dim, h, w] (384x32x32 for ViT-S/8 at 256), or, with --pca, <name>_feat16.png plus\n"
      "pca.safetensors. <name> is the image's stem without a trailing _rgb.\n"
      "  --weights PATH   ViT weights (timm/DINO names, safetensors; see nn/vit_weights.h)\n"
      "  --images PATH    an image or a directory of .png/.jpg images; further image paths may\n"
      "                   follow as plain arguments\n"
      "  --out DIR        output directory (created)\n"
      "  --size S         images are resized (bicubic) to S x S first (default 256 -> 32x32 tokens)\n"
      "  --pca K          fit a PCA with K <= 16 components on the L2-normalised patches of all\n"
      "                   images, L2-normalise the projections per pixel and write the feat16\n"
      "                   PNGs (DATA.md); without --masks the fit uses every patch\n"
      "  --facet F        the map the PCA uses: key (the last block's keys, default) or token\n"
      "  --masks DIR      with --pca: fit on foreground patches only and write background patches\n"
      "                   as 0. The mask of <name> is DIR/<name>_mask.png or DIR/<name>.png, the\n"
      "                   image's size; a patch is foreground when more than half its mask pixels\n"
      "                   are > 229\n"
      "Input: RGB mapped to [-1, 1] (x*2-1), as the training encoder does.\n");
}

bool has_image_ext(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return e == ".png" || e == ".jpg" || e == ".jpeg";
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string image_name(const fs::path& p) {
  std::string s = p.stem().string();
  if (ends_with(s, "_rgb")) s.resize(s.size() - 4);
  return s;
}

std::vector<fs::path> collect_images(const std::vector<std::string>& inputs) {
  std::vector<fs::path> out;
  for (const std::string& in : inputs) {
    const fs::path p(in);
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      std::vector<fs::path> found;
      for (const auto& e : fs::directory_iterator(p)) {
        const std::string stem = e.path().stem().string();
        if (e.is_regular_file() && has_image_ext(e.path()) && !ends_with(stem, "_mask") && !ends_with(stem, "_feat16"))
          found.push_back(e.path());
      }
      PONY_CHECK(!found.empty(), "directory ", in, " holds no .png or .jpg images");
      std::sort(found.begin(), found.end());
      out.insert(out.end(), found.begin(), found.end());
    } else {
      PONY_CHECK(fs::is_regular_file(p, ec), "image ", in, " does not exist");
      out.push_back(p);
    }
  }
  std::map<std::string, fs::path> seen;
  for (const fs::path& p : out) {
    auto [it, fresh] = seen.emplace(image_name(p), p);
    PONY_CHECK(fresh, "images ", it->second.string(), " and ", p.string(), " both give the name '",
               it->first, "'");
  }
  return out;
}

// DIR/<name>_mask.png, else DIR/<name>.png (never the image itself, when DIR holds the images).
fs::path find_mask(const fs::path& dir, const fs::path& image) {
  const std::string name = image_name(image);
  const fs::path candidates[] = {dir / (name + "_mask.png"), dir / (name + ".png")};
  std::error_code ec;
  for (const fs::path& c : candidates)
    if (fs::is_regular_file(c, ec) && !fs::equivalent(c, image, ec)) return c;
  throw_error("no mask for image ", image.string(), " in ", dir.string(), " (looked for ", candidates[0].string(),
              " and ", candidates[1].string(), ")");
}

}  // namespace

int features_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  Args args(argv, {}, {"weights", "images", "out", "size", "pca", "facet", "masks"}, "features");
  const auto weights = args.get("weights"), images = args.get("images"), out = args.get("out");
  PONY_CHECK(weights && images && out, "--weights, --images and --out are required (see --help)");
  const int size = args.get_int("size", 256);
  const int k = args.get_int("pca", 0);
  const std::string facet = args.get("facet").value_or("key");
  const auto masks = args.get("masks");
  PONY_CHECK(facet == "key" || facet == "token", "--facet '", facet, "', expected key or token");
  PONY_CHECK(args.has("pca") ? (k >= 1 && k <= data::kFeatureChannels) : true, "--pca ", k,
             " must be in [1, ", data::kFeatureChannels, "] (the feat16 PNG holds 16 channels)");
  PONY_CHECK(args.has("pca") || !(args.has("facet") || masks),
             "--facet and --masks apply to --pca only (without it both maps are written)");
  PONY_CHECK(size >= 1 && size <= 4096, "--size ", size, " must be in [1, 4096]");
  std::error_code ec;
  PONY_CHECK(!masks || fs::is_directory(*masks, ec), "--masks ", masks.value_or(""), " is not a directory");
  std::vector<std::string> inputs = {*images};
  inputs.insert(inputs.end(), args.positional().begin(), args.positional().end());
  const std::vector<fs::path> files = collect_images(inputs);
  std::vector<fs::path> mask_files;
  if (masks)  // all looked up before any work, so that a missing one fails at once
    for (const fs::path& f : files) mask_files.push_back(find_mask(*masks, f));

  auto model = load_pretrained_vit(*weights);
  const int64_t patch = model->vit.options().patch, dim = model->vit.options().dim;
  PONY_CHECK(size >= patch && size <= 4096, "--size ", size, " must be in [", patch, ", 4096]");
  PONY_CHECK(k <= dim, "--pca ", k, " exceeds the feature width ", dim);
  // Masks are checked against their images before the output directory exists, so that a bad
  // one leaves nothing behind (write_feat16 checks them again; it is cheap).
  for (size_t i = 0; i < mask_files.size(); ++i)
    features::foreground_patches(mask_files[i], files[i], size, int(patch), int(size / patch), int(size / patch));
  const fs::path out_dir(*out);
  fs::create_directories(out_dir, ec);
  PONY_CHECK(fs::is_directory(out_dir), "cannot create the output directory ", out_dir.string(),
             ec ? ": " + ec.message() : "");

  if (k == 0) {
    for (size_t i = 0; i < files.size(); ++i) {
      const features::FeatureMaps f = features::run_vit(*model, files[i], size);
      std::fprintf(stderr, "pony features: %zu/%zu %s -> %lldx%dx%d\n", i + 1, files.size(), files[i].string().c_str(),
                   static_cast<long long>(dim), f.h, f.w);
      const std::vector<int64_t> shape = {dim, f.h, f.w};
      const std::string name = image_name(files[i]);
      data::write_text_atomic(out_dir / (name + "_tokens.npy"),
                              features::npy_float32(features::channel_first(f.tokens, f.h, f.w, dim), shape));
      data::write_text_atomic(out_dir / (name + "_keys.npy"),
                              features::npy_float32(features::channel_first(f.keys, f.h, f.w, dim), shape));
    }
  } else {
    std::vector<features::Feat16Job> jobs;
    for (size_t i = 0; i < files.size(); ++i)
      jobs.push_back({files[i], masks ? mask_files[i] : fs::path(), out_dir / (image_name(files[i]) + "_feat16.png")});
    features::Feat16Options fo;
    fo.size = size;
    fo.components = k;
    fo.keys = facet == "key";
    fo.on_image = [&](size_t i, size_t n, bool first_pass) {
      if (first_pass)
        std::fprintf(stderr, "pony features: %zu/%zu %s\n", i + 1, n, files[i].string().c_str());
    };
    const features::Pca pca = features::write_feat16(*model, jobs, fo);
    SafeTensorsWriter w;
    w.add("mean", Shape{dim}, pca.mean);
    w.add("components", Shape{k, dim}, pca.components);
    w.add("eigenvalues", Shape{k}, pca.eigenvalues);
    w.set_metadata("facet", facet);
    w.set_metadata("size", std::to_string(size));
    w.set_metadata("images", std::to_string(files.size()));
    w.set_metadata("input_l2_normalised", "true");
    w.set_metadata("fitted_on", masks ? "foreground" : "all");
    w.set_metadata("fitted_patches", std::to_string(pca.fitted_patches));
    w.set_metadata("patches", std::to_string(pca.patches));
    w.set_metadata("weights", fs::path(*weights).filename().string());
    w.write((out_dir / "pca.safetensors").string());
  }
  std::printf("pony features: %zu images -> %s (%s)\n", files.size(), out_dir.string().c_str(),
              k > 0 ? ("PCA-" + std::to_string(k) + " feat16 PNGs").c_str() : "token and key maps (.npy)");
  return 0;
}

}  // namespace pony::cli

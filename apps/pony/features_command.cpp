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
// PCA as the reference's extractor (REFERENCE.md 1.3): descriptors are L2-normalised; with
// --masks the PCA is fitted on foreground patches only and background patches are zeroed before
// the per-pixel normalisation (so they stay 0, byte 127); without --masks it is fitted on every
// patch and none is zeroed. A patch is foreground when the fraction of its mask pixels that are
// foreground (> 229, as DATA.md defines mask pixels), i.e. the binary mask area-averaged onto the
// token grid, exceeds 0.5. The mask of image <name> is <name>_mask.png, else <name>.png, in the
// masks directory, and must have the image's size (it is resized to --size with it). Projections
// are L2-normalised per pixel; fewer than 16 components leave the remaining channels at 0. The
// fit needs only sums over patches; maps are kept for the writing pass up to 1 GiB, later ones
// are recomputed. The reference extractor's stride-4 patches and ImageNet normalisation are not
// reproduced: this is the training encoder (stride 8, x*2-1), so its features match Phi_t.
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

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "autodiff/tape.h"
#include "autodiff/thread_pool.h"
#include "cli.h"
#include "core/data/dataset_format.h"
#include "nn/safetensors.h"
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

// NumPy .npy version 1.0: magic, header length, a Python dict padded to a multiple of 64 bytes.
std::string npy_float32(const std::vector<float>& data, const std::vector<int64_t>& shape) {
  std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (";
  for (size_t i = 0; i < shape.size(); ++i) dict += std::to_string(shape[i]) + (shape.size() == 1 || i + 1 < shape.size() ? ", " : "");
  dict += "), }";
  const size_t unpadded = 10 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict += '\n';
  std::string out = "\x93NUMPY";
  out += char(1);
  out += char(0);
  out += char(dict.size() & 0xff);
  out += char(dict.size() >> 8);
  out += dict;
  const size_t at = out.size();
  out.resize(at + data.size() * sizeof(float));
  std::memcpy(out.data() + at, data.data(), data.size() * sizeof(float));  // little endian host
  return out;
}

// Both maps of one image, channel last as the ViT returns them: [h, w, dim].
struct FeatureMaps {
  std::string name;
  int h = 0, w = 0;
  std::vector<float> tokens, keys;
};

// [h, w, dim] -> [dim, h, w].
std::vector<float> channel_first(const std::vector<float>& v, int h, int w, int64_t dim) {
  std::vector<float> out(v.size());
  const int64_t hw = int64_t(h) * w;
  for (int64_t p = 0; p < hw; ++p)
    for (int64_t c = 0; c < dim; ++c) out[size_t(c * hw + p)] = v[size_t(p * dim + c)];
  return out;
}

cv::Mat read_rgb(const fs::path& path) {
  cv::Mat rgb = data::read_image_rgb(path);
  if (rgb.channels() == 1) cv::cvtColor(rgb, rgb, cv::COLOR_GRAY2RGB);
  PONY_CHECK(rgb.channels() == 3, path.string(), ": expected an RGB or grey image");
  return rgb;
}

FeatureMaps run_image(PretrainedViT& m, const fs::path& path, int size) {
  const cv::Mat rgb = read_rgb(path);
  cv::Mat img = rgb;
  if (rgb.rows != size || rgb.cols != size) cv::resize(rgb, img, cv::Size(size, size), 0, 0, cv::INTER_CUBIC);
  Tensor x(Shape{1, 3, size, size});
  for (int y = 0; y < size; ++y) {
    const uint8_t* row = img.ptr<uint8_t>(y);
    for (int xx = 0; xx < size; ++xx)
      for (int c = 0; c < 3; ++c) x[(int64_t(c) * size + y) * size + xx] = real(row[3 * xx + c]) / real(255);
  }
  NoGradGuard ng;
  Tape tape;
  const ViTOutputs o = m.vit.forward(tape, tape.constant(x));
  FeatureMaps f;
  f.name = image_name(path);
  f.h = int(o.tokens.shape()[1]);
  f.w = int(o.tokens.shape()[2]);
  f.tokens.assign(o.tokens.data(), o.tokens.data() + o.tokens.numel());
  f.keys.assign(o.keys.data(), o.keys.data() + o.keys.numel());
  return f;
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

// Per patch of the h x w token grid: 1 when more than half its mask pixels are foreground. The
// mask goes through the image's geometry: resized to size x size, cut to whole patches.
std::vector<uint8_t> foreground_patches(const fs::path& mask_path, const fs::path& image, int size, int patch,
                                        int h, int w) {
  const cv::Mat mask = data::read_image_grey(mask_path);
  const cv::Mat rgb = read_rgb(image);
  PONY_CHECK(mask.rows == rgb.rows && mask.cols == rgb.cols, "mask ", mask_path.string(), " is ", mask.cols, "x",
             mask.rows, ", expected the size of its image ", image.string(), " (", rgb.cols, "x", rgb.rows, ")");
  cv::Mat fg;
  mask.convertTo(fg, CV_32F);
  cv::threshold(fg, fg, 229.0, 1.0, cv::THRESH_BINARY);  // DATA.md: foreground > 229
  if (fg.rows != size || fg.cols != size) cv::resize(fg, fg, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  std::vector<uint8_t> out(size_t(h) * size_t(w));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double mean = cv::mean(fg(cv::Rect(x * patch, y * patch, patch, patch)))[0];
      out[size_t(y) * size_t(w) + size_t(x)] = mean > 0.5 ? 1 : 0;
    }
  return out;
}

void l2_normalise_rows(float* p, int64_t rows, int64_t dim) {
  for (int64_t r = 0; r < rows; ++r) {
    double s = 0;
    for (int64_t c = 0; c < dim; ++c) s += double(p[r * dim + c]) * p[r * dim + c];
    const float inv = s > 0 ? float(1 / std::sqrt(s)) : 0.f;
    for (int64_t c = 0; c < dim; ++c) p[r * dim + c] *= inv;
  }
}

struct Pca {
  std::vector<float> mean, components, eigenvalues;  // [D], [K, D] row-major, [K]
};

// Sums over the fitted patches (in double) so that maps need not stay in memory for the fit.
struct PcaStats {
  Eigen::VectorXd sum;
  Eigen::MatrixXd gram;
  int64_t n = 0;
  explicit PcaStats(int64_t dim) : sum(Eigen::VectorXd::Zero(dim)), gram(Eigen::MatrixXd::Zero(dim, dim)) {}
  // values [rows, dim]; fit[r] == 0 leaves row r out (an empty `fit` takes every row).
  void add(const std::vector<float>& values, const std::vector<uint8_t>& fit) {
    const int64_t dim = sum.size(), rows = int64_t(values.size()) / dim;
    Eigen::MatrixXd xd(rows, dim);
    int64_t used = 0;
    for (int64_t r = 0; r < rows; ++r) {
      if (!fit.empty() && !fit[size_t(r)]) continue;
      for (int64_t c = 0; c < dim; ++c) xd(used, c) = double(values[size_t(r * dim + c)]);
      ++used;
    }
    const auto x = xd.topRows(used);
    sum += x.colwise().sum().transpose();
    gram.noalias() += x.transpose() * x;
    n += used;
  }
};

Pca fit_pca(const PcaStats& st, int k) {
  const int64_t dim = st.sum.size(), n = st.n;
  PONY_CHECK(n > k, "--pca ", k, " needs more than ", k, " patches to fit on, the images give ", n);
  const Eigen::VectorXd mean = st.sum / double(n);
  const Eigen::MatrixXd cov = (st.gram - double(n) * mean * mean.transpose()) / double(n - 1);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov);
  PONY_CHECK(es.info() == Eigen::Success, "the PCA's eigen decomposition failed");
  Pca p;
  p.mean.assign(mean.data(), mean.data() + dim);
  for (int j = 0; j < k; ++j) {
    const int64_t col = dim - 1 - j;  // eigenvalues ascend
    Eigen::VectorXd v = es.eigenvectors().col(col);
    Eigen::Index big = 0;
    v.cwiseAbs().maxCoeff(&big);
    if (v[big] < 0) v = -v;  // a fixed sign, so that reruns give the same PNGs
    for (int64_t c = 0; c < dim; ++c) p.components.push_back(float(v[c]));
    p.eigenvalues.push_back(float(std::max(0.0, es.eigenvalues()[col])));
  }
  return p;
}

// Maps kept between the PCA's two passes; beyond this many bytes they are recomputed instead.
constexpr size_t kKeepBytes = size_t(1) << 30;

}  // namespace

int features_main(const std::vector<std::string>& argv) {
  for (const auto& a : argv)
    if (a == "--help" || a == "-h") {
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
  // Foreground patches per image (empty: every patch, no --masks), before anything is written.
  // Images are resized to size x size, so the token grid is (size / patch)^2 for all.
  const int grid_side = int(size / patch);
  std::vector<std::vector<uint8_t>> fg(files.size());
  for (size_t i = 0; i < mask_files.size(); ++i)
    fg[i] = foreground_patches(mask_files[i], files[i], size, int(patch), grid_side, grid_side);
  const fs::path out_dir(*out);
  fs::create_directories(out_dir, ec);
  PONY_CHECK(fs::is_directory(out_dir), "cannot create the output directory ", out_dir.string(),
             ec ? ": " + ec.message() : "");

  auto compute = [&](size_t i, bool log) {
    FeatureMaps f = run_image(*model, files[i], size);
    if (log)
      std::fprintf(stderr, "pony features: %zu/%zu %s -> %lldx%dx%d\n", i + 1, files.size(),
                   files[i].string().c_str(), static_cast<long long>(dim), f.h, f.w);
    return f;
  };
  if (k == 0) {
    for (size_t i = 0; i < files.size(); ++i) {
      const FeatureMaps f = compute(i, true);
      const std::vector<int64_t> shape = {dim, f.h, f.w};
      data::write_text_atomic(out_dir / (f.name + "_tokens.npy"),
                              npy_float32(channel_first(f.tokens, f.h, f.w, dim), shape));
      data::write_text_atomic(out_dir / (f.name + "_keys.npy"),
                              npy_float32(channel_first(f.keys, f.h, f.w, dim), shape));
    }
  } else {
    // Pass 1: the statistics (keeping maps while they fit), then the fit; pass 2: project, write.
    // The PCA's map, L2-normalised per patch, [h * w, dim].
    const bool keys = facet == "key";
    auto facet_map = [&](size_t i, bool log) {
      FeatureMaps f = compute(i, log);
      std::vector<float> v = std::move(keys ? f.keys : f.tokens);
      l2_normalise_rows(v.data(), int64_t(f.h) * f.w, dim);
      return std::make_pair(std::move(f), std::move(v));
    };
    PcaStats stats(dim);
    std::vector<std::vector<float>> kept(files.size());
    size_t kept_bytes = 0;
    int64_t patches = 0;
    for (size_t i = 0; i < files.size(); ++i) {
      auto [f, v] = facet_map(i, true);
      PONY_CHECK(f.h == grid_side && f.w == grid_side, "features: ", files[i].string(), " gave a ", f.h, "x", f.w,
                 " token grid, expected ", grid_side, "x", grid_side);
      stats.add(v, fg[i]);
      patches += int64_t(f.h) * f.w;
      const size_t bytes = v.size() * sizeof(float);
      if (kept_bytes + bytes <= kKeepBytes) {
        kept_bytes += bytes;
        kept[i] = std::move(v);
      }
    }
    const Pca pca = fit_pca(stats, k);
    for (size_t i = 0; i < files.size(); ++i) {
      const std::vector<float> v = kept[i].empty() ? facet_map(i, false).second : std::move(kept[i]);
      const int h = grid_side, w = grid_side;
      const int64_t rows = int64_t(h) * w;
      std::vector<float> feat(static_cast<size_t>(rows * data::kFeatureChannels), 0.f);
      for (int64_t r = 0; r < rows; ++r) {
        if (!fg[i].empty() && !fg[i][size_t(r)]) continue;  // background: zeroed, stays 0
        const float* x = v.data() + r * dim;
        for (int j = 0; j < k; ++j) {
          double s = 0;
          for (int64_t c = 0; c < dim; ++c) s += double(x[c] - pca.mean[size_t(c)]) * pca.components[size_t(j * dim + c)];
          feat[size_t(r * data::kFeatureChannels + j)] = float(s);
        }
      }
      l2_normalise_rows(feat.data(), rows, data::kFeatureChannels);
      data::write_image_atomic(out_dir / (image_name(files[i]) + "_feat16.png"), data::encode_feat16(feat.data(), h, w));
    }
    SafeTensorsWriter w;
    w.add("mean", Shape{dim}, pca.mean);
    w.add("components", Shape{k, dim}, pca.components);
    w.add("eigenvalues", Shape{k}, pca.eigenvalues);
    w.set_metadata("facet", facet);
    w.set_metadata("size", std::to_string(size));
    w.set_metadata("images", std::to_string(files.size()));
    w.set_metadata("input_l2_normalised", "true");
    w.set_metadata("fitted_on", masks ? "foreground" : "all");
    w.set_metadata("fitted_patches", std::to_string(stats.n));
    w.set_metadata("patches", std::to_string(patches));
    w.set_metadata("weights", fs::path(*weights).filename().string());
    w.write((out_dir / "pca.safetensors").string());
  }
  std::printf("pony features: %zu images -> %s (%s)\n", files.size(), out_dir.string().c_str(),
              k > 0 ? ("PCA-" + std::to_string(k) + " feat16 PNGs").c_str() : "token and key maps (.npy)");
  return 0;
}

}  // namespace pony::cli

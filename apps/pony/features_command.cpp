// features_command.cpp: `pony features`: the DINO ViT (nn/vit.h) on images, writing per image
// either the token map <name>_tokens.npy (float32 [h, w, dim], channel last) or, with --pca K,
// PCA-K features as <name>_feat16.png (DATA.md encoding) plus the fitted pca.safetensors.
//
// Image names: the file stem, without a trailing "_rgb", so a dataset sequence's 0001_rgb.png
// gives 0001_feat16.png beside the layout of DATA.md. A directory contributes its .png/.jpg
// files (not recursively), skipping *_mask and *_feat16 images.
//
// PCA as the reference's extractor (REFERENCE.md 1.3): descriptors are L2-normalised, the PCA is
// fitted over every token of every image (no masks: foreground-agnostic), and the projections
// are L2-normalised per pixel. Fewer than 16 components leave the remaining channels at 0. The
// fit needs only sums over tokens; maps are kept for the writing pass up to 1 GiB, later ones are
// recomputed. The reference extractor's stride-4 patches and ImageNet normalisation are not
// reproduced: this is the training encoder (stride 8, x*2-1), so its features match Phi_t.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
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
      "                     [--size 256] [--pca K] [--facet key|token]\n"
      "Runs the DINO ViT encoder on images and writes per image either <name>_tokens.npy\n"
      "(float32 [h, w, dim]) or, with --pca, <name>_feat16.png plus pca.safetensors.\n"
      "  --weights PATH   ViT weights (timm/DINO names, safetensors; see nn/vit_weights.h)\n"
      "  --images PATH    an image or a directory of .png/.jpg images; further image paths may\n"
      "                   follow as plain arguments\n"
      "  --out DIR        output directory (created)\n"
      "  --size S         images are resized (bicubic) to S x S first (default 256 -> 32x32 tokens)\n"
      "  --pca K          fit a PCA with K <= 16 components over all tokens of all images,\n"
      "                   L2-normalise per pixel and write the feat16 PNGs (DATA.md)\n"
      "  --facet F        key (the last block's keys, default) or token (final-norm tokens)\n"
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

struct FeatureMap {
  std::string name;
  int h = 0, w = 0;
  std::vector<float> values;  // [h, w, dim]
};

FeatureMap run_image(PretrainedViT& m, const fs::path& path, int size, bool keys) {
  cv::Mat rgb = data::read_image_rgb(path);
  if (rgb.channels() == 1) cv::cvtColor(rgb, rgb, cv::COLOR_GRAY2RGB);
  PONY_CHECK(rgb.channels() == 3, path.string(), ": expected an RGB or grey image");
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
  const Var v = keys ? o.keys : o.tokens;
  FeatureMap f;
  f.name = image_name(path);
  f.h = int(v.shape()[1]);
  f.w = int(v.shape()[2]);
  f.values.assign(v.data(), v.data() + v.numel());
  return f;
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

// Sums over all tokens (in double) so that maps need not stay in memory for the fit.
struct PcaStats {
  Eigen::VectorXd sum;
  Eigen::MatrixXd gram;
  int64_t n = 0;
  explicit PcaStats(int64_t dim) : sum(Eigen::VectorXd::Zero(dim)), gram(Eigen::MatrixXd::Zero(dim, dim)) {}
  void add(const FeatureMap& f) {
    const int64_t rows = int64_t(f.h) * f.w, dim = sum.size();
    using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const Eigen::MatrixXd xd = Eigen::Map<const RowMajor>(f.values.data(), rows, dim).cast<double>();
    sum += xd.colwise().sum().transpose();
    gram.noalias() += xd.transpose() * xd;
    n += rows;
  }
};

Pca fit_pca(const PcaStats& st, int k) {
  const int64_t dim = st.sum.size(), n = st.n;
  PONY_CHECK(n > k, "--pca ", k, " needs more than ", k, " tokens, the images give ", n);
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
  Args args(argv, {}, {"weights", "images", "out", "size", "pca", "facet"}, "features");
  const auto weights = args.get("weights"), images = args.get("images"), out = args.get("out");
  PONY_CHECK(weights && images && out, "--weights, --images and --out are required (see --help)");
  const int size = args.get_int("size", 256);
  const int k = args.get_int("pca", 0);
  const std::string facet = args.get("facet").value_or("key");
  PONY_CHECK(facet == "key" || facet == "token", "--facet '", facet, "', expected key or token");
  PONY_CHECK(args.has("pca") ? (k >= 1 && k <= data::kFeatureChannels) : true, "--pca ", k,
             " must be in [1, ", data::kFeatureChannels, "] (the feat16 PNG holds 16 channels)");
  PONY_CHECK(size >= 1 && size <= 4096, "--size ", size, " must be in [1, 4096]");
  std::vector<std::string> inputs = {*images};
  inputs.insert(inputs.end(), args.positional().begin(), args.positional().end());
  const std::vector<fs::path> files = collect_images(inputs);

  auto model = load_pretrained_vit(*weights);
  const int64_t patch = model->vit.options().patch, dim = model->vit.options().dim;
  PONY_CHECK(size >= patch && size <= 4096, "--size ", size, " must be in [", patch, ", 4096]");
  PONY_CHECK(k <= dim, "--pca ", k, " exceeds the feature width ", dim);
  const fs::path out_dir(*out);
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  PONY_CHECK(fs::is_directory(out_dir), "cannot create the output directory ", out_dir.string(),
             ec ? ": " + ec.message() : "");

  const bool keys = facet == "key";
  auto compute = [&](size_t i, bool log) {
    FeatureMap f = run_image(*model, files[i], size, keys);
    if (log)
      std::fprintf(stderr, "pony features: %zu/%zu %s -> %dx%dx%lld\n", i + 1, files.size(),
                   files[i].string().c_str(), f.h, f.w, static_cast<long long>(dim));
    if (k > 0) l2_normalise_rows(f.values.data(), int64_t(f.h) * f.w, dim);
    return f;
  };
  if (k == 0) {
    for (size_t i = 0; i < files.size(); ++i) {
      const FeatureMap f = compute(i, true);
      data::write_text_atomic(out_dir / (f.name + "_tokens.npy"), npy_float32(f.values, {f.h, f.w, dim}));
    }
  } else {
    // Pass 1: the statistics (keeping maps while they fit), then the fit; pass 2: project, write.
    PcaStats stats(dim);
    std::vector<FeatureMap> kept(files.size());
    size_t kept_bytes = 0;
    for (size_t i = 0; i < files.size(); ++i) {
      FeatureMap f = compute(i, true);
      stats.add(f);
      const size_t bytes = f.values.size() * sizeof(float);
      if (kept_bytes + bytes <= kKeepBytes) {
        kept_bytes += bytes;
        kept[i] = std::move(f);
      }
    }
    const Pca pca = fit_pca(stats, k);
    for (size_t i = 0; i < files.size(); ++i) {
      const FeatureMap f = kept[i].values.empty() ? compute(i, false) : std::move(kept[i]);
      const int64_t rows = int64_t(f.h) * f.w;
      std::vector<float> feat(static_cast<size_t>(rows * data::kFeatureChannels), 0.f);
      for (int64_t r = 0; r < rows; ++r) {
        const float* x = f.values.data() + r * dim;
        for (int j = 0; j < k; ++j) {
          double s = 0;
          for (int64_t c = 0; c < dim; ++c) s += double(x[c] - pca.mean[size_t(c)]) * pca.components[size_t(j * dim + c)];
          feat[size_t(r * data::kFeatureChannels + j)] = float(s);
        }
      }
      l2_normalise_rows(feat.data(), rows, data::kFeatureChannels);
      data::write_image_atomic(out_dir / (f.name + "_feat16.png"), data::encode_feat16(feat.data(), f.h, f.w));
    }
    SafeTensorsWriter w;
    w.add("mean", Shape{dim}, pca.mean);
    w.add("components", Shape{k, dim}, pca.components);
    w.add("eigenvalues", Shape{k}, pca.eigenvalues);
    w.set_metadata("facet", facet);
    w.set_metadata("size", std::to_string(size));
    w.set_metadata("images", std::to_string(files.size()));
    w.set_metadata("input_l2_normalised", "true");
    w.set_metadata("weights", fs::path(*weights).filename().string());
    w.write((out_dir / "pca.safetensors").string());
  }
  std::printf("pony features: %zu images -> %s (%s)\n", files.size(), out_dir.string().c_str(),
              k > 0 ? ("PCA-" + std::to_string(k) + " feat16 PNGs").c_str() : "token maps (.npy)");
  return 0;
}

}  // namespace pony::cli

// vit_features.cpp: the ViT pass, foreground patches, the PCA fit and the feat16 writer of
// vit_features.h.
#include "core/features/vit_features.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "autodiff/error.h"
#include "autodiff/tape.h"
#include "core/data/dataset_format.h"

namespace pony::features {

namespace fs = std::filesystem;

namespace {

cv::Mat read_rgb(const fs::path& path) {
  cv::Mat rgb = data::read_image_rgb(path);
  PONY_CHECK(rgb.channels() == 3, path.string(), ": expected an RGB or grey image");
  return rgb;
}

void l2_normalise_rows(float* p, int64_t rows, int64_t dim) {
  for (int64_t r = 0; r < rows; ++r) {
    double s = 0;
    for (int64_t c = 0; c < dim; ++c) s += double(p[r * dim + c]) * p[r * dim + c];
    const float inv = s > 0 ? float(1 / std::sqrt(s)) : 0.f;
    for (int64_t c = 0; c < dim; ++c) p[r * dim + c] *= inv;
  }
}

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
  PONY_CHECK(n > k, "PCA with ", k, " components needs more than ", k, " patches to fit on, the images give ", n);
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
  p.fitted_patches = n;
  return p;
}

// Maps kept between the PCA's two passes; beyond this many bytes they are recomputed instead.
constexpr size_t kKeepBytes = size_t(1) << 30;

}  // namespace

FeatureMaps run_vit(PretrainedViT& m, const fs::path& path, int size) {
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
  f.h = int(o.tokens.shape()[1]);
  f.w = int(o.tokens.shape()[2]);
  f.tokens.assign(o.tokens.data(), o.tokens.data() + o.tokens.numel());
  f.keys.assign(o.keys.data(), o.keys.data() + o.keys.numel());
  return f;
}

std::vector<uint8_t> foreground_patches(const fs::path& mask_path, const fs::path& image, int size, int patch, int h,
                                        int w) {
  const cv::Mat mask = data::read_image_grey(mask_path);
  const cv::Mat rgb = read_rgb(image);
  PONY_CHECK(mask.rows == rgb.rows && mask.cols == rgb.cols, "mask ", mask_path.string(), " is ", mask.cols, "x",
             mask.rows, ", expected the size of its image ", image.string(), " (", rgb.cols, "x", rgb.rows, ")");
  cv::Mat fg;
  mask.convertTo(fg, CV_32F);
  cv::threshold(fg, fg, double(data::kMaskForegroundByte), 1.0, cv::THRESH_BINARY);
  if (fg.rows != size || fg.cols != size) cv::resize(fg, fg, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  std::vector<uint8_t> out(size_t(h) * size_t(w));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double mean = cv::mean(fg(cv::Rect(x * patch, y * patch, patch, patch)))[0];
      out[size_t(y) * size_t(w) + size_t(x)] = mean > 0.5 ? 1 : 0;
    }
  return out;
}

Pca write_feat16(PretrainedViT& model, const std::vector<Feat16Job>& jobs, const Feat16Options& o) {
  PONY_CHECK(!jobs.empty(), "feat16: no images");
  PONY_CHECK(o.components >= 1 && o.components <= data::kFeatureChannels, "feat16: ", o.components,
             " PCA components, expected 1..", data::kFeatureChannels);
  const bool masked = !jobs.front().mask.empty();
  for (const auto& j : jobs)
    PONY_CHECK(j.mask.empty() != masked, "feat16: either every image has a mask or none (", j.image.string(), ")");
  const int64_t patch = model.vit.options().patch, dim = model.vit.options().dim;
  PONY_CHECK(o.size >= patch && o.size <= 4096, "feat16: size ", o.size, " must be in [", patch, ", 4096]");
  PONY_CHECK(o.components <= dim, "feat16: ", o.components, " components exceed the feature width ", dim);
  const int side = int(o.size / patch);
  // Foreground patches first, so that a bad mask fails before any ViT pass.
  std::vector<std::vector<uint8_t>> fg(jobs.size());
  if (masked)
    for (size_t i = 0; i < jobs.size(); ++i)
      fg[i] = foreground_patches(jobs[i].mask, jobs[i].image, o.size, int(patch), side, side);

  // The PCA's map, L2-normalised per patch, [h * w, dim].
  auto facet_map = [&](size_t i, bool first_pass) {
    FeatureMaps f = run_vit(model, jobs[i].image, o.size);
    PONY_CHECK(f.h == side && f.w == side, "feat16: ", jobs[i].image.string(), " gave a ", f.h, "x", f.w,
               " token grid, expected ", side, "x", side);
    if (o.on_image) o.on_image(i, jobs.size(), first_pass);
    std::vector<float> v = std::move(o.keys ? f.keys : f.tokens);
    l2_normalise_rows(v.data(), int64_t(f.h) * f.w, dim);
    return v;
  };
  PcaStats stats(dim);
  std::vector<std::vector<float>> kept(jobs.size());
  size_t kept_bytes = 0;
  for (size_t i = 0; i < jobs.size(); ++i) {
    std::vector<float> v = facet_map(i, true);
    stats.add(v, fg[i]);
    const size_t bytes = v.size() * sizeof(float);
    if (kept_bytes + bytes <= kKeepBytes) {
      kept_bytes += bytes;
      kept[i] = std::move(v);
    }
  }
  Pca pca = fit_pca(stats, o.components);
  pca.patches = int64_t(jobs.size()) * side * side;
  const int64_t rows = int64_t(side) * side;
  for (size_t i = 0; i < jobs.size(); ++i) {
    const std::vector<float> v = kept[i].empty() ? facet_map(i, false) : std::move(kept[i]);
    std::vector<float> feat(size_t(rows * data::kFeatureChannels), 0.f);
    for (int64_t r = 0; r < rows; ++r) {
      if (!fg[i].empty() && !fg[i][size_t(r)]) continue;  // background: zeroed, stays 0
      const float* x = v.data() + r * dim;
      for (int j = 0; j < o.components; ++j) {
        double s = 0;
        for (int64_t c = 0; c < dim; ++c) s += double(x[c] - pca.mean[size_t(c)]) * pca.components[size_t(j * dim + c)];
        feat[size_t(r * data::kFeatureChannels + j)] = float(s);
      }
    }
    l2_normalise_rows(feat.data(), rows, data::kFeatureChannels);
    data::write_image_atomic(jobs[i].out, data::encode_feat16(feat.data(), side, side));
  }
  return pca;
}

std::string npy_float32(const std::vector<float>& data, const std::vector<int64_t>& shape) {
  // Magic, header length, a Python dict padded to a multiple of 64 bytes, then the data.
  std::string dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (";
  for (size_t i = 0; i < shape.size(); ++i)
    dict += std::to_string(shape[i]) + (shape.size() == 1 || i + 1 < shape.size() ? ", " : "");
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

std::vector<float> channel_first(const std::vector<float>& v, int h, int w, int64_t dim) {
  std::vector<float> out(v.size());
  const int64_t hw = int64_t(h) * w;
  for (int64_t p = 0; p < hw; ++p)
    for (int64_t c = 0; c < dim; ++c) out[size_t(c * hw + p)] = v[size_t(p * dim + c)];
  return out;
}

}  // namespace pony::features

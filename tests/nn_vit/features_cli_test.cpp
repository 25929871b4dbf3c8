// features_cli_test.cpp: `pony features` end to end with the generated 2-block ViT-S/8-shaped
// weights (vit_fixture_weights.h, dim 384) on two tiny images: the .npy files hold both the final-
// norm tokens and the last block's keys, channel first [384, 8, 8], as the ViT computes them; the
// PCA PNGs decode to the DATA.md layout with unit-length pixels and hold the projection on a basis
// that is the top of the covariance of the fitted patches: every patch without --masks, only the
// foreground ones with --masks (area-averaged mask > 0.5, background written as 0); missing masks
// and bad arguments exit with status 2 without writing outputs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/data/dataset_format.h"
#include "nn/vit_weights.h"
#include "tests/common/temp_dir.h"
#include "vit_fixture_weights.h"

namespace pony {
namespace {

using test::TempDir;

constexpr int kDim = 384;

// The generated fixture weights, written once per test process.
const std::string& weights_file() {
  static const TempDir dir;
  static const std::string path = [] {
    const std::string p = dir.file("vit_s8_2block.safetensors");
    test::write_vit_fixture_weights(p);
    return p;
  }();
  return path;
}

std::string slurp_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

// Runs `pony features args`; the exit status, and what it printed if `output` is given.
int run(const std::string& args, std::string* output = nullptr) {
  static const TempDir log_dir;
  const std::string log = log_dir.file("out.txt");
  const std::string cmd = std::string("'") + PONY_EXE + "' features " + args + " >'" + log + "' 2>&1";
  const int st = std::system(cmd.c_str());
  if (output) *output = slurp_text(log);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// Two 64x64 RGB images with different content; returns their pixels as [1, 3, 64, 64] in [0, 1].
std::vector<Tensor> make_images(const TempDir& dir) {
  std::vector<Tensor> out;
  for (int k = 0; k < 2; ++k) {
    cv::Mat bgr(64, 64, CV_8UC3);
    Tensor t(Shape{1, 3, 64, 64});
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x) {
        const int rgb[3] = {(x * 4 + k * 90) % 256, (y * 4) % 256, ((x ^ y) * 3 + k * 50) % 256};
        for (int c = 0; c < 3; ++c) {
          bgr.at<cv::Vec3b>(y, x)[2 - c] = uint8_t(rgb[c]);
          t[(int64_t(c) * 64 + y) * 64 + x] = real(rgb[c]) / real(255);
        }
      }
    cv::imwrite(dir.file(k == 0 ? "a_rgb.png" : "b_rgb.png"), bgr);
    out.push_back(std::move(t));
  }
  cv::imwrite(dir.file("a_mask.png"), cv::Mat(64, 64, CV_8UC1, cv::Scalar(255)));  // skipped as an image
  return out;
}

// One map of an image from the library: [64 patches, 384] channel last, L2-normalised per patch
// when `normalise` (what the PCA is fitted on).
std::vector<double> vit_map(const PretrainedViT& m, const Tensor& img, bool keys, bool normalise) {
  Tape tape;
  NoGradGuard ng;
  const ViTOutputs o = m.vit.forward(tape, tape.constant(img));
  const Var v = keys ? o.keys : o.tokens;
  std::vector<double> out(v.data(), v.data() + v.numel());
  if (normalise)
    for (size_t r = 0; r < out.size() / kDim; ++r) {
      double s = 0;
      for (size_t c = 0; c < kDim; ++c) s += out[r * kDim + c] * out[r * kDim + c];
      for (size_t c = 0; c < kDim; ++c) out[r * kDim + c] /= std::sqrt(s);
    }
  return out;
}

TEST(FeaturesCli, NpyFilesHoldTokensAndKeysChannelFirst) {
  TempDir in, out;
  const std::vector<Tensor> imgs = make_images(in);
  ASSERT_EQ(run("--weights " + weights_file() + " --images " + in.path().string() + " --out " + out.path().string() +
                " --size 64"),
            0);
  EXPECT_EQ(out.list(), (std::vector<std::string>{"a_keys.npy", "a_tokens.npy", "b_keys.npy", "b_tokens.npy"}));
  const auto m = load_pretrained_vit(weights_file());
  for (int k = 0; k < 2; ++k)
    for (const bool keys : {true, false}) {
      const std::string path = out.file(std::string(k == 0 ? "a" : "b") + (keys ? "_keys.npy" : "_tokens.npy"));
      const std::string f = slurp_text(path);
      ASSERT_GT(f.size(), 10u) << path;
      ASSERT_EQ(std::memcmp(f.data(), "\x93NUMPY\x01\x00", 8), 0);
      const size_t hl = size_t(uint8_t(f[8])) | size_t(uint8_t(f[9])) << 8;
      ASSERT_EQ((10 + hl) % 64, 0u);
      const std::string header(f.data() + 10, hl);
      EXPECT_NE(header.find("'descr': '<f4'"), std::string::npos) << header;
      EXPECT_NE(header.find("'fortran_order': False"), std::string::npos) << header;
      EXPECT_NE(header.find("'shape': (384, 8, 8)"), std::string::npos) << header;
      ASSERT_EQ(f.size(), 10 + hl + size_t(kDim) * 64 * sizeof(float));
      std::vector<float> v(size_t(kDim) * 64);
      std::memcpy(v.data(), f.data() + 10 + hl, v.size() * sizeof(float));
      const std::vector<double> want = vit_map(*m, imgs[size_t(k)], keys, false);  // [64, 384]
      double err = 0, scale = 0;
      for (size_t c = 0; c < size_t(kDim); ++c)
        for (size_t p = 0; p < 64; ++p) {
          err = std::max(err, std::abs(double(v[c * 64 + p]) - want[p * kDim + c]));
          scale = std::max(scale, std::abs(want[p * kDim + c]));
        }
      EXPECT_LT(err, 1e-5 * scale) << path;
      EXPECT_GT(scale, 0.5) << path;
    }
  // Tokens and keys are different maps.
  EXPECT_NE(slurp_text(out.file("a_keys.npy")), slurp_text(out.file("a_tokens.npy")));
}

// Checks out_dir's PCA against the maps it was fitted on: `maps[i]` the normalised [64, 384] map
// of image i, `fg[i][p]` whether patch p was fitted on (and written). Components orthonormal and
// eigenvalues descending; the mean and C v = lambda v over the fitted patches only; each PNG holds
// normalise(V (x - mean)) at fitted patches and 0 elsewhere.
void check_pca(const TempDir& out, const std::vector<std::string>& names, const std::vector<std::vector<double>>& maps,
               const std::vector<std::vector<bool>>& fg, int k) {
  const SafeTensors pca = SafeTensors::load(out.file("pca.safetensors"));
  const Tensor comp = pca.tensor("components"), ev = pca.tensor("eigenvalues"), pmean = pca.tensor("mean");
  ASSERT_EQ(comp.shape(), (Shape{k, kDim}));
  ASSERT_EQ(pmean.shape(), (Shape{kDim}));
  for (int i = 0; i < k; ++i) {
    if (i > 0) {
      EXPECT_GE(ev[i - 1], ev[i]);
    }
    for (int j = 0; j < k; ++j) {
      double d = 0;
      for (int c = 0; c < kDim; ++c) d += double(comp[i * kDim + c]) * comp[j * kDim + c];
      EXPECT_NEAR(d, i == j ? 1.0 : 0.0, 1e-5);
    }
  }
  std::vector<const double*> rows;
  for (size_t i = 0; i < maps.size(); ++i)
    for (size_t p = 0; p < 64; ++p)
      if (fg[i][p]) rows.push_back(maps[i].data() + p * kDim);
  const size_t n = rows.size();
  EXPECT_EQ(pca.metadata("fitted_patches"), std::to_string(n));
  std::vector<double> mean(kDim, 0.0);
  for (const double* r : rows)
    for (size_t c = 0; c < size_t(kDim); ++c) mean[c] += r[c] / double(n);
  for (size_t c = 0; c < size_t(kDim); ++c) EXPECT_NEAR(pmean[int64_t(c)], mean[c], 1e-5);
  for (int j = 0; j < k; ++j) {
    std::vector<double> cv(kDim, 0.0);  // C v via the centred data: sum_r (x_r . v) x_r / (n - 1)
    for (const double* r : rows) {
      double d = 0;
      for (size_t c = 0; c < size_t(kDim); ++c) d += (r[c] - mean[c]) * comp[j * kDim + int64_t(c)];
      for (size_t c = 0; c < size_t(kDim); ++c) cv[c] += d * (r[c] - mean[c]) / double(n - 1);
    }
    for (size_t c = 0; c < size_t(kDim); ++c) EXPECT_NEAR(cv[c], ev[j] * comp[j * kDim + int64_t(c)], 1e-3 * ev[0]) << j;
  }
  for (size_t i = 0; i < names.size(); ++i) {
    const cv::Mat tiles = data::read_image_rgb(out.file(names[i] + "_feat16.png"));
    ASSERT_EQ(tiles.rows, 8);
    ASSERT_EQ(tiles.cols, 6 * 8);
    const std::vector<float> t = data::decode_feat16_targets(tiles);  // byte / 255, [8, 8, 16]
    ASSERT_EQ(t.size(), 8u * 8u * 16u);
    for (size_t p = 0; p < 64; ++p) {
      double f[16] = {}, s = 0;
      if (fg[i][p])
        for (int j = 0; j < k; ++j) {
          for (size_t c = 0; c < size_t(kDim); ++c) f[j] += (maps[i][p * kDim + c] - mean[c]) * comp[j * kDim + int64_t(c)];
          s += f[j] * f[j];
        }
      double norm2 = 0;
      for (int j = 0; j < 16; ++j) {
        const double got = double(t[p * 16 + size_t(j)]) * 255.0 / 127.0 - 1.0;  // back to [-1, 1]
        const double want = s > 0 ? f[j] / std::sqrt(s) : 0.0;
        // A byte b stands for b / 127 - 1: within half a step (plus float noise at the rounding edge).
        EXPECT_NEAR(got, want, 0.5 / 127 + 1e-5) << names[i] << " pixel " << p << " channel " << j;
        norm2 += got * got;
      }
      EXPECT_NEAR(std::sqrt(norm2), fg[i][p] ? 1.0 : 0.0, 0.03) << names[i] << " pixel " << p;
    }
  }
}

TEST(FeaturesCli, PcaWithoutMasksFitsEveryPatch) {
  TempDir in, out;
  const std::vector<Tensor> imgs = make_images(in);
  ASSERT_EQ(run("--weights " + weights_file() + " --images " + in.file("a_rgb.png") + " " + in.file("b_rgb.png") +
                " --out " + out.path().string() + " --size 64 --pca 5"),
            0);
  EXPECT_EQ(out.list(), (std::vector<std::string>{"a_feat16.png", "b_feat16.png", "pca.safetensors"}));
  const SafeTensors pca = SafeTensors::load(out.file("pca.safetensors"));
  EXPECT_EQ(pca.metadata("facet"), "key");
  EXPECT_EQ(pca.metadata("fitted_on"), "all");
  const auto m = load_pretrained_vit(weights_file());
  check_pca(out, {"a", "b"}, {vit_map(*m, imgs[0], true, true), vit_map(*m, imgs[1], true, true)},
            {std::vector<bool>(64, true), std::vector<bool>(64, true)}, 5);
}

TEST(FeaturesCli, PcaWithMasksFitsForegroundPatchesAndZerosTheRest) {
  TempDir in, masks, out;
  const std::vector<Tensor> imgs = make_images(in);
  // a: foreground x < 28, so patch column 3 is exactly half foreground (background, not > 0.5):
  // columns 0-2. b (found as b.png): rows y < 37 at 230 over a background of 229 (not above
  // DATA.md's 229), so row 4 is 5/8 foreground: rows 0-4.
  cv::Mat ma(64, 64, CV_8UC1, cv::Scalar(0)), mb(64, 64, CV_8UC1, cv::Scalar(229));
  ma(cv::Rect(0, 0, 28, 64)).setTo(255);
  mb(cv::Rect(0, 0, 64, 37)).setTo(230);
  cv::imwrite(masks.file("a_mask.png"), ma);
  cv::imwrite(masks.file("b.png"), mb);
  ASSERT_EQ(run("--weights " + weights_file() + " --images " + in.path().string() + " --out " + out.path().string() +
                " --size 64 --pca 4 --facet token --masks " + masks.path().string()),
            0);
  EXPECT_EQ(out.list(), (std::vector<std::string>{"a_feat16.png", "b_feat16.png", "pca.safetensors"}));
  const SafeTensors pca = SafeTensors::load(out.file("pca.safetensors"));
  EXPECT_EQ(pca.metadata("facet"), "token");
  EXPECT_EQ(pca.metadata("fitted_on"), "foreground");
  EXPECT_EQ(pca.metadata("patches"), "128");
  std::vector<std::vector<bool>> fg(2, std::vector<bool>(64));
  for (int p = 0; p < 64; ++p) {
    fg[0][size_t(p)] = p % 8 < 3;
    fg[1][size_t(p)] = p / 8 < 5;
  }
  const auto m = load_pretrained_vit(weights_file());
  check_pca(out, {"a", "b"}, {vit_map(*m, imgs[0], false, true), vit_map(*m, imgs[1], false, true)}, fg, 4);
}

TEST(FeaturesCli, MissingOrMisshapenMasksAreErrorsNamingTheImage) {
  TempDir in, masks, out;
  make_images(in);
  cv::imwrite(masks.file("a_mask.png"), cv::Mat(64, 64, CV_8UC1, cv::Scalar(255)));
  const std::string base = "--weights " + weights_file() + " --images " + in.path().string() + " --size 64 --pca 3" +
                           " --masks " + masks.path().string() + " --out ";
  std::string msg;
  EXPECT_EQ(run(base + out.file("x"), &msg), 2);
  EXPECT_NE(msg.find("no mask for image " + in.file("b_rgb.png")), std::string::npos) << msg;
  EXPECT_NE(msg.find(masks.file("b_mask.png")), std::string::npos) << msg;
  cv::imwrite(masks.file("b_mask.png"), cv::Mat(32, 64, CV_8UC1, cv::Scalar(255)));
  EXPECT_EQ(run(base + out.file("y"), &msg), 2);
  EXPECT_NE(msg.find("mask " + masks.file("b_mask.png") + " is 64x32"), std::string::npos) << msg;
  EXPECT_TRUE(out.list().empty());
  // The images' own directory as --masks: <name>.png never matches the image c.png itself.
  TempDir solo;
  cv::imwrite(solo.file("c.png"), cv::imread(in.file("a_rgb.png")));
  EXPECT_EQ(run("--weights " + weights_file() + " --images " + solo.path().string() + " --size 64 --pca 3 --masks " +
                    solo.path().string() + " --out " + out.file("z"),
                &msg),
            2);
  EXPECT_NE(msg.find("no mask for image " + solo.file("c.png")), std::string::npos) << msg;
  EXPECT_TRUE(out.list().empty());
}

TEST(FeaturesCli, BadArgumentsExitWithStatus2AndWriteNothing) {
  TempDir in, out;
  make_images(in);
  const std::string imgs = " --images " + in.path().string();
  const std::string w = "--weights " + weights_file();
  EXPECT_EQ(run("--weights " + in.file("none.safetensors") + imgs + " --out " + out.file("x")), 2);
  EXPECT_EQ(run(w + imgs + " --out " + out.file("x") + " --pca 17"), 2);
  EXPECT_EQ(run(w + imgs + " --out " + out.file("x") + " --pca 3 --facet value"), 2);
  EXPECT_EQ(run(w + imgs + " --out " + out.file("x") + " --facet token"), 2);  // --facet needs --pca
  EXPECT_EQ(run(w + imgs + " --out " + out.file("x") + " --masks " + in.path().string()), 2);
  EXPECT_EQ(run(w + imgs + " --out " + out.file("x") + " --pca 3 --masks " + in.file("nodir")), 2);
  EXPECT_EQ(run(w + " --images " + in.file("nope.png") + " --out " + out.file("x")), 2);
  EXPECT_EQ(run(w + imgs), 2);  // no --out
  EXPECT_TRUE(out.list().empty());
}

}  // namespace
}  // namespace pony

// features_cli_test.cpp: `pony features` end to end with the 2-block fixture weights on two tiny
// images: the token maps (.npy) hold what the ViT computes, the PCA PNGs decode to the DATA.md
// layout with unit-length pixels, pca.safetensors holds orthonormal components, and bad
// arguments exit with status 2 without writing outputs.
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
#include "../nn/temp_dir.h"

namespace pony {
namespace {

using test::TempDir;

const std::string kWeights = std::string(PONY_VIT_FIXTURES) + "/vit_s8_2block.safetensors";

int run(const std::string& args) {
  const std::string cmd = std::string("'") + PONY_EXE + "' features " + args + " >/dev/null 2>&1";
  const int st = std::system(cmd.c_str());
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
  cv::imwrite(dir.file("a_mask.png"), cv::Mat(64, 64, CV_8UC1, cv::Scalar(255)));  // skipped
  return out;
}

std::vector<char> slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<char>((std::istreambuf_iterator<char>(in)), {});
}

TEST(FeaturesCli, TokenMapsHoldTheViTKeysAndTokens) {
  TempDir in, out;
  const std::vector<Tensor> imgs = make_images(in);
  ASSERT_EQ(run("--weights " + kWeights + " --images " + in.path().string() + " --out " + out.file("keys") +
                " --size 64"),
            0);
  ASSERT_EQ(run("--weights " + kWeights + " --images " + in.file("b_rgb.png") + " --out " + out.file("tok") +
                " --size 64 --facet token"),
            0);
  const auto m = load_pretrained_vit(kWeights);
  for (int k = 0; k < 2; ++k) {
    for (const bool keys : {true, false}) {
      if (!keys && k == 0) continue;
      const std::string path = out.file(keys ? "keys" : "tok") + (k == 0 ? "/a_tokens.npy" : "/b_tokens.npy");
      const std::vector<char> f = slurp(path);
      ASSERT_GT(f.size(), 10u) << path;
      ASSERT_EQ(std::memcmp(f.data(), "\x93NUMPY\x01\x00", 8), 0);
      const size_t hl = size_t(uint8_t(f[8])) | size_t(uint8_t(f[9])) << 8;
      ASSERT_EQ((10 + hl) % 64, 0u);
      const std::string header(f.data() + 10, hl);
      EXPECT_NE(header.find("'descr': '<f4'"), std::string::npos) << header;
      EXPECT_NE(header.find("'shape': (8, 8, 128)"), std::string::npos) << header;
      ASSERT_EQ(f.size(), 10 + hl + 8 * 8 * 128 * sizeof(float));
      std::vector<float> v(8 * 8 * 128);
      std::memcpy(v.data(), f.data() + 10 + hl, v.size() * sizeof(float));
      Tape tape;
      NoGradGuard ng;
      const ViTOutputs o = m->vit.forward(tape, tape.constant(imgs[size_t(k)]));
      const Var want = keys ? o.keys : o.tokens;
      double err = 0;
      for (size_t i = 0; i < v.size(); ++i) err = std::max(err, double(std::abs(v[i] - want.data()[i])));
      EXPECT_LT(err, 1e-5) << path;
    }
  }
}

// The keys of an image, L2-normalised per token: what the PCA is fitted on.
std::vector<double> normalised_keys(const PretrainedViT& m, const Tensor& img) {
  Tape tape;
  NoGradGuard ng;
  const Var k = m.vit.forward(tape, tape.constant(img)).keys;
  std::vector<double> v(k.data(), k.data() + k.numel());
  for (size_t r = 0; r < v.size() / 128; ++r) {
    double s = 0;
    for (size_t c = 0; c < 128; ++c) s += v[r * 128 + c] * v[r * 128 + c];
    for (size_t c = 0; c < 128; ++c) v[r * 128 + c] /= std::sqrt(s);
  }
  return v;
}

TEST(FeaturesCli, PcaWritesFeat16PngsAndTheBasis) {
  TempDir in, out;
  const std::vector<Tensor> imgs = make_images(in);
  ASSERT_EQ(run("--weights " + kWeights + " --images " + in.file("a_rgb.png") + " " + in.file("b_rgb.png") +
                " --out " + out.path().string() + " --size 64 --pca 5"),
            0);
  EXPECT_EQ(out.list(), (std::vector<std::string>{"a_feat16.png", "b_feat16.png", "pca.safetensors"}));
  for (const char* name : {"a_feat16.png", "b_feat16.png"}) {
    const cv::Mat tiles = data::read_image_rgb(out.file(name));
    ASSERT_EQ(tiles.rows, 8);
    ASSERT_EQ(tiles.cols, 6 * 8);
    const std::vector<float> t = data::decode_feat16_targets(tiles);  // byte / 255, [8, 8, 16]
    ASSERT_EQ(t.size(), 8u * 8u * 16u);
    for (int p = 0; p < 64; ++p) {
      double norm2 = 0;
      for (int c = 0; c < 16; ++c) {
        const double f = double(t[size_t(p * 16 + c)]) * 255.0 / 127.0 - 1.0;  // back to [-1, 1]
        if (c >= 5) {
          EXPECT_NEAR(f, 0.0, 1e-6) << name << " pixel " << p << " channel " << c;
        }
        norm2 += f * f;
      }
      EXPECT_NEAR(std::sqrt(norm2), 1.0, 0.03) << name << " pixel " << p;  // quantised to 1/127
    }
  }
  const SafeTensors pca = SafeTensors::load(out.file("pca.safetensors"));
  const Tensor comp = pca.tensor("components");
  ASSERT_EQ(comp.shape(), (Shape{5, 128}));
  EXPECT_EQ(pca.tensor("mean").shape(), (Shape{128}));
  const Tensor ev = pca.tensor("eigenvalues");
  for (int i = 0; i < 5; ++i) {
    if (i > 0) {
      EXPECT_GE(ev[i - 1], ev[i]);
    }
    for (int j = 0; j < 5; ++j) {
      double d = 0;
      for (int c = 0; c < 128; ++c) d += double(comp[i * 128 + c]) * comp[j * 128 + c];
      EXPECT_NEAR(d, i == j ? 1.0 : 0.0, 1e-5);
    }
  }
  EXPECT_EQ(pca.metadata("facet"), "key");

  // The basis is the top of the covariance of both images' normalised keys: C v = lambda v, and
  // the mean is their mean.
  const auto m = load_pretrained_vit(kWeights);
  std::vector<double> all = normalised_keys(*m, imgs[0]);
  const std::vector<double> kb = normalised_keys(*m, imgs[1]);
  all.insert(all.end(), kb.begin(), kb.end());
  const size_t n = all.size() / 128;
  std::vector<double> mean(128, 0.0);
  for (size_t r = 0; r < n; ++r)
    for (size_t c = 0; c < 128; ++c) mean[c] += all[r * 128 + c] / double(n);
  const Tensor pmean = pca.tensor("mean");
  for (size_t c = 0; c < 128; ++c) EXPECT_NEAR(pmean[int64_t(c)], mean[c], 1e-5);
  for (int j = 0; j < 5; ++j) {
    std::vector<double> cv(128, 0.0);  // C v via the centred data: sum_r (x_r . v) x_r / (n - 1)
    for (size_t r = 0; r < n; ++r) {
      double d = 0;
      for (size_t c = 0; c < 128; ++c) d += (all[r * 128 + c] - mean[c]) * comp[j * 128 + int64_t(c)];
      for (size_t c = 0; c < 128; ++c) cv[c] += d * (all[r * 128 + c] - mean[c]) / double(n - 1);
    }
    for (size_t c = 0; c < 128; ++c) EXPECT_NEAR(cv[c], ev[j] * comp[j * 128 + int64_t(c)], 1e-3 * ev[0]) << j;
  }
  // Image a's PNG holds normalise(V (x - mean)) of its keys.
  const std::vector<float> t = data::decode_feat16_targets(data::read_image_rgb(out.file("a_feat16.png")));
  for (size_t r = 0; r < 64; ++r) {
    double f[5], s = 0;
    for (int j = 0; j < 5; ++j) {
      f[j] = 0;
      for (size_t c = 0; c < 128; ++c) f[j] += (all[r * 128 + c] - mean[c]) * comp[j * 128 + int64_t(c)];
      s += f[j] * f[j];
    }
    // A byte b stands for b / 127 - 1: within half a step (plus float noise at the rounding edge).
    for (int j = 0; j < 5; ++j)
      EXPECT_NEAR(double(t[r * 16 + size_t(j)]) * 255.0 / 127.0 - 1.0, f[j] / std::sqrt(s), 0.5 / 127 + 1e-5)
          << "pixel " << r << " channel " << j;
  }
}

TEST(FeaturesCli, BadArgumentsExitWithStatus2AndWriteNothing) {
  TempDir in, out;
  make_images(in);
  const std::string imgs = " --images " + in.path().string();
  EXPECT_EQ(run("--weights " + in.file("none.safetensors") + imgs + " --out " + out.file("x")), 2);
  EXPECT_EQ(run("--weights " + kWeights + imgs + " --out " + out.file("x") + " --pca 17"), 2);
  EXPECT_EQ(run("--weights " + kWeights + imgs + " --out " + out.file("x") + " --facet value"), 2);
  EXPECT_EQ(run("--weights " + kWeights + " --images " + in.file("nope.png") + " --out " + out.file("x")), 2);
  EXPECT_EQ(run("--weights " + kWeights + imgs), 2);  // no --out
  EXPECT_TRUE(out.list().empty());
}

}  // namespace
}  // namespace pony

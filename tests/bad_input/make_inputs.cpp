// make_inputs.cpp: writes the valid inputs the bad-input suite (bad_input.sh) corrupts: a 64x48
// MJPG video of a moving square with its label masks, RGB PNG/JPG crops, and a tiny but valid
// ViT weights file (1 block, dim 16, patch 8), so that each bad file is the only thing wrong.
// Usage: bad_input_make_inputs DIR
#include <cstdio>
#include <deque>
#include <filesystem>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "nn/safetensors.h"

namespace fs = std::filesystem;

namespace {

// The writer keeps views, so the tensors live here until write().
std::deque<pony::Tensor> g_tensors;
void add(pony::SafeTensorsWriter& w, pony::Rng& rng, const std::string& name, const pony::Shape& shape) {
  g_tensors.push_back(pony::Tensor::randn(shape, rng));
  w.add(name, g_tensors.back());
}

// Names and shapes of nn/vit_weights.h; the architecture is read back from the shapes.
void write_vit(const fs::path& path) {
  constexpr int64_t dim = 16, mlp = 32, patch = 8, grid = 4;
  pony::Rng rng(7);
  pony::SafeTensorsWriter w;
  add(w, rng, "cls_token", {1, 1, dim});
  add(w, rng, "pos_embed", {1, grid * grid + 1, dim});
  add(w, rng, "patch_embed.proj.weight", {dim, 3, patch, patch});
  add(w, rng, "patch_embed.proj.bias", {dim});
  const std::string b = "blocks.0.";
  add(w, rng, b + "norm1.weight", {dim});
  add(w, rng, b + "norm1.bias", {dim});
  add(w, rng, b + "attn.qkv.weight", {3 * dim, dim});
  add(w, rng, b + "attn.qkv.bias", {3 * dim});
  add(w, rng, b + "attn.proj.weight", {dim, dim});
  add(w, rng, b + "attn.proj.bias", {dim});
  add(w, rng, b + "norm2.weight", {dim});
  add(w, rng, b + "norm2.bias", {dim});
  add(w, rng, b + "mlp.fc1.weight", {mlp, dim});
  add(w, rng, b + "mlp.fc1.bias", {mlp});
  add(w, rng, b + "mlp.fc2.weight", {dim, mlp});
  add(w, rng, b + "mlp.fc2.bias", {dim});
  add(w, rng, "norm.weight", {dim});
  add(w, rng, "norm.bias", {dim});
  w.set_metadata("num_heads", "2");
  w.write(path.string());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: bad_input_make_inputs DIR\n");
    return 2;
  }
  const fs::path dir = argv[1];
  fs::create_directories(dir / "masks");
  fs::create_directories(dir / "masks_small");
  fs::create_directories(dir / "images");
  cv::VideoWriter video((dir / "video.avi").string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10, cv::Size(64, 48));
  if (!video.isOpened()) {
    std::fprintf(stderr, "cannot write %s\n", (dir / "video.avi").string().c_str());
    return 1;
  }
  for (int f = 0; f < 12; ++f) {
    cv::Mat frame(48, 64, CV_8UC3, cv::Scalar(40, 90, 30));
    const cv::Rect box(8 + 2 * f, 12, 16, 14);
    frame(box).setTo(cv::Scalar(200, 180, 160));
    video.write(frame);
    cv::Mat mask(48, 64, CV_8UC1, cv::Scalar(0));
    mask(box).setTo(1);
    char name[32];
    std::snprintf(name, sizeof name, "%04d.png", f);
    cv::imwrite((dir / "masks" / name).string(), mask);
    cv::Mat small(32, 32, CV_8UC1, cv::Scalar(0));
    small(cv::Rect(4, 4, 8, 8)).setTo(1);
    cv::imwrite((dir / "masks_small" / name).string(), small);
  }
  cv::Mat rgb(32, 32, CV_8UC3);
  cv::randu(rgb, 0, 255);
  cv::imwrite((dir / "images" / "a_rgb.png").string(), rgb);
  cv::imwrite((dir / "images" / "b_rgb.jpg").string(), rgb);
  write_vit(dir / "vit.safetensors");
  std::printf("wrote the bad-input fixtures to %s\n", dir.string().c_str());
  return 0;
}

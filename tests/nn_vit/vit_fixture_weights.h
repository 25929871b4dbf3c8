// vit_fixture_weights.h: the weights of the 2-block ViT-S/8-shaped golden fixture, generated rather
// than stored: the C++ twin of generated() / weight_spec() in tests/fixtures/make_vit_fixtures.py
// (see its docstring for the formula and why it is bit-identical in both languages).
//
// Tensors use timm/DINO names and PyTorch shapes (dim 384, 6 heads, MLP 1536, patch 8, 2 blocks,
// 28x28 position grid); write_vit_fixture_weights() stores them as an F32 safetensors file that
// load_pretrained_vit() takes, with num_heads in the metadata.
#pragma once
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "nn/safetensors.h"

namespace pony::test {

struct VitFixtureDims {
  int64_t depth = 2, dim = 384, heads = 6, mlp = 1536, patch = 8, grid = 28;
};

struct GeneratedTensor {
  std::string name;
  Shape shape;
  double offset = 0, scale = 0;
};

inline uint64_t fnv1a64(std::string_view s) {
  uint64_t h = 0xCBF29CE484222325ull;
  for (const unsigned char c : s) h = (h ^ c) * 0x100000001B3ull;
  return h;
}

// splitmix64's output mix of the state key + (i + 1) * golden ratio; the top 24 bits make u in
// [-1, 1) exactly, and the float32 scale keeps scale * u exact in double (no FMA dependence).
inline std::vector<real> generate_tensor(const GeneratedTensor& t) {
  const int64_t n = t.shape.numel();
  const uint64_t key = fnv1a64(t.name);
  const double scale = double(float(t.scale));
  std::vector<real> out(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    uint64_t z = key + uint64_t(i + 1) * 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    const int64_t m = int64_t(z >> 40);
    const double u = double(2 * m - (int64_t(1) << 24)) / double(int64_t(1) << 24);
    out[size_t(i)] = real(float(t.offset + scale * u));
  }
  return out;
}

inline std::vector<GeneratedTensor> vit_fixture_spec(const VitFixtureDims& d = {}) {
  const auto lin = [](int64_t fan_in) { return std::sqrt(3.0 / double(fan_in)); };
  std::vector<GeneratedTensor> s = {
      {"cls_token", Shape{1, 1, d.dim}, 0, 1},
      {"pos_embed", Shape{1, 1 + d.grid * d.grid, d.dim}, 0, 0.8},
      {"patch_embed.proj.weight", Shape{d.dim, 3, d.patch, d.patch}, 0, lin(3 * d.patch * d.patch)},
      {"patch_embed.proj.bias", Shape{d.dim}, 0, 0.1},
  };
  for (int64_t i = 0; i < d.depth; ++i) {
    const std::string b = "blocks." + std::to_string(i) + ".";
    s.push_back({b + "norm1.weight", Shape{d.dim}, 1, 0.2});
    s.push_back({b + "norm1.bias", Shape{d.dim}, 0, 0.1});
    s.push_back({b + "attn.qkv.weight", Shape{3 * d.dim, d.dim}, 0, lin(d.dim)});
    s.push_back({b + "attn.qkv.bias", Shape{3 * d.dim}, 0, 0.1});
    s.push_back({b + "attn.proj.weight", Shape{d.dim, d.dim}, 0, lin(d.dim)});
    s.push_back({b + "attn.proj.bias", Shape{d.dim}, 0, 0.1});
    s.push_back({b + "norm2.weight", Shape{d.dim}, 1, 0.2});
    s.push_back({b + "norm2.bias", Shape{d.dim}, 0, 0.1});
    s.push_back({b + "mlp.fc1.weight", Shape{d.mlp, d.dim}, 0, lin(d.dim)});
    s.push_back({b + "mlp.fc1.bias", Shape{d.mlp}, 0, 0.1});
    s.push_back({b + "mlp.fc2.weight", Shape{d.dim, d.mlp}, 0, lin(d.mlp)});
    s.push_back({b + "mlp.fc2.bias", Shape{d.dim}, 0, 0.1});
  }
  s.push_back({"norm.weight", Shape{d.dim}, 1, 0.2});
  s.push_back({"norm.bias", Shape{d.dim}, 0, 0.1});
  return s;
}

// Writes the generated weights to `path` (F32 safetensors, metadata num_heads).
inline void write_vit_fixture_weights(const std::string& path, const VitFixtureDims& d = {}) {
  const std::vector<GeneratedTensor> spec = vit_fixture_spec(d);
  std::vector<std::vector<real>> data;
  data.reserve(spec.size());
  SafeTensorsWriter w;
  for (const GeneratedTensor& t : spec) {
    data.push_back(generate_tensor(t));
    w.add(t.name, t.shape, data.back());
  }
  w.set_metadata("num_heads", std::to_string(d.heads));
  w.write(path);
}

}  // namespace pony::test

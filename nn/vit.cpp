// vit.cpp: DINO's ViT and PyTorch's bicubic resampling; see vit.h.
#include "nn/vit.h"

#include <cmath>
#include <string>

#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_linalg.h"
#include "autodiff/ops_nn.h"
#include "autodiff/ops_shape.h"

PONY_NS_BEGIN

namespace {

constexpr double kCubicA = -0.75;  // PyTorch's upsample_bicubic2d

// Keys's cubic convolution kernel on |x| <= 1 and 1 < |x| < 2 (PyTorch's cubic_convolution1/2).
double cubic1(double x) { return ((kCubicA + 2) * x - (kCubicA + 3)) * x * x + 1; }
double cubic2(double x) { return ((kCubicA * x - 5 * kCubicA) * x + 8 * kCubicA) * x - 4 * kCubicA; }

Tensor to_tensor(const std::vector<double>& m, int64_t rows, int64_t cols) {
  Tensor t(Shape{rows, cols});
  for (int64_t i = 0; i < rows * cols; ++i) t[i] = real(m[static_cast<size_t>(i)]);
  return t;
}

}  // namespace

int64_t bicubic_output_size(int64_t in, double scale_factor) {
  PONY_CHECK(in >= 1 && scale_factor > 0 && std::isfinite(scale_factor), "bicubic_output_size: input size ", in,
             " and scale factor ", scale_factor, " must be positive");
  return static_cast<int64_t>(std::floor(double(in) * scale_factor));
}

std::vector<double> bicubic_weights(int64_t in, int64_t out, double scale_factor) {
  PONY_CHECK(in >= 1 && out >= 1, "bicubic_weights: sizes ", in, " -> ", out, " must be positive");
  PONY_CHECK(scale_factor >= 0 && std::isfinite(scale_factor), "bicubic_weights: scale factor ", scale_factor,
             " must be 0 (size mode) or positive");
  // area_pixel_compute_scale and area_pixel_compute_source_index (cubic: no clamp at 0).
  const double scale = scale_factor > 0 ? 1.0 / scale_factor : double(in) / double(out);
  std::vector<double> m(static_cast<size_t>(in * out), 0.0);
  for (int64_t o = 0; o < out; ++o) {
    const double src = scale * (double(o) + 0.5) - 0.5;
    const double fl = std::floor(src);
    const double t = src - fl;
    const double c[4] = {cubic2(t + 1), cubic1(t), cubic1(1 - t), cubic2(2 - t)};
    for (int k = 0; k < 4; ++k) {
      int64_t i = static_cast<int64_t>(fl) - 1 + k;
      i = i < 0 ? 0 : (i > in - 1 ? in - 1 : i);  // border clamp
      m[static_cast<size_t>(o * in + i)] += c[k];
    }
  }
  return m;
}

Tensor resize_bicubic(const Tensor& x, int64_t out_h, int64_t out_w, double scale_h, double scale_w) {
  PONY_CHECK(x.ndim() == 3, "resize_bicubic: input ", x.shape().str(), ", expected [H, W, C]");
  const int64_t H = x.shape()[0], W = x.shape()[1], C = x.shape()[2];
  const std::vector<double> my = bicubic_weights(H, out_h, scale_h), mx = bicubic_weights(W, out_w, scale_w);
  // Rows first into a double buffer [out_h, W, C], then columns.
  std::vector<double> rows(static_cast<size_t>(out_h * W * C), 0.0);
  for (int64_t o = 0; o < out_h; ++o)
    for (int64_t i = 0; i < H; ++i) {
      const double w = my[static_cast<size_t>(o * H + i)];
      if (w == 0) continue;
      const real* src = x.data() + i * W * C;
      double* dst = rows.data() + o * W * C;
      for (int64_t k = 0; k < W * C; ++k) dst[k] += w * double(src[k]);
    }
  Tensor y(Shape{out_h, out_w, C});
  std::vector<double> acc(static_cast<size_t>(C));
  for (int64_t o = 0; o < out_h; ++o)
    for (int64_t q = 0; q < out_w; ++q) {
      std::fill(acc.begin(), acc.end(), 0.0);
      for (int64_t j = 0; j < W; ++j) {
        const double w = mx[static_cast<size_t>(q * W + j)];
        if (w == 0) continue;
        const double* src = rows.data() + (o * W + j) * C;
        for (int64_t c = 0; c < C; ++c) acc[static_cast<size_t>(c)] += w * src[c];
      }
      real* dst = y.data() + (o * out_w + q) * C;
      for (int64_t c = 0; c < C; ++c) dst[c] = real(acc[static_cast<size_t>(c)]);
    }
  return y;
}

Var resize_bicubic(Var x, int64_t out_h, int64_t out_w, double scale_h, double scale_w) {
  PONY_CHECK(x.valid() && x.ndim() == 3, "resize_bicubic: input ", x.valid() ? x.shape().str() : std::string("(empty)"),
             ", expected [H, W, C]");
  const int64_t H = x.shape()[0], W = x.shape()[1], C = x.shape()[2];
  Tape& tape = *x.tape;
  const Var my = tape.constant(to_tensor(bicubic_weights(H, out_h, scale_h), out_h, H));
  const Var mx = tape.constant(to_tensor(bicubic_weights(W, out_w, scale_w), out_w, W));
  const Var rows = reshape(matmul(my, reshape(x, {H, W * C})), {out_h, W, C});
  return matmul(mx, rows);  // [out_w, W] shared across the out_h batch -> [out_h, out_w, C]
}

ViT::ViT(ParamScope scope, const ViTOptions& o, Rng& rng) : o_(o), prefix_(scope.prefix()), store_(&scope.store()) {
  PONY_CHECK(o.depth >= 1 && o.dim >= 1 && o.heads >= 1 && o.dim % o.heads == 0 && o.mlp_hidden >= 1 &&
                 o.patch >= 1 && o.in_channels >= 1 && o.pos_grid >= 1,
             "ViT '", prefix_, "': depth ", o.depth, ", dim ", o.dim, ", heads ", o.heads, ", mlp ", o.mlp_hidden,
             ", patch ", o.patch, ", channels ", o.in_channels, ", pos grid ", o.pos_grid, " (all positive, dim % heads == 0)");
  PONY_CHECK(o.key_block >= -1 && o.key_block < o.depth, "ViT '", prefix_, "': key_block ", o.key_block,
             " outside [-1, ", o.depth, ")");
  const int64_t E = o.dim, G = o.pos_grid, K = o.in_channels * o.patch * o.patch;
  // DINO's state_dict order, so that a seeded model draws its values in a fixed order.
  cls_ = &scope.add("cls_token", Shape{1, 1, E}, init::normal(rng, real(0.02)));
  pos_ = &scope.add("pos_embed", Shape{1, 1 + G * G, E}, init::normal(rng, real(0.02)));
  const real bound = real(1) / std::sqrt(real(K));
  patch_w_ = &scope.add("patch_embed.proj.weight", Shape{E, o.in_channels, o.patch, o.patch},
                        init::uniform(rng, -bound, bound));
  patch_b_ = &scope.add("patch_embed.proj.bias", Shape{E}, init::uniform(rng, -bound, bound));
  ViTBlockOptions bo;
  bo.dim = E;
  bo.heads = o.heads;
  bo.mlp_hidden = o.mlp_hidden;
  bo.eps = o.eps;
  bo.activation = Activation::kGelu;
  const ParamScope blocks = scope.scope("blocks");
  blocks_.reserve(static_cast<size_t>(o.depth));
  for (int64_t i = 0; i < o.depth; ++i) blocks_.emplace_back(blocks.scope(std::to_string(i)), bo, rng);
  norm_ = LayerNorm(scope.scope("norm"), E, o.eps);
  if (o_.key_block < 0) o_.key_block = o.depth - 1;
  // The block's own forward does not expose its qkv, so the keys are recomputed from its weights.
  const ParamScope kb = blocks.scope(std::to_string(o_.key_block));
  key_norm_w_ = &kb.get("norm1.weight");
  key_norm_b_ = &kb.get("norm1.bias");
  key_qkv_w_ = &kb.get("attn.qkv.weight");
  key_qkv_b_ = &kb.get("attn.qkv.bias");
}

Var ViT::position_embedding(const ParamVars& pv, int64_t gh, int64_t gw) const {
  const int64_t E = o_.dim, G = o_.pos_grid;
  const Var pos = pv(*store_, *pos_);
  if (gh == G && gw == G) return pos;
  const Var cls = slice(pos, 1, 0, 1);
  const Var grid = reshape(slice(pos, 1, 1, 1 + G * G), {G, G, E});
  Var resized;
  if (o_.resize == PosEmbedResize::kDinoScaleFactor) {
    // DINO: scale_factor = (g + 0.1) / sqrt(N); PyTorch derives the size as floor(G * scale).
    const double sh = (double(gh) + 0.1) / double(G), sw = (double(gw) + 0.1) / double(G);
    PONY_CHECK(bicubic_output_size(G, sh) == gh && bicubic_output_size(G, sw) == gw, "ViT '", prefix_,
               "': DINO's scale factor does not give a ", gh, "x", gw, " grid from ", G, "x", G);
    resized = resize_bicubic(grid, gh, gw, sh, sw);
  } else {
    resized = resize_bicubic(grid, gh, gw);
  }
  return concat({cls, reshape(resized, {1, gh * gw, E})}, 1);
}

ViTOutputs ViT::forward(const ParamVars& pv, Var images) const {
  PONY_CHECK(images.valid() && images.ndim() == 4 && images.shape()[1] == o_.in_channels, "ViT '", prefix_,
             "': images ", images.valid() ? images.shape().str() : std::string("(empty)"), ", expected [N, ",
             o_.in_channels, ", H, W]");
  const int64_t N = images.shape()[0], C = o_.in_channels, p = o_.patch, E = o_.dim;
  const int64_t gh = images.shape()[2] / p, gw = images.shape()[3] / p, L = gh * gw;
  PONY_CHECK(gh >= 1 && gw >= 1, "ViT '", prefix_, "': images ", images.shape().str(), " are smaller than one ", p,
             "x", p, " patch");
  Var x = images;
  if (images.shape()[2] != gh * p) x = slice(x, 2, 0, gh * p);
  if (images.shape()[3] != gw * p) x = slice(x, 3, 0, gw * p);
  if (o_.map_to_pm1) x = add(mul(x, real(2)), real(-1));
  // The stride-p convolution as one GEMM over patches flattened in the weight's (c, ky, kx) order.
  x = reshape(permute(reshape(x, {N, C, gh, p, gw, p}), {0, 2, 4, 1, 3, 5}), {N, L, C * p * p});
  x = linear(x, reshape(pv(*store_, *patch_w_), {E, C * p * p}), pv(*store_, *patch_b_));
  x = concat({expand(pv(*store_, *cls_), Shape{N, 1, E}), x}, 1);
  x = add(x, position_embedding(pv, gh, gw));
  ViTOutputs out;
  for (int64_t i = 0; i < o_.depth; ++i) {
    if (i == o_.key_block) {
      const Var h = layer_norm(x, pv(*store_, *key_norm_w_), pv(*store_, *key_norm_b_), o_.eps);
      const Var k = linear(h, slice(pv(*store_, *key_qkv_w_), 0, E, 2 * E), slice(pv(*store_, *key_qkv_b_), 0, E, 2 * E));
      out.keys = reshape(slice(k, 1, 1, 1 + L), {N, gh, gw, E});
    }
    x = blocks_[static_cast<size_t>(i)].forward(pv, x);
  }
  const Var y = norm_.forward(pv, x);
  out.tokens = reshape(slice(y, 1, 1, 1 + L), {N, gh, gw, E});
  out.cls = reshape(slice(y, 1, 0, 1), {N, E});
  return out;
}

PONY_NS_END

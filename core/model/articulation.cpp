// articulation.cpp: the per-bone inputs and the attention network of articulation.h.
#include "core/model/articulation.h"

#include <algorithm>
#include <string>

#include "autodiff/ops.h"
#include "nn/embedding.h"

PONY_NS_BEGIN

namespace {
constexpr double kPi = 3.14159265358979323846;

std::string shape_of(Var v) { return v.valid() ? v.shape().str() : std::string("(empty)"); }
}  // namespace

ArticulationOptions articulation_options(const config::RunConfig& c) {
  ArticulationOptions o;
  o.dim = c.articulation.dim;
  o.blocks = c.articulation.blocks;
  o.heads = c.articulation.heads;
  o.mlp_dim = c.articulation.mlp_dim;
  o.position_frequencies = c.articulation.position_frequencies;
  o.image_tokens = c.articulation.image_tokens;
  o.feat_dim = c.encoder.feature_dim;
  o.token_dim = c.encoder.token_dim;
  o.bones = c.skeleton.bones;
  o.camera_distance = c.pose.camera_distance;
  o.spatial_scale = c.sdf.spatial_scale;
  o.constraints.constrain_legs = true;
  o.constraints.extra_constraints = c.skeleton.extra_constraints;
  return o;
}

Tensor image_token_centres(int M) {
  PONY_CHECK(M >= 1, "image_token_centres: grid ", M, ", expected >= 1");
  Tensor uv(Shape{1, 1, int64_t(M) * M, 2});
  for (int r = 0; r < M; ++r)
    for (int c = 0; c < M; ++c) {
      uv[2 * (r * M + c)] = real((2.0 * c + 1) / M - 1);
      uv[2 * (r * M + c) + 1] = real((2.0 * r + 1) / M - 1);
    }
  return uv;
}

BoneCodes bone_codes(const Tensor& bones, const Tensor& w2c, const Perspective& perspective, double distance,
                     double scale) {
  const Shape& bs = bones.shape();
  PONY_CHECK(bs.ndim == 4 && bs[2] == 2 && bs[3] == 3, "bone_codes: rest bones ", bs.str(), ", expected [N,J,2,3]");
  const int64_t N = bs[0], J = bs[1];
  PONY_CHECK(w2c.shape() == Shape({N, 4, 4}), "bone_codes: w2c ", w2c.shape().str(), ", expected [", N, ",4,4]");
  const Tensor P = perspective_matrix(perspective);
  BoneCodes out{Tensor(Shape{N, J, 2}), Tensor(Shape{N, J, 9})};
  for (int64_t n = 0; n < N; ++n) {
    const real* m = w2c.data() + 16 * n;
    double mvp[16];
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) {
        double acc = 0;
        for (int k = 0; k < 4; ++k) acc += double(P[4 * r + k]) * double(m[4 * k + c]);
        mvp[4 * r + c] = acc;
      }
    for (int64_t j = 0; j < J; ++j) {
      const real* b = bones.data() + ((n * J + j) * 6);
      double mid[3], clip[4];
      for (int k = 0; k < 3; ++k) mid[k] = 0.5 * (double(b[k]) + double(b[3 + k]));
      for (int r = 0; r < 4; ++r) clip[r] = mvp[4 * r + 0] * mid[0] + mvp[4 * r + 1] * mid[1] + mvp[4 * r + 2] * mid[2] + mvp[4 * r + 3];
      PONY_CHECK(clip[3] > 0, "bone_codes: bone ", j, " of frame ", n, " lies behind the camera (clip w ", clip[3], ")");
      real* uv = out.uv.data() + (n * J + j) * 2;
      real* code = out.code.data() + (n * J + j) * 9;
      uv[0] = real(clip[0] / clip[3]);
      uv[1] = real(clip[1] / clip[3]);
      code[0] = uv[0];
      code[1] = uv[1];
      for (int e = 0; e < 2; ++e)
        for (int r = 0; r < 3; ++r) {
          double cam = double(m[4 * r + 3]) + (r == 2 ? distance : 0.0);
          for (int k = 0; k < 3; ++k) cam += double(m[4 * r + k]) * double(b[3 * e + k]);
          code[2 + 3 * e + r] = real(cam / scale * 2);
        }
      code[8] = real((double(j) + 0.5) / double(J) * 2 - 1);
    }
  }
  return out;
}

Var bone_features(Var feat_key, Var tokens, const Tensor& uv) {
  PONY_CHECK(uv.ndim() == 3 && uv.shape()[2] == 2, "bone_features: uv ", uv.shape().str(), ", expected [N,J,2]");
  const int64_t N = uv.shape()[0], J = uv.shape()[1];
  PONY_CHECK(feat_key.valid() && feat_key.ndim() == 2 && feat_key.shape()[0] == N, "bone_features: feat_key ",
             shape_of(feat_key), ", expected [", N, ",F]");
  PONY_CHECK(tokens.valid() && tokens.ndim() == 4 && tokens.shape()[0] == N, "bone_features: tokens ",
             shape_of(tokens), ", expected [", N, ",G,G,C]");
  const int64_t F = feat_key.shape()[1], C = tokens.shape()[3];
  Tape& t = *feat_key.tape;
  Var grid = t.constant(Tensor(Shape{N, 1, J, 2}, std::span<const real>(uv.data(), size_t(uv.numel()))));
  Var sampled = grid_sample(permute(tokens, {0, 3, 1, 2}), grid);        // [N,C,1,J]
  Var per_bone = permute(reshape(sampled, {N, C, J}), {0, 2, 1});         // [N,J,C]
  Var global = expand(unsqueeze(feat_key, 1), Shape{N, J, F});            // [N,J,F]
  return concat({global, per_bone}, 2);
}

ArticulationNetwork::ArticulationNetwork(ParamScope scope, const ArticulationOptions& o, Rng& rng) : o_(o) {
  PONY_CHECK(o.dim >= 1 && o.blocks >= 0 && o.heads >= 1 && o.dim % o.heads == 0 && o.mlp_dim >= 1 &&
                 o.position_frequencies >= 0 && o.image_tokens >= 0 && o.feat_dim >= 1 && o.token_dim >= 1 &&
                 o.bones >= 1,
             "ArticulationNetwork: dim ", o.dim, ", blocks ", o.blocks, ", heads ", o.heads, ", mlp_dim ", o.mlp_dim,
             ", image_tokens ", o.image_tokens, ", feat_dim ", o.feat_dim, ", token_dim ", o.token_dim,
             ": expected positive sizes (image_tokens >= 0), dim % heads == 0");
  const int64_t in = o.feat_dim + o.token_dim + code_dim();
  in_linear_ = Linear(scope.scope("in_layer.0"), in, o.dim, true, rng);
  in_norm_ = LayerNorm(scope.scope("in_layer.2"), o.dim, real(1e-5));
  if (o.image_tokens > 0) {
    image_linear_ = Linear(scope.scope("image_in.0"), o.token_dim + image_code_dim(), o.dim, true, rng);
    image_norm_ = LayerNorm(scope.scope("image_in.2"), o.dim, real(1e-5));
  }
  ViTBlockOptions b;
  b.dim = o.dim;
  b.heads = o.heads;
  b.mlp_hidden = o.mlp_dim;
  b.qkv_bias = false;
  b.proj_bias = true;
  b.eps = real(1e-5);
  for (int i = 0; i < o.blocks; ++i) blocks_.emplace_back(scope.scope("blocks." + std::to_string(i)), b, rng);
  out_layer_ = Linear(scope.scope("out_layer"), o.dim, 3, true, rng);
}

Var ArticulationNetwork::raw(const ParamVars& pv, Var feat_key, Var tokens, const Tensor& rest_bones,
                             const Tensor& w2c, const Perspective& perspective) const {
  PONY_CHECK(feat_key.valid() && feat_key.ndim() == 2 && feat_key.shape()[1] == o_.feat_dim,
             "ArticulationNetwork: feat_key ", shape_of(feat_key), ", expected [N,", o_.feat_dim,
             "] (the network was built for encoder feature_dim ", o_.feat_dim, ")");
  const int64_t N = feat_key.shape()[0];
  PONY_CHECK(tokens.valid() && tokens.ndim() == 4 && tokens.shape()[0] == N && tokens.shape()[3] == o_.token_dim,
             "ArticulationNetwork: tokens ", shape_of(tokens), ", expected [", N, ",G,G,", o_.token_dim,
             "] (the network was built for encoder token_dim ", o_.token_dim, ")");
  PONY_CHECK(rest_bones.shape() == Shape({N, o_.bones, 2, 3}), "ArticulationNetwork: rest bones ",
             rest_bones.shape().str(), ", expected [", N, ",", o_.bones, ",2,3]");
  const BoneCodes codes = bone_codes(rest_bones, w2c, perspective, o_.camera_distance, o_.spatial_scale);
  Tape& t = pv.tape();
  Var feat = bone_features(feat_key, tokens, codes.uv);
  const HarmonicEmbedding emb{o_.position_frequencies, real(0.9 * kPi), true};
  Var code = emb.forward(t.constant(codes.code));  // [N,J,153]
  Var x = in_linear_.forward(pv, concat({feat, code}, 2), Activation::kGelu);
  x = in_norm_.forward(pv, x);
  const int64_t J = o_.bones;
  if (o_.image_tokens > 0) {
    const int64_t M = int64_t(o_.image_tokens) * o_.image_tokens, C = o_.token_dim;
    const Tensor centres = image_token_centres(o_.image_tokens);  // [1,1,M,2]
    Tensor grid(Shape{N, 1, M, 2});
    for (int64_t n = 0; n < N; ++n) std::copy_n(centres.data(), 2 * M, grid.data() + n * 2 * M);
    Var sampled = grid_sample(permute(tokens, {0, 3, 1, 2}), t.constant(grid));  // [N,C,1,M]
    Var image = permute(reshape(sampled, {N, C, M}), {0, 2, 1});                  // [N,M,C]
    Var where = emb.forward(t.constant(centres.reshaped(Shape{1, M, 2})));         // [1,M,34]
    Var y = image_linear_.forward(pv, concat({image, expand(where, Shape{N, M, image_code_dim()})}, 2),
                                  Activation::kGelu);
    x = concat({x, image_norm_.forward(pv, y)}, 1);  // [N,J+M,dim]
  }
  for (const ViTBlock& b : blocks_) x = b.forward(pv, x);
  if (o_.image_tokens > 0) x = slice(x, 1, 0, J);
  return out_layer_.forward(pv, x);  // [N,J,3]
}

Var ArticulationNetwork::forward(const ParamVars& pv, Var feat_key, Var tokens, const Tensor& rest_bones,
                                 const Tensor& w2c, const Perspective& perspective) const {
  return constrain_bone_angles(raw(pv, feat_key, tokens, rest_bones, w2c, perspective), o_.constraints);
}

PONY_NS_END

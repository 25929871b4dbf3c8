// articulation.h: the stage-1 articulation network of REFERENCE.md section 6.4 (parameters under
// the scope given, normally "articulation"), and the per-bone inputs it shares with the motion VAE.
//
// One token per bone, attention across the 20 bones of one frame:
//   feature [F + C] = [feat_key, Phi(u_b)]: Phi = the token map bilinearly sampled (align_corners
//     false, zero padding) at u_b, the NDC projection through mvp = P w2c of the rest bone's
//     midpoint (x = column, y = row, -1 = left/top);
//   code [9] = [u_b (2), start and end of the rest bone in camera space, (w2c p + (0, 0, d)) / s * 2
//     (6; d = camera distance 10, s = spatial scale 7), (b + 0.5) / 20 * 2 - 1 (1)], harmonic-
//     embedded with the raw values first (9 (1 + 2 K) = 153-d for K = 8, w_k = 0.9 pi 2^k).
// The projection and the code are detached (computed from the values of w2c and the bones);
// gradients reach feat_key and the token map.
// Network: in_layer = Linear(F + C + 153 -> dim), GELU, LayerNorm (eps 1e-5); `blocks` pre-LN ViT
// blocks (heads, mlp_dim, qkv without bias, eps 1e-5); out_layer Linear(dim -> 3); then
// constrain_bone_angles (render/skeleton_angles.h) -> radians.
// image_tokens = M > 0 (ours, not the reference's; 0 is the reference): the token map, sampled at
// the centres of an M x M grid of cells (an exact average pool when M divides G), joins the 20 bone
// tokens in every block's attention, so that a bone can look for its part anywhere in the image,
// not only where its rest pose projects. Each image token is image_in = Linear(C + 2 (1 + 2 K) ->
// dim), GELU, LayerNorm over [token, harmonic code of its NDC centre]; only the bone tokens reach
// out_layer.
// Parameter names: in_layer.0.*, in_layer.2.* (the LayerNorm), image_in.0.*, image_in.2.* (with
// image tokens), blocks.<i>.*, out_layer.*.
// Shapes: feat_key [N,F]; tokens [N,G,G,C] (channel-last); rest bones [N,20,2,3] in the model
// frame; w2c [N,4,4] -> angles [N,20,3].
#pragma once
#include <cstdint>
#include <vector>

#include "core/config/run_config.h"
#include "nn/linear.h"
#include "nn/norm.h"
#include "nn/transformer.h"
#include "render/camera.h"
#include "render/skeleton_angles.h"

PONY_NS_BEGIN

struct ArticulationOptions {
  int dim = 256;
  int blocks = 4;
  int heads = 8;
  int mlp_dim = 512;
  int position_frequencies = 8;
  int image_tokens = 0;     // M: an M x M grid of image tokens in the attention (0: bone tokens only)
  int64_t feat_dim = 256;   // F of feat_key
  int64_t token_dim = 384;  // C of the token map
  int bones = 20;
  double camera_distance = 10;
  double spatial_scale = 7;
  AngleConstraints constraints{true, false};  // horse training: extra_constraints false
};

ArticulationOptions articulation_options(const config::RunConfig& c);

// The detached per-bone inputs: NDC midpoints [N,J,2] and the 9-d codes [N,J,9].
struct BoneCodes {
  Tensor uv;    // [N,J,2]
  Tensor code;  // [N,J,9]
};
// NDC centres [1,1,M*M,2] of an M x M grid of cells, row-major (x = column, y = row).
Tensor image_token_centres(int M);

BoneCodes bone_codes(const Tensor& rest_bones, const Tensor& w2c, const Perspective& perspective,
                     double camera_distance = 10, double spatial_scale = 7);

// [feat_key, sampled tokens] per bone: [N,J,F+C] (the VAE's 640-d feature at the paper's sizes).
Var bone_features(Var feat_key, Var tokens, const Tensor& uv);

class ArticulationNetwork {
 public:
  ArticulationNetwork() = default;
  ArticulationNetwork(ParamScope scope, const ArticulationOptions& o, Rng& rng);

  // Raw network output [N,J,3] (before the constraints).
  Var raw(const ParamVars& pv, Var feat_key, Var tokens, const Tensor& rest_bones, const Tensor& w2c,
          const Perspective& perspective) const;
  // Constrained bone angles in radians [N,J,3].
  Var forward(const ParamVars& pv, Var feat_key, Var tokens, const Tensor& rest_bones, const Tensor& w2c,
              const Perspective& perspective) const;
  const ArticulationOptions& options() const { return o_; }
  int64_t code_dim() const { return 9 * (1 + 2 * int64_t(o_.position_frequencies)); }
  int64_t image_code_dim() const { return 2 * (1 + 2 * int64_t(o_.position_frequencies)); }

 private:
  ArticulationOptions o_;
  Linear in_linear_;
  LayerNorm in_norm_;
  Linear image_linear_;  // with image_tokens > 0
  LayerNorm image_norm_;
  std::vector<ViTBlock> blocks_;
  Linear out_layer_;
};

PONY_NS_END

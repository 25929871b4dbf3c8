// motion_vae.h: the stage-2 motion VAE of REFERENCE.md section 7 (parameters under the scope given,
// normally "vae"), its stage-2 loss, and longer motions by chaining decoded windows.
//
// Shapes: bone inputs [B,T,J,In] (J = 20 bones; In = F + C + 9 (1 + 2 K), the articulation
// network's per-bone input: 640 + 153 = 793 at the paper's sizes); mu, logvar, z [B,d];
// angles [B,T,J,3] in radians after constrain_bone_angles.
//
// Network (post-LN PyTorch layers, GELU, dropout 0, no masks, all tokens batch-first here):
//   in_layer.0 Linear(In -> d), GELU, in_layer.2 LayerNorm, skelEmbedding Linear(d -> d);
//   E_s: [boneFeatQuery; J bone tokens] (no PE) -> spatial_encoder.layers.<i>, nu_t = token 0;
//   E_t: [muQuery; sigmaQuery; nu_1..nu_T] + PE(0..T+1) -> temporal_encoder.layers.<i>,
//        mu = token 0, logvar = token 1;
//   z = mu + exp(logvar / 2) eps;
//   D_t: T queries PE(0..T-1), memory z (one token) -> temporal_decoder.layers.<i> -> z_t;
//   D_s: per (b, t) J queries PE(0..J-1), memory z_t -> spatial_decoder.layers.<i>,
//        final_layer Linear(d -> 3), then the constraints.
// The reference runs sequence-first with the encoder flattened batch-major (b T + t) and the
// decoder time-major (t B + b); both layouts only pick which tokens share an attention, so one
// consistent batch-major flattening (n = b T + t) gives the same function.
#pragma once
#include <cstdint>
#include <utility>
#include <vector>

#include "core/config/run_config.h"
#include "core/model/articulation.h"
#include "core/model/losses.h"
#include "nn/linear.h"
#include "nn/norm.h"
#include "nn/transformer.h"
#include "render/skeleton_angles.h"

PONY_NS_BEGIN

struct MotionVaeOptions {
  int dim = 256;        // latent_dim d
  int layers = 4;       // in each of the four stacks
  int heads = 4;
  int ff_dim = 1024;
  int64_t input_dim = 793;  // per-bone input width, from the articulation options
  int bones = 20;
  double sample_scale = 1.5;  // generation: z = scale * N(0, I)
  AngleConstraints constraints{true, false};  // horse training: extra_constraints false
};

// The per-bone input width of the articulation network: F + C + 9 (1 + 2 K).
int64_t bone_input_dim(const ArticulationOptions& a);
MotionVaeOptions motion_vae_options(const config::VaeConfig& v, const ArticulationOptions& a);
MotionVaeOptions motion_vae_options(const config::RunConfig& c);

// The VAE's per-bone input from the encoder outputs: [feature (F + C), harmonic code] per bone,
// [N,J,In] (the same tensors the articulation network builds; reshape to [B,T,J,In]).
Var vae_bone_inputs(Var feat_key, Var tokens, const Tensor& rest_bones, const Tensor& w2c,
                    const Perspective& perspective, const ArticulationOptions& a);

class MotionVAE {
 public:
  MotionVAE() = default;
  MotionVAE(ParamScope scope, const MotionVaeOptions& o, Rng& rng);

  // E_s + E_t: bone inputs [B,T,J,In] -> {mu, logvar} [B,d].
  std::pair<Var, Var> encode(const ParamVars& pv, Var bone_inputs) const;
  // D_t + D_s: z [B,d] -> raw angles [B,T,J,3] (before the constraints).
  Var decode_raw(const ParamVars& pv, Var z, int64_t T) const;
  // Constrained angles in radians [B,T,J,3].
  Var decode(const ParamVars& pv, Var z, int64_t T) const;

  const MotionVaeOptions& options() const { return o_; }
  ParamStore& store() const { return *store_; }

 private:
  MotionVaeOptions o_;
  ParamStore* store_ = nullptr;
  Linear in_linear_, skel_embedding_, final_layer_;
  LayerNorm in_norm_;
  Param* bone_query_ = nullptr;
  Param* mu_query_ = nullptr;
  Param* sigma_query_ = nullptr;
  std::vector<TransformerEncoderLayer> spatial_encoder_, temporal_encoder_;
  std::vector<TransformerDecoderLayer> temporal_decoder_, spatial_decoder_;
};

struct VaeOutput {
  Var angles;  // [B,T,J,3] radians
  Var mu;      // [B,d]
  Var logvar;  // [B,d]
};

// Encode, reparameterise with eps ~ N(0, I) drawn from rng ([B,d], row-major), decode.
VaeOutput encode_decode(const ParamVars& pv, const MotionVAE& vae, Var bone_inputs, Rng& rng);
// The same with a given eps [B,d] (gradient checks, deterministic tests).
VaeOutput encode_decode(const ParamVars& pv, const MotionVAE& vae, Var bone_inputs, const Tensor& eps);
// Generation: z = scale * N(0, I) [B,d], decoded to angles [B,T,J,3].
Var sample(const ParamVars& pv, const MotionVAE& vae, int B, int T, Rng& rng, double scale = 1.5);

// The released code's stage-2 objective: w.teacher * MSE(angles, teacher) + w.kld * KL(mu, logvar),
// through compute_losses (terms "teacher" and "kld"). teacher_angles [B,T,J,3] are the frozen
// stage-1 network's angles (a Tensor: no gradient).
LossResult vae_stage2_loss(const VaeOutput& out, const Tensor& teacher_angles, const config::LossWeights& w);

// Longer motions (the paper's "transition latent codes"; no reference code). Windows of T frames
// are decoded from latents z_0..z_{W-1}; consecutive windows overlap by `overlap` frames. z_0 is a
// sample; each next z_w starts as a sample and is optimised by Adam (the VAE's weights fixed) on
//   join(w) = mean over the overlap k = 0..K-1 of (A_{w-1}[T-K+k] - A_w[k])^2
//           + velocity_weight * mean over k = 1..K-1 of (dA_{w-1}[T-K+k] - dA_w[k])^2,
//             dA[k] = A[k] - A[k-1] (so K >= 2),
//   plus prior_weight * mean(z^2) / scale^2, which keeps z where the decoder was trained.
// The output crossfades the overlap linearly: frames T-K..T-1 of window w-1 blend into frames
// 0..K-1 of window w. T_total = W T - (W - 1) K.
struct ChainOptions {
  int windows = 3;
  int frames = 10;        // T of one window
  int overlap = 2;        // K, 2 <= K < T
  int steps = 100;        // Adam steps per transition
  double lr = 0.1;
  double velocity_weight = 1;
  double prior_weight = 1e-5;  // join mismatches are ~1e-3 rad^2: a larger prior would dominate them
  double scale = 1.5;
};
struct ChainResult {
  Tensor angles;                     // [1, T_total, J, 3] radians
  Tensor latents;                    // [W, d] the latents used (z_0 sampled, the rest optimised)
  std::vector<double> join_before;   // per join: join(w) with the sampled z_w (naive concatenation)
  std::vector<double> join_after;    // the same after optimisation
};
// Runs on its own tape, under no gradient for the VAE's parameters (their gradients are untouched).
ChainResult chain_samples(const MotionVAE& vae, const ChainOptions& o, Rng& rng);

PONY_NS_END

// motion_vae.cpp: the motion VAE, its stage-2 loss and window chaining; see motion_vae.h.
#include "core/model/motion_vae.h"

#include <cmath>
#include <limits>
#include <string>

#include "autodiff/ops.h"
#include "nn/embedding.h"
#include "nn/optim.h"

PONY_NS_BEGIN

namespace {
constexpr double kPi = 3.14159265358979323846;

std::string shape_of(Var v) { return v.valid() ? v.shape().str() : std::string("(empty)"); }

TransformerLayerOptions layer_options(const MotionVaeOptions& o) {
  TransformerLayerOptions l;
  l.d_model = o.dim;
  l.heads = o.heads;
  l.dim_feedforward = o.ff_dim;
  l.dropout = 0;
  l.activation = Activation::kGelu;
  l.layer_norm_eps = real(1e-5);
  l.batch_first = true;
  return l;
}

// PE(0..L-1) [L,d] repeated `copies` times: [copies, L, d].
Tensor repeated_encoding(int64_t copies, int64_t L, int64_t d) {
  const Tensor pe = sinusoidal_encoding(L, d);
  Tensor out(Shape{copies, L, d});
  for (int64_t c = 0; c < copies; ++c)
    for (int64_t i = 0; i < L * d; ++i) out[c * L * d + i] = pe[i];
  return out;
}

// A learned [1,1,d] query token repeated to [n,1,d].
Var query_tokens(const ParamVars& pv, ParamStore& store, Param& p, int64_t n) {
  const int64_t d = p.shape()[2];
  return expand(pv(store, p), Shape{n, 1, d});
}

}  // namespace

int64_t bone_input_dim(const ArticulationOptions& a) {
  return a.feat_dim + a.token_dim + 9 * (1 + 2 * int64_t(a.position_frequencies));
}

MotionVaeOptions motion_vae_options(const config::VaeConfig& v, const ArticulationOptions& a) {
  MotionVaeOptions o;
  o.dim = v.latent_dim;
  o.layers = v.layers;
  o.heads = v.heads;
  o.ff_dim = v.ff_dim;
  o.sample_scale = v.sample_scale;
  o.input_dim = bone_input_dim(a);
  o.bones = a.bones;
  o.constraints = a.constraints;
  return o;
}

MotionVaeOptions motion_vae_options(const config::RunConfig& c) {
  return motion_vae_options(c.vae, articulation_options(c));
}

Var vae_bone_inputs(Var feat_key, Var tokens, const Tensor& rest_bones, const Tensor& w2c,
                    const Perspective& perspective, const ArticulationOptions& a) {
  PONY_CHECK(feat_key.valid() && feat_key.ndim() == 2 && feat_key.shape()[1] == a.feat_dim, "vae_bone_inputs: feat_key ",
             shape_of(feat_key), ", expected [N,", a.feat_dim, "] (encoder feature_dim)");
  PONY_CHECK(tokens.valid() && tokens.ndim() == 4 && tokens.shape()[3] == a.token_dim, "vae_bone_inputs: tokens ",
             shape_of(tokens), ", expected [N,G,G,", a.token_dim, "] (encoder token_dim)");
  const BoneCodes codes = bone_codes(rest_bones, w2c, perspective, a.camera_distance, a.spatial_scale);
  Tape& t = *feat_key.tape;
  Var feat = bone_features(feat_key, tokens, codes.uv);
  const HarmonicEmbedding emb{a.position_frequencies, real(0.9 * kPi), true};
  return concat({feat, emb.forward(t.constant(codes.code))}, 2);
}

MotionVAE::MotionVAE(ParamScope scope, const MotionVaeOptions& o, Rng& rng) : o_(o), store_(&scope.store()) {
  PONY_CHECK(o.dim >= 1 && o.layers >= 1 && o.heads >= 1 && o.dim % o.heads == 0 && o.ff_dim >= 1 &&
                 o.input_dim >= 1 && o.bones >= 1 && o.sample_scale > 0,
             "MotionVAE: dim ", o.dim, ", layers ", o.layers, ", heads ", o.heads, ", ff_dim ", o.ff_dim, ", input_dim ",
             o.input_dim, ", bones ", o.bones, ", sample_scale ", o.sample_scale,
             ": expected positive sizes, dim % heads == 0, at least one layer");
  const int64_t d = o.dim;
  in_linear_ = Linear(scope.scope("in_layer.0"), o.input_dim, d, true, rng);
  in_norm_ = LayerNorm(scope.scope("in_layer.2"), d, real(1e-5));
  skel_embedding_ = Linear(scope.scope("skelEmbedding"), d, d, true, rng);
  // The reference initialises the three query tokens with torch.randn.
  bone_query_ = &scope.add("boneFeatQuery", Shape{1, 1, d}, init::normal(rng, 1));
  mu_query_ = &scope.add("muQuery", Shape{1, 1, d}, init::normal(rng, 1));
  sigma_query_ = &scope.add("sigmaQuery", Shape{1, 1, d}, init::normal(rng, 1));
  const TransformerLayerOptions l = layer_options(o);
  auto name = [](const char* stack, int i) { return std::string(stack) + ".layers." + std::to_string(i); };
  for (int i = 0; i < o.layers; ++i) spatial_encoder_.emplace_back(scope.scope(name("spatial_encoder", i)), l, rng);
  for (int i = 0; i < o.layers; ++i) temporal_encoder_.emplace_back(scope.scope(name("temporal_encoder", i)), l, rng);
  for (int i = 0; i < o.layers; ++i) temporal_decoder_.emplace_back(scope.scope(name("temporal_decoder", i)), l, rng);
  for (int i = 0; i < o.layers; ++i) spatial_decoder_.emplace_back(scope.scope(name("spatial_decoder", i)), l, rng);
  final_layer_ = Linear(scope.scope("final_layer"), d, 3, true, rng);
}

std::pair<Var, Var> MotionVAE::encode(const ParamVars& pv, Var x) const {
  PONY_CHECK(x.valid() && x.ndim() == 4 && x.shape()[2] == o_.bones && x.shape()[3] == o_.input_dim,
             "MotionVAE::encode: bone inputs ", shape_of(x), ", expected [B,T,", o_.bones, ",", o_.input_dim,
             "] (the VAE was built for input_dim ", o_.input_dim, ")");
  const int64_t B = x.shape()[0], T = x.shape()[1], J = o_.bones, d = o_.dim;
  PONY_CHECK(B >= 1 && T >= 1, "MotionVAE::encode: bone inputs ", x.shape().str(), " have no sequence or frame");
  Tape& t = pv.tape();
  // Spatial encoder: one sequence of [query; J bones] per frame (n = b T + t).
  Var h = in_linear_.forward(pv, reshape(x, {B * T, J, o_.input_dim}), Activation::kGelu);
  h = skel_embedding_.forward(pv, in_norm_.forward(pv, h));
  Var s = concat({query_tokens(pv, *store_, *bone_query_, B * T), h}, 1);  // [BT, J+1, d]
  for (const TransformerEncoderLayer& l : spatial_encoder_) s = l.forward(pv, s);
  Var nu = reshape(slice(s, 1, 0, 1), {B, T, d});
  // Temporal encoder: [muQuery; sigmaQuery; nu_1..nu_T] + PE(0..T+1) per sequence.
  Var q = concat({query_tokens(pv, *store_, *mu_query_, B), query_tokens(pv, *store_, *sigma_query_, B), nu}, 1);
  q = add(q, t.constant(repeated_encoding(1, T + 2, d)));
  for (const TransformerEncoderLayer& l : temporal_encoder_) q = l.forward(pv, q);
  return {reshape(slice(q, 1, 0, 1), {B, d}), reshape(slice(q, 1, 1, 2), {B, d})};
}

Var MotionVAE::decode_raw(const ParamVars& pv, Var z, int64_t T) const {
  PONY_CHECK(z.valid() && z.ndim() == 2 && z.shape()[1] == o_.dim && z.shape()[0] >= 1, "MotionVAE::decode: z ",
             shape_of(z), ", expected [B,", o_.dim, "]");
  PONY_CHECK(T >= 1, "MotionVAE::decode: frames ", T, ", expected at least 1");
  const int64_t B = z.shape()[0], J = o_.bones, d = o_.dim;
  Tape& t = pv.tape();
  // Temporal decoder: T time queries (zeros + PE) against the single latent token.
  Var memory = reshape(z, {B, 1, d});
  Var x = t.constant(repeated_encoding(B, T, d));
  for (const TransformerDecoderLayer& l : temporal_decoder_) x = l.forward(pv, x, memory);
  // Spatial decoder: J bone queries (zeros + PE) per frame against that frame's z_t.
  Var frame_memory = reshape(x, {B * T, 1, d});
  Var y = t.constant(repeated_encoding(B * T, J, d));
  for (const TransformerDecoderLayer& l : spatial_decoder_) y = l.forward(pv, y, frame_memory);
  return reshape(final_layer_.forward(pv, y), {B, T, J, 3});
}

Var MotionVAE::decode(const ParamVars& pv, Var z, int64_t T) const {
  return constrain_bone_angles(decode_raw(pv, z, T), o_.constraints);
}

VaeOutput encode_decode(const ParamVars& pv, const MotionVAE& vae, Var bone_inputs, const Tensor& eps) {
  auto [mu, logvar] = vae.encode(pv, bone_inputs);
  PONY_CHECK(eps.shape() == mu.shape(), "encode_decode: eps ", eps.shape().str(), ", expected ", mu.shape().str(),
             " ([B, latent_dim])");
  Var z = add(mu, mul(exp(mul(logvar, real(0.5))), pv.tape().constant(eps)));
  return {vae.decode(pv, z, bone_inputs.shape()[1]), mu, logvar};
}

VaeOutput encode_decode(const ParamVars& pv, const MotionVAE& vae, Var bone_inputs, Rng& rng) {
  PONY_CHECK(bone_inputs.valid() && bone_inputs.ndim() == 4, "encode_decode: bone inputs ", shape_of(bone_inputs),
             ", expected [B,T,J,In]");
  const Tensor eps = Tensor::randn(Shape{bone_inputs.shape()[0], vae.options().dim}, rng);
  return encode_decode(pv, vae, bone_inputs, eps);
}

Var sample(const ParamVars& pv, const MotionVAE& vae, int B, int T, Rng& rng, double scale) {
  PONY_CHECK(B >= 1 && T >= 1, "sample: ", B, " sequences of ", T, " frames, expected at least 1 of each");
  PONY_CHECK(scale > 0 && std::isfinite(scale), "sample: scale ", scale, ", expected a positive number");
  const Tensor z = Tensor::randn(Shape{B, vae.options().dim}, rng, real(scale));
  return vae.decode(pv, pv.tape().constant(z), T);
}

LossResult vae_stage2_loss(const VaeOutput& out, const Tensor& teacher_angles, const config::LossWeights& w) {
  PONY_CHECK(out.angles.valid() && out.mu.valid() && out.logvar.valid(),
             "vae_stage2_loss: the VAE output needs angles, mu and logvar");
  PONY_CHECK(teacher_angles.shape() == out.angles.shape(), "vae_stage2_loss: teacher angles ",
             teacher_angles.shape().str(), ", expected the VAE angles' ", out.angles.shape().str());
  LossInputs in;
  in.vae_angles = out.angles;
  in.teacher_angles = teacher_angles;
  in.mu = out.mu;
  in.logvar = out.logvar;
  // Every other input is empty, so compute_losses computes only "teacher" and "kld".
  return compute_losses(in, w);
}

// ---- chaining ----

namespace {

// join(w) of motion_vae.h: prev [1,T,J,3] fixed, a [1,T,J,3] the next window.
Var join_mismatch(Var a, const Tensor& prev, int64_t T, int64_t K, double velocity_weight) {
  Var p = slice(a.tape->constant(prev), 1, T - K, T);
  Var n = slice(a, 1, 0, K);
  Var pose = mean(square(sub(p, n)));
  Var dp = sub(slice(p, 1, 1, K), slice(p, 1, 0, K - 1));
  Var dn = sub(slice(n, 1, 1, K), slice(n, 1, 0, K - 1));
  return add(pose, mul(mean(square(sub(dp, dn))), real(velocity_weight)));
}

// The VAE's parameters as leaves that read in place and take no gradient.
std::vector<Var> fixed_params(Tape& t, ParamStore& s) {
  std::vector<Var> v;
  v.reserve(s.size());
  for (Param& p : s) v.push_back(t.param(p.shape(), p.value(), nullptr));
  return v;
}

}  // namespace

ChainResult chain_samples(const MotionVAE& vae, const ChainOptions& o, Rng& rng) {
  PONY_CHECK(o.windows >= 1 && o.frames >= 2 && o.overlap >= 2 && o.overlap < o.frames && o.steps >= 0 && o.lr > 0 &&
                 o.scale > 0 && o.velocity_weight >= 0 && o.prior_weight >= 0,
             "chain_samples: windows ", o.windows, ", frames ", o.frames, ", overlap ", o.overlap, ", steps ", o.steps,
             ", lr ", o.lr, ", scale ", o.scale,
             ": expected windows >= 1, 2 <= overlap < frames, steps >= 0, positive lr and scale");
  ParamStore& store = vae.store();
  PONY_CHECK(store.finalized(), "chain_samples: the VAE's parameter store is not finalized");
  const int64_t W = o.windows, T = o.frames, K = o.overlap, J = vae.options().bones, d = vae.options().dim;
  const int64_t frame = J * 3;

  ChainResult r;
  r.latents = Tensor(Shape{W, d});
  std::vector<Tensor> windows;
  Tape tape;
  auto decode_fixed = [&](const Tensor& z) {
    NoGradGuard ng;
    tape.clear();
    const std::vector<Var> vars = fixed_params(tape, store);
    const ParamVars pv(tape, store, vars);
    return vae.decode(pv, tape.constant(z), T).value();
  };

  Tensor z0 = Tensor::randn(Shape{1, d}, rng, real(o.scale));
  for (int64_t i = 0; i < d; ++i) r.latents[i] = z0[i];
  windows.push_back(decode_fixed(z0));

  for (int64_t w = 1; w < W; ++w) {
    ParamStore zs;
    Param& zp = zs.add("z", Tensor::randn(Shape{1, d}, rng, real(o.scale)));
    zs.finalize();
    Adam adam(zs, AdamOptions{o.lr});
    const Tensor& prev = windows.back();
    Tensor best = zp.value_tensor();
    double best_join = std::numeric_limits<double>::infinity();
    for (int step = 0; step <= o.steps; ++step) {
      tape.clear();
      const std::vector<Var> vars = fixed_params(tape, store);
      const ParamVars pv(tape, store, vars);
      Var z = zs.bind(tape, zp);
      Var join = join_mismatch(vae.decode(pv, z, T), prev, T, K, o.velocity_weight);
      const double j = double(join.item());
      PONY_CHECK(std::isfinite(j), "chain_samples: the join mismatch of window ", w, " became ", j, " at step ", step);
      if (step == 0) r.join_before.push_back(j);
      if (j < best_join) best_join = j, best = zp.value_tensor();
      if (step == o.steps) break;
      Var loss = add(join, mul(mean(square(z)), real(o.prior_weight / (o.scale * o.scale))));
      adam.zero_grad();
      tape.backward(loss);
      adam.step();
    }
    r.join_after.push_back(best_join);
    for (int64_t i = 0; i < d; ++i) r.latents[w * d + i] = best[i];
    windows.push_back(decode_fixed(best));
  }

  // Window w starts at frame w (T - K); its first K frames crossfade with the previous window's last K.
  const int64_t total = W * T - (W - 1) * K;
  r.angles = Tensor(Shape{1, total, J, 3});
  real* out = r.angles.data();
  for (int64_t w = 0; w < W; ++w) {
    const real* a = windows[size_t(w)].data();
    const int64_t start = w * (T - K);
    for (int64_t k = 0; k < T; ++k) {
      real* dst = out + (start + k) * frame;
      const real* src = a + k * frame;
      if (w > 0 && k < K) {
        const real alpha = real(double(k + 1) / double(K + 1));
        for (int64_t i = 0; i < frame; ++i) dst[i] = (1 - alpha) * dst[i] + alpha * src[i];
      } else {
        for (int64_t i = 0; i < frame; ++i) dst[i] = src[i];
      }
    }
  }
  return r;
}

PONY_NS_END

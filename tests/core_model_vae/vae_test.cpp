// vae_test.cpp: the stage-2 motion VAE (REFERENCE.md section 7): shapes, the angle constraints,
// determinism with a fixed eps, batch independence of the flattening, the KL at the prior, the
// parameter counts at the paper and cpu presets, overfitting a toy teacher, input-width plumbing
// from the articulation options, bad shapes, and chaining windows into longer motions.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "autodiff/ops.h"
#include "core/model/motion_vae.h"
#include "nn/optim.h"

using namespace pony;

namespace {

MotionVaeOptions small_vae(int64_t input_dim = 7, bool extra = false) {
  MotionVaeOptions o;
  o.dim = 16;
  o.layers = 1;
  o.heads = 2;
  o.ff_dim = 32;
  o.input_dim = input_dim;
  o.constraints.extra_constraints = extra;
  return o;
}

struct Model {
  ParamStore store;
  MotionVAE vae;
  Model(const MotionVaeOptions& o, uint64_t seed = 1) {
    Rng rng(seed);
    vae = MotionVAE(store.scope("vae"), o, rng);
    store.finalize();
  }
};

Tensor randn(const Shape& s, uint64_t seed, double sd = 1) {
  Rng rng(seed);
  return Tensor::randn(s, rng, real(sd));
}

// PyTorch's TransformerEncoderLayer / DecoderLayer parameter counts (biases, two / three norms).
int64_t encoder_layer_params(int64_t d, int64_t ff) { return (3 * d * d + 3 * d) + (d * d + d) + (d * ff + ff) + (ff * d + d) + 4 * d; }
int64_t decoder_layer_params(int64_t d, int64_t ff) { return encoder_layer_params(d, ff) + (4 * d * d + 4 * d) + 2 * d; }
int64_t expected_params(int64_t in, int64_t d, int64_t layers, int64_t ff) {
  const int64_t input = (in * d + d) + 2 * d + (d * d + d);  // in_layer.0, in_layer.2, skelEmbedding
  return input + 3 * d + 2 * layers * encoder_layer_params(d, ff) + 2 * layers * decoder_layer_params(d, ff) +
         (3 * d + 3);
}

}  // namespace

TEST(MotionVae, EncodeDecodeAndSampleShapes) {
  Model m(small_vae());
  Tape t;
  Rng rng(3);
  const VaeOutput o = encode_decode(t, m.vae, t.constant(randn(Shape{2, 5, 20, 7}, 4)), rng);
  EXPECT_EQ(o.angles.shape(), Shape({2, 5, 20, 3}));
  EXPECT_EQ(o.mu.shape(), Shape({2, 16}));
  EXPECT_EQ(o.logvar.shape(), Shape({2, 16}));
  EXPECT_EQ(sample(t, m.vae, 3, 4, rng).shape(), Shape({3, 4, 20, 3}));
}

TEST(MotionVae, AnglesStayWithinTheConstraints) {
  for (bool extra : {false, true}) {
    Model m(small_vae(7, extra), 5);
    Tape t;
    Rng rng(6);
    // A large latent scale pushes the raw outputs far out; the constraints must still hold.
    const Tensor a = sample(t, m.vae, 4, 6, rng, 20.0).value();
    const Tensor lim = angle_constraint_scale(m.vae.options().constraints);
    int nonzero = 0;
    for (int64_t i = 0; i < a.numel(); ++i) {
      const double l = lim[i % 60];
      EXPECT_LE(std::abs(double(a[i])), l) << i;
      if (l == 0) {
        EXPECT_EQ(a[i], 0) << i;
      }
      nonzero += a[i] != 0;
    }
    EXPECT_GT(nonzero, a.numel() / 3);
    // Body bones reach past half their 60-degree range somewhere: the output is not squashed to 0.
    double body_max = 0;
    for (int64_t i = 0; i < a.numel(); ++i)
      if ((i % 60) / 3 < 8) body_max = std::max(body_max, std::abs(double(a[i])));
    EXPECT_GT(body_max, 0.01);
  }
}

TEST(MotionVae, FixedEpsIsDeterministicAndEpsMatters) {
  Model m(small_vae(), 7);
  const Tensor x = randn(Shape{2, 4, 20, 7}, 8);
  const Tensor eps = randn(Shape{2, 16}, 9);
  auto run = [&](const Tensor& e) {
    Tape t;
    return encode_decode(t, m.vae, t.constant(x), e).angles.value();
  };
  const Tensor a = run(eps), b = run(eps);
  for (int64_t i = 0; i < a.numel(); ++i) ASSERT_EQ(a[i], b[i]) << i;
  // The Rng overload draws eps [B,d] from the generator: the same seed gives the same bits.
  Rng r1(10), r2(10);
  Tape t1, t2;
  const Tensor c = encode_decode(t1, m.vae, t1.constant(x), r1).angles.value();
  const Tensor d = encode_decode(t2, m.vae, t2.constant(x), r2).angles.value();
  for (int64_t i = 0; i < c.numel(); ++i) ASSERT_EQ(c[i], d[i]) << i;
  const Tensor e = run(randn(Shape{2, 16}, 11));
  double diff = 0;
  for (int64_t i = 0; i < a.numel(); ++i) diff = std::max(diff, std::abs(double(a[i] - e[i])));
  EXPECT_GT(diff, 1e-4);
}

TEST(MotionVae, SequencesOfABatchAreIndependent) {
  // Sequence 1 of a batch of 2 gives what it gives alone: the flattening keeps (b, t, bone) apart.
  Model m(small_vae(), 12);
  const Tensor x = randn(Shape{2, 3, 20, 7}, 13);
  const Tensor eps = randn(Shape{2, 16}, 14);
  Tape t;
  const VaeOutput both = encode_decode(t, m.vae, t.constant(x), eps);
  const Tensor x1(Shape{1, 3, 20, 7}, std::span<const real>(x.data() + 420, 420));
  const Tensor e1(Shape{1, 16}, std::span<const real>(eps.data() + 16, 16));
  const VaeOutput one = encode_decode(t, m.vae, t.constant(x1), e1);
  const Tensor a = both.angles.value(), b = one.angles.value();
  for (int64_t i = 0; i < 180; ++i) EXPECT_NEAR(a[180 + i], b[i], 1e-5) << i;
  const Tensor mu = both.mu.value(), mu1 = one.mu.value();
  for (int64_t i = 0; i < 16; ++i) EXPECT_NEAR(mu[16 + i], mu1[i], 1e-5) << i;
  // And the frame order matters to the temporal encoder (PE), so mu is not a bag of frames.
  Tensor swapped = x1;
  for (int64_t i = 0; i < 140; ++i) std::swap(swapped[i], swapped[140 + i]);
  const Tensor mu_s = encode_decode(t, m.vae, t.constant(swapped), e1).mu.value();
  double diff = 0;
  for (int64_t i = 0; i < 16; ++i) diff = std::max(diff, std::abs(double(mu_s[i] - mu1[i])));
  EXPECT_GT(diff, 1e-4);
}

TEST(MotionVae, KlIsZeroAtThePriorAndTheLossUsesItsWeights) {
  Tape t;
  const Tensor angles = randn(Shape{1, 2, 20, 3}, 15, 0.2);
  VaeOutput o{t.constant(angles), t.constant(Tensor(Shape{2, 5})), t.constant(Tensor(Shape{2, 5}))};
  const config::LossWeights w;
  LossResult r = vae_stage2_loss(o, angles, w);
  EXPECT_EQ(r.value("kld"), 0);
  EXPECT_EQ(r.value("teacher"), 0);
  EXPECT_EQ(r.total.item(), 0);
  EXPECT_EQ(r.terms.size(), 2u);
  // mu = 1, logvar = 0: KL = 0.5 sum mu^2 = 2.5 per row; teacher MSE of a 0.1 offset = 0.01.
  Tensor shifted = angles;
  for (int64_t i = 0; i < shifted.numel(); ++i) shifted[i] += real(0.1);
  o.mu = t.constant(Tensor::full(Shape{2, 5}, 1));
  r = vae_stage2_loss(o, shifted, w);
  EXPECT_NEAR(r.value("kld"), 2.5, 1e-6);
  EXPECT_NEAR(r.value("teacher"), 0.01, 1e-6);
  EXPECT_NEAR(r.total.item(), w.teacher * 0.01 + w.kld * 2.5, 1e-5);
}

TEST(MotionVae, ParameterCountsAtThePaperAndCpuPresets) {
  for (const char* preset : {"paper", "cpu"}) {
    const config::RunConfig c = config::preset_config(preset);
    const MotionVaeOptions o = motion_vae_options(c);
    Model m(o);
    const int64_t want = expected_params(o.input_dim, o.dim, o.layers, o.ff_dim);
    EXPECT_EQ(m.store.numel(), want) << preset;
    std::cout << "[ vae ] " << preset << ": input " << o.input_dim << ", d " << o.dim << ", layers " << o.layers
              << ", parameters " << m.store.numel() << "\n";
    if (std::string(preset) == "paper") {
      EXPECT_EQ(o.input_dim, 793);
      // REFERENCE.md section 7 estimates about 15M.
      EXPECT_GT(m.store.numel(), 14500000);
      EXPECT_LT(m.store.numel(), 15500000);
    }
  }
}

TEST(MotionVae, InputWidthFollowsTheArticulationInputs) {
  const config::RunConfig c = config::preset_config("tiny");
  const ArticulationOptions a = articulation_options(c);
  const MotionVaeOptions o = motion_vae_options(c);
  EXPECT_EQ(o.input_dim, a.feat_dim + a.token_dim + 9 * (1 + 2 * a.position_frequencies));
  EXPECT_EQ(o.dim, c.vae.latent_dim);
  EXPECT_EQ(o.layers, c.vae.layers);
  // vae_bone_inputs builds exactly that width, and the VAE takes it.
  const int64_t N = 2 * 3;
  Tensor bones(Shape{N, 20, 2, 3}), w2c(Shape{N, 4, 4});
  for (int64_t n = 0; n < N; ++n) {
    for (int j = 0; j < 20; ++j) {
      real* b = bones.data() + (n * 20 + j) * 6;
      b[0] = real(0.1 * j - 1), b[1] = real(0.05 * n), b[3] = real(0.1 * j - 0.9), b[4] = real(0.2);
    }
    real* m = w2c.data() + 16 * n;
    m[0] = m[5] = m[10] = m[15] = 1;
    m[11] = -10;
  }
  Tape t;
  Var feat = t.constant(randn(Shape{N, a.feat_dim}, 16));
  Var tokens = t.constant(randn(Shape{N, 4, 4, a.token_dim}, 17));
  Var in = vae_bone_inputs(feat, tokens, bones, w2c, Perspective{}, a);
  ASSERT_EQ(in.shape(), Shape({N, 20, o.input_dim}));
  Model m(o);
  Rng rng(18);
  EXPECT_EQ(encode_decode(t, m.vae, reshape(in, {2, 3, 20, o.input_dim}), rng).angles.shape(), Shape({2, 3, 20, 3}));
}

TEST(MotionVae, AdamOverfitsAToyTeacher) {
  Model m(small_vae(7), 19);
  const int64_t B = 2, T = 4;
  const Tensor x = randn(Shape{B, T, 20, 7}, 20);
  // A smooth toy motion inside the constraints: a sinusoid per bone and axis.
  Tape tt;
  Tensor raw(Shape{B, T, 20, 3});
  for (int64_t i = 0; i < raw.numel(); ++i) {
    const int64_t k = i % 60, f = (i / 60) % T, b = i / (60 * T);
    raw[i] = real(8 * std::sin(0.7 * double(f) + 0.3 * double(k) + 1.1 * double(b)));
  }
  const Tensor teacher = constrain_bone_angles(tt.constant(raw), m.vae.options().constraints).value();
  Adam adam(m.store, AdamOptions{3e-3});
  Rng rng(21);
  double first = 0, last = 0;
  const int nsteps = 100;
  for (int step = 0; step < nsteps; ++step) {
    Tape t;
    const LossResult r = vae_stage2_loss(encode_decode(t, m.vae, t.constant(x), rng), teacher, config::LossWeights{});
    if (step == 0) first = r.value("teacher");
    last = r.value("teacher");
    adam.zero_grad();
    t.backward(r.total);
    adam.step();
  }
  std::cout << "[ vae ] teacher MSE " << first << " -> " << last << " in " << nsteps << " Adam steps\n";
  EXPECT_LT(last, 0.3 * first);
}

TEST(MotionVae, BadShapesThrow) {
  Model m(small_vae(7));
  Tape t;
  Rng rng(22);
  EXPECT_THROW(encode_decode(t, m.vae, t.constant(Tensor(Shape{1, 2, 20, 8})), rng), Error);   // width
  EXPECT_THROW(encode_decode(t, m.vae, t.constant(Tensor(Shape{1, 2, 19, 7})), rng), Error);   // bones
  EXPECT_THROW(encode_decode(t, m.vae, t.constant(Tensor(Shape{2, 20, 7})), rng), Error);      // 3-D
  EXPECT_THROW(encode_decode(t, m.vae, t.constant(Tensor(Shape{2, 2, 20, 7})), Tensor(Shape{1, 16})), Error);
  EXPECT_THROW(m.vae.decode(t, t.constant(Tensor(Shape{2, 15})), 3), Error);
  EXPECT_THROW(m.vae.decode(t, t.constant(Tensor(Shape{2, 16})), 0), Error);
  EXPECT_THROW(sample(t, m.vae, 0, 3, rng), Error);
  const VaeOutput o = encode_decode(t, m.vae, t.constant(Tensor(Shape{1, 2, 20, 7})), rng);
  EXPECT_THROW(vae_stage2_loss(o, Tensor(Shape{1, 3, 20, 3}), config::LossWeights{}), Error);
  MotionVaeOptions bad = small_vae();
  bad.heads = 3;
  ParamStore s;
  EXPECT_THROW(MotionVAE(s.scope("vae"), bad, rng), Error);
  ChainOptions c;
  c.overlap = 1;
  EXPECT_THROW(chain_samples(m.vae, c, rng), Error);
}

TEST(MotionVae, ChainingLowersTheJoinMismatch) {
  Model m(small_vae(), 23);
  ChainOptions c;
  c.windows = 3;
  c.frames = 6;
  c.overlap = 2;
  Rng rng(24);
  const ChainResult r = chain_samples(m.vae, c, rng);
  ASSERT_EQ(r.angles.shape(), Shape({1, 3 * 6 - 2 * 2, 20, 3}));
  ASSERT_EQ(r.join_before.size(), 2u);
  ASSERT_EQ(r.join_after.size(), 2u);
  for (size_t j = 0; j < 2; ++j) {
    std::cout << "[ vae ] join " << j << ": " << r.join_before[j] << " -> " << r.join_after[j] << "\n";
    EXPECT_LT(r.join_after[j], 0.5 * r.join_before[j]) << j;
  }
  // The first window's frames before the overlap are its decoding, unchanged.
  Tape t;
  const Tensor z0(Shape{1, 16}, std::span<const real>(r.latents.data(), 16));
  const Tensor w0 = m.vae.decode(t, t.constant(z0), 6).value();
  for (int64_t i = 0; i < 4 * 60; ++i) EXPECT_EQ(r.angles[i], w0[i]) << i;
  // The VAE's own gradients are untouched by the latent optimisation.
  for (real g : m.store.grads()) ASSERT_EQ(g, 0);
}

// golden_layers_test.cpp: Linear (+ fused activations), MLP, CoordMLP (the SDF MLP with its
// Eikonal term, and the feature-conditioned deformation net), the harmonic and sinusoidal
// embeddings, LayerNorm, GroupNorm, Conv2d and Encoder32 against PyTorch (golden.h: metric and
// tolerances). Each test builds our module on the root scope so its names are the state_dict's.
#include <gtest/gtest.h>

#include <string>

#include "autodiff/dual.h"
#include "golden.h"
#include "nn/conv.h"
#include "nn/embedding.h"
#include "nn/mlp.h"
#include "nn/norm.h"

namespace pony::golden {
namespace {

TEST(GoldenLayers, Linear) {
  Fixture f("linear");
  const auto& c = f.config();
  ParamStore s;
  Rng rng(1);
  Linear lin(s.scope(""), c["in_features"], c["out_features"], c["bias"], rng);
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var x = f.input(t, "x");
  f.check_layer(t, lin.forward(t, x), s, {{"x", x}});
}

TEST(GoldenLayers, LinearActivations) {
  for (const char* act : {"relu", "leaky_relu", "gelu", "gelu_tanh", "sigmoid", "tanh"}) {
    SCOPED_TRACE(act);
    Fixture f(std::string("linear_") + act);
    const auto& c = f.config();
    ASSERT_EQ(c["activation"].get<std::string>(), act);
    ParamStore s;
    Rng rng(1);
    Linear lin(s.scope(""), c["in_features"], c["out_features"], c["bias"], rng);
    s.finalize();
    f.load_params(s);
    Tape t;
    const Var x = f.input(t, "x");
    f.check_layer(t, lin.forward(t, x, parse_activation(act), real(c["slope"].get<double>())), s, {{"x", x}});
  }
}

TEST(GoldenLayers, MlpRelu) {
  Fixture f("mlp_relu");
  const auto& c = f.config();
  ParamStore s;
  Rng rng(1);
  MLPOptions o;
  o.in = c["cin"], o.out = c["cout"], o.num_layers = c["num_layers"], o.hidden = c["nf"];
  MLP mlp(s.scope(""), o, rng);
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var x = f.input(t, "x");
  f.check_layer(t, mlp.forward(t, x), s, {{"x", x}});
}

TEST(GoldenLayers, HarmonicEmbedding) {
  for (const char* name : {"harmonic", "harmonic_noinput"}) {
    SCOPED_TRACE(name);
    Fixture f(name);
    const auto& c = f.config();
    // PyTorch's frequencies are float32(omega0 * 2^k) = float(omega0) * 2^k, as ours.
    const HarmonicEmbedding emb{c["freqs"].get<int>(), real(c["omega0"].get<double>()), c["include_input"]};
    ParamStore s;
    s.finalize();
    Tape t;
    const Var x = f.input(t, "x");
    f.check_layer(t, emb.forward(x), s, {{"x", x}});
  }
}

TEST(GoldenLayers, SinusoidalEncoding) {
  Fixture f("sinusoidal");
  const auto& c = f.config();
  const Tensor pe = sinusoidal_encoding(c["length"], c["dim"]);
  // Ours is computed in double and rounded once: compare with both of PyTorch's tables.
  f.check(pe, "out", kForwardTol);
  EXPECT_LE(rel_err(pe, f["f64.out"], "sinusoidal f64"), 1e-7);
}

CoordMLPOptions coord_options(const nlohmann::json& c) {
  CoordMLPOptions o;
  o.in = c["cin"], o.out = c["cout"], o.num_layers = c["num_layers"], o.hidden = c["nf"];
  o.harmonics = c["harmonics"], o.base_freq = real(c["omega0"].get<double>()), o.concat_input = true;
  o.feat_dim = c["extra_dim"], o.symmetrize = c["symmetrize"];
  return o;
}

TEST(GoldenLayers, CoordMlpSdf) {
  Fixture f("coordmlp_sdf");
  ParamStore s;
  Rng rng(1);
  CoordMLP sdf(s.scope(""), coord_options(f.config()), rng);
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var x = f.input(t, "x");
  f.check_layer(t, sdf.forward(t, x), s, {{"x", x}});
}

// The Eikonal term through the Dual forward, against PyTorch's double backward.
TEST(GoldenLayers, CoordMlpSdfEikonal) {
  Fixture f("coordmlp_sdf");
  ParamStore s;
  Rng rng(1);
  CoordMLP sdf(s.scope(""), coord_options(f.config()), rng);
  s.finalize();
  f.load_params(s);
  Tape t;
  const Dual y = sdf.forward(t, dual_seed(t.constant(f["in.x"])));
  f.check(y.value.value(), "out", kForwardTol);
  f.check(dual_gradient(y).value(), "eik.grad_x", kGradTol);
  const Var loss = eikonal_loss(y);
  f.check(Tensor(Shape{1}, loss.value().values()), "eik.loss", kForwardTol);
  s.zero_grad();
  t.backward(loss);
  for (const Param& p : s) f.check(p.grad_tensor(), "eik.grad.param." + p.name(), kGradTol);
}

TEST(GoldenLayers, CoordMlpWithFeature) {
  Fixture f("coordmlp_feat");
  ParamStore s;
  Rng rng(1);
  CoordMLP net(s.scope(""), coord_options(f.config()), rng);
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var x = f.input(t, "x"), feat = f.input(t, "feat");
  f.check_layer(t, net.forward(t, x, feat), s, {{"x", x}, {"feat", feat}});
}

TEST(GoldenLayers, LayerNorm) {
  Fixture f("layernorm");
  ParamStore s;
  LayerNorm ln(s.scope(""), f.config()["dim"], real(f.config()["eps"].get<double>()));
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var x = f.input(t, "x");
  f.check_layer(t, ln.forward(t, x), s, {{"x", x}});
}

TEST(GoldenLayers, LayerNormOfResidualSum) {
  Fixture f("layernorm_residual");
  ParamStore s;
  LayerNorm ln(s.scope(""), f.config()["dim"], real(f.config()["eps"].get<double>()));
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var x = f.input(t, "x"), r = f.input(t, "r");
  f.check_layer(t, ln.forward(t, x, r), s, {{"x", x}, {"r", r}});
}

TEST(GoldenLayers, GroupNorm) {
  Fixture f("groupnorm");
  const auto& c = f.config();
  ParamStore s;
  GroupNorm gn(s.scope(""), c["groups"], c["channels"], real(c["eps"].get<double>()));
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var x = f.input(t, "x");
  f.check_layer(t, gn.forward(t, x), s, {{"x", x}});
}

TEST(GoldenLayers, Conv2d) {
  Fixture f("conv2d");
  const auto& c = f.config();
  ParamStore s;
  Rng rng(1);
  Conv2d conv(s.scope(""), c["cin"], c["cout"], c["kernel"], c["stride"], c["padding"], c["bias"], rng);
  s.finalize();
  f.load_params(s);
  Tape t;
  const Var x = f.input(t, "x");
  f.check_layer(t, conv.forward(t, x), s, {{"x", x}});
}

TEST(GoldenLayers, Encoder32) {
  for (const char* name : {"encoder32_pose", "encoder32_feat"}) {
    SCOPED_TRACE(name);
    Fixture f(name);
    const auto& c = f.config();
    ParamStore s;
    Rng rng(1);
    Encoder32 enc(s.scope(""), c["cin"], c["cout"], c["nf"], rng);
    s.finalize();
    f.load_params(s);
    Tape t;
    const Var x = f.input(t, "x");
    f.check_layer(t, enc.forward(t, x), s, {{"x", x}});
  }
}

}  // namespace
}  // namespace pony::golden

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

using Json = nlohmann::json;

// x -> module.forward(t, x), the shape of most single-input fixtures.
constexpr auto kForwardX = [](Tape& t, const auto& m, const Inputs& in) { return m.forward(t, in["x"]); };

TEST(GoldenLayers, Linear) {
  check_module(
      "linear",
      [](const Json& c, ParamScope s, Rng& rng) { return Linear(s, c["in_features"], c["out_features"], c["bias"], rng); },
      kForwardX);
}

TEST(GoldenLayers, LinearActivations) {
  for (const std::string act : {"relu", "leaky_relu", "gelu", "gelu_tanh", "sigmoid", "tanh"}) {
    real slope = 0;
    check_module(
        "linear_" + act,
        [&](const Json& c, ParamScope s, Rng& rng) {
          EXPECT_EQ(c["activation"].get<std::string>(), act);
          slope = real(c["slope"].get<double>());
          return Linear(s, c["in_features"], c["out_features"], c["bias"], rng);
        },
        [&](Tape& t, const Linear& lin, const Inputs& in) { return lin.forward(t, in["x"], parse_activation(act), slope); });
  }
}

TEST(GoldenLayers, MlpRelu) {
  check_module(
      "mlp_relu", [](const Json& c, ParamScope s, Rng& rng) { return MLP(s, mlp_options(c), rng); }, kForwardX);
}

TEST(GoldenLayers, HarmonicEmbedding) {
  for (const char* name : {"harmonic", "harmonic_noinput"})
    check_module(
        name,
        [](const Json& c, ParamScope, Rng&) {
          // PyTorch's frequencies are float32(omega0 * 2^k) = float(omega0) * 2^k, as ours.
          return HarmonicEmbedding{c["freqs"].get<int>(), real(c["omega0"].get<double>()), c["include_input"]};
        },
        [](Tape&, const HarmonicEmbedding& emb, const Inputs& in) { return emb.forward(in["x"]); });
}

TEST(GoldenLayers, SinusoidalEncoding) {
  Fixture f("sinusoidal");
  const auto& c = f.config();
  const Tensor pe = sinusoidal_encoding(c["length"], c["dim"]);
  // Ours is computed in double and rounded once: compare with both of PyTorch's tables.
  f.check(pe, "out", kForwardTol);
  EXPECT_LE(rel_err(pe, f["f64.out"], "sinusoidal f64"), 1e-7);
}

CoordMLP make_coord_mlp(const Json& c, ParamScope s, Rng& rng) {
  CoordMLPOptions o;
  o.in = c["cin"], o.out = c["cout"], o.num_layers = c["num_layers"], o.hidden = c["nf"];
  o.harmonics = c["harmonics"], o.base_freq = real(c["omega0"].get<double>()), o.concat_input = true;
  o.feat_dim = c["extra_dim"], o.symmetrize = c["symmetrize"];
  return CoordMLP(s, o, rng);
}

TEST(GoldenLayers, CoordMlpSdf) { check_module("coordmlp_sdf", make_coord_mlp, kForwardX); }

// The Eikonal term through the Dual forward, against PyTorch's double backward.
TEST(GoldenLayers, CoordMlpSdfEikonal) {
  Fixture f("coordmlp_sdf");
  LoadedModule<CoordMLP> sdf(f, make_coord_mlp);
  Tape t;
  const Dual y = sdf.module.forward(t, dual_seed(t.constant(f["in.x"])));
  f.check(y.value.value(), "out", kForwardTol);
  f.check(dual_gradient(y).value(), "eik.grad_x", kGradTol);
  const Var loss = eikonal_loss(y);
  f.check(Tensor(Shape{1}, loss.value().values()), "eik.loss", kForwardTol);
  sdf.store.zero_grad();
  t.backward(loss);
  for (const Param& p : sdf.store) f.check(p.grad_tensor(), "eik.grad.param." + p.name(), kGradTol);
}

TEST(GoldenLayers, CoordMlpWithFeature) {
  check_module("coordmlp_feat", make_coord_mlp,
               [](Tape& t, const CoordMLP& net, const Inputs& in) { return net.forward(t, in["x"], in["feat"]); });
}

LayerNorm make_layer_norm(const Json& c, ParamScope s, Rng&) {
  return LayerNorm(s, c["dim"], real(c["eps"].get<double>()));
}

TEST(GoldenLayers, LayerNorm) { check_module("layernorm", make_layer_norm, kForwardX); }

TEST(GoldenLayers, LayerNormOfResidualSum) {
  check_module("layernorm_residual", make_layer_norm,
               [](Tape& t, const LayerNorm& ln, const Inputs& in) { return ln.forward(t, in["x"], in["r"]); });
}

TEST(GoldenLayers, GroupNorm) {
  check_module(
      "groupnorm",
      [](const Json& c, ParamScope s, Rng&) { return GroupNorm(s, c["groups"], c["channels"], real(c["eps"].get<double>())); },
      kForwardX);
}

TEST(GoldenLayers, Conv2d) {
  check_module(
      "conv2d",
      [](const Json& c, ParamScope s, Rng& rng) {
        return Conv2d(s, c["cin"], c["cout"], c["kernel"], c["stride"], c["padding"], c["bias"], rng);
      },
      kForwardX);
}

TEST(GoldenLayers, Encoder32) {
  for (const char* name : {"encoder32_pose", "encoder32_feat"})
    check_module(
        name, [](const Json& c, ParamScope s, Rng& rng) { return Encoder32(s, c["cin"], c["cout"], c["nf"], rng); },
        kForwardX);
}

}  // namespace
}  // namespace pony::golden

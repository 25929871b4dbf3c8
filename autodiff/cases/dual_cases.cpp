// dual_cases.cpp: gradient checks of forward-mode tangents (dual.h): the spatial gradient of a
// small SDF-like network and the Eikonal loss, differentiated with respect to the points and
// every weight. The network mirrors the reference's SDF field: |x| mirroring, a harmonic
// embedding (frequencies as a constant linear map, then sin and cos), a biased input layer,
// bias-free ReLU layers and a scalar output.
#include "autodiff/cases/cases.h"
#include "autodiff/dual.h"
#include "autodiff/ops.h"

PONY_NS_BEGIN

namespace {

// Frequencies as a [3*F, 3] matrix: row c*F + k picks coordinate c times w_k (coordinate-major).
Tensor frequency_matrix(int freqs, double base) {
  Tensor m(Shape{3 * freqs, 3});
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < freqs; ++k) m[(c * freqs + k) * 3 + c] = real(base * double(1 << k));
  return m;
}

Dual sdf_net(Tape& t, Var x, Var w_in, Var b_in, Var w_hidden, Var w_out, bool mirror) {
  Dual p = dual_seed(x);
  if (mirror) p = dual_abs(p);
  Dual xf = dual_linear(p, t.constant(frequency_matrix(2, 0.8)));
  Dual emb = dual_concat({p, dual_sin(xf), dual_cos(xf)});
  Dual h = dual_relu(dual_linear(emb, w_in, b_in));
  h = dual_relu(dual_linear(h, w_hidden));
  return dual_linear(h, w_out);
}

}  // namespace

void register_dual_cases(GradcheckRegistry& r) {
  for (bool mirror : {false, true}) {
    const std::string n = std::string("eikonal/sdf_mlp") + (mirror ? "_mirrored" : "");
    const int emb = 3 + 2 * 3 * 2;
    Tensor x = case_uniform(n, 0, Shape{6, 3}, -1.5, 1.5);
    nudge_from(x, {0.0}, 0.05);  // |x| has a kink at 0
    Tensor w_in = case_randn(n, 1, Shape{8, emb}, 0.5), b_in = case_randn(n, 2, Shape{8}, 0.3);
    Tensor w_hidden = case_randn(n, 3, Shape{8, 8}, 0.5), w_out = case_randn(n, 4, Shape{1, 8}, 0.5);
    auto fn = [mirror](Tape& t, std::span<const Var> in) {
      return eikonal_loss(sdf_net(t, in[0], in[1], in[2], in[3], in[4], mirror));
    };
    r.push_back({n, {x, w_in, b_in, w_hidden, w_out}, {}, fn});
    // The spatial gradient itself (all K x N entries), not only the loss.
    auto grad_fn = [mirror](Tape& t, std::span<const Var> in) {
      return dual_gradient(sdf_net(t, in[0], in[1], in[2], in[3], in[4], mirror));
    };
    r.push_back({n + "/gradient", {x, w_in, b_in, w_hidden, w_out}, {}, grad_fn});
  }
  {
    // Products of duals and added constants.
    const std::string n = "dual/mul_add";
    Tensor x = case_randn(n, 0, Shape{4, 3});
    Tensor w = case_randn(n, 1, Shape{2, 3}), c = case_randn(n, 2, Shape{2});
    r.push_back({n, {x, w, c}, {true, true, false}, [](Tape& t, std::span<const Var> in) {
                   Dual a = dual_sin(dual_linear(dual_seed(in[0]), in[1]));
                   Dual b = dual_add(dual_scale(dual_cos(dual_linear(dual_seed(in[0]), in[1])), 0.5), in[2]);
                   return dual_mul(a, b).tangent;
                 }});
  }
}

PONY_NS_END

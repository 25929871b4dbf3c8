// dual_test.cpp: forward-mode tangents (autodiff/dual.h) against reverse mode, in double.
// For a network f applied pointwise to x [N, 3], the reverse-mode gradient of sum_n f(x_n) with
// respect to x is, row by row, grad_x f(x_n): the tangents must equal it.
#include <gtest/gtest.h>

#include <cmath>

#include "autodiff/dual.h"
#include "autodiff/ops.h"

using namespace pony;

namespace {

Tensor randn(Shape s, uint64_t seed, double sd = 0.5) {
  Rng rng(seed);
  return Tensor::randn(s, rng, real(sd));
}

// |x| mirroring, sin/cos features, biased ReLU layer, tanh layer, scalar output.
Dual net(Tape& t, Var x, const Tensor& w1, const Tensor& b1, const Tensor& w2, const Tensor& w3) {
  Dual p = dual_abs(dual_seed(x));
  Dual f = dual_linear(p, t.constant(w1), t.constant(b1));
  Dual h = dual_relu(dual_concat({dual_sin(f), dual_cos(f), p}));
  Dual g = dual_linear(h, t.constant(w2));
  Dual g2 = dual_mul(g, g);  // a product of duals
  return dual_linear(dual_add(g2, dual_scale(g, 0.5)), t.constant(w3));
}

}  // namespace

TEST(Dual, TangentsEqualReverseModeGradient) {
  const int n = 9;
  Tensor x = randn(Shape{n, 3}, 1, 1.0);
  Tensor w1 = randn(Shape{6, 3}, 2), b1 = randn(Shape{6}, 3), w2 = randn(Shape{4, 15}, 4), w3 = randn(Shape{1, 4}, 5);

  Tape tape;
  Var xv = tape.input(x, true);
  Dual f = net(tape, xv, w1, b1, w2, w3);
  Tensor tangent = dual_gradient(f).value();  // [n, 3]
  tape.backward(sum(f.value));
  Tensor reverse = xv.grad_tensor();

  ASSERT_EQ(tangent.shape(), (Shape{n, 3}));
  double worst = 0, scale = 0;
  for (int64_t i = 0; i < tangent.numel(); ++i) {
    worst = std::max(worst, std::abs(double(tangent[i]) - double(reverse[i])));
    scale = std::max(scale, std::abs(double(reverse[i])));
  }
  EXPECT_GT(scale, 1e-3);  // the comparison is not between zeros
  EXPECT_LT(worst, 1e-12 * std::max(1.0, scale));
}

TEST(Dual, EikonalLossOfDistanceFunctionIsZero) {
  // f(x) = 2 - |x| (an exact distance, SDF > 0 inside) has |grad f| = 1 away from the origin,
  // so its Eikonal loss vanishes; dual.h has no sqrt, so the tangent -x/|x| is written by hand.
  Tape tape;
  Tensor x = randn(Shape{16, 3}, 7, 1.0);
  Var xv = tape.constant(x);
  // Tangent of -|x| by hand (dual.h has no sqrt): value -|x|, tangent -x/|x|.
  Var norm = sqrt(sum(square(xv), {-1}, true));  // [16, 1]
  Var tangent = unsqueeze(neg(div(xv, norm)), 2);  // [16, 3, 1]
  Dual f{add(neg(norm), real(2)), tangent};
  EXPECT_LT(std::abs(double(eikonal_loss(f).item())), 1e-24);
  // A scaled field has |grad| = 3: loss = (3 - 1)^2 = 4.
  EXPECT_NEAR(double(eikonal_loss(dual_scale(f, 3)).item()), 4.0, 1e-12);
}

TEST(Dual, ShapeErrorsNameTheOp) {
  Tape tape;
  Var x = tape.constant(Tensor(Shape{4, 3}));
  Dual d = dual_seed(x);
  Dual bad{x, x};
  try {
    dual_relu(bad);
    FAIL() << "expected pony::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("dual_relu"), std::string::npos) << e.what();
  }
  EXPECT_EQ(d.tangent.shape(), (Shape{4, 3, 3}));
}

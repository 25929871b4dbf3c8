// gradcheck_harness_test.cpp: the finite-difference harness itself, in the double build (pony::f64,
// the precision `pony gradcheck` runs in). A harness that never fails proves nothing, so this file
// writes small custom ops whose backward is deliberately wrong (scaled, overwriting instead of
// accumulating, missing) and checks that gradcheck() rejects them, while the correct op passes.
// Also: non-differentiable inputs are skipped, failures inside a case are reported, nudge_from.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <span>
#include <string>

#include "autodiff/gradcheck.h"
#include "autodiff/ops_elementwise.h"
#include "autodiff/tape.h"

namespace {

using pony::GradcheckCase;
using pony::GradcheckResult;
using pony::Node;
using pony::real;
using pony::Shape;
using pony::Tape;
using pony::Tensor;
using pony::Var;

static_assert(sizeof(real) == sizeof(double), "this test must be built against the double library");

// test_cube(x) = x^3 with a backward of scale * 3x^2 * g, written (=) or accumulated (+=).
struct CubeAttrs {
  double scale;
  bool overwrite;
};

void cube_backward(Tape& t, const Node& n) {
  real* ga = t.input_grad(n, 0);
  if (!ga) return;
  const CubeAttrs at = Tape::attrs<CubeAttrs>(n);
  const real* x = t.input(n, 0).value;
  for (int64_t i = 0; i < n.numel(); ++i) {
    const real contrib = real(at.scale) * 3 * x[i] * x[i] * n.grad[i];
    if (at.overwrite) ga[i] = contrib;
    else ga[i] += contrib;
  }
}

Var cube(Var a, double scale = 1, bool overwrite = false, bool with_backward = true) {
  Tape& t = *a.tape;
  Var out = t.record("test_cube", a.shape(), {a}, with_backward ? &cube_backward : nullptr);
  t.attrs<CubeAttrs>(out) = {scale, overwrite};
  for (int64_t i = 0; i < a.numel(); ++i) out.data()[i] = a.data()[i] * a.data()[i] * a.data()[i];
  return out;
}

Tensor inputs(const Shape& s, uint64_t seed) {
  pony::Rng rng(seed);
  return Tensor::uniform(s, rng, -1.5, 1.5);
}

GradcheckResult check_unary(const std::string& name, const Shape& s, std::function<Var(Var)> f) {
  GradcheckCase c{name, {inputs(s, 11)}, {}, [f](Tape&, std::span<const Var> in) { return f(in[0]); }};
  return pony::gradcheck(c);
}

TEST(GradcheckHarness, CorrectCustomOpPasses) {
  for (const Shape& s : {Shape{}, Shape{5}, Shape{2, 3}, Shape{2, 1, 4}}) {
    GradcheckResult r = check_unary("cube_ok", s, [](Var x) { return cube(x); });
    EXPECT_TRUE(r.ok) << s.str() << ": " << r.error;
    EXPECT_LT(r.max_rel_err, 1e-8) << s.str();
    EXPECT_EQ(r.checked, s.numel());
    EXPECT_NE(r.shapes.find(s.str()), std::string::npos) << r.shapes;
  }
}

TEST(GradcheckHarness, BackwardScaledBy1001Fails) {
  GradcheckResult r = check_unary("cube_scaled", Shape{2, 3}, [](Var x) { return cube(x, 1.001); });
  EXPECT_FALSE(r.ok);
  // |1.001a - a| / (1.001|a| + |a|) = 0.001 / 2.001 on every element.
  EXPECT_NEAR(r.max_rel_err, 0.001 / 2.001, 1e-6);
  EXPECT_NE(r.error.find("analytic"), std::string::npos) << r.error;
}

TEST(GradcheckHarness, ToleranceSitsWhereDocumented) {
  // Relative error 5e-6 fails, 5e-8 passes: the 1e-6 criterion is what is enforced.
  EXPECT_FALSE(check_unary("cube_1e-5", Shape{6}, [](Var x) { return cube(x, 1 + 1e-5); }).ok);
  EXPECT_TRUE(check_unary("cube_1e-7", Shape{6}, [](Var x) { return cube(x, 1 + 1e-7); }).ok);
}

TEST(GradcheckHarness, OverwritingInsteadOfAccumulatingFails) {
  // Used once, `=` and `+=` agree (the buffer starts at zero)...
  EXPECT_TRUE(check_unary("cube_overwrite_once", Shape{4}, [](Var x) { return cube(x, 1, true); }).ok);
  // ...used twice, the second contribution erases the first.
  GradcheckResult r =
      check_unary("cube_overwrite_twice", Shape{4}, [](Var x) { return cube(x, 1, true) + cube(x, 1, true); });
  EXPECT_FALSE(r.ok);
  EXPECT_GT(r.max_rel_err, 0.3);  // analytic is half the true gradient: 1/3
  EXPECT_TRUE(check_unary("cube_accumulate_twice", Shape{4}, [](Var x) { return cube(x) + cube(x); }).ok);
}

TEST(GradcheckHarness, MissingBackwardFails) {
  GradcheckResult r = check_unary("cube_no_backward", Shape{3}, [](Var x) { return cube(x, 1, false, false) * x; });
  EXPECT_FALSE(r.ok);
}

TEST(GradcheckHarness, ZeroGradientPasses) {
  GradcheckResult r = check_unary("times_zero", Shape{3, 2}, [](Var x) { return x * real(0); });
  EXPECT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.max_abs_err, 0);
}

TEST(GradcheckHarness, NonDifferentiableInputsAreSkipped) {
  // The wrong backward is on input 1, which the case declares non-differentiable.
  GradcheckCase c{"skip_second",
                  {inputs(Shape{3}, 1), inputs(Shape{3}, 2)},
                  {true, false},
                  [](Tape&, std::span<const Var> in) { return in[0] * cube(in[1], 2.0); }};
  GradcheckResult r = pony::gradcheck(c);
  EXPECT_TRUE(r.ok) << r.error;
  EXPECT_EQ(r.checked, 3);
  c.differentiable = {};
  r = pony::gradcheck(c);
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.checked, 6);
}

TEST(GradcheckHarness, ErrorsInsideACaseAreReported) {
  GradcheckCase throws{"throws", {inputs(Shape{2}, 3)}, {}, [](Tape&, std::span<const Var>) -> Var {
                         throw pony::Error("custom failure");
                       }};
  GradcheckResult r = pony::gradcheck(throws);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("custom failure"), std::string::npos) << r.error;

  Tensor neg(Shape{2}, {-1.0, -2.0});
  GradcheckCase nan{"log_of_negative", {neg}, {}, [](Tape&, std::span<const Var> in) { return pony::log(in[0]); }};
  r = pony::gradcheck(nan);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("finite"), std::string::npos) << r.error;

  // A shape error inside the case surfaces as its message.
  GradcheckCase bad{"bad_shapes", {inputs(Shape{2, 3}, 4), inputs(Shape{4}, 5)}, {},
                    [](Tape&, std::span<const Var> in) { return in[0] + in[1]; }};
  r = pony::gradcheck(bad);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("[2, 3]"), std::string::npos) << r.error;
}

TEST(GradcheckHarness, IsDeterministic) {
  auto f = [](Var x) { return pony::sin(x) * cube(x, 1.0003); };
  GradcheckResult a = check_unary("det", Shape{7}, f), b = check_unary("det", Shape{7}, f);
  EXPECT_EQ(a.max_rel_err, b.max_rel_err);
  EXPECT_EQ(a.max_abs_err, b.max_abs_err);
  EXPECT_EQ(a.ok, b.ok);
}

TEST(NudgeFrom, MovesValuesNearKinksToTheMarginOnTheirSide) {
  Tensor t(Shape{8}, {0.005, -0.005, 0.0, 0.5, 1.003, 0.98, 0.995, -3});
  pony::nudge_from(t, {0.0, 1.0});  // default margin 1e-2
  const double expect[8] = {0.01, -0.01, 0.01, 0.5, 1.01, 0.98, 0.99, -3};
  for (int i = 0; i < 8; ++i) EXPECT_DOUBLE_EQ(t[i], expect[i]) << i;

  Tensor u(Shape{3}, {0.95, 1.05, 0.5});
  pony::nudge_from(u, {1.0}, 0.1);
  EXPECT_DOUBLE_EQ(u[0], 0.9);
  EXPECT_DOUBLE_EQ(u[1], 1.1);
  EXPECT_DOUBLE_EQ(u[2], 0.5);
}

TEST(NudgeFrom, LeavesEveryValueAtLeastTheMarginAway) {
  pony::Rng rng(5);
  Tensor t = Tensor::uniform(Shape{4000}, rng, -2, 2);
  const Tensor before = t;
  pony::nudge_from(t, {-1.0, 0.0, 1.0}, 0.02);
  int moved = 0;
  for (int64_t i = 0; i < t.numel(); ++i) {
    for (double k : {-1.0, 0.0, 1.0}) EXPECT_GE(std::abs(t[i] - k), 0.02 - 1e-12) << t[i];
    if (t[i] != before[i]) {
      ++moved;
      EXPECT_LE(std::abs(t[i] - before[i]), 0.02) << "moved further than the margin";
    }
  }
  EXPECT_GT(moved, 0);  // 4000 draws: about 60 land within 0.02 of a kink
}

}  // namespace

// optim_test.cpp: Adam and AdamW against their closed forms on scalars for steps 1 and 2, groups,
// freezing, state access, and gradient clipping with torch.nn.utils.clip_grad_norm_ semantics.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "nn/optim.h"
#include "error_of.h"

namespace pony {
namespace {

using test::error_of;

// A few ulps of `real` around x: the optimizer works in `real`, the closed forms in double.
double tol(double x) { return 8 * std::numeric_limits<real>::epsilon() * std::max(1.0, std::abs(x)); }

struct Hyper {
  double lr, b1, b2, eps, wd;
};

// Closed forms for two steps on a scalar p0 with gradients g1, g2 (gradients do not depend on p,
// so L2 decay enters through the p at each step).
//   step 1: m1 = (1-b1) g1, v1 = (1-b2) g1^2, bias-corrected m1/(1-b1) = g1, v1/(1-b2) = g1^2:
//           p1 = p0 - lr g1 / (|g1| + eps)
//   step 2: m2 = (1-b1)(b1 g1 + g2), v2 = (1-b2)(b2 g1^2 + g2^2):
//           p2 = p1 - lr (m2 / (1-b1^2)) / (sqrt(v2 / (1-b2^2)) + eps)
std::pair<double, double> closed_form(double p0, double g1, double g2, const Hyper& h, bool adamw) {
  if (adamw) p0 *= 1 - h.lr * h.wd;
  else g1 += h.wd * p0;
  const double p1_ = p0 - h.lr * g1 / (std::abs(g1) + h.eps);
  double p1 = p1_;
  if (adamw) p1 *= 1 - h.lr * h.wd;
  else g2 += h.wd * p1;
  const double m2 = (1 - h.b1) * (h.b1 * g1 + g2);
  const double v2 = (1 - h.b2) * (h.b2 * g1 * g1 + g2 * g2);
  const double p2 = p1 - h.lr * (m2 / (1 - h.b1 * h.b1)) / (std::sqrt(v2 / (1 - h.b2 * h.b2)) + h.eps);
  return {p1_, p2};
}

template <class Opt, class Options>
void check_two_steps(double p0, double g1, double g2, const Hyper& h, bool adamw) {
  ParamStore store;
  Param& p = store.add("p", Shape{}, init::constant(static_cast<real>(p0)));
  store.finalize();
  Options o;
  o.lr = h.lr;
  o.beta1 = h.b1;
  o.beta2 = h.b2;
  o.eps = h.eps;
  o.weight_decay = h.wd;
  Opt opt(store, o);
  const auto [p1, p2] = closed_form(static_cast<real>(p0), static_cast<real>(g1), static_cast<real>(g2), h, adamw);
  p.grads()[0] = static_cast<real>(g1);
  opt.step();
  EXPECT_NEAR(p.values()[0], p1, tol(p1)) << "step 1, p0 " << p0 << " g1 " << g1;
  EXPECT_EQ(opt.step_count("p"), 1);
  // After step 1 the moments are (1-b1) g and (1-b2) g^2.
  const double g1e = adamw ? g1 : g1 + h.wd * static_cast<real>(p0);
  EXPECT_NEAR(opt.exp_avg("p")[0], (1 - h.b1) * g1e, tol(g1e));
  EXPECT_NEAR(opt.exp_avg_sq("p")[0], (1 - h.b2) * g1e * g1e, tol(g1e * g1e));
  p.grads()[0] = static_cast<real>(g2);
  opt.step();
  EXPECT_NEAR(p.values()[0], p2, tol(p2)) << "step 2, p0 " << p0 << " g1 " << g1 << " g2 " << g2;
  EXPECT_EQ(opt.step_count("p"), 2);
}

TEST(Adam, DefaultsArePyTorchs) {
  const AdamOptions a;
  EXPECT_EQ(a.lr, 1e-3);
  EXPECT_EQ(a.beta1, 0.9);
  EXPECT_EQ(a.beta2, 0.999);
  EXPECT_EQ(a.eps, 1e-8);
  EXPECT_EQ(a.weight_decay, 0.0);
  const AdamWOptions w;
  EXPECT_EQ(w.lr, 1e-3);
  EXPECT_EQ(w.beta1, 0.9);
  EXPECT_EQ(w.beta2, 0.999);
  EXPECT_EQ(w.eps, 1e-8);
  EXPECT_EQ(w.weight_decay, 1e-2);
}

TEST(Adam, FirstStepMovesByLrTimesSign) {
  // With default hyper-parameters step 1 is p - lr g / (|g| + eps), about lr against the gradient.
  ParamStore store;
  Param& p = store.add("p", Tensor(Shape{3}, {real(1), real(1), real(1)}));
  store.finalize();
  Adam opt(store);
  p.grads()[0] = real(0.5);
  p.grads()[1] = real(-20);
  p.grads()[2] = real(0);
  opt.step();
  EXPECT_NEAR(p.values()[0], 1 - 1e-3 * 0.5 / (0.5 + 1e-8), tol(1));
  EXPECT_NEAR(p.values()[1], 1 + 1e-3 * 20 / (20 + 1e-8), tol(1));
  EXPECT_EQ(p.values()[2], real(1));  // zero gradient: m = 0, no move
}

TEST(Adam, TwoStepsMatchTheClosedForm) {
  const Hyper def{1e-3, 0.9, 0.999, 1e-8, 0};
  check_two_steps<Adam, AdamOptions>(1.0, 0.5, -0.25, def, false);
  check_two_steps<Adam, AdamOptions>(-3.0, 2.0, 2.0, def, false);
  check_two_steps<Adam, AdamOptions>(0.25, -1e-3, 4.0, def, false);
  // Large lr and eps so that each term is visible; beta1 = 0.5 takes lerp's other branch.
  check_two_steps<Adam, AdamOptions>(2.0, 0.3, -0.7, {0.1, 0.5, 0.9, 0.05, 0}, false);
  check_two_steps<Adam, AdamOptions>(2.0, 0.3, -0.7, {0.1, 0.8, 0.99, 1e-3, 0}, false);
}

TEST(Adam, L2WeightDecayIsAddedToTheGradient) {
  check_two_steps<Adam, AdamOptions>(2.0, 0.3, -0.7, {0.1, 0.9, 0.999, 1e-8, 0.5}, false);
  check_two_steps<Adam, AdamOptions>(-1.5, 0.0, 0.0, {0.01, 0.9, 0.999, 1e-8, 0.1}, false);
}

TEST(AdamW, DecoupledWeightDecayScalesTheParameter) {
  check_two_steps<AdamW, AdamWOptions>(1.0, 0.5, -0.25, {1e-3, 0.9, 0.999, 1e-8, 1e-2}, true);
  check_two_steps<AdamW, AdamWOptions>(2.0, 0.3, -0.7, {0.1, 0.9, 0.999, 1e-8, 0.5}, true);
  // With a zero gradient only the decay acts: p (1 - lr wd) per step.
  ParamStore store;
  Param& p = store.add("p", Shape{}, init::constant(real(4)));
  store.finalize();
  AdamW opt(store, {.lr = 0.1, .weight_decay = 0.5});
  opt.step();
  EXPECT_NEAR(p.values()[0], 4 * 0.95, tol(4));
  opt.step();
  EXPECT_NEAR(p.values()[0], 4 * 0.95 * 0.95, tol(4));
  EXPECT_STREQ(opt.kind(), "adamw");
  EXPECT_TRUE(opt.decoupled_weight_decay());
}

TEST(Adam, LargeParametersSplitIntoBlocksMatchElementwise) {
  const int64_t n = 100'003;  // several blocks, odd tail
  ParamStore store;
  Param& p = store.add("big", Shape{n}, init::constant(real(0.5)));
  Param& q = store.add("small", Shape{7}, init::constant(real(-0.5)));
  store.finalize();
  for (int64_t i = 0; i < n; ++i)
    p.grads()[static_cast<size_t>(i)] = static_cast<real>(std::sin(0.001 * static_cast<double>(i)));
  for (size_t i = 0; i < 7; ++i) q.grads()[i] = real(1);
  Adam opt(store, {.lr = 0.01, .eps = 1e-3});
  opt.step();
  for (int64_t i = 0; i < n; i += 997) {
    const double g = static_cast<real>(std::sin(0.001 * static_cast<double>(i)));
    const double want = 0.5 - 0.01 * g / (std::abs(g) + 1e-3);
    ASSERT_NEAR(p.values()[static_cast<size_t>(i)], want, tol(1)) << i;
  }
  EXPECT_NEAR(q.values()[6], -0.5 - 0.01 / (1 + 1e-3), tol(1));
}

TEST(Adam, GroupsByLongestPrefixWithTheirOwnLr) {
  ParamStore store;
  Param& a = store.add("enc.a", Shape{}, init::constant(real(1)));
  Param& b = store.add("enc.head.b", Shape{}, init::constant(real(1)));
  Param& c = store.add("dec.c", Shape{}, init::constant(real(1)));
  Param& d = store.add("encoder.d", Shape{}, init::constant(real(1)));  // not under "enc"
  store.finalize();
  Adam opt(store, {.lr = 1e-3}, {{"enc", 0.1, std::nullopt}, {"enc.head", 0.01, std::nullopt}});
  EXPECT_EQ(opt.group_of(a).prefix, "enc");
  EXPECT_EQ(opt.group_of(b).prefix, "enc.head");
  EXPECT_EQ(opt.group_of(c).prefix, "");
  EXPECT_EQ(opt.group_of(d).prefix, "");
  for (real& g : store.grads()) g = real(1);
  opt.step();
  // With g = 1 every bias-corrected step is lr * g / (|g| + eps): its group's lr, up to eps.
  const double unit = 1 / (1 + 1e-8);
  EXPECT_NEAR(a.values()[0], 1 - 0.1 * unit, tol(1));
  EXPECT_NEAR(b.values()[0], 1 - 0.01 * unit, tol(1));
  EXPECT_NEAR(c.values()[0], 1 - 1e-3 * unit, tol(1));
  EXPECT_NEAR(d.values()[0], 1 - 1e-3 * unit, tol(1));
  // Learning-rate schedules change a group between steps. With a constant gradient the
  // bias-corrected moments are again g and g^2, so the step is again lr / (1 + eps).
  opt.group("enc").lr = 0.2;
  opt.step();
  EXPECT_NEAR(a.values()[0], 1 - (0.1 + 0.2) * unit, tol(1));
  EXPECT_NEAR(b.values()[0], 1 - 0.02 * unit, tol(1));
}

TEST(Adam, GroupWeightDecayOverridesTheDefault) {
  ParamStore store;
  Param& a = store.add("a.w", Shape{}, init::constant(real(2)));
  Param& b = store.add("b.w", Shape{}, init::constant(real(2)));
  store.finalize();
  AdamW opt(store, {.lr = 0.1, .weight_decay = 0.5}, {{"b", 0.1, 0.0}});
  opt.step();  // zero gradients: only decay moves
  EXPECT_NEAR(a.values()[0], 2 * (1 - 0.05), tol(2));
  EXPECT_EQ(b.values()[0], real(2));
}

TEST(Adam, GroupErrors) {
  ParamStore store;
  store.add("enc.a", Shape{1});
  store.finalize();
  EXPECT_NE(error_of([&] { Adam(store, {}, {{"dec", 0.1, std::nullopt}}); }).find("'dec' matches no parameter"),
            std::string::npos);
  EXPECT_NE(error_of([&] { Adam(store, {}, {{"enc", 0.1, std::nullopt}, {"enc", 0.2, std::nullopt}}); })
                .find("two parameter groups with prefix 'enc'"),
            std::string::npos);
  EXPECT_NE(error_of([&] { Adam(store, {.lr = -1}); }).find("invalid learning rate"), std::string::npos);
  EXPECT_NE(error_of([&] { Adam(store, {.beta2 = 1.0}); }).find("beta2"), std::string::npos);
  ParamStore unfinished;
  unfinished.add("x", Shape{1});
  EXPECT_NE(error_of([&] { Adam opt(unfinished); }).find("finalized"), std::string::npos);
}

TEST(Adam, FrozenParametersAreSkipped) {
  ParamStore store;
  Param& a = store.add("a", Shape{}, init::constant(real(1)));
  Param& f = store.add("f", Shape{}, init::constant(real(1)));
  store.finalize();
  store.freeze("f");
  Adam opt(store, {.lr = 0.1});
  a.grads()[0] = real(1);
  opt.step();
  opt.step();
  EXPECT_EQ(f.values()[0], real(1));
  EXPECT_EQ(opt.step_count("f"), 0);
  EXPECT_EQ(opt.step_count("a"), 2);
  // Unfrozen, it starts its own bias correction at step 1: the first move is lr again.
  store.unfreeze("f");
  f.grads()[0] = real(-1);
  opt.step();
  EXPECT_NEAR(f.values()[0], 1 + 0.1 / (1 + 1e-8), tol(1));
  EXPECT_EQ(opt.step_count("f"), 1);
}

TEST(Adam, StateByNameAndZeroGrad) {
  ParamStore store;
  Param& p = store.add("p", Shape{2}, init::constant(real(1)));
  store.finalize();
  Adam opt(store);
  const real m[2] = {real(0.1), real(0.2)}, v[2] = {real(0.3), real(0.4)};
  opt.set_state("p", 5, m, v);
  EXPECT_EQ(opt.step_count("p"), 5);
  EXPECT_EQ(opt.exp_avg("p")[1], real(0.2));
  EXPECT_EQ(opt.exp_avg_sq("p")[0], real(0.3));
  EXPECT_NE(error_of([&] { opt.set_state("p", 1, std::span<const real>(m, 1), v); }).find("'p' has 2 elements"),
            std::string::npos);
  EXPECT_NE(error_of([&] { opt.step_count("q"); }).find("no parameter named 'q'"), std::string::npos);
  p.grads()[0] = real(3);
  opt.zero_grad();
  EXPECT_EQ(p.grads()[0], real(0));
}

// ---- clipping ----

TEST(ClipGradNorm, ScalesByMaxNormOverTotalAndReturnsTheTotal) {
  ParamStore store;
  Param& a = store.add("a", Shape{1});
  Param& b = store.add("b", Shape{1});
  store.finalize();
  a.grads()[0] = real(3);
  b.grads()[0] = real(4);
  const double total = clip_grad_norm(store, 1.0);
  EXPECT_DOUBLE_EQ(total, 5.0);
  const double coef = 1.0 / (5.0 + 1e-6);  // torch: max_norm / (total + 1e-6)
  EXPECT_NEAR(a.grads()[0], 3 * coef, tol(1));
  EXPECT_NEAR(b.grads()[0], 4 * coef, tol(1));
  EXPECT_NEAR(grad_norm(store), 5 * coef, tol(1));
}

TEST(ClipGradNorm, BelowTheLimitNothingChanges) {
  ParamStore store;
  Param& a = store.add("a", Shape{2});
  store.finalize();
  a.grads()[0] = real(3);
  a.grads()[1] = real(-4);
  EXPECT_DOUBLE_EQ(clip_grad_norm(store, 10.0), 5.0);
  EXPECT_EQ(a.grads()[0], real(3));
  EXPECT_EQ(a.grads()[1], real(-4));
}

TEST(ClipGradNorm, OtherNormsAndFrozenParametersExcluded) {
  ParamStore store;
  Param& a = store.add("a", Shape{2});
  Param& f = store.add("f", Shape{1});
  store.finalize();
  store.freeze("f");
  a.grads()[0] = real(-7);
  a.grads()[1] = real(2);
  f.grads()[0] = real(100);  // frozen: ignored by the norm and left alone
  EXPECT_DOUBLE_EQ(grad_norm(store, INFINITY), 7.0);
  EXPECT_DOUBLE_EQ(grad_norm(store, 1.0), 9.0);
  EXPECT_NEAR(grad_norm(store, 2.0), std::sqrt(53.0), 1e-12);
  EXPECT_NEAR(grad_norm(store, 3.0), std::cbrt(343.0 + 8.0), 1e-12);
  EXPECT_DOUBLE_EQ(clip_grad_norm(store, 3.5, INFINITY), 7.0);
  EXPECT_NEAR(a.grads()[0], -7 * 3.5 / (7 + 1e-6), tol(7));
  EXPECT_EQ(f.grads()[0], real(100));
  EXPECT_THROW(grad_norm(store, 0.0), Error);
}

TEST(ClipGradNorm, ManyBlocksAndNonFinite) {
  const int64_t n = 200'000;
  ParamStore store;
  Param& a = store.add("a", Shape{n});
  store.finalize();
  for (real& g : a.grads()) g = real(1);
  EXPECT_NEAR(clip_grad_norm(store, 1.0), std::sqrt(static_cast<double>(n)), 1e-9);
  EXPECT_NEAR(grad_norm(store), 1.0, 1e-5);
  a.grads()[5] = std::numeric_limits<real>::infinity();
  EXPECT_TRUE(std::isinf(clip_grad_norm(store, 1.0)));
  EXPECT_EQ(a.grads()[0], real(0));  // scaled by max_norm / inf = 0, as torch does
}

}  // namespace
}  // namespace pony

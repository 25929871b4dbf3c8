// viewpoint_test.cpp: the quadlookat pose of REFERENCE.md section 5: quadrant coverage, yaw-only
// rotations, the translation bounds, the camera offset, the temperature and uniform schedules.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "autodiff/ops.h"
#include "core/model/viewpoint.h"

using namespace pony;

namespace {
constexpr double kPi = 3.14159265358979323846;
}

TEST(Viewpoint, ZeroInputLooksAlongTheQuadrantDiagonals) {
  Tape tape;
  Tensor raw(Shape{1, 19});
  const Viewpoint v = predict_viewpoint(tape.constant(raw), 0, ViewpointOptions{});
  const Tensor f = v.forward.value();
  const double s = 1 / std::sqrt(2.0);
  const double expect[4][3] = {{s, 0, s}, {-s, 0, s}, {-s, 0, -s}, {s, 0, -s}};
  for (int k = 0; k < 4; ++k)
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(f[k * 3 + a], expect[k][a], 1e-6) << k << "," << a;
  // Zero translation: the object sits 10 units in front of the camera.
  const Tensor w2c = v.w2c.value();
  EXPECT_NEAR(w2c[3], 0, 1e-6);
  EXPECT_NEAR(w2c[7], 0, 1e-6);
  EXPECT_NEAR(w2c[11], -10, 1e-6);
}

TEST(Viewpoint, RotationIsAYawAboutY) {
  // Hypothesis 0 with forward (sin a, 0, cos a): R must be the rotation about y by a, i.e.
  // R = [[cos a, 0, sin a], [0, 1, 0], [-sin a, 0, cos a]] (columns r, u', f).
  const double a = 0.4;
  Tape tape;
  Tensor raw(Shape{1, 19});
  // softplus_beta^-1 so that the hypothesis-0 forward is (sin a, *, cos a) up to scale.
  const double beta = std::log(2.0) / 0.5;
  auto inv_softplus = [&](double y) { return std::log(std::expm1(beta * y)) / beta; };
  raw[1] = real(inv_softplus(std::sin(a)));
  raw[2] = 5;  // y is forced to zero whatever its raw value
  raw[3] = real(inv_softplus(std::cos(a)));
  raw[4] = raw[8] = raw[12] = 10;  // the other hypotheses lose
  const Viewpoint v = predict_viewpoint(tape.constant(raw), 1000000, ViewpointOptions{});
  ASSERT_EQ(v.selected[0], 0);
  const Tensor m = v.w2c.value();
  const double expect[3][3] = {{std::cos(a), 0, std::sin(a)}, {0, 1, 0}, {-std::sin(a), 0, std::cos(a)}};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(m[i * 4 + j], expect[i][j], 1e-5) << i << "," << j;
  EXPECT_NEAR(m[15], 1, 0);
}

TEST(Viewpoint, TranslationStaysWithinTheLimits) {
  Tape tape;
  Tensor raw(Shape{2, 19});
  for (int i = 16; i < 19; ++i) raw[i] = 50, raw[19 + i] = -50;
  const Viewpoint v = predict_viewpoint(tape.constant(raw), 0, ViewpointOptions{});
  const double h = std::tan(12.5 * kPi / 180) * 10;  // about 2.217
  const Tensor t = v.translation.value();
  const double limit[3] = {0.2 * h, 0.2 * h, 0.5 * h};
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(t[a], limit[a], 1e-5);
    EXPECT_NEAR(t[3 + a], -limit[a], 1e-5);
  }
}

TEST(Viewpoint, ProbabilitiesFollowTheSchedules) {
  ViewpointOptions o;
  Tensor logits(Shape{1, 4}, {0.1f, 0.5f, 0.2f, 0.9f});
  // Until 2k iterations: uniform.
  const Tensor p0 = hypothesis_probabilities(logits, 1000, o);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(p0[k], 0.25, 1e-7);
  // Past 4k: softmax(-logit / tau) with tau = 1 / clip(iter / 1000 / 2, 1, 100).
  const int64_t iter = 10000;
  const double inv_tau = 5;
  const Tensor p = hypothesis_probabilities(logits, iter, o);
  double sum = 0;
  for (int k = 0; k < 4; ++k) sum += std::exp(-logits[k] * inv_tau);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(p[k], std::exp(-logits[k] * inv_tau) / sum, 1e-6);
  // Half way through the blend (3k): half uniform.
  const Tensor ph = hypothesis_probabilities(logits, 3000, o);
  double s1 = 0;
  for (int k = 0; k < 4; ++k) s1 += std::exp(-logits[k] * 1.5);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(ph[k], 0.125 + 0.5 * std::exp(-logits[k] * 1.5) / s1, 1e-6);
  // The lowest logit (lowest expected error) is selected.
  Tape tape;
  Tensor raw(Shape{1, 19});
  for (int k = 0; k < 4; ++k) raw[4 * k] = logits[k];
  EXPECT_EQ(predict_viewpoint(tape.constant(raw), iter, o).selected[0], 0);
}

// Probabilities [N,4] whose argmax is hypothesis `best` for every frame.
static Tensor peaked_probabilities(int64_t N, int best) {
  Tensor p(Shape{N, 4});
  for (int64_t n = 0; n < N; ++n)
    for (int k = 0; k < 4; ++k) p[n * 4 + k] = k == best ? 0.7f : 0.1f;
  return p;
}

TEST(Viewpoint, ExploringSelectionSpreadsHypothesesEvenlyBeforeBestStart) {
  ViewpointOptions o;  // best_start 6000, ramp 2000, cap 0.8
  Rng rng(3);
  const Tensor p = peaked_probabilities(8, 2);
  int64_t explored = -1;
  // Before best_start every frame is drawn: randperm(8) % 4 gives each hypothesis exactly twice.
  const std::vector<int32_t> s = select_hypotheses(p, 100, o, {&rng}, &explored);
  EXPECT_EQ(explored, 8);
  int count[4] = {0, 0, 0, 0};
  for (int32_t k : s) ++count[k];
  for (int k = 0; k < 4; ++k) EXPECT_EQ(count[k], 2) << "hypothesis " << k;
  // Two draws differ (the generator advances), and the same seed repeats them.
  Rng again(3);
  EXPECT_EQ(select_hypotheses(p, 100, o, {&again}), s);
  EXPECT_NE(select_hypotheses(p, 100, o, {&again}), s);
  // Without a generator (stage 1, inference): argmax everywhere.
  for (int32_t k : select_hypotheses(p, 100, o, {}, &explored)) EXPECT_EQ(k, 2);
  EXPECT_EQ(explored, 0);
}

TEST(Viewpoint, ExploringSelectionOfASliceEqualsTheWholeBatchs) {
  // Two ranks holding frames [0,3) and [3,6) of a batch of 6 select what one process does.
  ViewpointOptions o;
  const Tensor p6 = peaked_probabilities(6, 3), p3 = peaked_probabilities(3, 3);
  for (int64_t iter : {int64_t(0), int64_t(6500), int64_t(9000)}) {
    Rng whole(21), first(21), second(21);
    const std::vector<int32_t> all = select_hypotheses(p6, iter, o, {&whole});
    std::vector<int32_t> sliced = select_hypotheses(p3, iter, o, {&first, 0, 6});
    const std::vector<int32_t> rest = select_hypotheses(p3, iter, o, {&second, 3, 6});
    sliced.insert(sliced.end(), rest.begin(), rest.end());
    EXPECT_EQ(sliced, all) << "iteration " << iter;
  }
  Rng rng(1);
  EXPECT_THROW(select_hypotheses(p3, 0, o, {&rng, 4, 6}), pony::Error);
}

TEST(Viewpoint, ExploringSelectionKeepsArgmaxForTheScheduledShare) {
  ViewpointOptions o;
  Rng rng(11);
  const Tensor p = peaked_probabilities(10, 1);
  // Half way up the ramp (7000: (7000 - 6000) / 2000 = 0.5) exactly 5 of 10 frames keep argmax;
  // past the ramp the share stops at the 0.8 cap, so 2 of 10 still explore.
  for (const auto& [iter, kept] : {std::pair<int64_t, int>{7000, 5}, {20000, 8}}) {
    int64_t explored = -1;
    const std::vector<int32_t> s = select_hypotheses(p, iter, o, {&rng}, &explored);
    EXPECT_EQ(explored, 10 - kept) << "iteration " << iter;
    EXPECT_GE(std::count(s.begin(), s.end(), 1), kept) << "iteration " << iter;
  }
  // predict_viewpoint follows the selection: its gathered logit is the selected hypothesis'.
  Tape tape;
  Tensor raw(Shape{8, 19});
  for (int64_t n = 0; n < 8; ++n)
    for (int k = 0; k < 4; ++k) raw[n * 19 + 4 * k] = real(k) + real(0.1) * real(n);
  Rng r1(5);
  const Viewpoint v = predict_viewpoint(tape.constant(raw), 0, o, {&r1});
  EXPECT_EQ(v.explored, 8);
  for (int64_t n = 0; n < 8; ++n)
    EXPECT_FLOAT_EQ(v.selected_logit.value()[n], raw[n * 19 + 4 * v.selected[size_t(n)]]) << "frame " << n;
}

TEST(Viewpoint, BadShapesAreErrors) {
  Tape tape;
  EXPECT_THROW(predict_viewpoint(tape.constant(Tensor(Shape{2, 18})), 0, ViewpointOptions{}), pony::Error);
  EXPECT_THROW(hypothesis_probabilities(Tensor(Shape{2, 3}), 0, ViewpointOptions{}), pony::Error);
}

TEST(Viewpoint, MirroredRawGivesTheMirroredCamera) {
  // mirror_pose_raw must give w2c' = S w2c S (S = diag(-1, 1, 1, 1)) with the mirrored
  // hypothesis selected, and be an involution.
  Rng rng(11);
  Tape tape;
  const Tensor raw = Tensor::randn(Shape{6, 19}, rng);
  Var r = tape.constant(raw);
  Var m = mirror_pose_raw(r);
  const Tensor back = mirror_pose_raw(m).value();
  for (int64_t i = 0; i < raw.numel(); ++i) ASSERT_EQ(back[i], raw[i]) << i;
  const Viewpoint v = predict_viewpoint(r, 100000, ViewpointOptions{});
  const Viewpoint w = predict_viewpoint(m, 100000, ViewpointOptions{});
  const int mirror_of[4] = {1, 0, 3, 2};
  const Tensor a = v.w2c.value(), b = w.w2c.value();
  for (int n = 0; n < 6; ++n) {
    ASSERT_EQ(w.selected[size_t(n)], mirror_of[v.selected[size_t(n)]]) << n;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        const double s = (i == 0 ? -1.0 : 1.0) * (j == 0 ? -1.0 : 1.0);
        EXPECT_NEAR(b[n * 16 + i * 4 + j], s * a[n * 16 + i * 4 + j], 1e-5) << n << ": " << i << "," << j;
      }
  }
  EXPECT_THROW(mirror_pose_raw(tape.constant(Tensor(Shape{2, 18}))), pony::Error);
}

// viewpoint_test.cpp: the quadlookat pose of REFERENCE.md section 5: quadrant coverage, yaw-only
// rotations, the translation bounds, the camera offset, the temperature and uniform schedules.
#include <gtest/gtest.h>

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

TEST(Viewpoint, BadShapesAreErrors) {
  Tape tape;
  EXPECT_THROW(predict_viewpoint(tape.constant(Tensor(Shape{2, 18})), 0, ViewpointOptions{}), pony::Error);
  EXPECT_THROW(hypothesis_probabilities(Tensor(Shape{2, 3}), 0, ViewpointOptions{}), pony::Error);
}

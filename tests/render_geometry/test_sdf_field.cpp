// test_sdf_field.cpp: mirroring, the ellipsoid prior's values and spatial gradient (against the
// forward-mode tangent), and the Eikonal sample points.
#include <gtest/gtest.h>

#include <cmath>

#include "autodiff/dual.h"
#include "autodiff/ops.h"
#include "render/sdf_field.h"

using namespace pony;

TEST(SdfField, MirrorAndPriorValues) {
  Tape t;
  Var p = t.constant(Tensor(Shape{5, 3}, {-1.05, 0, 0, 0, 1.05, 0, 0, 0, -2.1, 0, 0, 0, -0.3, 0.4, 1.2}));
  Var m = mirror_x(p);
  EXPECT_EQ(m.data()[0], 1.05);
  EXPECT_EQ(m.data()[12], 0.3);
  EXPECT_EQ(m.data()[14], 1.2);
  Var prior = ellipsoid_prior(m);
  ASSERT_EQ(prior.shape(), Shape({5, 1}));
  EXPECT_NEAR(prior.data()[0], 0, 1e-15);  // on the ellipsoid: semi-axes 1.05, 1.05, 2.1
  EXPECT_NEAR(prior.data()[1], 0, 1e-15);
  EXPECT_NEAR(prior.data()[2], 0, 1e-15);
  EXPECT_NEAR(prior.data()[3], 1.05, 1e-15);  // inside: positive
  EXPECT_NEAR(prior.data()[4], 1.05 - std::sqrt(0.09 + 0.16 + 0.36), 1e-15);
  Var g = ellipsoid_prior_gradient(m);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(g.data()[9 + k], 0);  // the origin: zero by convention
  EXPECT_NEAR(g.data()[0], -1, 1e-15);                         // unit gradient on the x axis
}

TEST(SdfField, DualPriorTangentIsTheSpatialGradient) {
  Tape t;
  Rng rng(3);
  Tensor x = Tensor::uniform(Shape{16, 3}, rng, -3, 3);
  Dual d = dual_ellipsoid_prior(dual_mirror_x(dual_seed(t.constant(x))));
  Var grad = dual_gradient(d);  // [N,3]
  const double h = 1e-6;
  for (int64_t i = 0; i < 16; ++i)
    for (int k = 0; k < 3; ++k) {
      Tensor xp = x, xm = x;
      xp[3 * i + k] += real(h);
      xm[3 * i + k] -= real(h);
      const double fp = ellipsoid_prior(mirror_x(t.constant(xp))).data()[i];
      const double fm = ellipsoid_prior(mirror_x(t.constant(xm))).data()[i];
      EXPECT_NEAR(grad.data()[3 * i + k], (fp - fm) / (2 * h), 1e-7);
    }
}

TEST(SdfField, EikonalPoints) {
  Rng rng(5);
  Tensor mesh(Shape{100, 3});
  for (int64_t i = 0; i < 100; ++i) mesh[3 * i] = real(i);  // distinct x per vertex
  EikonalSampling s;
  s.random_points = 50;
  s.surface_points = 30;
  const Tensor p = eikonal_points(rng, mesh, s);
  ASSERT_EQ(p.shape(), Shape({80, 3}));
  for (int64_t i = 0; i < 50 * 3; ++i) EXPECT_LE(std::abs(p[i]), 3.5);
  std::vector<int> used;
  for (int64_t i = 50; i < 80; ++i) {
    const int v = int(std::lround(p[3 * i]));
    EXPECT_LE(std::abs(p[3 * i] - v), 0.35);
    EXPECT_LE(std::abs(p[3 * i + 1]), 0.35);
    used.push_back(v);
  }
  std::sort(used.begin(), used.end());
  EXPECT_EQ(std::unique(used.begin(), used.end()), used.end());  // without replacement
  // Fewer mesh vertices than asked for: all of them.
  s.surface_points = 5000;
  EXPECT_EQ(eikonal_points(rng, mesh, s).shape(), Shape({150, 3}));
  EXPECT_EQ(eikonal_points(rng, Tensor(), s).shape(), Shape({50, 3}));
}

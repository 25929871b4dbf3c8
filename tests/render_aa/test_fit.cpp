// test_fit.cpp: the silhouette-fitting toy problem that compares the two kinds of edge gradient:
// a triangle's three vertices (NDC, w = 1) are fitted with Adam to a target triangle's binary
// mask, once through antialias (hard coverage, analytic edge blend) and once through the SoftRas
// silhouette (blur of 1 and 2 px), from several starts. Each run reports the first iteration
// whose hard-raster IoU with the target reaches 0.95 and the IoU after 300 Adam steps.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>

#include "autodiff/ops_loss.h"
#include "autodiff/ops_shape.h"
#include "render/antialias.h"
#include "render/rasterize.h"
#include "render/silhouette.h"

namespace pony {
namespace {

constexpr int S = 64;
const std::vector<int32_t> kTri = {0, 1, 2};

Tensor clip_of(const double xy[6]) {
  Tensor c(Shape{1, 3, 4});
  for (int k = 0; k < 3; ++k) {
    c[k * 4 + 0] = real(xy[2 * k]);
    c[k * 4 + 1] = real(xy[2 * k + 1]);
    c[k * 4 + 2] = 0;
    c[k * 4 + 3] = 1;
  }
  return c;
}

Tensor hard_mask(const Tensor& clip) {
  NoGradGuard ng;
  Tape t;
  const Tensor r = rasterize(t.constant(clip), kTri, {S, S, 1}).value();
  Tensor m(Shape{1, S, S, 1});
  for (int64_t p = 0; p < S * S; ++p) m[p] = r[p * 4 + 3] > 0 ? real(1) : real(0);
  return m;
}

double iou(const Tensor& a, const Tensor& b) {
  double i = 0, u = 0;
  for (int64_t p = 0; p < a.numel(); ++p) {
    i += a[p] > 0 && b[p] > 0;
    u += a[p] > 0 || b[p] > 0;
  }
  return u > 0 ? i / u : 0;
}

struct Fit {
  int converged_at = -1;  // first iteration with IoU >= 0.95, -1 if never
  double final_iou = 0;
};

// mask_fn(tape, clip) -> [1,S,S,1] predicted mask.
Fit fit(const double start[6], const Tensor& target, const std::function<Var(Tape&, Var)>& mask_fn, int iters) {
  Tensor clip = clip_of(start), grad(clip.shape()), m1(clip.shape()), m2(clip.shape());
  m1.fill(0);
  m2.fill(0);
  const double lr = 0.01, b1 = 0.9, b2 = 0.999;
  Fit f;
  Tape t;
  for (int it = 0; it < iters; ++it) {
    const double now = iou(hard_mask(clip), target);
    if (f.converged_at < 0 && now >= 0.95) f.converged_at = it;
    t.clear();
    grad.fill(0);
    Var c = t.param(clip, grad);
    t.backward(mse_loss(mask_fn(t, c), t.constant(target)));
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 2; ++j) {  // x and y only; z and w stay
        const int i = k * 4 + j;
        m1[i] = real(b1 * m1[i] + (1 - b1) * grad[i]);
        m2[i] = real(b2 * m2[i] + (1 - b2) * grad[i] * grad[i]);
        const double mh = m1[i] / (1 - std::pow(b1, it + 1)), vh = m2[i] / (1 - std::pow(b2, it + 1));
        clip[i] = real(clip[i] - lr * mh / (std::sqrt(vh) + 1e-8));
      }
  }
  f.final_iou = iou(hard_mask(clip), target);
  return f;
}

TEST(SilhouetteFit, AntialiasAndSoftRasBothFitATriangle) {
  const double target_xy[6] = {-0.5, -0.4, 0.6, -0.3, 0.0, 0.6};
  const Tensor target = hard_mask(clip_of(target_xy));
  const double starts[3][6] = {
      {-0.2, -0.1, 0.3, -0.2, 0.1, 0.3},    // inside, too small
      {-0.7, -0.6, 0.8, -0.5, 0.1, 0.85},   // around, too large
      {-0.3, -0.5, 0.7, -0.1, -0.2, 0.5},   // overlapping, rotated
  };
  const int iters = 300;
  auto aa = [](Tape& t, Var clip) {
    Var rast = rasterize(clip, kTri, {S, S, 1});
    Tensor cov(Shape{1, S, S, 1});
    for (int64_t p = 0; p < S * S; ++p) cov[p] = rast.data()[p * 4 + 3] > 0 ? real(1) : real(0);
    return antialias(t.constant(cov), rast, clip, kTri);
  };
  // sigma in NDC^2: sqrt(sigma) S / 2 pixels of blur (1 px and 2 px here).
  const double px = 2.0 / S;
  std::vector<std::pair<std::string, std::function<Var(Tape&, Var)>>> methods = {{"antialias", aa}};
  for (double blur : {1.0, 2.0}) {
    const double sigma = blur * blur * px * px;
    methods.push_back({"softras(" + std::to_string(int(blur)) + "px)", [sigma](Tape&, Var clip) {
                         const SilhouetteOptions so{S, S, sigma, 1e-4};
                         return reshape(soft_silhouette(clip, kTri, so), Shape{1, S, S, 1});
                       }});
  }
  std::printf("  %-14s %-6s %-12s %s\n", "method", "start", "iters->0.95", "final IoU");
  std::vector<std::vector<Fit>> res(methods.size());
  for (size_t m = 0; m < methods.size(); ++m)
    for (int s = 0; s < 3; ++s) {
      res[m].push_back(fit(starts[s], target, methods[m].second, iters));
      std::printf("  %-14s %-6d %-12d %.4f\n", methods[m].first.c_str(), s, res[m].back().converged_at,
                  res[m].back().final_iou);
    }
  for (int s = 0; s < 3; ++s) {
    // antialias fits the binary mask to the pixel; the SoftRas blur fits the shape but settles on
    // a slightly smaller triangle (a bias that grows with sigma), so its final IoU is lower.
    EXPECT_GE(res[0][size_t(s)].converged_at, 0) << "antialias start " << s;
    EXPECT_GE(res[0][size_t(s)].final_iou, 0.98) << "antialias start " << s;
    EXPECT_GE(res[1][size_t(s)].final_iou, 0.9) << "softras 1px start " << s;
    EXPECT_GT(res[0][size_t(s)].final_iou, res[1][size_t(s)].final_iou) << "start " << s;
    EXPECT_GT(res[1][size_t(s)].final_iou, res[2][size_t(s)].final_iou) << "start " << s;
  }
}

}  // namespace
}  // namespace pony

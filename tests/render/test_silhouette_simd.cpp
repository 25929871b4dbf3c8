// test_silhouette_simd.cpp: the vectorised soft silhouette (RasterBackend::kCpuSimd) against the
// C++ reference: outputs and gradients on partial tiles and several views, a single triangle
// against the closed form (checks the polynomial exp over the whole range it sees), run-to-run
// and batched-vs-single bit equality, and the backend choice.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <vector>
#include <span>
#include <string>

#include "render/camera.h"
#include "render/silhouette.h"
#include "test_util.h"

namespace pony {
namespace {

using test::mvps_of;
using test::ring_poses;

struct SilRun {
  Tensor alpha, grad;
};

SilRun run_sil(const TriMesh& m, const Tensor& mvp, SilhouetteOptions o, uint64_t seed = 3) {
  Tape t;
  Var clip = project_vertices(t.input(m.vertices), t.constant(mvp));
  Var a = soft_silhouette(clip, m.faces, o);
  Tensor s(a.shape());
  Rng rng(seed);
  for (auto& v : s.values()) v = real(rng.normal());
  t.backward(a, s.data());
  return {a.value(), clip.grad_tensor()};
}

// Float: the exp is a ~2 ulp polynomial and the sigmoid's reciprocal one Newton step from
// rcp14 (~1 ulp), the edge arithmetic fuses multiply-adds; alpha = 1 - prod of ~10 factors moves
// by a few 1e-7. These are the tolerances of the OpenCL-vs-reference test (whose exp differs too).
void expect_close(const SilRun& a, const SilRun& b) {
  ASSERT_EQ(a.alpha.shape(), b.alpha.shape());
  for (int64_t i = 0; i < a.alpha.numel(); ++i) ASSERT_NEAR(a.alpha[i], b.alpha[i], 1e-5) << "pixel " << i;
  double scale = 0;
  for (int64_t i = 0; i < b.grad.numel(); ++i) scale = std::max(scale, double(std::abs(b.grad[i])));
  ASSERT_GT(scale, 0);
  for (int64_t i = 0; i < a.grad.numel(); ++i) ASSERT_NEAR(a.grad[i], b.grad[i], 1e-4 * scale) << "grad " << i;
}

TEST(SilhouetteSimd, MatchesCpuReference) {
  const TriMesh m = make_torus(40, 20, 1.0, 0.4, 0.3);
  const Tensor mvp = mvps_of(ring_poses(3, 3.5));
  // 48x40 leaves partial tiles; the second case has sigma and image of raster_fwd_bwd_256's kind.
  for (const SilhouetteOptions& o : {SilhouetteOptions{48, 40, 1e-4, 1e-3}, SilhouetteOptions{70, 64, 1e-5, 1e-3}}) {
    SilhouetteOptions s = o, c = o;
    s.backend = RasterBackend::kCpuSimd;
    c.backend = RasterBackend::kCpu;
    expect_close(run_sil(m, mvp, s), run_sil(m, mvp, c));
  }
}

TEST(SilhouetteSimd, SingleTriangleMatchesClosedForm) {
  // Clip = NDC (w = 1), a right triangle with dyadic corners, 64x64 pixels and sigma = 2^-9: for
  // pixels nearest to one of the two axis-aligned edges, d^2 and d^2 / sigma are exact in float,
  // so the only error left is the exp and the sigmoid: alpha = sigmoid(+-d^2 / sigma).
  const double P[3][2] = {{-0.5, -0.5}, {0.5, -0.5}, {-0.5, 0.5}};
  std::vector<real> cv(12, real(0));
  for (int k = 0; k < 3; ++k) {
    cv[k * 4 + 0] = real(P[k][0]);
    cv[k * 4 + 1] = real(P[k][1]);
    cv[k * 4 + 3] = 1;
  }
  const std::vector<int32_t> faces = {0, 1, 2};
  const int W = 64, H = 64;
  const double sigma = 1.0 / 512, eps = 1e-6, r2 = std::log(1 / eps - 1) * sigma;
  Tape t;
  Var clip = t.constant(Tensor(Shape{1, 3, 4}, std::span<const real>(cv)));
  const Tensor a = soft_silhouette(clip, faces, {W, H, sigma, eps, RasterBackend::kCpuSimd}).value();
  int checked = 0;
  double max_x = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double px = pixel_center_ndc(x, W), py = pixel_center_ndc(y, H);
      double d2[3];
      bool inside = true;
      for (int k = 0; k < 3; ++k) {
        const double ax = P[k][0], ay = P[k][1], ex = P[(k + 1) % 3][0] - ax, ey = P[(k + 1) % 3][1] - ay;
        const double u = std::clamp(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0);
        const double qx = px - ax - u * ex, qy = py - ay - u * ey;
        d2[k] = qx * qx + qy * qy;
        inside = inside && (ex * (py - ay) - ey * (px - ax)) > 0;
      }
      const double d = std::min(d2[0], d2[2]);
      const real got = a[y * W + x];
      if (!inside && std::min(d, d2[1]) > r2 * 1.01) {
        EXPECT_EQ(got, 0) << x << "," << y;
        continue;
      }
      // Edge 1 is the diagonal (inexact in float); stay clear of the cull radius.
      if (d2[1] < 1.5 * d + 1e-6 || (!inside && d > r2 * 0.99)) continue;
      const double xs = (inside ? d : -d) / sigma;
      const double alpha = 1 / (1 + std::exp(-xs));
      // A few ulp, plus one ulp of 1 for alpha = 1 - T, which rounds T to the spacing near 1
      // (so small T and small alpha are only seen to ~1e-7 absolute here).
      EXPECT_NEAR(got, alpha, 8 * std::numeric_limits<float>::epsilon() * alpha + 1.2e-7) << x << "," << y;
      max_x = std::max(max_x, std::abs(xs));
      ++checked;
    }
  EXPECT_GT(checked, 300);
  EXPECT_GT(max_x, 20);  // the test reached deep inside, where T is far below 1e-7
}

TEST(SilhouetteSimd, DeterministicAndBatchedEqualsSingle) {
  const TriMesh m = make_torus(40, 20, 1.0, 0.4, 0.2);
  const auto poses = ring_poses(3, 3.5);
  const SilhouetteOptions o{48, 48, 1e-4, 1e-3, RasterBackend::kCpuSimd};
  const SilRun a = run_sil(m, mvps_of(poses), o), b = run_sil(m, mvps_of(poses), o);
  ASSERT_EQ(std::memcmp(a.alpha.data(), b.alpha.data(), sizeof(real) * size_t(a.alpha.numel())), 0);
  ASSERT_EQ(std::memcmp(a.grad.data(), b.grad.data(), sizeof(real) * size_t(a.grad.numel())), 0);
  const int64_t per = 48 * 48;
  for (size_t v = 0; v < poses.size(); ++v) {
    Tape t;
    Var clip = project_vertices(t.constant(m.vertices), t.constant(mvps_of({poses[v]})));
    const Tensor one = soft_silhouette(clip, m.faces, o).value();
    for (int64_t i = 0; i < per; ++i) ASSERT_EQ(one[i], a.alpha[int64_t(v) * per + i]) << "view " << v << " pixel " << i;
  }
}

TEST(SilhouetteSimd, BackendChoice) {
  const char* saved = std::getenv("PONY_RASTER_BACKEND");
  const std::string keep = saved ? saved : "";
  unsetenv("PONY_RASTER_BACKEND");
  EXPECT_EQ(resolve_silhouette_backend(RasterBackend::kAuto), RasterBackend::kCpuSimd);
  EXPECT_EQ(resolve_silhouette_backend(RasterBackend::kCpu), RasterBackend::kCpu);
  EXPECT_EQ(resolve_silhouette_backend(RasterBackend::kCpuSimd), RasterBackend::kCpuSimd);
  EXPECT_EQ(resolve_backend(RasterBackend::kCpuSimd, "rasterize"), RasterBackend::kCpu);
  setenv("PONY_RASTER_BACKEND", "cpu", 1);
  EXPECT_EQ(resolve_silhouette_backend(RasterBackend::kAuto), RasterBackend::kCpu);
  EXPECT_STREQ(backend_name(RasterBackend::kCpuSimd), "simd");
  if (saved)
    setenv("PONY_RASTER_BACKEND", keep.c_str(), 1);
  else
    unsetenv("PONY_RASTER_BACKEND");
}

}  // namespace
}  // namespace pony

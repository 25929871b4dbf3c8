// test_raster.cpp: rasterize, interpolate and soft silhouette behaviour: OpenCL against the C++
// references, batched views against single views, degenerate triangles, meshes behind the camera,
// empty frames, perspective-correct barycentrics, watertightness, run-to-run determinism and the
// checks of the pixel lists that the deferred ops share.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>

#include "autodiff/ops_reduce.h"
#include "render/camera.h"
#include "render/interpolate.h"
#include "render/shading.h"
#include "render/opencl_runtime.h"
#include "render/rasterize.h"
#include "render/silhouette.h"
#include "test_util.h"

namespace pony {
namespace {

using test::mvps_of;
using test::Pose;
using test::ring_poses;

bool have_cl() { return ClRuntime::get() != nullptr; }

Tensor render(const TriMesh& m, const Tensor& mvp, RasterOptions o) {
  Tape t;
  Var clip = project_vertices(t.constant(m.vertices), t.constant(mvp));
  return rasterize(clip, m.faces, o).value();
}

TEST(Raster, OpenClMatchesCpuReference) {
  if (!have_cl()) GTEST_SKIP() << ClRuntime::unavailable_reason();
  const TriMesh m = make_torus(60, 30, 1.0, 0.4, 0.3);
  const Tensor mvp = mvps_of(ring_poses(4, 3.5));
  for (int spp : {1, 2}) {
    const Tensor a = render(m, mvp, {40, 36, spp, RasterBackend::kOpenCL});
    const Tensor b = render(m, mvp, {40, 36, spp, RasterBackend::kCpu});
    ASSERT_EQ(a.shape(), b.shape());
    int64_t covered = 0;
    for (int64_t p = 0; p < a.numel() / 4; ++p) {
      ASSERT_EQ(a[p * 4 + 3], b[p * 4 + 3]) << "pixel " << p;
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(a[p * 4 + c], b[p * 4 + c], 1e-5) << "pixel " << p << " channel " << c;
      covered += a[p * 4 + 3] > 0;
    }
    EXPECT_GT(covered, a.numel() / 4 / 10);
  }
}

TEST(Raster, BatchedViewsEqualSingleViews) {
  const TriMesh m = make_icosphere(3, 1.0);
  const auto poses = ring_poses(3);
  const Tensor all = render(m, mvps_of(poses), {32, 32, 1});
  const int64_t per = 32 * 32 * 4;
  for (size_t v = 0; v < poses.size(); ++v) {
    const Tensor one = render(m, mvps_of({poses[v]}), {32, 32, 1});
    for (int64_t i = 0; i < per; ++i) ASSERT_EQ(one[i], all[int64_t(v) * per + i]) << "view " << v << " elem " << i;
  }
}

TEST(Raster, PerspectiveCorrectBarycentrics) {
  // A steeply tilted quad: the interpolated world point at each covered pixel must project back
  // onto the pixel centre (screen-space interpolation would not).
  TriMesh m;
  m.vertices = Tensor(Shape{4, 3}, {-1, -1, -3, 1, -1, -3, 1, 1, 2, -1, 1, 2});
  m.faces = {0, 1, 2, 0, 2, 3};
  const Tensor mvp = mvps_of({{0.0, 0.0, 4.0}});
  Tape t;
  Var clip = project_vertices(t.constant(m.vertices), t.constant(mvp));
  Var rast = rasterize(clip, m.faces, {24, 24, 1});
  Var pos = interpolate(t.constant(m.vertices), rast, m.faces);
  Var cpos = interpolate(t.constant(clip.value().reshaped(Shape{4, 4})), rast, m.faces);
  int checked = 0;
  for (int y = 0; y < 24; ++y)
    for (int x = 0; x < 24; ++x) {
      const int64_t p = y * 24 + x;
      if (rast.data()[p * 4 + 3] == 0) continue;
      const real* c = cpos.data() + p * 4;
      EXPECT_NEAR(c[0] / c[3], pixel_center_ndc(x, 24), 1e-4);
      EXPECT_NEAR(c[1] / c[3], pixel_center_ndc(y, 24), 1e-4);
      EXPECT_NEAR(c[2] / c[3], rast.data()[p * 4 + 2], 1e-4);
      ++checked;
    }
  EXPECT_GT(checked, 100);
  (void)pos;
}

TEST(Raster, ImageYPointsDown) {
  // A triangle above the camera axis (world +y, camera up) lands in the top rows.
  TriMesh m;
  m.vertices = Tensor(Shape{3, 3}, {-0.5f, 0.3f, 0, 0.5f, 0.3f, 0, 0, 0.8f, 0});
  m.faces = {0, 1, 2};
  const Tensor r = render(m, mvps_of({{0, 0, 4}}), {16, 16, 1});
  int top = 0, bottom = 0;
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) (y < 8 ? top : bottom) += r[(y * 16 + x) * 4 + 3] > 0;
  EXPECT_GT(top, 0);
  EXPECT_EQ(bottom, 0);
}

TEST(Raster, DegenerateTrianglesAreSkipped) {
  TriMesh m;
  m.vertices = Tensor(Shape{6, 3}, {0, 0, 0, 0.5f, 0.5f, 0, 1, 1, 0,          // collinear
                                    0.2f, 0.2f, 0, 0.2f, 0.2f, 0, 0.2f, 0.2f, 0});  // one point
  m.faces = {0, 1, 2, 3, 4, 5, 0, 0, 1};
  for (RasterBackend b : {RasterBackend::kCpu, RasterBackend::kAuto}) {
    const Tensor r = render(m, mvps_of({{0.1, 0.1, 3}}), {16, 16, 1, b});
    for (int64_t i = 0; i < r.numel(); ++i) ASSERT_EQ(r[i], 0);
  }
}

TEST(Raster, BehindCameraAndNearPlaneAreCulled) {
  const TriMesh m = make_icosphere(2, 1.0);
  // Camera inside the sphere's far side: the sphere straddles the near plane and z < 0.
  const Tensor r1 = render(m, mvps_of({{0, 0, -3}}), {16, 16, 1});  // sphere behind the camera
  for (int64_t i = 0; i < r1.numel(); ++i) ASSERT_EQ(r1[i], 0);
  // Straddling: only faces entirely in front of near remain; none has a vertex behind it.
  Tape t;
  const Tensor mvp = mvps_of({{0, 0, 0.5}});
  Var clip = project_vertices(t.constant(m.vertices), t.constant(mvp));
  Var rast = rasterize(clip, m.faces, {16, 16, 1});
  const real* c = clip.data();
  for (int64_t p = 0; p < 256; ++p) {
    const int f = rast_face(rast.data() + p * 4);
    if (f < 0) continue;
    for (int k = 0; k < 3; ++k) {
      const real* q = c + m.faces[size_t(f) * 3 + k] * 4;
      EXPECT_GE(q[2], -q[3]);
      EXPECT_GT(q[3], 0);
    }
  }
}

TEST(Raster, EmptyFrames) {
  TriMesh none;
  none.vertices = Tensor(Shape{3, 3});
  const Tensor r0 = render(none, mvps_of({{0, 0, 4}, {1, 0, 4}}), {8, 8, 1});
  for (int64_t i = 0; i < r0.numel(); ++i) ASSERT_EQ(r0[i], 0);
  {
    // No faces at all, through interpolate and its backward (the sanitizer pass runs this: empty
    // face lists once reached memcpy with a null source).
    Tape t0;
    Var verts = t0.input(Tensor::full(Shape{3, 3}, 1));
    Var clip0 = project_vertices(verts, t0.constant(mvps_of({{0, 0, 4}})));
    Var rast0 = rasterize(clip0, none.faces, {8, 8, 1});
    Var ip0 = interpolate(verts, rast0, none.faces);
    for (int64_t i = 0; i < ip0.numel(); ++i) ASSERT_EQ(ip0.data()[i], 0);
    Var ipl0 = interpolate_pixels(verts, rast0, none.faces, covered_pixels(rast0));
    EXPECT_EQ(ipl0.numel(), 0);
    t0.backward(sum(ip0));
    for (int64_t i = 0; i < 9; ++i) EXPECT_EQ(verts.grad()[i], 0);
  }
  // Mesh off screen.
  TriMesh m = make_icosphere(1, 0.2);
  for (int64_t i = 0; i < m.vertices.numel(); i += 3) m.vertices[i] += 30;
  Tape t;
  Var clip = project_vertices(t.constant(m.vertices), t.constant(mvps_of({{0, 0, 4}})));
  Var rast = rasterize(clip, m.faces, {8, 8, 1});
  for (int64_t i = 0; i < rast.numel(); ++i) ASSERT_EQ(rast.data()[i], 0);
  Var sil = soft_silhouette(clip, m.faces, {8, 8});
  for (int64_t i = 0; i < sil.numel(); ++i) ASSERT_EQ(sil.data()[i], 0);
  const PixelList pl = covered_pixels(rast);
  EXPECT_EQ(pl.size(), 0);
  Var ip = interpolate_pixels(t.constant(m.vertices), rast, m.faces, pl);
  EXPECT_EQ(ip.numel(), 0);
}

TEST(Raster, ClosedMeshIsWatertight) {
  // Seen from outside, every pixel whose centre lies well inside the sphere's outline is covered.
  const TriMesh m = make_icosphere(4, 1.0);
  const Tensor mvp = mvps_of({{0.3, 0.2, 4}});
  const Tensor r = render(m, mvp, {128, 128, 1});
  // Projected radius of a unit sphere at distance 4: asin(1/4) half-angle.
  const double th = std::tan(25.0 * M_PI / 360.0);
  const double rad = std::tan(std::asin(0.25)) / th;
  int holes = 0;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      const double px = pixel_center_ndc(x, 128), py = pixel_center_ndc(y, 128);
      if (std::sqrt(px * px + py * py) < rad * 0.97) holes += r[(y * 128 + x) * 4 + 3] == 0;
    }
  EXPECT_EQ(holes, 0);
}

TEST(Silhouette, OpenClMatchesCpuReference) {
  if (!have_cl()) GTEST_SKIP() << ClRuntime::unavailable_reason();
  const TriMesh m = make_torus(40, 20, 1.0, 0.4, 0.3);
  const Tensor mvp = mvps_of(ring_poses(3, 3.5));
  Tape t;
  Var clip = project_vertices(t.input(m.vertices), t.constant(mvp));
  Var a = soft_silhouette(clip, m.faces, {48, 40, 1e-4, 1e-3, RasterBackend::kOpenCL});
  Var b = soft_silhouette(clip, m.faces, {48, 40, 1e-4, 1e-3, RasterBackend::kCpu});
  for (int64_t i = 0; i < a.numel(); ++i) ASSERT_NEAR(a.data()[i], b.data()[i], 1e-5) << i;
  // Backward: the same seed through both.
  Tensor seed(a.shape());
  Rng rng(3);
  for (auto& v : seed.values()) v = real(rng.normal());
  Tape t2;
  Var c2 = project_vertices(t2.input(m.vertices), t2.constant(mvp));
  Var a2 = soft_silhouette(c2, m.faces, {48, 40, 1e-4, 1e-3, RasterBackend::kOpenCL});
  t2.backward(a2, seed.data());
  const Tensor ga = c2.grad_tensor();
  Tape t3;
  Var c3 = project_vertices(t3.input(m.vertices), t3.constant(mvp));
  Var b3 = soft_silhouette(c3, m.faces, {48, 40, 1e-4, 1e-3, RasterBackend::kCpu});
  t3.backward(b3, seed.data());
  const Tensor gb = c3.grad_tensor();
  double scale = 0;
  for (int64_t i = 0; i < ga.numel(); ++i) scale = std::max(scale, double(std::abs(gb[i])));
  ASSERT_GT(scale, 0);
  for (int64_t i = 0; i < ga.numel(); ++i) ASSERT_NEAR(ga[i], gb[i], 1e-4 * scale) << i;
}

TEST(Silhouette, InsideIsOneOutsideIsZero) {
  // With sigma small against the pixel size, the interior of a closed mesh is opaque and the
  // background is empty.
  const TriMesh m = make_icosphere(3, 1.0);
  Tape t;
  Var clip = project_vertices(t.constant(m.vertices), t.constant(mvps_of({{0.3, 0.2, 4}})));
  Var a = soft_silhouette(clip, m.faces, {64, 64, 1e-5, 1e-3});
  const double th = std::tan(25.0 * M_PI / 360.0);
  const double rad = std::tan(std::asin(0.25)) / th;
  int inner = 0, opaque = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const double r = std::hypot(pixel_center_ndc(x, 64), pixel_center_ndc(y, 64));
      const real v = a.data()[y * 64 + x];
      if (r < rad * 0.9) {
        ++inner;
        opaque += v > 0.99;
        EXPECT_GT(v, 0.5);
      } else if (r > rad * 1.1) {
        EXPECT_LT(v, 1e-6);
      }
    }
  EXPECT_GT(opaque, inner * 90 / 100);  // pixels near the edges of small faces stay below 1 (SoftRas)
}

// Runs a full forward+backward and returns the vertex gradient bits.
std::vector<real> pipeline_grad(const TriMesh& m, const Tensor& mvp) {
  Tape t;
  Var v = t.input(m.vertices);
  Var clip = project_vertices(v, t.constant(mvp));
  Var rast = rasterize(clip, m.faces, {48, 48, 1});
  Var pos = interpolate(v, rast, m.faces);
  Var sil = soft_silhouette(clip, m.faces, {48, 48});
  Tensor s1(pos.shape()), s2(sil.shape());
  Rng rng(5);
  for (auto& x : s1.values()) x = real(rng.normal());
  for (auto& x : s2.values()) x = real(rng.normal());
  t.backward(pos, s1.data());
  t.backward(sil, s2.data());
  const Tensor g = v.grad_tensor();
  return std::vector<real>(g.data(), g.data() + g.numel());
}

TEST(Raster, GradientsAreDeterministic) {
  const TriMesh m = make_torus(40, 20, 1.0, 0.4, 0.2);
  const Tensor mvp = mvps_of(ring_poses(3, 3.5));
  const auto a = pipeline_grad(m, mvp), b = pipeline_grad(m, mvp);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), sizeof(real) * a.size()), 0);
}

TEST(Raster, ErrorsNameTheOp) {
  Tape t;
  Var clip = t.constant(Tensor(Shape{1, 3, 3}));
  std::vector<int32_t> f = {0, 1, 2};
  EXPECT_THROW(rasterize(clip, f, {8, 8, 1}), Error);
  Var clip4 = t.constant(Tensor(Shape{1, 3, 4}));
  std::vector<int32_t> bad = {0, 1, 3};
  try {
    rasterize(clip4, bad, {8, 8, 1});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rasterize"), std::string::npos);
  }
}

// The deferred path's list ops run on the pool; the list they share is checked, since their
// parallel loops rely on each view's pixels being distinct, ascending and inside that view.
TEST(Raster, PixelListIsAscendingPerViewAndMalformedListsAreRejected) {
  const TriMesh m = make_torus(24, 12, 1.0, 0.4, 0.2);
  Tape t;
  Var v = t.input(m.vertices);
  Var clip = project_vertices(v, t.constant(mvps_of(ring_poses(3, 3.5))));
  Var rast = rasterize(clip, m.faces, {40, 40, 1});
  const PixelList pl = covered_pixels(rast);
  // Against a serial scan of the face channel.
  std::vector<int32_t> expect;
  std::vector<int64_t> offsets = {0};
  for (int view = 0; view < 3; ++view) {
    for (int64_t p = view * 1600; p < (view + 1) * 1600; ++p)
      if (rast.data()[p * 4 + 3] > 0) expect.push_back(int32_t(p));
    offsets.push_back(int64_t(expect.size()));
  }
  ASSERT_GT(expect.size(), 300u);
  EXPECT_EQ(pl.index, expect);
  EXPECT_EQ(pl.view_offsets, offsets);

  Var normals = face_normals(v, m.faces);
  Var image = t.constant(Tensor::full(Shape{3, 40, 40, 2}, 1));
  Var values = t.constant(Tensor::full(Shape{pl.size(), 2}, 1));
  Var per_pixel = t.constant(Tensor::full(Shape{pl.size(), 3}, 1));
  Var campos = t.constant(Tensor(Shape{3, 3})), rotation = t.constant(Tensor(Shape{3, 3, 3}));
  Var light = t.constant(Tensor(Shape{3, 5}));
  const auto all_ops_reject = [&](const PixelList& bad, const char* why) {
    SCOPED_TRACE(why);
    const auto expect_error = [](const std::function<void()>& f, const std::string& op) {
      try {
        f();
        ADD_FAILURE() << op << " accepted the list";
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find(op + ": pixel list"), std::string::npos) << e.what();
      }
    };
    expect_error([&] { interpolate_pixels(v, rast, m.faces, bad); }, "interpolate_pixels");
    expect_error([&] { gather_face_values(normals, rast, bad); }, "gather_face_values");
    expect_error([&] { gather_pixels(image, bad); }, "gather_pixels");
    if (bad.size() == pl.size()) expect_error([&] { scatter_pixels(values, bad); }, "scatter_pixels");
    expect_error([&] { shade_diffuse(per_pixel, per_pixel, per_pixel, campos, rotation, light, bad); },
                 "shade_diffuse");
  };
  PixelList twice = pl;
  twice.index[5] = twice.index[4];  // a pixel listed twice: parallel scatters would race on it
  all_ops_reject(twice, "duplicate");
  PixelList descending = pl;
  std::swap(descending.index[7], descending.index[8]);
  all_ops_reject(descending, "not ascending");
  PixelList wrong_view = pl;
  wrong_view.view_offsets[1] += 1;  // view 1's first pixel counted in view 0
  all_ops_reject(wrong_view, "pixel outside its view");
  PixelList outside = pl;
  outside.index.back() = 3 * 1600;  // past the last pixel
  all_ops_reject(outside, "outside the image");
  PixelList short_offsets = pl;
  short_offsets.view_offsets.back() -= 1;
  all_ops_reject(short_offsets, "offsets do not end at the size");
}

}  // namespace
}  // namespace pony

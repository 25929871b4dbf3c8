// test_antialias.cpp: antialias against the exact box-filter coverage of axis-aligned half-plane
// edges (over the background and over an occluded face, in perspective), the sign and size of the
// edge gradient, interior edges left alone, the topology, batching, determinism and bad inputs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "autodiff/error.h"
#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_reduce.h"
#include "render/antialias.h"
#include "render/camera.h"
#include "render/interpolate.h"
#include "render/rasterize.h"
#include "render/test_meshes.h"

namespace pony {
namespace {

constexpr int W = 16, H = 12;

// A quad (two triangles, shared diagonal 0-2) over NDC [x0, x1] x [y0, y1] at depth z, every
// clip coordinate scaled by w (the same NDC, a perspective divide to undo).
void add_quad(std::vector<real>& clip, std::vector<int32_t>& faces, double x0, double x1, double y0, double y1,
              double z, double w) {
  const int32_t b = int32_t(clip.size() / 4);
  const double xy[4][2] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
  for (auto& p : xy)
    for (double c : {p[0], p[1], z, 1.0}) clip.push_back(real(c * w));
  for (int32_t f : {0, 1, 2, 0, 2, 3}) faces.push_back(b + f);
}

double ndc_x(double px) { return px / (0.5 * W) - 1; }
double ndc_y(double py) { return py / (0.5 * H) - 1; }

// Exact fraction of pixel column i covered by x > xe (pixel units).
double coverage_right(int i, double xe) { return std::clamp(double(i) + 1 - xe, 0.0, 1.0); }

struct Scene {
  std::vector<real> clip;
  std::vector<int32_t> faces;
  Tensor clip_t() const { return Tensor(Shape{1, int64_t(clip.size() / 4), 4}, clip); }
};

// Colour per pixel from its face: fg (faces 0, 1), bg (others), 0 where empty.
Tensor face_colour(const Tensor& rast, real fg, real bg) {
  Tensor c(Shape{rast.shape()[0], rast.shape()[1], rast.shape()[2], 1});
  for (int64_t p = 0; p < c.numel(); ++p) {
    const int f = rast_face(rast.data() + p * 4);
    c[p] = f < 0 ? real(0) : (f < 2 ? fg : bg);
  }
  return c;
}

TEST(Antialias, VerticalHalfPlaneGivesExactCoverage) {
  for (double xe : {4.3, 4.8, 9.05, 9.95}) {
    for (double w : {1.0, 2.5}) {
      Scene s;
      add_quad(s.clip, s.faces, ndc_x(xe), 3, -3, 3, 0.2, w);
      Tape t;
      Var clip = t.constant(s.clip_t());
      Var rast = rasterize(clip, s.faces, {W, H, 1, RasterBackend::kCpu});
      Var out = antialias(t.constant(face_colour(rast.value(), 1, 0)), rast, clip, s.faces);
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
          EXPECT_NEAR(out.data()[y * W + x], coverage_right(x, xe), 1e-5) << "xe " << xe << " w " << w << " at " << x
                                                                           << "," << y;
    }
  }
}

TEST(Antialias, SlantedHalfPlaneGivesExactRowAreas) {
  // Edge x = xc + m (y - yc) with |m| < 1 (steep): each row is blended across its horizontal
  // pairs only, and the 1-D box coverage of a row's centre line sums to the row's exact area.
  for (double m : {0.3, -0.7}) {
    const double xc = 7.4, yc = 6.0;
    const double ytop = -2.0 * H, ybot = 3.0 * H;  // far outside the image
    Scene s;
    const double xt = xc + m * (ytop - yc), xb = xc + m * (ybot - yc);
    const double big = 3 * W;
    const double xy[4][2] = {{xt, ytop}, {big, ytop}, {big, ybot}, {xb, ybot}};
    for (auto& p : xy)
      for (double c : {ndc_x(p[0]), ndc_y(p[1]), 0.2, 1.0}) s.clip.push_back(real(c));
    s.faces = {0, 1, 2, 0, 2, 3};
    Tape t;
    Var clip = t.constant(s.clip_t());
    Var rast = rasterize(clip, s.faces, {W, H, 1, RasterBackend::kCpu});
    Var out = antialias(t.constant(face_colour(rast.value(), 1, 0)), rast, clip, s.faces);
    for (int y = 0; y < H; ++y) {
      double row = 0;
      for (int x = 0; x < W; ++x) row += out.data()[y * W + x];
      const double xe = xc + m * (y + 0.5 - yc);  // the row band's mean edge position
      EXPECT_NEAR(row, W - xe, 1e-4) << "m " << m << " row " << y;
    }
  }
}

TEST(Antialias, HorizontalEdgeOverAnOccludedFaceBlendsTheTwoColours) {
  // Front quad below row ye (y > ye, image y down) over a back quad covering everything.
  for (double ye : {3.2, 3.7}) {
    Scene s;
    add_quad(s.clip, s.faces, -3, 3, ndc_y(ye), 3, 0.1, 1.7);
    add_quad(s.clip, s.faces, -3, 3, -3, 3, 0.6, 1.7);
    Tape t;
    Var clip = t.constant(s.clip_t());
    Var rast = rasterize(clip, s.faces, {W, H, 1, RasterBackend::kCpu});
    Var out = antialias(t.constant(face_colour(rast.value(), 1, 0.25)), rast, clip, s.faces);
    for (int y = 0; y < H; ++y) {
      const double cov = std::clamp(double(y) + 1 - ye, 0.0, 1.0);
      for (int x = 0; x < W; ++x) EXPECT_NEAR(out.data()[y * W + x], 0.25 + 0.75 * cov, 1e-5) << x << "," << y;
    }
  }
}

TEST(Antialias, MovingTheEdgeOutwardRaisesForegroundColour) {
  // Left edge of a quad at xe: d(sum of the image)/d(x of the edge's two vertices) must be
  // negative (moving left grows the coverage) and add up to -H rows * dpixel/dclip_x = -H W / (2w).
  const double xe = 6.35, w = 2.0;
  Scene s;
  add_quad(s.clip, s.faces, ndc_x(xe), 3, -3, 3, 0.2, w);
  Tape t;
  Tensor g(Shape{1, 4, 4});
  g.fill(0);
  Tensor ct = s.clip_t();
  Var clip = t.param(ct, g);
  Var rast = rasterize(clip, s.faces, {W, H, 1, RasterBackend::kCpu});
  Var out = antialias(t.constant(face_colour(rast.value(), 1, 0)), rast, clip, s.faces);
  Var total = sum(out);
  t.backward(total);
  // Vertices 0 and 3 are on the left edge (x0); 1 and 2 lie outside the image.
  EXPECT_LT(g[0 * 4 + 0], 0);
  EXPECT_LT(g[3 * 4 + 0], 0);
  EXPECT_NEAR(g[0 * 4 + 0] + g[3 * 4 + 0], -double(H) * W / (2 * w), 1e-3);
  EXPECT_EQ(g[1 * 4 + 0], 0);
  EXPECT_EQ(g[2 * 4 + 0], 0);
  // A finite difference of the whole op agrees (the edge stays between the same pixel centres).
  auto total_at = [&](double dx) {
    Tape t2;
    Tensor c = s.clip_t();
    c[0] += real(dx);
    c[12] += real(dx);
    Var cl = t2.constant(c);
    Var r = rasterize(cl, s.faces, {W, H, 1, RasterBackend::kCpu});
    return double(sum(antialias(t2.constant(face_colour(r.value(), 1, 0)), r, cl, s.faces)).item());
  };
  const double h = 1e-2;
  EXPECT_NEAR((total_at(h) - total_at(-h)) / (2 * h), g[0] + g[12], 2e-2);
}

TEST(Antialias, InteriorEdgesOfAClosedMeshAreLeftAlone) {
  // A convex closed mesh: its only silhouettes are against the background.
  const TriMesh m = make_icosphere(2, 1.0);
  Tensor mvp(Shape{1, 4, 4});
  {
    const Tensor P = perspective_matrix(Perspective{});
    Tensor w2c(Shape{4, 4});
    w2c.fill(0);
    w2c[0] = w2c[5] = w2c[10] = w2c[15] = 1;
    w2c[11] = -8;  // radius ~0.56 NDC: the whole silhouette is in view
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        double a = 0;
        for (int k = 0; k < 4; ++k) a += double(P[i * 4 + k]) * double(w2c[k * 4 + j]);
        mvp[i * 4 + j] = real(a);
      }
  }
  Tape t;
  Var clip = project_vertices(t.constant(m.vertices), t.constant(mvp));
  Var rast = rasterize(clip, m.faces, {48, 48, 1});
  const EdgeTopology topo = edge_topology(m.faces);
  for (int32_t o : topo.opposite) ASSERT_GE(o, 0);  // closed: every edge has a neighbour
  const auto edges = antialias_edges(rast.value(), clip.value(), m.faces, &topo);
  ASSERT_GT(edges.size(), 40u);
  int64_t differing = 0;
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x + 1 < 48; ++x) differing += rast.data()[(y * 48 + x) * 4 + 3] != rast.data()[(y * 48 + x + 1) * 4 + 3];
  EXPECT_GT(differing, 2 * int64_t(edges.size()));  // most id changes are interior edges
  for (const AntialiasEdge& e : edges) {
    const bool m_empty = rast.data()[int64_t(e.modified) * 4 + 3] == 0, o_empty = rast.data()[int64_t(e.other) * 4 + 3] == 0;
    EXPECT_NE(m_empty, o_empty) << "edge at " << e.ax << "," << e.ay;
    EXPECT_GE(e.t, 0);
    EXPECT_LE(e.t, 1);
  }
  // A smooth attribute is unchanged away from the silhouette.
  Var attr = interpolate(t.constant(m.vertices), rast, m.faces);
  Var out = antialias(attr, rast, clip, m.faces, &topo);
  std::vector<bool> touched(48 * 48, false);
  for (const AntialiasEdge& e : edges) touched[size_t(e.modified)] = true;
  for (int64_t p = 0; p < 48 * 48; ++p)
    if (!touched[size_t(p)]) {
      for (int c = 0; c < 3; ++c) ASSERT_EQ(out.data()[p * 3 + c], attr.data()[p * 3 + c]) << "pixel " << p;
    }
}

TEST(Antialias, TopologyOfAQuadAndANonManifoldFan) {
  const std::vector<int32_t> quad = {0, 1, 2, 0, 2, 3};
  const EdgeTopology t = edge_topology(quad);
  // Face 0 edge 1 (vertices 2, 0) is the diagonal; its neighbour's opposite vertex is 3.
  EXPECT_EQ(t.opposite, (std::vector<int32_t>{-1, 3, -1, -1, -1, 1}));
  EXPECT_EQ(t.neighbor, (std::vector<int32_t>{-1, 1, -1, -1, -1, 0}));
  // Three faces on edge (0, 1): each sees the next one around the edge.
  const EdgeTopology fan = edge_topology(std::vector<int32_t>{0, 1, 2, 0, 1, 3, 1, 0, 4});
  EXPECT_EQ(fan.opposite[2], 3);
  EXPECT_EQ(fan.opposite[5], 4);
  EXPECT_EQ(fan.opposite[8], 2);
}

Tensor torus_clip(int views, const TriMesh& m) {
  const Tensor P = perspective_matrix(Perspective{});
  const int64_t V = m.vertices.shape()[0];
  Tensor clip(Shape{views, V, 4});
  for (int v = 0; v < views; ++v) {
    const double a = 0.7 * v + 0.2, c = std::cos(a), s = std::sin(a);
    const double R[9] = {c, 0, s, 0.3 * s, std::cos(0.3), -0.3 * c, -s, 0.3, c};
    for (int64_t i = 0; i < V; ++i) {
      double cam[4] = {0, 0, -4.5, 1};
      for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) cam[r] += R[r * 3 + k] * double(m.vertices[i * 3 + k]);
      for (int r = 0; r < 4; ++r) {
        double acc = 0;
        for (int k = 0; k < 4; ++k) acc += double(P[r * 4 + k]) * cam[k];
        clip[(int64_t(v) * V + i) * 4 + r] = real(acc);
      }
    }
  }
  return clip;
}

struct TorusRun {
  Tensor out, gcolor, gclip;
};

TorusRun run_torus(const Tensor& clip_in, const TriMesh& m, int size) {
  Tape t;
  Tensor ct = clip_in, g(clip_in.shape());
  g.fill(0);
  Var clip = t.param(ct, g);
  Var rast = rasterize(clip, m.faces, {size, size, 1});
  Var col = interpolate(t.constant(m.vertices), rast, m.faces);
  Var out = antialias(col, rast, clip, m.faces);
  Var loss = sum(out * out);
  t.backward(loss);
  return {out.value(), col.grad_tensor(), g};
}

TEST(Antialias, DeterministicAndBatchedEqualsSingleViews) {
  const TriMesh m = make_torus(40, 20, 1.0, 0.4, 0.3);
  const Tensor clip = torus_clip(3, m);
  const TorusRun a = run_torus(clip, m, 64), b = run_torus(clip, m, 64);
  ASSERT_EQ(a.out.numel(), b.out.numel());
  EXPECT_EQ(std::memcmp(a.out.data(), b.out.data(), sizeof(real) * size_t(a.out.numel())), 0);
  EXPECT_EQ(std::memcmp(a.gclip.data(), b.gclip.data(), sizeof(real) * size_t(a.gclip.numel())), 0);
  double gnorm = 0;
  for (int64_t i = 0; i < a.gclip.numel(); ++i) gnorm += std::abs(double(a.gclip[i]));
  EXPECT_GT(gnorm, 0);
  const int64_t V = m.vertices.shape()[0], per = 64 * 64 * 3;
  for (int v = 0; v < 3; ++v) {
    Tensor one(Shape{1, V, 4});
    for (int64_t i = 0; i < V * 4; ++i) one[i] = clip[int64_t(v) * V * 4 + i];
    const TorusRun s = run_torus(one, m, 64);
    for (int64_t i = 0; i < per; ++i) ASSERT_EQ(s.out[i], a.out[int64_t(v) * per + i]) << "view " << v;
    for (int64_t i = 0; i < V * 4; ++i) ASSERT_EQ(s.gclip[i], a.gclip[int64_t(v) * V * 4 + i]) << "view " << v;
  }
}

TEST(Antialias, NoFacesPassColourThrough) {
  // An empty face list (nothing to render) leaves the colour as it is, forward and backward.
  Tape t;
  const Tensor clip(Shape{1, 3, 4}, std::vector<real>{0, 0, 0, 1, 0.5, 0, 0, 1, 0, 0.5, 0, 1});
  const std::vector<int32_t> none;
  Var cl = t.constant(clip);
  Var rast = rasterize(cl, none, {W, H, 1});
  Var col = t.input(Tensor::full(Shape{1, H, W, 3}, 0.25));
  Var out = antialias(col, rast, cl, none);
  for (int64_t i = 0; i < out.numel(); ++i) ASSERT_EQ(out.data()[i], real(0.25));
  t.backward(sum(out));
  for (int64_t i = 0; i < col.numel(); ++i) ASSERT_EQ(col.grad()[i], 1);
}

TEST(Antialias, BadInputsThrow) {
  Scene s;
  add_quad(s.clip, s.faces, -0.5, 0.5, -0.5, 0.5, 0.2, 1);
  Tape t;
  Var clip = t.constant(s.clip_t());
  Var rast = rasterize(clip, s.faces, {8, 8, 1});
  EXPECT_THROW(antialias(t.constant(Tensor(Shape{1, 8, 7, 3})), rast, clip, s.faces), Error);
  EXPECT_THROW(antialias(t.constant(Tensor(Shape{1, 8, 8, 3})), clip, clip, s.faces), Error);
  const std::vector<int32_t> bad = {0, 1, 9};
  EXPECT_THROW(antialias(t.constant(Tensor(Shape{1, 8, 8, 3})), rast, clip, bad), Error);
  // rast from a bigger mesh names faces this one lacks.
  const std::vector<int32_t> one = {0, 1, 2};
  EXPECT_THROW(antialias(t.constant(Tensor(Shape{1, 8, 8, 3})), rast, clip, one), Error);
  const EdgeTopology wrong = edge_topology(one);
  EXPECT_THROW(antialias(t.constant(Tensor(Shape{1, 8, 8, 3})), rast, clip, s.faces, &wrong), Error);
}

}  // namespace
}  // namespace pony

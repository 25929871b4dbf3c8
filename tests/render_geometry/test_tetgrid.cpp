// test_tetgrid.cpp: the Freudenthal tet grid: counts, extent, orientation, volume, conformity
// (every interior triangle shared by exactly two tets), and the training-time jitter.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include "render/tetgrid.h"

using namespace pony;

namespace {

double det3(const real* a, const real* b, const real* c, const real* d) {
  double u[3], v[3], w[3];
  for (int k = 0; k < 3; ++k) {
    u[k] = double(b[k]) - a[k];
    v[k] = double(c[k]) - a[k];
    w[k] = double(d[k]) - a[k];
  }
  return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) + u[2] * (v[0] * w[1] - v[1] * w[0]);
}

}  // namespace

TEST(TetGrid, CountsPerResolution) {
  std::printf("resolution  cells  vertices     tets\n");
  for (int res : {16, 32, 64, 128, 256}) {
    const TetGridCounts c = tetgrid_counts(res);
    const int64_t n = res / 2;
    EXPECT_EQ(c.vertices, (n + 1) * (n + 1) * (n + 1));
    EXPECT_EQ(c.tets, 6 * n * n * n);
    std::printf("%10d %6lld %9lld %9lld\n", res, (long long)n, (long long)c.vertices, (long long)c.tets);
  }
  for (int res : {16, 32, 64}) {
    const TetGrid g = make_tet_grid(res);
    const TetGridCounts c = tetgrid_counts(res);
    EXPECT_EQ(g.num_vertices(), c.vertices);
    EXPECT_EQ(g.num_tets(), c.tets);
    EXPECT_EQ(g.cells, res / 2);
    EXPECT_EQ(g.resolution, res);
  }
  EXPECT_THROW(make_tet_grid(33), Error);
  EXPECT_THROW(make_tet_grid_cells(0), Error);
}

TEST(TetGrid, ExtentOrientationVolume) {
  const TetGrid g = make_tet_grid(16);
  real lo = 1e9, hi = -1e9;
  for (real v : g.vertices.values()) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  EXPECT_EQ(lo, real(-3.5));
  EXPECT_EQ(hi, real(3.5));
  const double h = 7.0 / g.cells;
  double volume = 0;
  const real* p = g.vertices.data();
  for (int64_t t = 0; t < g.num_tets(); ++t) {
    const int32_t* q = g.tets.data() + 4 * t;
    const double d = det3(p + 3 * q[0], p + 3 * q[1], p + 3 * q[2], p + 3 * q[3]);
    ASSERT_NEAR(d, -h * h * h, 1e-9) << "tet " << t;  // every tet negatively oriented, volume h^3/6
    volume += -d / 6;
  }
  EXPECT_NEAR(volume, 343.0, 1e-6);
}

TEST(TetGrid, FacesMatchAcrossCubes) {
  const TetGrid g = make_tet_grid_cells(5, 1);
  std::vector<std::array<int32_t, 3>> tris;
  for (int64_t t = 0; t < g.num_tets(); ++t) {
    const int32_t* q = g.tets.data() + 4 * t;
    for (int skip = 0; skip < 4; ++skip) {
      std::array<int32_t, 3> f;
      int k = 0;
      for (int c = 0; c < 4; ++c)
        if (c != skip) f[size_t(k++)] = q[c];
      std::sort(f.begin(), f.end());
      tris.push_back(f);
    }
  }
  std::sort(tris.begin(), tris.end());
  int64_t once = 0, twice = 0, more = 0;
  for (size_t i = 0; i < tris.size();) {
    size_t j = i;
    while (j < tris.size() && tris[j] == tris[i]) ++j;
    const size_t n = j - i;
    (n == 1 ? once : n == 2 ? twice : more) += 1;
    i = j;
  }
  EXPECT_EQ(more, 0);
  EXPECT_EQ(once, 6 * 2 * 5 * 5);  // the cube's boundary: 2 triangles per boundary square
  EXPECT_EQ(once + 2 * twice, int64_t(tris.size()));
}

TEST(TetGrid, Jitter) {
  Rng rng(7);
  real lo = 1, hi = -1;
  for (int i = 0; i < 2000; ++i) {
    const real u = sample_grid_jitter(rng);
    EXPECT_LE(std::abs(u), real(0.35));
    lo = std::min(lo, u);
    hi = std::max(hi, u);
  }
  EXPECT_LT(lo, real(-0.3));
  EXPECT_GT(hi, real(0.3));
  const TetGrid g = make_tet_grid(8);
  const Tensor j = jittered_vertices(g, real(0.25));
  for (int64_t i = 0; i < j.numel(); ++i) EXPECT_EQ(j[i], g.vertices[i] + real(0.25));
}

TEST(TetGrid, OrientExternalTets) {
  TetGrid g = make_tet_grid_cells(3, 1);
  EXPECT_EQ(orient_tets_for_dmtet(g.vertices, g.tets), 0);  // ours are already negative
  std::vector<int32_t> flipped = g.tets;
  for (size_t t = 0; t < flipped.size(); t += 8) std::swap(flipped[t], flipped[t + 1]);  // every other tet
  EXPECT_EQ(orient_tets_for_dmtet(g.vertices, flipped), g.num_tets() / 2);
  const real* p = g.vertices.data();
  for (size_t t = 0; t < flipped.size(); t += 4)
    EXPECT_LT(det3(p + 3 * flipped[t], p + 3 * flipped[t + 1], p + 3 * flipped[t + 2], p + 3 * flipped[t + 3]), 0);
}

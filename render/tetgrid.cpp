// tetgrid.cpp: Freudenthal tet grids and the training-time jitter; see tetgrid.h.
#include "render/tetgrid.h"

#include <utility>

#include "autodiff/error.h"
#include "autodiff/thread_pool.h"

PONY_NS_BEGIN

namespace {

constexpr int64_t kGrain = 1 << 14;

// The 6 tets of the unit cube as corner offsets (dx, dy, dz) packed as dx*4 + dy*2 + dz. Tet p
// walks from corner 000 to 111 adding the axes in the order of permutation p; even permutations
// swap the last two corners so that every tet has the same (negative) orientation.
struct KuhnTable {
  int corner[6][4];
  KuhnTable() {
    const int perms[6][3] = {{0, 1, 2}, {1, 2, 0}, {2, 0, 1}, {0, 2, 1}, {1, 0, 2}, {2, 1, 0}};
    for (int p = 0; p < 6; ++p) {
      int bits = 0;
      int path[4] = {0, 0, 0, 0};
      for (int s = 0; s < 3; ++s) {
        bits |= 4 >> perms[p][s];  // axis 0 (x) is bit 2, axis 2 (z) is bit 0
        path[s + 1] = bits;
      }
      if (p < 3) std::swap(path[2], path[3]);
      for (int c = 0; c < 4; ++c) corner[p][c] = path[c];
    }
  }
};

}  // namespace

TetGridCounts tetgrid_counts(int resolution) {
  PONY_CHECK(resolution >= 4 && resolution <= 512 && resolution % 2 == 0, "tetgrid_counts: resolution ", resolution,
             ", expected an even value in [4, 512]");
  const int64_t n = resolution / 2;
  return {(n + 1) * (n + 1) * (n + 1), 6 * n * n * n};
}

TetGrid make_tet_grid(int resolution, real scale) {
  PONY_CHECK(resolution >= 4 && resolution <= 512 && resolution % 2 == 0, "make_tet_grid: resolution ", resolution,
             ", expected an even value in [4, 512]");
  TetGrid g = make_tet_grid_cells(resolution / 2, scale);
  g.resolution = resolution;
  return g;
}

TetGrid make_tet_grid_cells(int cells, real scale) {
  PONY_CHECK(cells >= 1 && cells <= 512, "make_tet_grid_cells: cells ", cells, ", expected 1..512");
  PONY_CHECK(scale > 0, "make_tet_grid_cells: scale ", scale, " must be positive");
  static const KuhnTable kuhn;
  const int64_t n = cells, n1 = n + 1;
  TetGrid g;
  g.cells = cells;
  g.scale = scale;
  g.vertices = Tensor(Shape{n1 * n1 * n1, 3});
  real* v = g.vertices.data();
  const double step = double(scale) / double(n), lo = -0.5 * double(scale);
  ThreadPool::global().parallel_for(0, n1 * n1 * n1, kGrain, [&](int64_t b, int64_t e) {
    for (int64_t idx = b; idx < e; ++idx) {
      const int64_t i = idx / (n1 * n1), j = (idx / n1) % n1, k = idx % n1;
      // Exact endpoints: the last layer lands on +scale/2, not on lo + n * step.
      v[idx * 3 + 0] = real(i == n ? -lo : lo + double(i) * step);
      v[idx * 3 + 1] = real(j == n ? -lo : lo + double(j) * step);
      v[idx * 3 + 2] = real(k == n ? -lo : lo + double(k) * step);
    }
  });
  g.tets.resize(size_t(6 * n * n * n * 4));
  int32_t* t = g.tets.data();
  ThreadPool::global().parallel_for(0, n * n * n, kGrain / 8, [&](int64_t b, int64_t e) {
    for (int64_t c = b; c < e; ++c) {
      const int64_t i = c / (n * n), j = (c / n) % n, k = c % n;
      int32_t corner[8];
      for (int bits = 0; bits < 8; ++bits)
        corner[bits] = int32_t(((i + (bits >> 2)) * n1 + (j + ((bits >> 1) & 1))) * n1 + (k + (bits & 1)));
      int32_t* out = t + c * 24;
      for (int p = 0; p < 6; ++p)
        for (int q = 0; q < 4; ++q) out[p * 4 + q] = corner[kuhn.corner[p][q]];
    }
  });
  return g;
}

int64_t orient_tets_for_dmtet(const Tensor& vertices, std::vector<int32_t>& tets) {
  PONY_CHECK(vertices.ndim() == 2 && vertices.shape()[1] == 3, "orient_tets_for_dmtet: vertices ", vertices.shape().str(),
             ", expected [V,3]");
  PONY_CHECK(tets.size() % 4 == 0, "orient_tets_for_dmtet: ", tets.size(), " indices, not a multiple of 4");
  const int64_t V = vertices.shape()[0];
  for (int32_t i : tets) PONY_CHECK(i >= 0 && i < V, "orient_tets_for_dmtet: index ", i, " outside [0, ", V, ")");
  const real* p = vertices.data();
  int64_t flipped = 0;
  for (size_t t = 0; t < tets.size(); t += 4) {
    const real* a = p + 3 * int64_t(tets[t]);
    double u[3][3];
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) u[c][k] = double(p[3 * int64_t(tets[t + size_t(c) + 1]) + k]) - double(a[k]);
    const double det = u[0][0] * (u[1][1] * u[2][2] - u[1][2] * u[2][1]) - u[0][1] * (u[1][0] * u[2][2] - u[1][2] * u[2][0]) +
                       u[0][2] * (u[1][0] * u[2][1] - u[1][1] * u[2][0]);
    if (det > 0) {
      std::swap(tets[t + 2], tets[t + 3]);
      ++flipped;
    }
  }
  return flipped;
}

real sample_grid_jitter(Rng& rng, real amount, real scale) {
  return real(rng.uniform(-1.0, 1.0) * double(amount) * double(scale));
}

Tensor jittered_vertices(const TetGrid& grid, real u) {
  Tensor out = grid.vertices;
  real* p = out.data();
  ThreadPool::global().parallel_for(0, out.numel(), kGrain * 4, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) p[i] += u;
  });
  return out;
}

PONY_NS_END

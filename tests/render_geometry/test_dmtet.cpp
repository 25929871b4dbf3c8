// test_dmtet.cpp: marching tetrahedra. Kaolin-style exact cases on one cube (6 tets) with
// hand-computed SDF values, expected vertices and faces; all 16 cases of a single tet (count,
// positions, outward winding); a sphere on the 64 grid (closed, consistently oriented, manifold,
// Euler characteristic 2, radius within half a cell, outward); output order and errors.
#include <gtest/gtest.h>

#include <cmath>

#include "render/dmtet.h"
#include "render/mesh_topology.h"
#include "render/tetgrid.h"

using namespace pony;

namespace {

void cross(const double* a, const double* b, double* c) {
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

// Face normal (v1 - v0) x (v2 - v0).
void face_normal(const real* v, const int32_t* f, double* n) {
  double e1[3], e2[3];
  for (int k = 0; k < 3; ++k) {
    e1[k] = double(v[3 * f[1] + k]) - v[3 * f[0] + k];
    e2[k] = double(v[3 * f[2] + k]) - v[3 * f[0] + k];
  }
  cross(e1, e2, n);
}

// The unit cube [0,1]^3 split like one cell of the grid: vertex (i,j,k) = index 4i + 2j + k.
struct UnitCube {
  Tensor pos{Shape{8, 3}};
  std::vector<int32_t> tets;
  UnitCube() {
    const TetGrid g = make_tet_grid_cells(1, 1);
    tets = g.tets;
    for (int v = 0; v < 8; ++v) {
      pos[3 * v] = real(v >> 2);
      pos[3 * v + 1] = real((v >> 1) & 1);
      pos[3 * v + 2] = real(v & 1);
    }
  }
};

DmtetMesh extract(Tape& t, const Tensor& pos, const Tensor& sdf, std::span<const int32_t> tets) {
  return marching_tets(t.constant(pos), t.constant(sdf), tets);
}

}  // namespace

TEST(Dmtet, CubeTetsAreTheKuhnSplit) {
  const UnitCube c;
  const std::vector<int32_t> expected = {0, 4, 7, 6, 0, 2, 7, 3, 0, 1, 7, 5, 0, 4, 5, 7, 0, 2, 6, 7, 0, 1, 3, 7};
  EXPECT_EQ(c.tets, expected);
}

// Corner 0 inside (0.3), corner b outside (-0.1 b): vertex on (0, b) at p_b * 0.3 / (0.3 + 0.1 b).
TEST(Dmtet, CubeOneCornerExact) {
  const UnitCube c;
  Tensor sdf(Shape{8});
  sdf[0] = real(0.3);
  for (int b = 1; b < 8; ++b) sdf[b] = real(-0.1 * b);
  Tape t;
  DmtetMesh m = extract(t, c.pos, sdf, c.tets);
  const std::vector<int32_t> edges = {0, 1, 0, 2, 0, 3, 0, 4, 0, 5, 0, 6, 0, 7};
  EXPECT_EQ(m.topology.edges, edges);
  const double expected[7][3] = {{0, 0, 0.75},        {0, 0.6, 0},       {0, 0.5, 0.5},  {3.0 / 7, 0, 0},
                                 {0.375, 0, 0.375},   {1.0 / 3, 1.0 / 3, 0}, {0.3, 0.3, 0.3}};
  ASSERT_EQ(m.vertices.shape(), Shape({7, 3}));
  for (int i = 0; i < 7; ++i)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(m.vertices.data()[3 * i + k], expected[i][k], 1e-15) << i << "," << k;
  const std::vector<int32_t> faces = {6, 3, 5, 6, 1, 2, 6, 0, 4, 4, 3, 6, 5, 1, 6, 2, 0, 6};
  EXPECT_EQ(m.topology.faces, faces);
  // Outward: away from corner 0.
  for (int f = 0; f < 6; ++f) {
    double n[3];
    face_normal(m.vertices.data(), m.topology.faces.data() + 3 * f, n);
    EXPECT_GT(n[0] + n[1] + n[2], 0) << "face " << f;
  }
}

// The x = 0 face inside (+1), the x = 1 face outside (-1): the plane x = 0.5 in 8 triangles.
TEST(Dmtet, CubePlaneExact) {
  const UnitCube c;
  Tensor sdf(Shape{8});
  for (int v = 0; v < 8; ++v) sdf[v] = (v >> 2) ? real(-1) : real(1);
  Tape t;
  DmtetMesh m = extract(t, c.pos, sdf, c.tets);
  const std::vector<int32_t> edges = {0, 4, 0, 5, 0, 6, 0, 7, 1, 5, 1, 7, 2, 6, 2, 7, 3, 7};
  EXPECT_EQ(m.topology.edges, edges);
  const double expected[9][3] = {{0.5, 0, 0}, {0.5, 0, 0.5}, {0.5, 0.5, 0}, {0.5, 0.5, 0.5}, {0.5, 0, 1},
                                 {0.5, 0.5, 1}, {0.5, 1, 0}, {0.5, 1, 0.5}, {0.5, 1, 1}};
  for (int i = 0; i < 9; ++i)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(m.vertices.data()[3 * i + k], real(expected[i][k])) << i << "," << k;
  // One-triangle tets 0, 1, 3, 5 first, then the two-triangle tets 2 and 4.
  const std::vector<int32_t> faces = {3, 0, 2, 3, 7, 8, 1, 0, 3, 5, 3, 8, 3, 4, 1, 3, 5, 4, 2, 7, 3, 2, 6, 7};
  EXPECT_EQ(m.topology.faces, faces);
  double area = 0;
  for (int f = 0; f < 8; ++f) {
    double n[3];
    face_normal(m.vertices.data(), m.topology.faces.data() + 3 * f, n);
    EXPECT_GT(n[0], 0) << "face " << f;  // toward the outside, +x
    EXPECT_NEAR(n[1], 0, 1e-15);
    EXPECT_NEAR(n[2], 0, 1e-15);
    area += 0.5 * n[0];
  }
  EXPECT_NEAR(area, 1.0, 1e-15);
  const MeshTopologyReport r = mesh_topology(m.topology.num_vertices(), m.topology.faces);
  EXPECT_EQ(r.misoriented_edges, 0);
  EXPECT_EQ(r.nonmanifold_edges, 0);
  EXPECT_EQ(r.euler(), 1);  // a disk
}

// Every occupancy pattern of one negatively oriented tet.
TEST(Dmtet, SingleTetAllCases) {
  Tensor pos(Shape{4, 3}, {0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0, 1});  // det = -1
  const std::vector<int32_t> tet = {0, 1, 2, 3};
  const int expected_faces[16] = {0, 1, 1, 2, 1, 2, 2, 1, 1, 2, 2, 1, 2, 1, 1, 0};
  for (int code = 0; code < 16; ++code) {
    Tensor sdf(Shape{4});
    for (int i = 0; i < 4; ++i) sdf[i] = ((code >> i) & 1) ? real(0.2 + 0.1 * i) : real(-0.15 - 0.2 * i);
    Tape t;
    DmtetMesh m = extract(t, pos, sdf, tet);
    ASSERT_EQ(m.topology.num_faces(), expected_faces[code]) << "case " << code;
    const int64_t E = m.topology.num_vertices();
    EXPECT_EQ(E, expected_faces[code] == 0 ? 0 : expected_faces[code] + 2) << "case " << code;
    double cin[3] = {0, 0, 0}, cout[3] = {0, 0, 0};
    int nin = 0, nout = 0;
    for (int i = 0; i < 4; ++i) {
      const bool in = (code >> i) & 1;
      for (int k = 0; k < 3; ++k) (in ? cin : cout)[k] += pos[3 * i + k];
      (in ? nin : nout) += 1;
    }
    for (int64_t e = 0; e < E; ++e) {
      const int a = m.topology.edges[size_t(2 * e)], b = m.topology.edges[size_t(2 * e + 1)];
      ASSERT_LT(a, b);
      const double sa = sdf[a], sb = sdf[b];
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(m.vertices.data()[3 * e + k], (pos[3 * a + k] * -sb + pos[3 * b + k] * sa) / (sa - sb), 1e-15);
    }
    for (int64_t f = 0; f < m.topology.num_faces(); ++f) {
      double n[3];
      face_normal(m.vertices.data(), m.topology.faces.data() + 3 * f, n);
      double d = 0;
      for (int k = 0; k < 3; ++k) d += n[k] * (cout[k] / nout - cin[k] / nin);
      EXPECT_GT(d, 0) << "case " << code << " face " << f << " points inward";
    }
  }
}

TEST(Dmtet, SphereOn64GridIsClosedManifold) {
  const TetGrid g = make_tet_grid(64);
  const double R = 2.0, h = 7.0 / g.cells;
  for (real jitter : {real(0), real(0.173)}) {
    const Tensor pos = jittered_vertices(g, jitter);
    Tensor sdf(Shape{g.num_vertices(), 1});
    for (int64_t i = 0; i < g.num_vertices(); ++i) {
      const double x = pos[3 * i], y = pos[3 * i + 1], z = pos[3 * i + 2];
      sdf[i] = real(R - std::sqrt(x * x + y * y + z * z));
    }
    Tape t;
    DmtetMesh m = extract(t, pos, sdf, g.tets);
    const MeshTopologyReport r = mesh_topology(m.topology.num_vertices(), m.topology.faces);
    std::printf("sphere R=2 on grid 64 (jitter %.3f): %lld vertices, %lld faces\n", double(jitter),
                (long long)r.vertices, (long long)r.faces);
    EXPECT_TRUE(r.closed_oriented_manifold());
    EXPECT_EQ(r.boundary_edges, 0);
    EXPECT_EQ(r.nonmanifold_edges, 0);
    EXPECT_EQ(r.misoriented_edges, 0);
    EXPECT_EQ(r.nonmanifold_vertices, 0);
    EXPECT_EQ(r.unused_vertices, 0);
    EXPECT_EQ(r.components, 1);
    EXPECT_EQ(r.euler(), 2);
    const real* v = m.vertices.data();
    double worst = 0, volume = 0;
    for (int64_t i = 0; i < r.vertices; ++i) {
      const double rad = std::sqrt(double(v[3 * i]) * v[3 * i] + double(v[3 * i + 1]) * v[3 * i + 1] +
                                   double(v[3 * i + 2]) * v[3 * i + 2]);
      worst = std::max(worst, std::abs(rad - R));
    }
    for (int64_t f = 0; f < r.faces; ++f) {
      const int32_t* q = m.topology.faces.data() + 3 * f;
      double a[3], b[3], c[3], n[3];
      for (int k = 0; k < 3; ++k) {
        a[k] = v[3 * q[0] + k];
        b[k] = v[3 * q[1] + k];
        c[k] = v[3 * q[2] + k];
      }
      cross(b, c, n);
      volume += (a[0] * n[0] + a[1] * n[1] + a[2] * n[2]) / 6;
    }
    std::printf("  max |r - R| = %.4f (half a cell: %.4f), enclosed volume %.3f (sphere %.3f)\n", worst, h / 2, volume,
                4.0 / 3 * M_PI * R * R * R);
    EXPECT_LT(worst, h / 2);
    EXPECT_NEAR(volume, 4.0 / 3 * M_PI * R * R * R, 0.02 * 4.0 / 3 * M_PI * R * R * R);  // positive: outward
  }
}

TEST(Dmtet, OutputOrderAndErrors) {
  const TetGrid g = make_tet_grid_cells(6, 2);
  Tensor sdf(Shape{g.num_vertices()});
  for (int64_t i = 0; i < g.num_vertices(); ++i)
    sdf[i] = real(0.6 - std::abs(g.vertices[3 * i]) - 0.5 * std::abs(g.vertices[3 * i + 1] - 0.1));
  const DmtetTopology topo = dmtet_topology(sdf.values(), g.tets);
  ASSERT_GT(topo.num_vertices(), 0);
  for (int64_t e = 1; e < topo.num_vertices(); ++e) {
    const auto prev = std::make_pair(topo.edges[size_t(2 * e - 2)], topo.edges[size_t(2 * e - 1)]);
    const auto cur = std::make_pair(topo.edges[size_t(2 * e)], topo.edges[size_t(2 * e + 1)]);
    EXPECT_LT(prev, cur);
  }
  // Deterministic: same bits twice.
  const DmtetTopology again = dmtet_topology(sdf.values(), g.tets);
  EXPECT_EQ(topo.edges, again.edges);
  EXPECT_EQ(topo.faces, again.faces);
  // Errors.
  std::vector<int32_t> bad = {0, 1, 2, int32_t(g.num_vertices())};
  EXPECT_THROW(dmtet_topology(sdf.values(), bad), Error);
  std::vector<int32_t> partial = {0, 1, 2};
  EXPECT_THROW(dmtet_topology(sdf.values(), partial), Error);
  Tape t;
  Var pos = t.constant(g.vertices);
  Var wrong = t.constant(Tensor(Shape{g.num_vertices() - 1}));
  EXPECT_THROW(marching_tets(pos, wrong, g.tets), Error);
  const std::vector<int32_t> flat_edge = {0, 1};
  Var flat = t.constant(Tensor(Shape{g.num_vertices()}));
  EXPECT_THROW(dmtet_interpolate(pos, flat, flat_edge), Error);
  // An all-outside SDF gives an empty mesh.
  Var outside = t.constant(Tensor::full(Shape{g.num_vertices()}, real(-1)));
  DmtetMesh m = marching_tets(pos, outside, g.tets);
  EXPECT_EQ(m.vertices.shape(), Shape({0, 3}));
  EXPECT_EQ(m.topology.num_faces(), 0);
}

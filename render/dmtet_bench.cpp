// dmtet_bench.cpp: see dmtet_bench.h.
#include "render/dmtet_bench.h"

#include <algorithm>
#include <chrono>
#include <vector>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "render/dmtet.h"
#include "render/mesh_normals.h"
#include "render/tetgrid.h"

PONY_NS_BEGIN

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace

DmtetBenchResult bench_dmtet(int resolution, const SdfEvaluator& sdf, int iterations) {
  PONY_CHECK(iterations >= 1, "bench_dmtet: iterations ", iterations, " must be >= 1");
  PONY_CHECK(bool(sdf), "bench_dmtet: no SDF evaluator");
  const TetGrid grid = make_tet_grid(resolution);
  DmtetBenchResult r;
  r.resolution = resolution;
  r.iterations = iterations;
  r.grid_vertices = grid.num_vertices();
  r.grid_tets = grid.num_tets();
  Rng rng(1234);
  Tape tape;
  std::vector<double> total, fwd, ext, bwd;
  for (int it = 0; it <= iterations; ++it) {
    tape.clear();
    const Tensor pos = jittered_vertices(grid, sample_grid_jitter(rng));
    const auto t0 = Clock::now();
    Var points = tape.constant(pos);
    Var s = sdf(tape, points);
    const double t_sdf = ms_since(t0);
    const auto t1 = Clock::now();
    DmtetMesh mesh = marching_tets(points, s, grid.tets);
    Var normals = mesh_vertex_normals(mesh.vertices, mesh.topology.faces);
    Var loss = add(mean(square(mesh.vertices)), mean(normals));
    const double t_ext = ms_since(t1);
    const auto t2 = Clock::now();
    tape.backward(loss);
    const double t_bwd = ms_since(t2);
    r.mesh_vertices = mesh.topology.num_vertices();
    r.mesh_faces = mesh.topology.num_faces();
    if (it == 0) continue;  // warm-up
    fwd.push_back(t_sdf);
    ext.push_back(t_ext);
    bwd.push_back(t_bwd);
    total.push_back(t_sdf + t_ext + t_bwd);
  }
  r.ms_total = median(total);
  r.ms_sdf = median(fwd);
  r.ms_extract = median(ext);
  r.ms_backward = median(bwd);
  return r;
}

PONY_NS_END

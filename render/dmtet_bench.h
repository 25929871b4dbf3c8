// dmtet_bench.h: the body of the `dmtet_64` / `dmtet_128` benchmarks: the SDF over the whole tet
// grid (a caller-provided evaluator: the reference MLP lives in nn/), marching tetrahedra, vertex
// normals, a scalar loss on the mesh, and the backward pass through all of it, timed.
// Each iteration re-draws the training-time grid jitter and clears the tape; one untimed warm-up.
#pragma once
#include <cstdint>
#include <functional>

#include "autodiff/tape.h"

PONY_NS_BEGIN

// points [V,3] on `tape` -> sdf [V,1] or [V] on the same tape (SDF > 0 inside).
using SdfEvaluator = std::function<Var(Tape& tape, Var points)>;

struct DmtetBenchResult {
  int resolution = 0, iterations = 0;
  int64_t grid_vertices = 0, grid_tets = 0;
  int64_t mesh_vertices = 0, mesh_faces = 0;  // of the last iteration
  // Medians over the timed iterations, milliseconds.
  double ms_total = 0;     // SDF forward + extraction + backward
  double ms_sdf = 0;       // the evaluator's forward over the grid
  double ms_extract = 0;   // sign pass, interpolation, normals, loss
  double ms_backward = 0;  // the whole reverse sweep
};

DmtetBenchResult bench_dmtet(int resolution, const SdfEvaluator& sdf, int iterations = 5);
inline DmtetBenchResult bench_dmtet_64(const SdfEvaluator& sdf, int iterations = 5) {
  return bench_dmtet(64, sdf, iterations);
}
inline DmtetBenchResult bench_dmtet_128(const SdfEvaluator& sdf, int iterations = 3) {
  return bench_dmtet(128, sdf, iterations);
}

PONY_NS_END

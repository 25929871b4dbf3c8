// bench_dmtet.cpp: dmtet_64 and dmtet_128, the reference SDF field over the whole tet grid
// (mirrored input, 8-frequency harmonic embedding, CoordMLP 51 -> 256 -> 4 x 256 -> 1 with ReLU,
// plus the ellipsoid prior), marching tetrahedra, normals, and the backward pass, ms
// (render/dmtet_bench.h). Peer: the same MLP forward and backward in PyTorch on as many points
// (bench/peers/torch_bench.py), so the ratio charges our extraction against PyTorch's MLP alone.
#include <cmath>

#include "bench/bench.h"
#include "autodiff/ops_elementwise.h"
#include "nn/mlp.h"
#include "render/dmtet_bench.h"
#include "render/sdf_field.h"

namespace pony::bench {

static_assert(sizeof(real) == sizeof(float), "benchmarks must build against the float library");

namespace {

Result run_dmtet(const Context& ctx, int resolution, const char* name, double recorded_ms) {
  ParamStore store;
  Rng rng(7);
  CoordMLPOptions o;
  o.harmonics = 8;
  o.base_freq = real(0.9 * 2 * 3.141592653589793 / 7);  // REFERENCE.md section 2
  o.num_layers = 5;
  o.hidden = 256;
  CoordMLP mlp(store.scope("sdf"), o, rng);
  store.finalize();
  const SdfEvaluator sdf = [&](Tape& tape, Var points) {
    const Var q = mirror_x(points);
    return add(mlp.forward(tape, q), ellipsoid_prior(q));
  };
  const int iterations = ctx.timing.repeat > 0 ? ctx.timing.repeat : (resolution >= 128 ? 3 : 5);
  const DmtetBenchResult b = bench_dmtet(resolution, sdf, iterations);
  Result r;
  r.name = name;
  r.unit = "ms";
  r.better = "lower";
  r.value = r.median_ms = b.ms_total;
  r.reps = b.iterations;
  r.extra = {{"grid_vertices", double(b.grid_vertices)}, {"grid_tets", double(b.grid_tets)},
             {"mesh_vertices", double(b.mesh_vertices)}, {"mesh_faces", double(b.mesh_faces)},
             {"sdf_ms", b.ms_sdf},                      {"extract_ms", b.ms_extract},
             {"backward_ms", b.ms_backward}};
  set_peer(r, ctx, name, "pytorch SDF MLP fwd+bwd on the grid points (recorded, helper session)", recorded_ms);
  return r;
}

}  // namespace

Result bench_dmtet_64(const Context& ctx) { return run_dmtet(ctx, 64, "dmtet_64", 780); }
Result bench_dmtet_128(const Context& ctx) { return run_dmtet(ctx, 128, "dmtet_128", 4900); }

}  // namespace pony::bench

// bench_layers_render.cpp: transformer_fwd_bwd (nn/bench_layers.h) and raster_fwd_bwd_256
// (render/bench_raster.h) as pony bench entries. The workloads themselves live beside the code
// they measure; this file only times them and attaches the peer figures.
#include "bench/bench.h"
#include "nn/bench_layers.h"
#include "render/bench_raster.h"

namespace pony::bench {

static_assert(sizeof(real) == sizeof(float), "benchmarks must build against the float library");

Result bench_transformer_fwd_bwd(const Context& ctx) {
  TransformerFwdBwd b;
  real loss = 0;
  const Timing t = time_runs(ctx.timing, [&] { loss = b.step(); });
  Result r;
  r.name = "transformer_fwd_bwd";
  r.unit = "ms";
  r.better = "lower";
  r.value = r.median_ms = t.median_s * 1e3;
  r.min_ms = t.min_s * 1e3;
  r.reps = t.reps;
  r.extra["loss"] = double(loss);
  set_peer(r, ctx, "transformer_fwd_bwd", "pytorch 2.15 2 threads (recorded 11.0-12.4 ms)", 11.7);
  r.goal = "<= 0.6 x peer";
  r.goal_met = r.ratio() <= 0.6;
  return r;
}

Result bench_raster_fwd_bwd_256(const Context& ctx) {
  const RasterBenchResult b = bench_raster_fwd_bwd(10, 256, 10000, RasterBackend::kAuto,
                                                   ctx.timing.repeat > 0 ? ctx.timing.repeat : 7);
  Result r;
  r.name = "raster_fwd_bwd_256";
  r.unit = "ms/view";
  r.better = "lower";
  r.value = r.median_ms = b.ms_per_view;
  r.reps = b.iterations;
  r.extra = {{"cpu_ms_per_view", b.cpu_ms_per_view}, {"covered_fraction", b.covered_fraction},
             {"binning_ms", b.binning},         {"rasterize_ms", b.rasterize},
             {"interpolate_ms", b.interpolate}, {"silhouette_ms", b.silhouette},
             {"shading_ms", b.shading},         {"backward_ms", b.backward},
             {"other_ms", b.other}};
  // Mitsuba 3 needs its own venv (pass --peer-script bench/peers/mitsuba_raster.py); the recorded
  // figure is its prb integrator on this machine kind, quiet (2026-12-14, 2 threads).
  set_peer(r, ctx, "raster_fwd_bwd_256", "mitsuba 3.9.1 prb 2 threads", 25.7);
  if (r.peer_source == "recorded") r.note = "peer figure: bench/peers/mitsuba_raster.py run alone on a quiet machine";
  r.goal = "<= 10 ms/view";
  r.goal_met = r.value <= 10;
  return r;
}

}  // namespace pony::bench

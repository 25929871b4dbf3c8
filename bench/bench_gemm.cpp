// bench_gemm.cpp: gemm_512, a 512 x 512 x 512 SGEMM through gemm() on the library's pool, GFLOP/s.
// Peer: Eigen 3 with OpenMP on the same thread count (bench/peers/eigen_gemm.cpp), else its figure
// recorded on this machine kind (279 GFLOP/s on 2 threads, ANCHORS.md).
//
#include "autodiff/gemm.h"
#include "autodiff/tensor.h"
#include "bench/bench.h"

namespace pony::bench {

static_assert(sizeof(real) == sizeof(float), "benchmarks must build against the float library");

Result bench_gemm_512(const Context& ctx) {
  constexpr int64_t n = 512;
  Rng rng(1);
  const Tensor a = Tensor::randn(Shape{n, n}, rng), b = Tensor::randn(Shape{n, n}, rng);
  Tensor c(Shape{n, n});
  const Timing t = time_runs(ctx.timing, [&] {
    gemm(false, false, n, n, n, 1, a.data(), n, b.data(), n, 0, c.data(), n);
  });
  const double flops = 2.0 * n * n * n;
  Result r;
  r.name = "gemm_512";
  r.unit = "GFLOP/s";
  r.better = "higher";
  r.value = flops / t.median_s / 1e9;
  r.median_ms = t.median_s * 1e3;
  r.min_ms = t.min_s * 1e3;
  r.reps = t.reps;
  r.extra["best_gflops"] = flops / t.min_s / 1e9;
  set_peer(r, ctx, "gemm_512", "eigen-openmp 2 threads", 279);
  if (r.peer_source == "recorded") r.note = "peer figure: Eigen 3.4 with OpenMP on 2 threads (ANCHORS.md)";
  if (auto it = ctx.peers.find("gemm_512_torch"); it != ctx.peers.end()) r.extra["torch_mm_gflops"] = it->second.value;
  r.goal = ">= 250 GFLOP/s";
  r.goal_met = r.value >= 250;
  return r;
}

}  // namespace pony::bench

// registry.cpp: the benchmarks `pony bench` knows, in the order it runs them, and the choice
// between a measured and a recorded peer figure. A new benchmark is one function and one line here.
#include "bench/bench.h"

namespace pony::bench {

const std::vector<Benchmark>& registry() {
  static const std::vector<Benchmark> list = {
      {"gemm_512", "512x512x512 SGEMM through gemm(), GFLOP/s", bench_gemm_512},
      {"tape_overhead", "ns per recorded mul/add on a 16-element tensor, forward + backward", bench_tape_overhead},
      {"mlp_fwd_bwd", "MLP 3-256-256-4 (ReLU) on 4096 points, mean-square loss, forward + backward, ms",
       bench_mlp_fwd_bwd},
      {"transformer_fwd_bwd", "4-layer post-LN encoder (d 256, 4 heads, ff 1024, batch 8, seq 10), fwd + bwd, ms",
       bench_transformer_fwd_bwd},
      {"raster_fwd_bwd_256", "10 views 256x256 of a 10k-face mesh, stage-1 render path fwd + bwd, ms per view",
       bench_raster_fwd_bwd_256},
      {"dmtet_64", "reference SDF MLP on the 64 tet grid, DMTet extraction, normals, backward, ms", bench_dmtet_64},
      {"dmtet_128", "the same on the 128 grid, ms", bench_dmtet_128},
      {"vit_s8_256", "DINO ViT-S/8 forward on one 256x256 image (1025 tokens), random weights, ms",
       bench_vit_s8_256},
      {"train_step_cpu", "one stage-1 iteration (cpu preset, B x T frames) split by part, plus pretrain's, ms",
       bench_train_step_cpu},
      {"train_step_paper", "one stage-1 iteration at the paper preset (256^2, T 10, grid 256; 128 below 32 GB free), by part, ms",
       bench_train_step_paper},
      {"animate", "pony animate of the bundled model's 256x256 example image (load, reconstruct, motion, glb/mp4/PNGs), ms",
       bench_animate},
      {"animate_finetune100", "the same with 100 texture fine-tuning steps, ms", bench_animate_finetune100},
  };
  return list;
}

void set_peer(Result& r, const Context& ctx, const std::string& key, const std::string& recorded_peer,
              double recorded_value) {
  auto it = ctx.peers.find(key);
  if (it != ctx.peers.end() && it->second.value > 0) {
    r.peer = it->second.peer;
    r.peer_value = it->second.value;
    r.peer_source = "measured";
  } else {
    r.peer = recorded_peer;
    r.peer_value = recorded_value;
    r.peer_source = "recorded";
  }
}

}  // namespace pony::bench

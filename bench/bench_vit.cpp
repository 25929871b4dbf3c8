// bench_vit.cpp: vit_s8_256, the forward pass of the full DINO ViT-S/8 (nn/vit.h: 12 blocks, dim
// 384, 6 heads, MLP 1536) on one 256x256 image (32x32 patches + CLS = 1025 tokens), batch 1,
// random weights, no gradient (the encoder is frozen), ms. Includes the position-embedding
// resampling 28x28 -> 32x32 and the last block's keys, as the training encoder needs them.
// Peer: timm's vit_small_patch8_224 at 256 in PyTorch on as many threads, under inference_mode
// (bench/peers/torch_bench.py).
#include "autodiff/tape.h"
#include "bench/bench.h"
#include "nn/vit.h"

namespace pony::bench {

static_assert(sizeof(real) == sizeof(float), "benchmarks must build against the float library");

Result bench_vit_s8_256(const Context& ctx) {
  ParamStore store;
  Rng rng(11);
  const ViT vit(store.scope(""), ViTOptions{}, rng);
  store.finalize();
  const Tensor image = Tensor::uniform(Shape{1, 3, 256, 256}, rng, 0, 1);
  Tape tape;
  double checksum = 0;
  auto step = [&] {
    NoGradGuard ng;
    tape.clear();
    const ViTOutputs o = vit.forward(tape, tape.constant(image));
    checksum = double(o.tokens.data()[0]) + double(o.keys.data()[o.keys.numel() - 1]);
  };
  TimingOptions t = ctx.timing;
  if (t.repeat == 0) {  // about a second per run: a few runs suffice for a stable median
    t.min_reps = 5;
    t.warmup_reps = 1;
    t.warmup_seconds = 0;
  }
  const Timing tm = time_runs(t, step);
  Result r;
  r.name = "vit_s8_256";
  r.unit = "ms";
  r.better = "lower";
  r.value = r.median_ms = tm.median_s * 1e3;
  r.min_ms = tm.min_s * 1e3;
  r.reps = tm.reps;
  r.extra["checksum"] = checksum;
  // 12 blocks x (qkv, proj, fc1, fc2 and the two attention products) over 1025 tokens.
  const double n = 1025, d = 384, gflop = 12 * 2 * n * d * (3 * d + d + 2 * 1536 + 2 * n) / 1e9;
  r.extra["gflop"] = gflop;
  r.extra["gflops"] = gflop / tm.median_s;
  set_peer(r, ctx, "vit_s8_256", "none recorded (run with --peer-python)", 0);
  return r;
}

}  // namespace pony::bench

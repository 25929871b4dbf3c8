// bench_mlp.cpp: mlp_fwd_bwd, one training step's forward and backward of the MLP
// 3 -> 256 -> ReLU -> 256 -> ReLU -> 4 on 4096 points with loss mean(out^2), in ms.
// Parameters (PyTorch's Linear layout and initialisation) live outside the tape and are bound with
// tape.param each run, in ParamGrad::kOverwrite mode (the peer's zero_grad(set_to_none=True)):
// backward replaces the gradients, so nothing zeroes them; the tape is cleared and reused.
// Peer: PyTorch in the same session (bench/peers/torch_bench.py), else its figure recorded on
// this machine kind (10.1-10.7 ms on 2 threads, ANCHORS.md). Goal: at most 0.6 of PyTorch.
// The figure is the library's MLP path: nn's fused linear + bias + ReLU nodes (linear_act). The
// same step through the separate autodiff ops (linear, then relu) is reported as unfused_ms.
//
#include <cmath>

#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_linalg.h"
#include "autodiff/ops_reduce.h"
#include "autodiff/tape.h"
#include "bench/bench.h"
#include "nn/fused_linear.h"

namespace pony::bench {

static_assert(sizeof(real) == sizeof(float), "benchmarks must build against the float library");

Result bench_mlp_fwd_bwd(const Context& ctx) {
  constexpr int64_t kPoints = 4096;
  const int64_t widths[4] = {3, 256, 256, 4};
  Rng rng(3);
  Tensor w[3], b[3], gw[3], gb[3];
  for (int l = 0; l < 3; ++l) {
    const real bound = real(1) / std::sqrt(real(widths[l]));
    w[l] = Tensor::uniform(Shape{widths[l + 1], widths[l]}, rng, -bound, bound);
    b[l] = Tensor::uniform(Shape{widths[l + 1]}, rng, -bound, bound);
    gw[l] = Tensor(w[l].shape());
    gb[l] = Tensor(b[l].shape());
  }
  const Tensor x = Tensor::randn(Shape{kPoints, 3}, rng);
  Tape tape;
  real loss_value = 0;
  tape.set_param_grad(ParamGrad::kOverwrite);  // backward writes dW and db whole: no zero fill
  auto step = [&](bool fused) {
    tape.clear();
    Var h = tape.constant(x);
    for (int l = 0; l < 3; ++l) {
      const Var wl = tape.param(w[l], gw[l]), bl = tape.param(b[l], gb[l]);
      const bool hidden = l < 2;
      if (fused) {
        h = linear_act(h, wl, bl, hidden ? Activation::kRelu : Activation::kNone);
      } else {
        h = linear(h, wl, bl);
        if (hidden) h = relu(h);
      }
    }
    const Var loss = mean(square(h));
    tape.backward(loss);
    loss_value = loss.item();
  };
  const Timing unfused = time_runs(ctx.timing, [&] { step(false); });
  const Timing t = time_runs(ctx.timing, [&] { step(true); });
  Result r;
  r.name = "mlp_fwd_bwd";
  r.unit = "ms";
  r.better = "lower";
  r.value = t.median_s * 1e3;
  r.median_ms = r.value;
  r.min_ms = t.min_s * 1e3;
  r.reps = t.reps;
  r.extra["loss"] = loss_value;
  r.extra["unfused_ms"] = unfused.median_s * 1e3;
  set_peer(r, ctx, "mlp_fwd_bwd", "pytorch 2.15 2 threads", 10.4);
  if (r.peer_source == "recorded") r.note = "peer figure: midpoint of 10.1-10.7 ms (ANCHORS.md)";
  r.goal = "<= 0.6 x peer";
  r.goal_met = r.ratio() <= 0.6;
  return r;
}

}  // namespace pony::bench

// bench_tape.cpp: tape_overhead, the cost of recording and differentiating tiny ops.
// A chain of 10^4 alternating mul / add ops on a 16-element tensor (multipliers near 1, so values
// and gradients stay normal numbers) is recorded on a Tape that is cleared and reused every run,
// then swept backward: ns per op, forward + backward. Peer: the same chain in PyTorch through
// TorchScript (ops dispatched from C++), else the ~1 us/op recorded in the issue.
//
#include "autodiff/ops_elementwise.h"
#include "autodiff/tape.h"
#include "bench/bench.h"

namespace pony::bench {

static_assert(sizeof(real) == sizeof(float), "benchmarks must build against the float library");

Result bench_tape_overhead(const Context& ctx) {
  constexpr int kOps = 10000;
  Rng rng(2);
  const Tensor x = Tensor::randn(Shape{16}, rng);
  Tensor gx(Shape{16});
  const Tensor c = Tensor::uniform(Shape{16}, rng, real(0.999), real(1.001));
  const Tensor d = Tensor::uniform(Shape{16}, rng, real(-0.001), real(0.001));
  const Tensor seed = Tensor::full(Shape{16}, 1);
  Tape tape;
  const Timing t = time_runs(ctx.timing, [&] {
    tape.clear();
    gx.fill(0);
    Var v = tape.param(x, gx);
    const Var cc = tape.constant(c), dd = tape.constant(d);
    for (int i = 0; i < kOps / 2; ++i) {
      v = mul(v, cc);
      v = add(v, dd);
    }
    tape.backward(v, seed.data());
  });
  Result r;
  r.name = "tape_overhead";
  r.unit = "ns/op";
  r.better = "lower";
  r.value = t.median_s / kOps * 1e9;
  r.median_ms = t.median_s * 1e3;
  r.min_ms = t.min_s * 1e3;
  r.reps = t.reps;
  set_peer(r, ctx, "tape_overhead", "pytorch from C++", 1000);
  if (r.peer_source == "recorded") r.note = "peer figure: about 1 us per op (issue 2)";
  if (auto it = ctx.peers.find("tape_overhead_eager"); it != ctx.peers.end())
    r.extra["torch_eager_python_ns"] = it->second.value;
  r.goal = "<= 300 ns/op";
  r.goal_met = r.value <= 300;
  return r;
}

}  // namespace pony::bench

// step_bench.h: timing training steps of the assembled model, split by part (autodiff/profile.h),
// for `pony bench train_step_*` and the step-profile tests.
//
// train_step takes one optimizer step exactly as run_phase does (tape.clear, zero_grad,
// model.step, backward, gradient-norm check, Adam), with the Adam step labelled
// profile::Part::kOptimizer. bench_training_steps runs `warmup` steps, then `steps` timed ones on
// the given batches in turn, all at the same global iteration (so the schedule's gates and the
// grid resolution stay put), and returns each timed step's wall time and, with `profile`, the
// per-part split summed over the timed steps.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "autodiff/profile.h"
#include "autodiff/tape.h"
#include "core/train/ponymation_step.h"
#include "nn/optim.h"

namespace pony::train {

// One step as run_phase takes it; returns the loss (a non-finite loss or gradient skips Adam, as
// run_phase does). The model's context must have been set (StepContext::rng for the jitter).
double train_step(PonymationModel& model, Tape& tape, Adam& adam, const FrameBatch& batch, int64_t iter);

struct StepBenchOptions {
  int warmup = 2;
  int steps = 3;
  bool profile = true;
  int64_t iter = 0;      // global iteration every step runs at
  std::string phase = "stage1";
  double lr = 1e-4;
  uint64_t seed = 0;     // the run generator (grid jitter, eikonal samples)
};

struct StepBenchResult {
  std::vector<double> step_ms;  // wall time of each timed step
  std::vector<double> cpu_ms;   // process CPU time of each timed step (all threads): on a shared
                                // machine, wall / CPU shows how much of a core the steps got
  std::vector<double> losses;   // of every step, warm-up included
  double median_ms = 0, min_ms = 0, median_cpu_ms = 0;
  profile::StepProfile split;   // summed over the timed steps (zeros without `profile`)
  int steps = 0;
  // The split per step in ms: forward and backward of one part, averaged over the timed steps.
  double forward_ms(profile::Part p) const { return steps ? split.forward_ms(p) / steps : 0; }
  double backward_ms(profile::Part p) const { return steps ? split.backward_ms(p) / steps : 0; }
};

StepBenchResult bench_training_steps(PonymationModel& model, const std::vector<FrameBatch>& batches,
                                     const StepBenchOptions& options);

}  // namespace pony::train

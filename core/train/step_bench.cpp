// step_bench.cpp: see step_bench.h.
#include "core/train/step_bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <optional>

#include "autodiff/error.h"

namespace pony::train {

namespace {

double process_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

double train_step(PonymationModel& model, Tape& tape, Adam& adam, const FrameBatch& batch, int64_t iter) {
  ParamStore& store = model.params();
  tape.clear();
  store.zero_grad();
  StepResult r = model.step(tape, batch, iter);
  PONY_CHECK(r.total.valid() && r.total.numel() == 1, "train_step: the model's step returned no scalar loss");
  const double loss = double(r.total.item());
  if (std::isfinite(loss)) {
    tape.backward(r.total);
    profile::PartScope part(profile::Part::kOptimizer);
    if (std::isfinite(grad_norm(store))) adam.step();
  }
  tape.clear();
  return loss;
}

StepBenchResult bench_training_steps(PonymationModel& model, const std::vector<FrameBatch>& batches,
                                     const StepBenchOptions& o) {
  PONY_CHECK(!batches.empty(), "bench_training_steps: no batches");
  PONY_CHECK(o.warmup >= 0 && o.steps >= 1, "bench_training_steps: warmup ", o.warmup, " and steps ", o.steps,
             " must be >= 0 and >= 1");
  Rng rng(o.seed);
  StepContext ctx;
  ctx.phase = o.phase;
  ctx.phase_begin = o.iter;
  ctx.phase_end = o.iter + o.warmup + o.steps;
  ctx.rng = &rng;
  model.set_context(ctx);
  AdamOptions ao;
  ao.lr = o.lr;
  Adam adam(model.params(), ao);
  Tape tape;
  StepBenchResult out;
  using clock = std::chrono::steady_clock;
  for (int k = 0; k < o.warmup + o.steps; ++k) {
    const FrameBatch& batch = batches[size_t(k) % batches.size()];
    const bool timed = k >= o.warmup;
    profile::StepProfile split;
    const double c0 = process_cpu_ms();
    const auto t0 = clock::now();
    {
      std::optional<profile::ProfileSession> session;
      if (timed && o.profile) session.emplace(split);
      out.losses.push_back(train_step(model, tape, adam, batch, o.iter));
    }
    const double ms = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
    if (!timed) continue;
    out.step_ms.push_back(ms);
    out.cpu_ms.push_back(process_cpu_ms() - c0);
    out.split += split;
  }
  out.steps = int(out.step_ms.size());
  out.median_ms = median(out.step_ms);
  out.median_cpu_ms = median(out.cpu_ms);
  out.min_ms = *std::min_element(out.step_ms.begin(), out.step_ms.end());
  return out;
}

}  // namespace pony::train

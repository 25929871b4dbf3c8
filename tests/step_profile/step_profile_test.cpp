// step_profile_test.cpp: a tiny-preset stage-1 step of PonymationModel under the step profiler:
// every part of the model gets forward and backward time, the parts add up to the step's wall
// time, and steps with profiling on give bit-identical losses and parameters to steps without.
// Frames are synthetic tensors (a disc mask over noise): the cost and the code paths, not the fit,
// are under test. No timing threshold on speed is asserted.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>

#include "autodiff/profile.h"
#include "core/config/run_config.h"
#include "core/train/step_bench.h"

using namespace pony;
using profile::Part;

namespace {

// B clips of T frames of S x S: noise RGB and feat16, a disc of radius S/4 as the mask.
FrameBatch synthetic_batch(int B, int T, int S, uint64_t seed) {
  FrameBatch b;
  b.B = B, b.T = T, b.H = S, b.W = S;
  const int64_t N = int64_t(B) * T;
  Rng rng(seed);
  b.rgb = Tensor(Shape{N, S, S, 3});
  b.mask = Tensor(Shape{N, S, S});
  b.dt = Tensor(Shape{N, S, S, 2});
  b.valid = Tensor(Shape{N, S, S});
  b.feat = Tensor(Shape{N, S, S, 16});
  for (int64_t i = 0; i < b.rgb.numel(); ++i) b.rgb[i] = real(rng.uniform());
  for (int64_t i = 0; i < b.feat.numel(); ++i) b.feat[i] = real(rng.uniform());
  for (int64_t n = 0; n < N; ++n)
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        const int64_t p = (n * S + y) * S + x;
        const double r = std::hypot(x + 0.5 - S / 2.0, y + 0.5 - S / 2.0) - S / 4.0;
        b.mask[p] = r < 0 ? 1 : 0;
        b.dt[p * 2 + 0] = real(r < 0 ? -r : 0);
        b.dt[p * 2 + 1] = real(r > 0 ? r : 0);
        b.valid[p] = 1;
      }
  return b;
}

config::RunConfig tiny() { return config::preset_config("tiny"); }

// Stage 1 runs at the global iteration where it starts, with every gate of tiny open.
int64_t stage1_iter(const config::RunConfig& c) { return c.train.pretrain.iterations; }

}  // namespace

TEST(StepProfile, EveryPartOfTheStepIsCharged) {
  const config::RunConfig cfg = tiny();
  train::PonymationModel model(cfg, false);
  const FrameBatch batch = synthetic_batch(cfg.train.stage1.batch, cfg.train.stage1.frames, cfg.render.image_size, 1);
  train::StepBenchOptions o;
  o.iter = stage1_iter(cfg);
  o.warmup = 1;
  o.steps = 2;
  const train::StepBenchResult r = train::bench_training_steps(model, {batch}, o);
  ASSERT_EQ(r.steps, 2);
  for (Part p : {Part::kEncoder, Part::kViewpoint, Part::kSdf, Part::kDeform, Part::kRaster, Part::kShading,
                 Part::kLosses}) {
    EXPECT_GT(r.split.forward_ns[size_t(p)], 0) << profile::part_name(p);
    EXPECT_GT(r.split.backward_ns[size_t(p)], 0) << profile::part_name(p);
  }
  EXPECT_GT(r.split.forward_ns[size_t(Part::kOptimizer)], 0);
  EXPECT_EQ(r.split.backward_ns[size_t(Part::kOptimizer)], 0);  // nothing is recorded under Adam
  EXPECT_EQ(profile::current_part(), Part::kOther);
  EXPECT_EQ(profile::active_session(), nullptr);
}

// The session spans the whole step and its bins partition that span (profile.h), so the sum
// misses only the clock reads between the session and the clock read around it: microseconds
// at most, against a step of tens of milliseconds. 2% + 0.5 ms leaves room for one preemption on
// this shared machine; a lost or double-counted part (the backward alone is ~half the step) is
// far outside it.
TEST(StepProfile, PartsAddUpToTheStepWallTime) {
  const config::RunConfig cfg = tiny();
  train::PonymationModel model(cfg, false);
  const FrameBatch batch = synthetic_batch(cfg.train.stage1.batch, cfg.train.stage1.frames, cfg.render.image_size, 2);
  Rng rng(cfg.train.seed);
  train::StepContext ctx;
  ctx.phase = "stage1";
  ctx.rng = &rng;
  model.set_context(ctx);
  Adam adam(model.params());
  Tape tape;
  train::train_step(model, tape, adam, batch, stage1_iter(cfg));  // warm-up
  for (int rep = 0; rep < 3; ++rep) {
    profile::StepProfile prof;
    const auto t0 = std::chrono::steady_clock::now();
    {
      profile::ProfileSession session(prof);
      train::train_step(model, tape, adam, batch, stage1_iter(cfg));
    }
    const double wall = double(
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count());
    const double sum = double(prof.total_ns());
    EXPECT_LE(sum, wall);
    EXPECT_NEAR(sum, wall, 0.02 * wall + 5e5);
    EXPECT_GT(prof.backward_total_ns(), 0);
  }
}

TEST(StepProfile, ProfilingOffIsBitIdenticalToOn) {
  const config::RunConfig cfg = tiny();
  const std::vector<FrameBatch> batches = {
      synthetic_batch(cfg.train.stage1.batch, cfg.train.stage1.frames, cfg.render.image_size, 3),
      synthetic_batch(cfg.train.stage1.batch, cfg.train.stage1.frames, cfg.render.image_size, 4)};
  train::PonymationModel on(cfg, false), off(cfg, false);
  train::StepBenchOptions o;
  o.iter = stage1_iter(cfg);
  o.warmup = 1;
  o.steps = 3;
  o.lr = 1e-3;
  o.profile = true;
  const train::StepBenchResult r_on = train::bench_training_steps(on, batches, o);
  o.profile = false;
  const train::StepBenchResult r_off = train::bench_training_steps(off, batches, o);
  ASSERT_GT(r_on.split.total_ns(), 0);
  EXPECT_EQ(r_off.split.total_ns(), 0);
  ASSERT_EQ(r_on.losses.size(), r_off.losses.size());
  for (size_t k = 0; k < r_on.losses.size(); ++k) {
    EXPECT_TRUE(std::isfinite(r_on.losses[k]));
    EXPECT_EQ(std::memcmp(&r_on.losses[k], &r_off.losses[k], sizeof(double)), 0) << "step " << k;
  }
  // The parameters after four Adam steps, and they did move.
  ParamStore& a = on.params();
  ParamStore& b = off.params();
  train::PonymationModel fresh(cfg, false);
  size_t moved = 0, count = 0;
  auto ia = a.begin(), ib = b.begin(), ic = fresh.params().begin();
  for (; ia != a.end() && ib != b.end(); ++ia, ++ib, ++ic) {
    ASSERT_EQ(ia->name(), ib->name());
    const size_t bytes = sizeof(real) * size_t(ia->numel());
    ASSERT_EQ(ia->numel(), ib->numel());
    EXPECT_EQ(std::memcmp(ia->value(), ib->value(), bytes), 0) << ia->name();
    moved += std::memcmp(ia->value(), ic->value(), bytes) != 0;
    ++count;
  }
  EXPECT_TRUE(ia == a.end() && ib == b.end());
  EXPECT_GT(moved, count / 2) << "most parameters should have been updated";
}

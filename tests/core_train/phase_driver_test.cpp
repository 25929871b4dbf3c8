// phase_driver_test.cpp: the phase driver on the toy model: the loss falls; the run directory
// holds the log, K checkpoints, plots and vis; resume after --steps, after SIGINT and past a
// truncated checkpoint gives the parameters of an uninterrupted run bit for bit; trainable
// prefixes freeze the rest; non-finite steps are skipped and then stop the run by name.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "autodiff/error.h"
#include "core/train/checkpoints.h"
#include "core/train/loss_plot.h"
#include "core/train/stack_clips.h"
#include "tests/core_train/toy_model.h"

namespace pony::train {
namespace {

using namespace testing;

class Driver : public ::testing::Test {
 protected:
  void SetUp() override {
    clear_stop_request();
    data_ = write_toy_dataset(tmp_.path() / "data");
  }
  fs::path run(const std::string& name) const { return tmp_.path() / name; }
  data::testing::TempDir tmp_;
  fs::path data_;
};

bool same_bits(const std::vector<real>& a, const std::vector<real>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(real)) == 0;
}

std::vector<fs::path> files_with(const fs::path& dir, const std::string& ext) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ext) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

TEST_F(Driver, LossFallsAndTheRunDirectoryIsComplete) {
  const config::RunConfig cfg = toy_config();
  const ToyRun r = run_toy(data_, run("a"), cfg);
  EXPECT_EQ(r.outcome.iter, 40);
  EXPECT_EQ(r.outcome.steps, 40);
  EXPECT_TRUE(r.outcome.finished);
  EXPECT_FALSE(r.outcome.interrupted);

  // log.jsonl: one parsable line per step (log_every = 1), iterations 1..40, every term.
  const std::vector<LogRecord> log = read_log(run("a") / "log.jsonl");
  ASSERT_EQ(log.size(), 40u);
  for (size_t i = 0; i < log.size(); ++i) {
    EXPECT_EQ(log[i].iter, int64_t(i + 1));
    EXPECT_EQ(log[i].phase, "pretrain");
    ASSERT_EQ(log[i].losses.size(), 3u);
    EXPECT_EQ(log[i].losses[0].first, "total");
    EXPECT_EQ(log[i].losses[1].first, "mse");
    EXPECT_DOUBLE_EQ(log[i].lr, 0.05);
    EXPECT_GT(log[i].sec_per_iter, 0);
  }
  const double first = log.front().losses[0].second, last = log.back().losses[0].second;
  EXPECT_LT(last, 0.25 * first) << "first " << first << " last " << last;

  // Checkpoints every 10, keep 2: steps 30 and 40, `last` -> 40.
  const auto ckpt = files_with(run("a") / "checkpoints", ".safetensors");
  ASSERT_EQ(ckpt.size(), 2u);
  EXPECT_EQ(ckpt[0].filename(), "step_00000030.safetensors");
  EXPECT_EQ(ckpt[1].filename(), "step_00000040.safetensors");
  EXPECT_EQ(files_with(run("a") / "checkpoints", ".json").size(), 2u);
  EXPECT_EQ(resolve_checkpoint(run("a")).filename(), "step_00000040.safetensors");
  EXPECT_EQ(resolve_checkpoint(run("a") / "checkpoints" / "last").filename(), "step_00000040.safetensors");

  // config.json, plots and vis decode.
  EXPECT_TRUE(fs::exists(run("a") / "config.json"));
  const cv::Mat plot = cv::imread((run("a") / "plots" / "losses.png").string());
  ASSERT_FALSE(plot.empty());
  EXPECT_EQ(plot.cols, 3 * PlotOptions{}.panel_width);  // total, mse, pred_mean
  const auto vis = files_with(run("a") / "vis", ".png");
  ASSERT_EQ(vis.size(), 4u);  // steps 10, 20, 30, 40
  EXPECT_EQ(vis[0].filename(), "pretrain_00000010.png");
  EXPECT_FALSE(cv::imread(vis[0].string()).empty());
}

TEST_F(Driver, ResumeAfterMaxStepsIsBitwiseIdenticalToAnUninterruptedRun) {
  const config::RunConfig cfg = toy_config();
  const ToyRun whole = run_toy(data_, run("whole"), cfg);

  RunPhaseOptions part;
  part.max_steps = 17;
  const ToyRun a = run_toy(data_, run("split"), cfg, part);
  EXPECT_EQ(a.outcome.iter, 17);
  EXPECT_FALSE(a.outcome.finished);
  EXPECT_EQ(resolve_checkpoint(run("split")).filename(), "step_00000017.safetensors");

  RunPhaseOptions resume;
  resume.resume = true;
  ToyModel model;
  const ToyRun b = run_toy(data_, run("split"), cfg, resume, &model);
  EXPECT_EQ(b.outcome.resumed_from, 17);
  EXPECT_EQ(b.outcome.steps, 23);
  EXPECT_EQ(model.steps_seen, 23);
  EXPECT_TRUE(b.outcome.finished);
  EXPECT_TRUE(same_bits(whole.values, b.values));
  EXPECT_FALSE(same_bits(whole.values, a.values));

  const std::vector<LogRecord> log = read_log(run("split") / "log.jsonl");
  ASSERT_EQ(log.size(), 40u);
  const std::vector<LogRecord> ref = read_log(run("whole") / "log.jsonl");
  for (size_t i = 0; i < log.size(); ++i) {
    EXPECT_EQ(log[i].iter, int64_t(i + 1));
    EXPECT_EQ(log[i].losses[0].second, ref[i].losses[0].second) << "iteration " << i + 1;
  }

  // A second resume of the finished run does nothing.
  const ToyRun c = run_toy(data_, run("split"), cfg, resume);
  EXPECT_EQ(c.outcome.steps, 0);
  EXPECT_TRUE(c.outcome.finished);
  EXPECT_TRUE(same_bits(whole.values, c.values));
}

TEST_F(Driver, SigintWritesACheckpointAndTheResumedRunMatches) {
  const config::RunConfig cfg = toy_config();
  const ToyRun whole = run_toy(data_, run("whole"), cfg);

  ToyModel model;
  model.sigint_at = 12;  // raised inside step 13 (iter 12 -> 13); the driver stops before step 14
  const ToyRun a = run_toy(data_, run("int"), cfg, {}, &model);
  EXPECT_TRUE(a.outcome.interrupted);
  EXPECT_TRUE(stop_requested());
  EXPECT_EQ(a.outcome.iter, 13);
  EXPECT_TRUE(contains(a.messages, "interrupted at iteration 13"));
  EXPECT_EQ(resolve_checkpoint(run("int")).filename(), "step_00000013.safetensors");
  clear_stop_request();

  RunPhaseOptions resume;
  resume.resume = true;
  const ToyRun b = run_toy(data_, run("int"), cfg, resume);
  EXPECT_EQ(b.outcome.resumed_from, 13);
  EXPECT_TRUE(same_bits(whole.values, b.values));
}

TEST_F(Driver, ATruncatedLatestCheckpointIsSkippedWithAMessageNamingIt) {
  const config::RunConfig cfg = toy_config();
  const ToyRun whole = run_toy(data_, run("whole"), cfg);

  RunPhaseOptions part;
  part.max_steps = 25;  // checkpoints 20 and 25 remain (keep 2)
  run_toy(data_, run("t"), cfg, part);
  const fs::path newest = run("t") / "checkpoints" / "step_00000025.safetensors";
  ASSERT_TRUE(fs::exists(newest));
  fs::resize_file(newest, fs::file_size(newest) / 2);

  try {
    resolve_checkpoint(run("t"));
    FAIL() << "a truncated checkpoint was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("step_00000025.safetensors"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }

  RunPhaseOptions resume;
  resume.resume = true;
  const ToyRun b = run_toy(data_, run("t"), cfg, resume);
  EXPECT_EQ(b.outcome.resumed_from, 20);
  EXPECT_TRUE(contains(b.messages, "step_00000025.safetensors")) << "no warning naming the truncated file";
  EXPECT_TRUE(same_bits(whole.values, b.values));
  // The rewritten step 25 and the final step 40 are complete; `last` points at 40.
  EXPECT_EQ(resolve_checkpoint(run("t")).filename(), "step_00000040.safetensors");
}

TEST_F(Driver, TrainablePrefixesFreezeTheRestForThePhaseOnly) {
  config::RunConfig cfg = toy_config();
  cfg.train.pretrain.trainable = "head";
  cfg.train.pretrain.iterations = 5;
  ToyModel model;
  const std::vector<real> before = model.values();
  run_toy(data_, run("f"), cfg, {}, &model);
  const Param& body = model.params().get("body.bias");
  for (real v : body.values()) EXPECT_EQ(v, 0.0f);
  EXPECT_FALSE(body.frozen());  // restored after the phase
  EXPECT_FALSE(same_bits(before, model.values()));
  cfg.train.pretrain.trainable = "haed";
  try {
    run_toy(data_, run("g"), cfg);
    FAIL() << "a trainable prefix matching nothing was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("haed"), std::string::npos) << e.what();
  }
}

TEST_F(Driver, LrGroupsGiveAPrefixItsOwnRate) {
  // Adam's first step moves every parameter with a non-zero gradient by its rate exactly
  // (m / sqrt(v) = g / |g| after bias correction), so one step shows each parameter's rate.
  config::RunConfig cfg = toy_config();
  cfg.train.pretrain.iterations = 1;
  cfg.train.pretrain.lr_groups = {{"head", 0.2}};
  ToyModel model;
  std::vector<std::vector<real>> before;
  for (const Param& p : model.params()) before.emplace_back(p.values().begin(), p.values().end());
  run_toy(data_, run("lr"), cfg, {}, &model);
  size_t i = 0;
  for (const Param& p : model.params()) {
    const double rate = p.name().rfind("head.", 0) == 0 ? 0.2 : 0.05;
    double largest = 0;
    for (size_t k = 0; k < before[i].size(); ++k)
      largest = std::max(largest, double(std::abs(p.values()[k] - before[i][k])));
    EXPECT_NEAR(largest, rate, 1e-5) << p.name();
    ++i;
  }
  const std::vector<LogRecord> log = read_log(run("lr") / "log.jsonl");  // the rates are logged
  ASSERT_FALSE(log.empty());
  EXPECT_DOUBLE_EQ(log.back().lr, 0.05);
  ASSERT_EQ(log.back().lr_groups.size(), 1u);
  EXPECT_EQ(log.back().lr_groups[0].first, "head");
  EXPECT_DOUBLE_EQ(log.back().lr_groups[0].second, 0.2);
  cfg.train.pretrain.lr_groups = {{"haed", 0.2}};
  try {
    run_toy(data_, run("lr2"), cfg);
    FAIL() << "an lr group matching no parameter was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("haed"), std::string::npos) << e.what();
  }
}

TEST_F(Driver, NonFiniteStepsAreSkippedAndThenStopTheRunNamingTheTerm) {
  config::RunConfig cfg = toy_config();
  ToyModel model;
  model.nan_from = 8;
  RunPhaseOptions opt;
  opt.max_nonfinite = 3;
  try {
    run_toy(data_, run("n"), cfg, opt, &model);
    FAIL() << "expected the run to stop";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("non-finite mse"), std::string::npos) << e.what();
  }
  const std::vector<LogRecord> log = read_log(run("n") / "log.jsonl");
  ASSERT_EQ(log.size(), 10u);  // 8 good steps, then 2 skipped ones logged before the third throws
  EXPECT_EQ(log[8].skipped, "mse");
  EXPECT_EQ(log[9].skipped, "mse");
}

TEST_F(Driver, PhasesContinueTheIterationCounterAndResumeSkipsFinishedPhases) {
  config::RunConfig cfg = toy_config();
  cfg.train.pretrain.iterations = 10;
  cfg.train.stage1 = cfg.train.pretrain;
  cfg.train.stage1.frames = 3;
  cfg.train.stage1.batch = 1;
  cfg.train.stage1.trainable = "head";
  RunPhaseOptions p0;
  p0.phase = "pretrain";
  ToyModel model;
  run_toy(data_, run("p"), cfg, p0, &model, &cfg.train.pretrain);
  const std::vector<real> after_pretrain = model.values();
  RunPhaseOptions p1;
  p1.phase = "stage1";
  p1.phase_begin = 10;
  p1.resume = true;  // picks up the pretrain checkpoint at 10: parameters only, a new optimizer
  const ToyRun s1 = run_toy(data_, run("p"), cfg, p1, nullptr, &cfg.train.stage1);
  EXPECT_EQ(s1.outcome.resumed_from, 10);
  EXPECT_EQ(s1.outcome.steps, 10);
  EXPECT_EQ(s1.outcome.iter, 20);
  EXPECT_TRUE(contains(s1.messages, "parameters only"));
  EXPECT_FALSE(same_bits(after_pretrain, s1.values));
  const std::vector<LogRecord> log = read_log(run("p") / "log.jsonl");
  ASSERT_EQ(log.size(), 20u);
  EXPECT_EQ(log[9].phase, "pretrain");
  EXPECT_EQ(log[10].phase, "stage1");
  EXPECT_EQ(log[19].iter, 20);
  EXPECT_EQ(Checkpoints::verify(resolve_checkpoint(run("p"))).phase, "stage1");
  // Resuming the whole run: pretrain is past, stage 1 is done; the final parameters are loaded.
  p0.resume = true;
  const ToyRun again0 = run_toy(data_, run("p"), cfg, p0, nullptr, &cfg.train.pretrain);
  EXPECT_EQ(again0.outcome.steps, 0);
  EXPECT_TRUE(again0.outcome.finished);
  const ToyRun again1 = run_toy(data_, run("p"), cfg, p1, nullptr, &cfg.train.stage1);
  EXPECT_EQ(again1.outcome.steps, 0);
  EXPECT_TRUE(same_bits(again1.values, s1.values));
}

TEST(StackClips, FramesAreSequenceMajor) {
  std::vector<data::Clip> clips(2);
  for (int b = 0; b < 2; ++b) {
    data::Clip& c = clips[size_t(b)];
    c.frames = 3, c.size = 2;
    c.rgb.assign(3 * 4 * 3, 0);
    c.mask.assign(3 * 4, 0);
    c.dt.assign(3 * 4 * 2, 0);
    c.valid.assign(3 * 4, 1);
    for (int t = 0; t < 3; ++t) c.mask[size_t(t) * 4] = float(10 * b + t);
  }
  FrameBatch fb = stack_clips(clips);
  EXPECT_EQ(fb.B, 2);
  EXPECT_EQ(fb.T, 3);
  EXPECT_EQ(fb.mask.shape(), (Shape{6, 2, 2}));
  for (int b = 0; b < 2; ++b)
    for (int t = 0; t < 3; ++t) EXPECT_EQ(fb.mask[(b * 3 + t) * 4], float(10 * b + t));
  EXPECT_EQ(fb.feat.numel(), 0);  // no clip has features
  clips[1].frames = 2;
  EXPECT_THROW(stack_clips(clips), Error);
}

}  // namespace
}  // namespace pony::train

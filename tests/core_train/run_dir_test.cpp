// run_dir_test.cpp: the run directory (config, log, resume rule), checkpoints (keep K, `last`,
// corrupt and truncated files), loss plots and image grids, each on its own.
#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "autodiff/error.h"
#include "core/config/run_config.h"
#include "core/train/checkpoints.h"
#include "core/train/image_grid.h"
#include "core/train/loss_plot.h"
#include "core/train/run_dir.h"
#include "nn/checkpoint.h"
#include "tests/core_data/dataset_builder.h"

namespace pony::train {
namespace {

namespace fs = std::filesystem;
using data::testing::TempDir;

std::string what_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(RunDir, CreateWritesConfigAndRefusesAnExistingRun) {
  TempDir tmp;
  const std::string cfg = config::to_json(config::preset_config("tiny"));
  RunDir r = RunDir::create(tmp.path() / "run", cfg);
  for (const char* d : {"checkpoints", "plots", "vis"}) EXPECT_TRUE(fs::is_directory(tmp.path() / "run" / d)) << d;
  std::ifstream in(r.config_path());
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), cfg);
  EXPECT_NE(what_of([&] { RunDir::create(tmp.path() / "run", cfg); }).find("already holds a run"), std::string::npos);
  EXPECT_NE(what_of([&] { RunDir::resume(tmp.path() / "nothing", cfg); }).find("not a run directory"), std::string::npos);
}

TEST(RunDir, ResumeAcceptsScheduleEditsAndRejectsChangesThatAlterTraining) {
  TempDir tmp;
  config::RunConfig c = config::preset_config("tiny");
  RunDir::create(tmp.path() / "run", config::to_json(c));
  config::RunConfig longer = c;
  longer.train.pretrain.iterations *= 2;
  longer.train.log_every = 7;
  longer.train.keep_checkpoints = 5;
  EXPECT_NO_THROW(RunDir::resume(tmp.path() / "run", config::to_json(longer)));
  config::RunConfig other = longer;
  other.loss.mask = 3;
  other.train.pretrain.lr = 1;
  const std::string msg = what_of([&] { RunDir::resume(tmp.path() / "run", config::to_json(other)); });
  EXPECT_NE(msg.find("2 field(s)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("loss.mask: 10.0 -> 3.0"), std::string::npos) << msg;
  EXPECT_NE(msg.find("train.pretrain.lr"), std::string::npos) << msg;
  EXPECT_TRUE(config_differences(config::to_json(c), config::to_json(longer)).empty());
}

// A run written before a field existed resumes when the new configuration keeps that field at its
// default, and is refused when it changes it.
TEST(RunDir, ResumeReadsAnOlderRunsMissingFieldsAsDefaults) {
  TempDir tmp;
  const config::RunConfig c = config::preset_config("tiny");
  nlohmann::json old = nlohmann::json::parse(config::to_json(c));
  ASSERT_TRUE(old["loss"].contains("eikonal"));
  old["loss"].erase("eikonal");
  const fs::path root = tmp.path() / "run";
  RunDir::create(root, old.dump());
  EXPECT_NO_THROW(RunDir::resume(root, config::to_json(c)));
  RunDir::create(tmp.path() / "run2", old.dump());
  config::RunConfig changed = c;
  changed.loss.eikonal = c.loss.eikonal + 1;
  const std::string msg = what_of([&] { RunDir::resume(tmp.path() / "run2", config::to_json(changed)); });
  EXPECT_NE(msg.find("loss.eikonal"), std::string::npos) << msg;
}

TEST(RunDir, LogRoundTripsSkipsTornLinesAndTruncatesOnResume) {
  TempDir tmp;
  RunDir r = RunDir::create(tmp.path() / "run", "{}");
  for (int i = 1; i <= 5; ++i) {
    LogRecord rec;
    rec.iter = i;
    rec.phase = "stage1";
    rec.losses = {{"total", 1.0 / i}, {"mask", 0.5 / i}};
    rec.lr = 1e-4;
    if (i == 2) rec.lr_groups = {{"articulation", 1e-3}, {"encoder.stem", 2e-4}};
    rec.sec_per_iter = 0.25;
    r.append_log(rec);
  }
  { std::ofstream(r.log_path(), std::ios::app) << "{\"iter\": 6, \"pha"; }  // a kill mid-line
  std::vector<LogRecord> log = r.read_log();
  ASSERT_EQ(log.size(), 5u);
  EXPECT_EQ(log[2].iter, 3);
  EXPECT_EQ(log[2].phase, "stage1");
  ASSERT_EQ(log[2].losses.size(), 2u);
  EXPECT_EQ(log[2].losses[1].first, "mask");
  EXPECT_DOUBLE_EQ(log[2].losses[1].second, 0.5 / 3);
  EXPECT_DOUBLE_EQ(log[2].lr, 1e-4);
  EXPECT_TRUE(log[2].lr_groups.empty());
  ASSERT_EQ(log[1].lr_groups.size(), 2u);
  EXPECT_EQ(log[1].lr_groups[1].first, "encoder.stem");
  EXPECT_DOUBLE_EQ(log[1].lr_groups[1].second, 2e-4);
  r.truncate_log(3);
  log = r.read_log();
  ASSERT_EQ(log.size(), 3u);
  EXPECT_EQ(log.back().iter, 3);
}

struct TinyModel {
  ParamStore store;
  std::unique_ptr<Adam> adam;
  TinyModel() {
    Rng rng(1);
    store.add("a.w", Shape{4, 3}, init::normal(rng, 1));
    store.add("b.w", Shape{5}, init::normal(rng, 1));
    store.finalize();
    adam = std::make_unique<Adam>(store);
  }
  void train_step() {
    for (Param& p : store)
      for (size_t i = 0; i < p.grads().size(); ++i) p.grads()[i] = p.values()[i];
    adam->step();
  }
};

TEST(Checkpoints, KeepTheNewestKAndPointLastAtTheNewest) {
  TempDir tmp;
  TinyModel m;
  Rng rng(5);
  std::vector<std::string> warnings;
  Checkpoints c(tmp.path() / "ck", 2, [&](const std::string& w) { warnings.push_back(w); });
  for (int it = 1; it <= 4; ++it) {
    m.train_step();
    rng.next_u64();
    const CheckpointInfo info = c.save(m.store, m.adam.get(), it * 10, rng, "pretrain", 0, "{}");
    EXPECT_EQ(info.iter, it * 10);
  }
  const std::vector<CheckpointInfo> all = c.list();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].iter, 40);
  EXPECT_EQ(all[1].iter, 30);
  EXPECT_EQ(all[0].phase, "pretrain");
  EXPECT_EQ(all[0].rng_state[0], rng.state()[0]);
  EXPECT_FALSE(fs::exists(tmp.path() / "ck" / "step_00000010.safetensors"));
  EXPECT_FALSE(fs::exists(tmp.path() / "ck" / "step_00000020.json"));
  EXPECT_EQ(resolve_checkpoint(tmp.path() / "ck").filename(), "step_00000040.safetensors");
  EXPECT_TRUE(warnings.empty());

  // The Adam state and the RNG round-trip through the checkpoint (nn/checkpoint.h).
  TinyModel fresh;
  Adam& adam = *fresh.adam;
  Rng r2(0);
  load_checkpoint(all[0].file.string(), fresh.store, &adam, &r2);
  EXPECT_EQ(adam.step_count("a.w"), 4);
  for (size_t i = 0; i < 12; ++i) EXPECT_EQ(adam.exp_avg("a.w")[i], m.adam->exp_avg("a.w")[i]);
  EXPECT_EQ(r2.next_u64(), rng.next_u64());
}

TEST(Checkpoints, CorruptTruncatedOrUnvouchedFilesAreNamedAndNeverLatest) {
  TempDir tmp;
  TinyModel m;
  Rng rng(5);
  std::vector<std::string> warnings;
  Checkpoints c(tmp.path() / "ck", 0, [&](const std::string& w) { warnings.push_back(w); });
  for (int it = 1; it <= 4; ++it) c.save(m.store, m.adam.get(), it, rng, "stage1", 0, "{}");
  const fs::path dir = tmp.path() / "ck";
  // 4: one byte flipped; 3: truncated; 2: sidecar missing (killed between the two writes).
  {
    std::fstream f(dir / "step_00000004.safetensors", std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-3, std::ios::end);
    f.put('\x7f');
  }
  fs::resize_file(dir / "step_00000003.safetensors", 100);
  fs::remove(dir / "step_00000002.json");
  const auto latest = c.latest();
  ASSERT_TRUE(latest.has_value());
  EXPECT_EQ(latest->iter, 1);
  ASSERT_EQ(warnings.size(), 3u);
  EXPECT_NE(warnings[0].find("step_00000004.safetensors: corrupt checkpoint"), std::string::npos) << warnings[0];
  EXPECT_NE(warnings[1].find("step_00000003.safetensors: truncated"), std::string::npos) << warnings[1];
  EXPECT_NE(warnings[2].find("step_00000002.safetensors: incomplete"), std::string::npos) << warnings[2];
  EXPECT_NE(what_of([&] { Checkpoints::verify(dir / "step_00000003.safetensors"); }).find("step_00000003"),
            std::string::npos);
  // `last` still names step 4 (it was complete when written); resolving it reports the damage.
  EXPECT_NE(what_of([&] { resolve_checkpoint(dir / "last"); }).find("step_00000004.safetensors: corrupt"),
            std::string::npos);
  // A torn sidecar is named too.
  { std::ofstream(dir / "step_00000001.json") << "{\"iter\": 1, \"fi"; }
  EXPECT_NE(what_of([&] { Checkpoints::verify(dir / "step_00000001.safetensors"); }).find("step_00000001.json"),
            std::string::npos);
  EXPECT_FALSE(c.latest().has_value());
  EXPECT_NE(what_of([&] { resolve_checkpoint(tmp.path() / "nowhere"); }).find("not a checkpoint"), std::string::npos);
}

TEST(LossPlot, OnePanelPerTermWithTheAverageDrawn) {
  TempDir tmp;
  std::vector<LogRecord> log;
  for (int i = 1; i <= 50; ++i) {
    LogRecord r;
    r.iter = i * 10;
    r.losses = {{"total", 10.0 / i}, {"mask", 1.0 / (i * i)}, {"logit", i % 2 ? 0.0 : 0.5}, {"rgb", 0.1}};
    log.push_back(r);
  }
  const fs::path png = tmp.path() / "plots" / "losses.png";
  fs::create_directories(png.parent_path());
  write_loss_plot(log, png);
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  const PlotOptions o;
  EXPECT_EQ(img.cols, 3 * o.panel_width);
  EXPECT_EQ(img.rows, 2 * o.panel_height);  // 4 panels in rows of 3
  // The moving average is drawn in blue (BGR on disk) inside the first panel.
  int blue = 0;
  for (int y = 0; y < o.panel_height; ++y)
    for (int x = 0; x < o.panel_width; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      blue += p[0] > 150 && p[2] < 80;
    }
  EXPECT_GT(blue, 50);
  EXPECT_FALSE(plot_losses({}).empty());
}

TEST(ImageGrid, TilesCentreImagesUnderCaptions) {
  cv::Mat a(8, 8, CV_8UC3, cv::Scalar(255, 0, 0)), b(8, 8, CV_8UC3, cv::Scalar(0, 255, 0));
  cv::Mat g(4, 4, CV_8UC1, cv::Scalar(100));
  const cv::Mat grid = tile_images({{a, "a"}, {b, "b"}, {g, "grey"}}, 2, 16);
  EXPECT_EQ(grid.cols, 2 * 64);  // cells are at least 64 wide for the captions
  EXPECT_EQ(grid.rows, 2 * (8 + 16));
  EXPECT_EQ(grid.at<cv::Vec3b>(16 + 4, 28 + 4), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(grid.at<cv::Vec3b>(16 + 4, 64 + 28 + 4), cv::Vec3b(0, 255, 0));
  EXPECT_EQ(grid.at<cv::Vec3b>(24 + 16 + 2 + 1, 30 + 1), cv::Vec3b(100, 100, 100));
  EXPECT_THROW(tile_images({{cv::Mat(), "empty"}}, 2), Error);
  const float px[4] = {0, 0.5f, 1, 2};
  const cv::Mat m = grey_to_image(px, 2, 2);
  EXPECT_EQ(m.at<uint8_t>(0, 1), 128);
  EXPECT_EQ(m.at<uint8_t>(1, 1), 255);
}

}  // namespace
}  // namespace pony::train

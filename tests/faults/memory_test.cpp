// memory_test.cpp: a 1,000-step `tiny` pretrain run in process (the phase driver and the
// assembled model, as `pony train` runs them, on 16x16 frames so that it takes seconds) holds its
// resident set flat: VmRSS at step 1,000 is within 5% of VmRSS at step 100 (after warm-up: the
// thread pool, the loader's prefetch, allocator arenas and the tape's buffers are all in use by
// then). A leak of even 1 KB per step would show as ~0.9 MB here.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/synth/synth.h"
#include "core/train/phase_driver.h"
#include "core/train/ponymation_step.h"
#include "core/train/run_dir.h"
#include "tests/faults/faults_common.h"

namespace pony::faults {
namespace {

long rss_bytes() {
  long pages_total = 0, pages_resident = 0;
  FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return -1;
  const int n = std::fscanf(f, "%ld %ld", &pages_total, &pages_resident);
  std::fclose(f);
  return n == 2 ? pages_resident * ::sysconf(_SC_PAGESIZE) : -1;
}

// The model as the driver sees it, sampling the resident set before every step.
class Probe : public train::StepModel {
 public:
  Probe(train::PonymationModel& m, std::vector<long>& rss) : m_(m), rss_(rss) {}
  ParamStore& params() override { return m_.params(); }
  train::StepResult step(Tape& tape, const FrameBatch& batch, int64_t iter) override {
    rss_.push_back(rss_bytes());
    m_.set_context(context());
    return m_.step(tape, batch, iter);
  }

 private:
  train::PonymationModel& m_;
  std::vector<long>& rss_;
};

TEST(Memory, AThousandStepTinyRunHoldsItsResidentSetFlatAfterWarmUp) {
  Scratch tmp("memory");
  data::run_synth(data::synth_options_from_strings({{"sequences", "2"},
                                                    {"test-sequences", "0"},
                                                    {"frames", "6"},
                                                    {"size", "16"},
                                                    {"seed", "5"},
                                                    {"out", (tmp.path / "data").string()},
                                                    {"quiet", "1"}}));
  config::RunConfig cfg = config::preset_config("tiny");
  cfg.render.image_size = 16;
  cfg.train.pretrain.iterations = 1000;
  cfg.train.pretrain.batch = 1;
  cfg.train.stage1.iterations = 0;
  cfg.train.log_every = 10;
  cfg.train.vis_every = 250;
  cfg.train.checkpoint_every = 250;
  data::ScanOptions so;
  so.features_optional = cfg.loss.feature == 0;
  const data::DatasetIndex index = data::scan_dataset(tmp.path / "data", "train", so);
  train::RunDir run = train::RunDir::create(tmp.path / "run", config::to_json(cfg));
  train::PonymationModel model(cfg, /*dino_tokens=*/false);
  std::vector<long> rss;
  rss.reserve(1100);
  Probe probe(model, rss);
  train::TrainState state;
  state.rng = Rng(cfg.train.seed);
  data::ClipLoader loader(index, train::phase_loader_options(cfg.train.pretrain, cfg.train, cfg.render.image_size));
  train::RunPhaseOptions ro;
  ro.phase = "pretrain";
  ro.progress = data::Progress::Mode::kQuiet;
  ro.handle_sigint = false;
  const auto t0 = std::chrono::steady_clock::now();
  const train::PhaseOutcome o = train::run_phase(probe, loader, cfg.train.pretrain, cfg.train, run, state, ro);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  rss.push_back(rss_bytes());  // after step 1,000 and its checkpoint
  ASSERT_EQ(o.steps, 1000);
  ASSERT_EQ(rss.size(), 1001u);
  ASSERT_GT(rss[100], 0);
  const double growth = double(rss[1000] - rss[100]) / double(rss[100]);
  long peak = 0;
  for (size_t i = 100; i < rss.size(); ++i) peak = std::max(peak, rss[i]);
  std::printf("VmRSS: step 1 %.1f MB, step 100 %.1f MB, step 500 %.1f MB, step 1000 %.1f MB (%+.2f%%), peak after "
              "warm-up %.1f MB; %.1f ms per step\n",
              rss[0] / 1e6, rss[100] / 1e6, rss[500] / 1e6, rss[1000] / 1e6, 100 * growth, peak / 1e6,
              1e3 * seconds / 1000);
  RecordProperty("rss_growth_percent", std::to_string(100 * growth));
  RecordProperty("ms_per_step", std::to_string(1e3 * seconds / 1000));
  EXPECT_LT(growth, 0.05) << "resident set grew from " << rss[100] << " to " << rss[1000] << " bytes";
}

}  // namespace
}  // namespace pony::faults

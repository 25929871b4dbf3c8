// toy_model.h: what the trainer tests train: a linear map from each frame's mean colour to the
// mean of its masked colour, on a tiny dataset of 2 sequences x 4 frames at 8 px written with
// core/data's format helpers (tests/core_data/dataset_builder.h). Small enough that a few dozen
// steps take milliseconds, real enough that its loss falls and every driver path runs.
#pragma once
#include <csignal>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "autodiff/ops.h"
#include "core/config/run_config.h"
#include "core/data/dataset_scan.h"
#include "core/train/image_grid.h"
#include "core/train/phase_driver.h"
#include "tests/core_data/dataset_builder.h"

namespace pony::train::testing {

namespace fs = std::filesystem;

inline fs::path write_toy_dataset(const fs::path& root) {
  data::testing::FrameSpec spec;
  spec.size = 8;
  spec.feat_size = 8;
  data::testing::write_sequence(root / "train" / "seq_a", 4, spec, 1);
  data::testing::write_sequence(root / "train" / "seq_b", 4, spec, 11);
  return root;
}

class ToyModel : public StepModel {
 public:
  int64_t nan_from = -1;     // >= 0: the loss is NaN from this iteration on
  int64_t sigint_at = -1;    // >= 0: raise(SIGINT) during this iteration's step
  int64_t steps_seen = 0;

  ToyModel() {
    Rng rng(7);
    store_.add("head.w", Shape{3, 3}, init::normal(rng, 0.1f));
    store_.add("head.b", Shape{3});
    store_.add("body.bias", Shape{3});
    store_.finalize();
  }
  ParamStore& params() override { return store_; }

  StepResult step(Tape& tape, const FrameBatch& b, int64_t iter) override {
    ++steps_seen;
    if (iter == sigint_at) std::raise(SIGINT);
    const int64_t N = b.frames(), P = int64_t(b.H) * b.W;
    Tensor x(Shape{N, 3}), y(Shape{N, 3});
    for (int64_t n = 0; n < N; ++n)
      for (int64_t p = 0; p < P; ++p)
        for (int c = 0; c < 3; ++c) {
          x[n * 3 + c] += b.rgb[(n * P + p) * 3 + c] / float(P);
          y[n * 3 + c] += b.rgb[(n * P + p) * 3 + c] * b.mask[n * P + p] / float(P);
        }
    Var pred = add(add(matmul(tape.constant(x), store_.bind(tape, "head.w")), store_.bind(tape, "head.b")),
                   store_.bind(tape, "body.bias"));
    Var loss = mse_loss(pred, tape.constant(y));
    if (nan_from >= 0 && iter >= nan_from) loss = mul(loss, std::numeric_limits<real>::quiet_NaN());
    StepResult r;
    r.total = loss;
    r.terms = {{"mse", double(loss.item())}, {"pred_mean", double(mean(pred).item())}};
    if (context().want_vis) {
      r.vis.push_back({rgb_to_image(b.rgb.data(), b.H, b.W), "input"});
      r.vis.push_back({grey_to_image(b.mask.data(), b.H, b.W), "mask"});
    }
    return r;
  }

  std::vector<real> values() const {
    std::vector<real> v;
    for (const Param& p : store_)
      for (real x : p.values()) v.push_back(x);
    return v;
  }

 private:
  ParamStore store_;
};

// The tiny preset with a toy phase: 40 steps of 2 clips x 2 frames.
inline config::RunConfig toy_config() {
  config::RunConfig c = config::preset_config("tiny");
  c.train.seed = 3;
  c.train.log_every = 1;
  c.train.vis_every = 10;
  c.train.checkpoint_every = 10;
  c.train.keep_checkpoints = 2;
  c.train.pretrain.iterations = 40;
  c.train.pretrain.batch = 2;
  c.train.pretrain.frames = 2;
  c.train.pretrain.lr = 0.05;
  c.train.pretrain.trainable = "all";
  return c;
}

struct ToyRun {
  PhaseOutcome outcome;
  std::vector<real> values;
  std::vector<std::string> messages;
};

// One call of run_phase on a fresh model and loader (as a new process would make them).
inline ToyRun run_toy(const fs::path& data_root, const fs::path& run_root, const config::RunConfig& cfg,
                      RunPhaseOptions opt = {}, ToyModel* model_in = nullptr,
                      const config::PhaseConfig* phase_in = nullptr) {
  const config::PhaseConfig& phase = phase_in ? *phase_in : cfg.train.pretrain;
  ToyModel local;
  ToyModel& model = model_in ? *model_in : local;
  data::ScanOptions so;
  so.on_warning = [](const std::string&) {};
  const data::DatasetIndex index = data::scan_dataset(data_root, "train", so);
  data::ClipLoader loader(index, phase_loader_options(phase, cfg.train, 0));
  RunDir run = RunDir::open(run_root, config::to_json(cfg));
  TrainState state;
  state.rng.seed_with(cfg.train.seed);
  ToyRun out;
  opt.progress = data::Progress::Mode::kQuiet;
  opt.on_message = [&](const std::string& m) { out.messages.push_back(m); };
  out.outcome = run_phase(model, loader, phase, cfg.train, run, state, opt);
  out.values = model.values();
  return out;
}

inline bool contains(const std::vector<std::string>& v, const std::string& s) {
  for (const auto& x : v)
    if (x.find(s) != std::string::npos) return true;
  return false;
}

}  // namespace pony::train::testing

// phase_driver.cpp: see phase_driver.h.
#include "core/train/phase_driver.h"

#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "autodiff/error.h"
#include "core/train/checkpoints.h"
#include "core/train/loss_plot.h"
#include "core/train/stack_clips.h"
#include "nn/checkpoint.h"

namespace pony::train {

namespace {

volatile std::sig_atomic_t g_stop = 0;

extern "C" void on_sigint(int) { g_stop = 1; }

// Installs the SIGINT handler for a scope and puts the previous one back.
class SigintScope {
 public:
  explicit SigintScope(bool on) : on_(on) {
    if (!on_) return;
    struct sigaction sa {};
    sa.sa_handler = on_sigint;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: a blocking read returns and the loop sees the flag
    sigaction(SIGINT, &sa, &previous_);
  }
  ~SigintScope() {
    if (on_) sigaction(SIGINT, &previous_, nullptr);
  }
  SigintScope(const SigintScope&) = delete;
  SigintScope& operator=(const SigintScope&) = delete;

 private:
  bool on_;
  struct sigaction previous_ {};
};

// Freezes everything outside `trainable` for a scope and restores the previous flags.
class TrainableScope {
 public:
  TrainableScope(ParamStore& store, const std::string& trainable) : store_(store) {
    for (Param& p : store_) was_frozen_.push_back(p.frozen());
    if (trainable.empty() || trainable == "all") return;
    store_.freeze("");
    std::stringstream ss(trainable);
    std::string prefix;
    int selected = 0;
    while (std::getline(ss, prefix, ',')) {
      if (prefix.empty()) continue;
      PONY_CHECK(!store_.under(prefix).empty(), "trainable: prefix '", prefix, "' (from \"", trainable,
                 "\") matches no parameter");
      selected += store_.unfreeze(prefix);
    }
    PONY_CHECK(selected > 0, "trainable: \"", trainable, "\" selects no parameter");
  }
  ~TrainableScope() {
    size_t i = 0;
    for (Param& p : store_) {
      if (was_frozen_[i] != p.frozen()) {
        if (was_frozen_[i]) store_.freeze(p.name());
        else store_.unfreeze(p.name());
      }
      ++i;
    }
  }
  TrainableScope(const TrainableScope&) = delete;
  TrainableScope& operator=(const TrainableScope&) = delete;

 private:
  ParamStore& store_;
  std::vector<bool> was_frozen_;
};

std::string vis_name(const std::string& phase, int64_t iter) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%08lld.png", phase.c_str(), static_cast<long long>(iter));
  return buf;
}

}  // namespace

StepModel::~StepModel() = default;

void request_stop() { g_stop = 1; }
void clear_stop_request() { g_stop = 0; }
bool stop_requested() { return g_stop != 0; }

data::LoaderOptions phase_loader_options(const config::PhaseConfig& phase, const config::TrainConfig& train,
                                         int image_size) {
  data::LoaderOptions o;
  o.frames = phase.frames;
  o.image_size = image_size;
  o.stride = 1;
  o.shuffle = true;
  o.seed = train.seed;
  o.flip = phase.flip;
  return o;
}

PhaseOutcome run_phase(StepModel& model, data::ClipLoader& loader, const config::PhaseConfig& phase,
                       const config::TrainConfig& train, RunDir& run, TrainState& state, const RunPhaseOptions& opt) {
  auto say = opt.on_message ? opt.on_message : [](const std::string& m) { std::cerr << m << "\n"; };
  PONY_CHECK(phase.iterations >= 0 && phase.batch > 0, "run_phase ", opt.phase, ": iterations ", phase.iterations,
             " and batch ", phase.batch, " must be >= 0 and > 0");
  ParamStore& store = model.params();
  PONY_CHECK(store.finalized(), "run_phase ", opt.phase, ": the model's ParamStore is not finalized");
  const int64_t begin = opt.phase_begin, end = opt.phase_begin + phase.iterations;

  SigintScope sigint(opt.handle_sigint);
  TrainableScope trainable(store, phase.trainable);
  AdamOptions ao;
  ao.lr = phase.lr;
  Adam adam(store, ao, opt.groups);
  Checkpoints ckpts(run.checkpoints(), train.keep_checkpoints, [&](const std::string& m) { say("warning: " + m); });

  PhaseOutcome out;
  if (opt.resume) {
    if (auto c = ckpts.latest()) {
      out.resumed_from = c->iter;
      if (c->iter >= end) {
        load_checkpoint(c->file.string(), store, nullptr, &state.rng);
        state.iter = c->iter;
        out.iter = state.iter;
        out.finished = true;
        say("resume: " + c->file.filename().string() + " is past phase " + opt.phase + " (ends at " +
            std::to_string(end) + "); nothing to do");
        return out;
      }
      const bool inside = c->phase == opt.phase && c->iter >= begin;
      load_checkpoint(c->file.string(), store, inside ? &adam : nullptr, &state.rng);
      state.iter = c->iter;
      say("resume: " + opt.phase + " from " + c->file.filename().string() + " (iteration " + std::to_string(c->iter) +
          (inside ? ")" : ", parameters only)"));
      run.truncate_log(c->iter);
    }
  }
  PONY_CHECK(state.iter >= begin, "run_phase ", opt.phase, ": the run is at iteration ", state.iter,
             ", before the phase begins (", begin, ")");
  if (state.iter >= end) {
    out.iter = state.iter;
    out.finished = true;
    return out;
  }
  // The loader hands out clips in a fixed order from its seed; a resumed phase skips what the
  // steps before the checkpoint consumed.
  for (int64_t k = 0; k < (state.iter - begin) * phase.batch; ++k) loader.next();

  data::Progress progress("train " + opt.phase, end - state.iter, "it", opt.progress);
  Tape tape;
  int64_t last_ckpt = -1, nonfinite_run = 0;
  double window_seconds = 0;
  int64_t window_steps = 0;
  auto checkpoint = [&] {
    ckpts.save(store, &adam, state.iter, state.rng, opt.phase, begin, run.config_json());
    last_ckpt = state.iter;
    write_loss_plot(run.read_log(), run.plots() / "losses.png");
  };

  while (state.iter < end) {
    if (stop_requested()) {
      out.interrupted = true;
      break;
    }
    if (opt.max_steps >= 0 && out.steps >= opt.max_steps) break;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<data::Clip> clips;
    clips.reserve(size_t(phase.batch));
    for (int b = 0; b < phase.batch; ++b) clips.push_back(loader.next());
    const FrameBatch batch = stack_clips(clips);
    clips.clear();

    const int64_t next = state.iter + 1;
    StepContext ctx;
    ctx.phase = opt.phase;
    ctx.phase_begin = begin;
    ctx.phase_end = end;
    ctx.want_vis = train.vis_every > 0 && next % train.vis_every == 0;
    ctx.rng = &state.rng;
    model.set_context(ctx);

    tape.clear();
    store.zero_grad();
    StepResult r = model.step(tape, batch, state.iter);
    PONY_CHECK(r.total.valid() && r.total.numel() == 1, "run_phase ", opt.phase, ": the model's step returned no scalar loss");
    const double loss = double(r.total.item());
    std::string bad;
    if (!std::isfinite(loss)) {
      bad = "total";
      for (const auto& [name, v] : r.terms)
        if (!std::isfinite(v)) {
          bad = name;
          break;
        }
    } else {
      tape.backward(r.total);
      if (!std::isfinite(grad_norm(store))) bad = "gradient";
    }
    LogRecord rec;
    rec.phase = opt.phase;
    rec.lr = phase.lr;
    rec.losses.emplace_back("total", loss);
    for (const auto& t : r.terms) rec.losses.push_back(t);
    if (bad.empty()) {
      nonfinite_run = 0;
      if (opt.clip_grad_norm > 0) clip_grad_norm(store, opt.clip_grad_norm);
      adam.step();
      out.last_loss = loss;
    } else {
      ++out.skipped;
      rec.skipped = bad;
      say("warning: " + opt.phase + " iteration " + std::to_string(next) + ": non-finite " + bad + ", step skipped");
      PONY_CHECK(++nonfinite_run < opt.max_nonfinite, "run_phase ", opt.phase, ": ", nonfinite_run,
                 " steps in a row with a non-finite ", bad, " (last at iteration ", next, ")");
    }
    tape.clear();
    state.iter = next;
    ++out.steps;
    window_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++window_steps;

    rec.iter = state.iter;
    if (!rec.skipped.empty() || (train.log_every > 0 && state.iter % train.log_every == 0)) {
      rec.sec_per_iter = window_seconds / double(window_steps);
      window_seconds = 0, window_steps = 0;
      run.append_log(rec);
    }
    if (ctx.want_vis && !r.vis.empty()) write_image_grid(r.vis, opt.vis_columns, run.vis() / vis_name(opt.phase, state.iter));
    if (train.checkpoint_every > 0 && state.iter % train.checkpoint_every == 0) checkpoint();
    progress.tick();
  }
  progress.finish();
  if (out.steps > 0 && last_ckpt != state.iter) checkpoint();
  if (out.interrupted) say(opt.phase + ": interrupted at iteration " + std::to_string(state.iter) + ", checkpoint written");
  out.iter = state.iter;
  out.finished = state.iter >= end;
  return out;
}

}  // namespace pony::train

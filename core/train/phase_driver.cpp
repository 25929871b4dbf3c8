// phase_driver.cpp: see phase_driver.h.
#include "core/train/phase_driver.h"

#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <span>
#include <sstream>
#include <type_traits>

#include "autodiff/error.h"
#include "core/train/checkpoints.h"
#include "core/train/communicator.h"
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

// splitmix64: the per-micro-batch generators of deterministic data parallelism.
uint64_t mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

Rng derived_rng(uint64_t seed, int64_t iter, int64_t index) {
  return Rng(mix64(mix64(mix64(seed) ^ uint64_t(iter)) ^ uint64_t(index)));
}

// This rank's share of the next global batch of ranks * phase.batch clips (rank r takes clips
// [r*B, (r+1)*B)), stacked into one FrameBatch, or into B one-clip batches when `micro`. Every
// rank walks the whole global batch in its loader so that all ranks keep the single-process
// clip order; the other ranks' clips are skipped without being loaded.
std::vector<FrameBatch> rank_batches(data::ClipLoader& loader, bool reads, const config::PhaseConfig& phase,
                                     int ranks, int rank, bool micro) {
  std::vector<data::Clip> clips;
  if (reads) {
    clips.reserve(size_t(phase.batch));
    loader.skip(uint64_t(rank) * uint64_t(phase.batch));
    for (int64_t k = 0; k < phase.batch; ++k) clips.push_back(loader.next());
    loader.skip(uint64_t(ranks - 1 - rank) * uint64_t(phase.batch));
  }
  const int parts = micro ? phase.batch : 1, per = micro ? 1 : phase.batch;
  std::vector<FrameBatch> out;
  for (int i = 0; i < parts; ++i) {
    if (!reads) {
      FrameBatch b;
      b.B = per;
      b.T = phase.frames;
      out.push_back(std::move(b));
      continue;
    }
    std::vector<data::Clip> part(std::make_move_iterator(clips.begin() + i * per),
                                 std::make_move_iterator(clips.begin() + (i + 1) * per));
    out.push_back(stack_clips(part));
  }
  return out;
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
  return run_phase(model, loader, phase, train, &run, run.checkpoints(), state, opt);
}

PhaseOutcome run_phase(StepModel& model, data::ClipLoader& loader, const config::PhaseConfig& phase,
                       const config::TrainConfig& train, RunDir* run, const std::filesystem::path& checkpoints_dir,
                       TrainState& state, const RunPhaseOptions& opt) {
  std::unique_ptr<Communicator> one_process;
  if (!opt.comm) one_process = local_communicator();
  Communicator& comm = opt.comm ? *opt.comm : *one_process;
  const int ranks = comm.size(), rank = comm.rank();
  PONY_CHECK((run != nullptr) == (rank == 0), "run_phase ", opt.phase, ": rank ", rank,
             (run ? " was given the run directory (only rank 0 writes it)" : " needs the run directory"));
  // Only rank 0 speaks: the others would repeat its warnings.
  std::function<void(const std::string&)> say = [](const std::string&) {};
  if (rank == 0) say = opt.on_message ? opt.on_message : [](const std::string& m) { std::cerr << m << "\n"; };
  PONY_CHECK(phase.iterations >= 0 && phase.batch > 0, "run_phase ", opt.phase, ": iterations ", phase.iterations,
             " and batch ", phase.batch, " must be >= 0 and > 0");
  ParamStore& store = model.params();
  PONY_CHECK(store.finalized(), "run_phase ", opt.phase, ": the model's ParamStore is not finalized");
  const int64_t begin = opt.phase_begin, end = opt.phase_begin + phase.iterations;

  SigintScope sigint(opt.handle_sigint);
  TrainableScope trainable(store, phase.trainable);
  AdamOptions ao;
  ao.lr = phase.lr;
  std::vector<ParamGroup> groups = opt.groups;
  for (const auto& [prefix, lr] : phase.lr_groups) groups.push_back({prefix, lr, std::nullopt});
  Adam adam(store, ao, groups);
  Checkpoints ckpts(checkpoints_dir, train.keep_checkpoints, [&](const std::string& m) { say("warning: " + m); });
  const int64_t global_batch = int64_t(ranks) * phase.batch;

  // A phase may add parameters of its own (stage 2's "vae"): an earlier phase's checkpoint lacks them.
  std::vector<std::string> new_prefixes;
  if (!phase.trainable.empty() && phase.trainable != "all") {
    std::stringstream ss(phase.trainable);
    for (std::string prefix; std::getline(ss, prefix, ',');)
      if (!prefix.empty()) new_prefixes.push_back(prefix);
  }

  PhaseOutcome out;
  if (opt.resume) {
    // Every rank reads the checkpoint itself; rank 0 finished writing it before this barrier.
    comm.barrier();
    auto c = ckpts.latest();
    if (ranks > 1) {
      double root_iter = c ? double(c->iter) : -1.0;
      comm.broadcast(std::span<double>(&root_iter, 1), 0);
      const double mine = c ? double(c->iter) : -1.0;
      PONY_CHECK(comm.any(mine != root_iter) == false, "run_phase ", opt.phase, ": rank ", rank,
                 " finds the checkpoint of iteration ", mine, " in ", checkpoints_dir.string(), " but rank 0 finds ",
                 root_iter, " (-1: none); every rank must see the run directory on a shared filesystem");
    }
    if (c) {
      out.resumed_from = c->iter;
      if (c->iter >= end) {
        load_checkpoint(c->file.string(), store, nullptr, &state.rng, new_prefixes);
        state.iter = c->iter;
        out.iter = state.iter;
        out.finished = true;
        say("resume: " + c->file.filename().string() + " is past phase " + opt.phase + " (ends at " +
            std::to_string(end) + "); nothing to do");
        return out;
      }
      const bool inside = c->phase == opt.phase && c->iter >= begin;
      load_checkpoint(c->file.string(), store, inside ? &adam : nullptr, &state.rng,
                      inside ? std::vector<std::string>{} : new_prefixes);
      state.iter = c->iter;
      say("resume: " + opt.phase + " from " + c->file.filename().string() + " (iteration " + std::to_string(c->iter) +
          (inside ? ")" : ", parameters only)"));
      if (run) run->truncate_log(c->iter);
    } else if (run) {
      // No complete checkpoint (a kill during the first one): the steps logged after this point
      // will run again, so their lines go, as after a resume from a checkpoint.
      run->truncate_log(state.iter);
    }
  }
  PONY_CHECK(state.iter >= begin, "run_phase ", opt.phase, ": the run is at iteration ", state.iter,
             ", before the phase begins (", begin, ")");
  if (state.iter >= end) {
    out.iter = state.iter;
    out.finished = true;
    return out;
  }
  StepContext prep;
  prep.phase = opt.phase;
  prep.phase_begin = begin;
  prep.phase_end = end;
  prep.rng = &state.rng;
  model.set_context(prep);
  model.prepare_phase();
  const bool reads = model.reads_batches();
  // The loader hands out clips in a fixed order from its seed; a resumed phase skips what the
  // steps before the checkpoint consumed.
  if (reads)
    loader.skip(uint64_t(state.iter - begin) * uint64_t(global_batch));

  data::Progress progress("train " + opt.phase, end - state.iter, "it",
                          rank == 0 ? opt.progress : data::Progress::Mode::kQuiet);
  Tape tape;
  int64_t last_ckpt = -1, nonfinite_run = 0;
  double window_seconds = 0;
  int64_t window_steps = 0;
  auto checkpoint = [&] {
    last_ckpt = state.iter;
    if (!run) return;
    ckpts.save(store, &adam, state.iter, state.rng, opt.phase, begin, run->config_json());
    write_loss_plot(run->read_log(), run->plots() / "losses.png");
  };
  static_assert(std::is_same_v<real, float>, "the gradient all-reduce and gather are written for float");
  const std::span<real> grads = store.grads();
  std::vector<float> micro_grads, all_micro_grads;  // deterministic mode: [micro-batch][gradient]

  while (state.iter < end) {
    if (comm.any(stop_requested())) {
      out.interrupted = true;
      break;
    }
    if (opt.max_steps >= 0 && out.steps >= opt.max_steps) break;
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<FrameBatch> batches = rank_batches(loader, reads, phase, ranks, rank, opt.deterministic);

    const int64_t next = state.iter + 1;
    StepContext ctx;
    ctx.phase = opt.phase;
    ctx.phase_begin = begin;
    ctx.phase_end = end;
    const bool want_vis = run && train.vis_every > 0 && next % train.vis_every == 0;

    // Forward and backward of each (micro-)batch of this rank. `sums` holds total then terms,
    // summed over the micro-batches; deterministic mode keeps every micro-batch's gradient.
    std::vector<std::string> names;
    std::vector<double> sums;
    std::vector<VisImage> vis;
    std::string bad;
    const size_t G = grads.size();
    if (opt.deterministic) micro_grads.resize(batches.size() * G);
    for (size_t m = 0; m < batches.size() && bad.empty(); ++m) {
      // Deterministic: randomness from (seed, step, global micro-batch), whichever rank runs it.
      // A model that draws its own samples gets a generator per (step, rank) with several ranks,
      // or every rank would train on the same samples.
      Rng local;
      ctx.rng = &state.rng;
      ctx.batch_offset = int64_t(rank) * phase.batch;
      ctx.global_batch = global_batch;
      if (opt.deterministic) {
        ctx.batch_offset = 0, ctx.global_batch = 0;  // each micro-batch has its own generator
        local = derived_rng(train.seed, state.iter, int64_t(rank) * phase.batch + int64_t(m));
        ctx.rng = &local;
      } else if (!reads && ranks > 1) {
        local = derived_rng(train.seed, state.iter, rank);
        ctx.rng = &local;
      }
      ctx.want_vis = want_vis && m == 0;
      model.set_context(ctx);

      tape.clear();
      store.zero_grad();
      StepResult r = model.step(tape, batches[m], state.iter);
      PONY_CHECK(r.total.valid() && r.total.numel() == 1, "run_phase ", opt.phase, ": the model's step returned no scalar loss");
      const double loss = double(r.total.item());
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
      if (m == 0) {
        sums.assign(1 + r.terms.size(), 0.0);
        for (const auto& t : r.terms) names.push_back(t.first);
        vis = std::move(r.vis);
      }
      PONY_CHECK(r.terms.size() + 1 == sums.size(), "run_phase ", opt.phase, ": micro-batch ", m, " returned ",
                 r.terms.size(), " loss terms, the first ", sums.size() - 1);
      sums[0] += loss;
      for (size_t i = 0; i < r.terms.size(); ++i) sums[i + 1] += r.terms[i].second;
      if (opt.deterministic) std::copy(grads.begin(), grads.end(), micro_grads.begin() + ptrdiff_t(m * G));
    }
    // Every rank agrees to skip when any rank saw a non-finite value.
    const double micro_count = double(int64_t(ranks) * int64_t(batches.size()));
    double flags[2] = {bad.empty() ? 0.0 : 1.0, double(sums.size())};
    if (ranks > 1) {
      comm.allreduce_sum(std::span<double>(flags, 2));
      PONY_CHECK(flags[1] == double(ranks) * double(sums.size()), "run_phase ", opt.phase, ": rank ", rank, " has ",
                 sums.size(), " loss values, not the same number as every rank");
      comm.allreduce_sum(std::span<double>(sums));
      if (bad.empty() && flags[0] > 0) bad = "total or gradient (on another rank)";
    }
    for (double& v : sums) v /= micro_count;
    LogRecord rec;
    rec.phase = opt.phase;
    rec.lr = phase.lr;
    for (size_t g = 1; g < adam.groups().size(); ++g)
      rec.lr_groups.emplace_back(adam.groups()[g].prefix, adam.groups()[g].lr);
    rec.losses.emplace_back("total", sums[0]);
    for (size_t i = 0; i < names.size(); ++i) rec.losses.emplace_back(names[i], sums[i + 1]);
    if (bad.empty()) {
      nonfinite_run = 0;
      if (opt.deterministic) {
        // Fixed order: micro-batches in global order (rank-major), summed in double, then the
        // mean, so the bits do not depend on how the global batch is split across ranks.
        all_micro_grads.resize(size_t(ranks) * micro_grads.size());
        comm.allgather(micro_grads, all_micro_grads);
        const size_t M = all_micro_grads.size() / std::max<size_t>(G, 1);
        const double inv = 1.0 / double(M);
        for (size_t j = 0; j < G; ++j) {
          double acc = 0;
          for (size_t i = 0; i < M; ++i) acc += double(all_micro_grads[i * G + j]);
          grads[j] = real(acc * inv);
        }
      } else if (ranks > 1) {
        comm.allreduce_sum(grads);
        const real inv = real(1.0 / double(ranks));
        for (real& g : grads) g *= inv;
      }
      if (opt.clip_grad_norm > 0) clip_grad_norm(store, opt.clip_grad_norm);
      adam.step();
      out.last_loss = sums[0];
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
      if (run) run->append_log(rec);
    }
    if (want_vis && !vis.empty()) write_image_grid(vis, opt.vis_columns, run->vis() / vis_name(opt.phase, state.iter));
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

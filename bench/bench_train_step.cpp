// bench_train_step.cpp: train_step_cpu and train_step_paper, one stage-1 iteration of the
// assembled model (B clips of T frames as the preset's train.stage1 says, every network
// trainable) at the preset's sizes, in ms, split by part (autodiff/profile.h), plus the pretrain
// iteration (B single frames) at the start of pretrain and at its end (every gate on, fine grid).
//
// Data: a small procedural dataset rendered by core/synth at the preset's image size into a
// temporary directory (removed afterwards), loaded with the training loader. Stage 1 runs at the
// global iteration where it starts (pretrain.iterations), as `pony train` does, so the gates and
// the grid are the ones stage 1 trains with. No peer: the reference trains on CUDA; REFERENCE.md
// section 14 gives costs in multiply-accumulates, not times, so its figures go beside ours as
// `ref_*_gmac`.
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "bench/bench.h"
#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/synth/synth.h"
#include "core/train/phase_driver.h"
#include "core/train/stack_clips.h"
#include "core/train/step_bench.h"

namespace pony::bench {

static_assert(sizeof(real) == sizeof(float), "benchmarks must build against the float library");

namespace {

namespace fs = std::filesystem;

struct ScratchDir {
  fs::path path;
  explicit ScratchDir(const std::string& tag)
      : path(fs::temp_directory_path() / ("pony_bench_" + tag + "_" + std::to_string(getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// MemAvailable of /proc/meminfo in GB, or -1 where it cannot be read.
double mem_available_gb() {
  double kb = -1;
  if (FILE* f = std::fopen("/proc/meminfo", "r")) {
    char line[256];
    while (std::fgets(line, sizeof line, f))
      if (std::sscanf(line, "MemAvailable: %lf kB", &kb) == 1) break;
    std::fclose(f);
  }
  return kb < 0 ? -1 : kb / (1024.0 * 1024.0);
}

// Memory of a paper step, measured here: on the coarse grid (128) the process peaks at ~16 GB
// resident (the texture and feature fields' activations on the covered pixels of 10 frames at
// 256^2, and their gradients); on the fine grid (256) it passed 18 GB and was stopped, since the
// SDF pass over its ~2.2M vertices adds ~2.2 GB of kept activations per 256-wide layer. Below
// this much available memory the bench measures the paper step on the paper's coarse grid (its
// first 100k pretrain iterations) instead of letting the machine run out, and says so.
constexpr double kPaperFineGridGb = 32;
// Below this, not even the coarse-grid paper step fits: the entry reports "not measured".
constexpr double kPaperCoarseGridGb = 17;

double peak_rss_mb() {
  struct rusage u {};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;  // Linux: kilobytes
}

// `count` batches of phase.batch clips of phase.frames frames from the dataset at `root`.
std::vector<FrameBatch> load_batches(const fs::path& root, const config::RunConfig& cfg,
                                     const config::PhaseConfig& phase, int count) {
  const data::DatasetIndex index = data::scan_dataset(root, "train", {});
  data::ClipLoader loader(index, train::phase_loader_options(phase, cfg.train, cfg.render.image_size));
  std::vector<FrameBatch> out;
  for (int k = 0; k < count; ++k) {
    std::vector<data::Clip> clips;
    for (int b = 0; b < phase.batch; ++b) clips.push_back(loader.next());
    out.push_back(train::stack_clips(clips));
  }
  return out;
}

void add_split(Result& r, const train::StepBenchResult& s, const std::string& prefix) {
  double fwd = 0, bwd = 0;
  for (int i = 0; i < profile::kParts; ++i) {
    const auto p = profile::Part(i);
    const std::string name = profile::part_name(p);
    if (p == profile::Part::kOptimizer) {
      r.extra[prefix + "optimizer_ms"] = s.forward_ms(p);
      continue;
    }
    r.extra[prefix + "fwd_" + name + "_ms"] = s.forward_ms(p);
    r.extra[prefix + "bwd_" + name + "_ms"] = s.backward_ms(p);
    fwd += s.forward_ms(p);
    bwd += s.backward_ms(p);
  }
  r.extra[prefix + "forward_ms"] = fwd;
  r.extra[prefix + "backward_ms"] = bwd;
  // Sum of every bin: equals the profiled wall time by construction (profile.h), so a gap to
  // the step's own wall time would show lost or double-counted time.
  r.extra[prefix + "parts_sum_ms"] = double(s.split.total_ns()) * 1e-6 / std::max(s.steps, 1);
}

Result run_train_step(const Context& ctx, const std::string& preset, int stage1_steps, int pretrain_steps) {
  config::RunConfig cfg = config::preset_config(preset);
  const double avail_gb = mem_available_gb();
  const bool coarse_fallback = preset == "paper" && avail_gb >= 0 && avail_gb < kPaperFineGridGb;
  if (preset == "paper" && avail_gb >= 0 && avail_gb < kPaperCoarseGridGb) {
    Result r;
    r.name = "train_step_" + preset;
    r.unit = "ms";
    r.better = "lower";
    r.peer = "none (the reference trains on CUDA; no CPU peer exists)";
    r.peer_source = "none";
    r.extra["mem_available_gb"] = avail_gb;
    r.note = "not measured: a paper step peaks at ~16 GB resident even on the coarse grid and only " +
             std::to_string(avail_gb) + " GB are available";
    return r;
  }
  if (coarse_fallback) cfg.sdf.grid_res = cfg.sdf.grid_res_coarse;
  const config::PhaseConfig& s1 = cfg.train.stage1;
  const config::PhaseConfig& pre = cfg.train.pretrain;
  const int S = cfg.render.image_size;

  ScratchDir dir("step_" + preset);
  const fs::path data = dir.path / "data";
  data::run_synth(data::synth_options_from_strings({{"sequences", "2"},
                                                    {"test-sequences", "0"},
                                                    {"assets", "1"},
                                                    {"frames", std::to_string(s1.frames + 2)},
                                                    {"size", std::to_string(S)},
                                                    {"seed", "5"},
                                                    {"clips", "walk"},
                                                    {"out", data.string()},
                                                    {"quiet", "1"}}));
  const std::vector<FrameBatch> s1_batches = load_batches(data, cfg, s1, 2);
  const std::vector<FrameBatch> pre_batches = load_batches(data, cfg, pre, 2);

  const bool repeat = ctx.timing.repeat > 0;
  train::StepBenchOptions so;
  so.seed = cfg.train.seed;

  // Stage 1: a fresh model, as stage 1's optimizer would see it after pretrain (the weights'
  // values do not change the cost; the gates and the grid do).
  train::PonymationModel stage1_model(cfg, false);
  so.phase = "stage1";
  so.iter = pre.iterations;
  so.lr = s1.lr;
  so.warmup = stage1_steps > 2 ? 2 : 1;
  so.steps = repeat ? ctx.timing.repeat : stage1_steps;
  const train::StepBenchResult st = train::bench_training_steps(stage1_model, s1_batches, so);

  // Pretrain: its first iteration (coarse grid, no articulation or deformation) and its last.
  train::PonymationModel pre_model(cfg, false);
  so.phase = "pretrain";
  so.lr = pre.lr;
  so.warmup = 1;
  so.steps = repeat ? ctx.timing.repeat : pretrain_steps;
  so.iter = 0;
  const train::StepBenchResult pt_early = train::bench_training_steps(pre_model, pre_batches, so);
  so.iter = pre.iterations - 1;
  const train::StepBenchResult pt_late = train::bench_training_steps(pre_model, pre_batches, so);

  Result r;
  r.name = "train_step_" + preset;
  r.unit = "ms";
  r.better = "lower";
  r.value = r.median_ms = st.median_ms;
  r.min_ms = st.min_ms;
  r.reps = st.steps;
  r.extra["cpu_ms"] = st.median_cpu_ms;
  r.extra["pretrain_late_cpu_ms"] = pt_late.median_cpu_ms;
  add_split(r, st, "");
  r.extra["stage1_B"] = s1.batch;
  r.extra["stage1_T"] = s1.frames;
  r.extra["image_size"] = S;
  r.extra["grid_res"] = pre.iterations >= cfg.schedule.fine_grid_iter ? cfg.sdf.grid_res : cfg.sdf.grid_res_coarse;
  r.extra["stage1_loss_last"] = st.losses.back();
  r.extra["pretrain_batch"] = pre.batch;
  r.extra["pretrain_early_ms"] = pt_early.median_ms;
  r.extra["pretrain_late_ms"] = pt_late.median_ms;
  add_split(r, pt_late, "pretrain_late_");
  r.extra["pretrain_reps"] = pt_late.steps;
  r.extra["peak_rss_mb"] = peak_rss_mb();
  r.extra["mem_available_gb"] = avail_gb;
  r.extra["grid_fallback"] = coarse_fallback ? 1 : 0;
  // A whole run at these rates (pretrain charged at the mean of its first and last iteration).
  const double run_s = (0.5 * (pt_early.median_ms + pt_late.median_ms) * double(pre.iterations) +
                        st.median_ms * double(s1.iterations)) * 1e-3;
  r.extra["est_pretrain_plus_stage1_hours"] = run_s / 3600;
  r.peer = "none (the reference trains on CUDA; no CPU peer exists)";
  r.peer_source = "none";
  r.peer_value = 0;
  if (preset == "paper") {
    // REFERENCE.md section 14 (multiply-accumulates, forward): SDF MLP on the 256 grid, the
    // texture + DINO field on the covered pixels of 10 frames, the articulation transformer.
    r.extra["ref_sdf_fwd_gmac"] = coarse_fallback ? 77 : 600;  // section 14: grid 128 ~7.7e10, 256 ~6e11
    r.extra["ref_render_mlp_fwd_gmac_low"] = 100;
    r.extra["ref_render_mlp_fwd_gmac_high"] = 200;
    r.extra["ref_articulation_fwd_gmac"] = 0.4;
    r.note = "no peer: the reference runs on CUDA. REFERENCE.md s14 gives MAC counts, not times: SDF ~6e11 MAC forward "
             "on the 256 grid, ~7.7e10 on the 128 grid (+~2x backward), texture+DINO fields on covered pixels ~1-2e11, articulation ~0.4 GMAC "
             "(ref_*_gmac). peak_rss_mb is the process peak so far. Wall times on a shared machine: cpu_ms is the "
             "process CPU time per step.";
    if (coarse_fallback)
      r.note += " MEASURED ON THE COARSE GRID (grid_res 128, grid_fallback 1): the coarse grid already peaks at ~16 GB "
                "resident and the fine 256 grid passed 18 GB (the SDF pass keeps ~2.2 GB of activations per layer); "
                "available here: " +
                std::to_string(int(avail_gb)) + " GB.";
  } else {
    r.goal = "pretrain + stage 1 <= 2 h on 2 cores (issue 7)";
    r.goal_met = run_s <= 7200;
    r.note = "no peer: the reference runs on CUDA. REFERENCE.md s14 sizes the paper preset only (grid 64 there: ~1e10 "
             "MAC of SDF forward at the paper's widths). est_pretrain_plus_stage1_hours charges pretrain at the mean of "
             "its first and last iteration. peak_rss_mb is the process peak so far. Wall times on a shared machine: "
             "cpu_ms is the process CPU time per step.";
  }
  return r;
}

}  // namespace

Result bench_train_step_cpu(const Context& ctx) { return run_train_step(ctx, "cpu", 5, 3); }
Result bench_train_step_paper(const Context& ctx) { return run_train_step(ctx, "paper", 2, 1); }

}  // namespace pony::bench

// train_command.cpp: `pony train`: the pretrain and stage-1 phases of the reconstruction model and
// the motion VAE's stage 2 on a dataset in DATA.md's layout, into a run directory (config.json,
// log.jsonl, checkpoints/, plots/, vis/). The phases share one iteration counter; --resume
// continues from the last complete checkpoint (core/train/checkpoints.h). Stage 2 starts from the
// run's stage-1 checkpoint (the VAE at its seeded initial values). Ctrl-C writes a checkpoint and
// exits cleanly.
#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <thread>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"
#include "cli.h"
#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_format.h"
#include "core/data/dataset_scan.h"
#include "core/train/checkpoints.h"
#include "core/train/communicator.h"
#include "core/train/phase_driver.h"
#include "core/train/ponymation_step.h"
#include "core/train/run_dir.h"
#include "core/train/stage2_model.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony train (--preset paper|cpu|tiny | --config FILE) --data DIR --out RUN\n"
      "                  [--phase all|pretrain|stage1|stage2] [--resume] [--steps N] [--skip-bad]\n"
      "Trains the reconstruction model: `pretrain` on single frames, then `stage1` on T-frame clips,\n"
      "then `stage2`: the motion VAE on the frozen stage-1 predictions (teacher + KL losses; its\n"
      "inputs are computed once per training frame) (REFERENCE.md sections 0-10).\n\n"
      "  --preset NAME   a named configuration (paper = the reference's numbers, cpu, tiny)\n"
      "  --config FILE   a JSON configuration laid over the defaults (\"preset\": NAME inside\n"
      "                  starts from that preset); unknown keys are errors naming the field\n"
      "  --data DIR      the dataset (DIR/train/<sequence>/<id>_rgb.png, ...)\n"
      "  --out RUN       the run directory (created; an existing run needs --resume)\n"
      "  --phase P       all (default: pretrain, stage1, stage2), pretrain, stage1 or stage2;\n"
      "                  stage2 alone continues a run that holds a stage-1 checkpoint (--resume)\n"
      "  --resume        continue the run in RUN from its last complete checkpoint; the config\n"
      "                  may differ only in logging, checkpoint and iteration counts\n"
      "  --steps N       stop after N optimizer steps of this call (and write a checkpoint)\n"
      "  --skip-bad      skip bad frames of the dataset (reported) instead of failing\n"
      "  --seed S        overrides train.seed\n"
      "  --batch-per-rank B  overrides every phase's batch; under mpirun each of N ranks takes B clips\n"
      "                  of a global batch of N x B (the same clip order as one process)\n"
      "  --deterministic one clip per micro-batch, randomness from (seed, step, clip) and the\n"
      "                  gradients summed in a fixed order: the same bits for any number of ranks\n"
      "                  with the same global batch (slower; holds N x B gradients per rank)\n"
      "Data parallel: `mpirun -np N pony train ...` (a build with PONY_MPI) averages the gradients\n"
      "over the ranks each step; rank 0 writes the run directory, which every rank must see.\n");
}

// parallel.json: how the run splits its global batch over ranks and reduces the gradients.
// config.json holds the per-rank batch, so like a changed batch (an error of the resume rule),
// another rank count or reduction on resume would change what a step computes: refused.
// A run without the file (made before it existed) resumes under any split.
void check_and_write_parallel(const std::filesystem::path& path, int ranks, bool deterministic, bool resume) {
  const nlohmann::ordered_json now = {{"ranks", ranks}, {"deterministic", deterministic}};
  if (resume && std::filesystem::exists(path)) {
    std::ifstream f(path);
    const auto old = nlohmann::json::parse(f, nullptr, false);
    PONY_CHECK(!old.is_discarded() && old.is_object(), "pony train --resume: ", path.string(), " is not JSON");
    const int old_ranks = old.value("ranks", -1);
    const bool old_det = old.value("deterministic", false);
    PONY_CHECK(old_ranks == ranks && old_det == deterministic, "pony train --resume: ", path.string(),
               " says the run was trained on ", old_ranks, " rank(s)", old_det ? " with --deterministic" : "",
               "; this resume has ", ranks, " rank(s)", deterministic ? " with --deterministic" : "",
               " (the global batch and the reduction must stay the same: use mpirun -np ", old_ranks,
               old_det ? " and --deterministic)" : " without --deterministic)");
  }
  data::write_text_atomic(path, now.dump() + "\n");
}

}  // namespace

int train_run(const std::vector<std::string>& argv, train::Communicator& comm);

int train_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  // Under mpirun each rank would otherwise size its thread pool for the whole machine.
  if (train::launched_by_mpi() && !std::getenv("PONY_THREADS"))
    if (const char* local = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE")) {
      const int per_node = std::max(1, std::atoi(local));
      const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
      setenv("PONY_THREADS", std::to_string(std::max(1, cores / per_node)).c_str(), 1);
    }
  std::unique_ptr<train::Communicator> comm = train::make_communicator();
  if (comm->size() == 1) return train_run(argv, *comm);
  // The other ranks print nothing on stdout (rank 0 reports); errors still go to stderr.
  if (!comm->root()) (void)!std::freopen("/dev/null", "w", stdout);
  // An error on one rank must end the whole job: the others would wait in a collective forever.
  try {
    return train_run(argv, *comm);
  } catch (const pony::Error& e) {
    std::fprintf(stderr, "pony train (rank %d of %d): error: %s\n", comm->rank(), comm->size(), e.what());
    comm->abort(2);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pony train (rank %d of %d): internal error: %s\n", comm->rank(), comm->size(), e.what());
    comm->abort(1);
  }
  return 1;  // not reached: abort() ends the process
}

int train_run(const std::vector<std::string>& argv, train::Communicator& comm) {
  Args args(argv, {"resume", "skip-bad", "deterministic"},
            {"preset", "config", "data", "out", "phase", "steps", "seed", "batch-per-rank"}, "train");
  args.reject_positional();
  PONY_CHECK(args.has("preset") != args.has("config"), "pony train: give exactly one of --preset and --config");
  const auto data_dir = args.get("data"), out = args.get("out");
  PONY_CHECK(data_dir && out, "pony train: --data and --out are required (see --help)");
  const std::string phase = args.get("phase").value_or("all");
  PONY_CHECK(phase == "all" || phase == "pretrain" || phase == "stage1" || phase == "stage2", "pony train: --phase '",
             phase, "' (expected all, pretrain, stage1 or stage2)");
  PONY_CHECK(phase != "stage2" || args.has("resume"), "pony train --phase stage2: stage 2 starts from a stage-1 ",
             "checkpoint, and a fresh run directory has none; continue the stage-1 run with --resume --out RUN, ",
             "or train every phase with --phase all");
  const int64_t steps = args.get_int("steps", -1);
  PONY_CHECK(!args.has("steps") || steps >= 1, "pony train: --steps must be at least 1");
  const int batch_per_rank = args.get_int("batch-per-rank", 0);
  PONY_CHECK(!args.has("batch-per-rank") || batch_per_rank >= 1, "pony train: --batch-per-rank must be at least 1");
  std::optional<uint64_t> seed;
  if (auto s = args.get("seed")) {
    char* end = nullptr;
    errno = 0;
    const unsigned long long v = std::strtoull(s->c_str(), &end, 10);
    PONY_CHECK(!s->empty() && s->front() != '-' && end && *end == '\0' && errno == 0, "pony train: --seed expects an ",
               "integer in [0, 2^64), got '", *s, "'");
    seed = uint64_t(v);
  }

  config::RunConfig cfg =
      args.has("preset") ? config::preset_config(*args.get("preset")) : config::load_config_file(*args.get("config"));
  if (seed) cfg.train.seed = *seed;
  if (batch_per_rank > 0)
    for (config::PhaseConfig* pc : {&cfg.train.pretrain, &cfg.train.stage1, &cfg.train.stage2}) pc->batch = batch_per_rank;
  config::validate(cfg);
  data::ScanOptions so;
  so.skip_bad = args.has("skip-bad");
  so.features_optional = cfg.loss.feature == 0;
  const data::DatasetIndex index = data::scan_dataset(*data_dir, "train", so);
  if (!index.problems.empty())
    std::fprintf(stderr, "pony train: skipped bad input:\n%s\n", data::format_problems(index.problems).c_str());

  const std::string config_json = config::to_json(cfg);
  // Rank 0 alone writes the run directory; the others wait until it exists and only read it.
  std::optional<train::RunDir> run_dir;
  if (comm.root()) {
    run_dir = args.has("resume") ? train::RunDir::resume(*out, config_json) : train::RunDir::create(*out, config_json);
    check_and_write_parallel(run_dir->root() / "parallel.json", comm.size(), args.has("deterministic"),
                             args.has("resume"));
  }
  comm.barrier();
  const std::filesystem::path checkpoints_dir = run_dir ? run_dir->checkpoints() : std::filesystem::path(*out) / "checkpoints";
  train::PonymationModel model(cfg, /*dino_tokens=*/false);
  train::TrainState state;
  // The newest complete checkpoint, read before each phase (the one before may have written it).
  auto latest_iter = [&]() -> int64_t {
    comm.barrier();  // rank 0 may still be writing the previous phase's last checkpoint
    train::Checkpoints ckpts(checkpoints_dir, cfg.train.keep_checkpoints,
                             [](const std::string& m) { std::fprintf(stderr, "warning: %s\n", m.c_str()); });
    const auto c = ckpts.latest();
    return c ? c->iter : -1;
  };
  state.rng = Rng(cfg.train.seed);

  struct Phase {
    const char* name;
    const config::PhaseConfig* config;
  };
  const Phase phases[] = {
      {"pretrain", &cfg.train.pretrain}, {"stage1", &cfg.train.stage1}, {"stage2", &cfg.train.stage2}};
  int64_t begin = 0;
  int64_t steps_left = steps;
  for (const Phase& p : phases) {
    const int64_t phase_begin = begin;
    begin += p.config->iterations;
    if (phase != "all" && phase != p.name) continue;
    if (p.config->iterations == 0) continue;
    const bool stage2 = std::string(p.name) == "stage2";
    const int64_t done = args.has("resume") || phase_begin > 0 ? latest_iter() : -1;
    if (!stage2 && done >= begin) {
      // Finished before: its checkpoint may already hold a later phase's parameters (the VAE).
      std::printf("pony train: %s: done (the run's checkpoint is at iteration %lld)\n", p.name,
                  static_cast<long long>(done));
      continue;
    }
    PONY_CHECK(!stage2 || done >= phase_begin, "pony train: stage 2 starts from a stage-1 checkpoint at iteration ",
               phase_begin, " or later, and ", checkpoints_dir.string(),
               done < 0 ? std::string(" holds none") : " holds only one at iteration " + std::to_string(done),
               "; run --phase stage1 (or --phase all) first");
    data::LoaderOptions lo = train::phase_loader_options(*p.config, cfg.train, cfg.render.image_size);
    if (stage2) lo.threads = 0;  // stage 2 draws windows from its input cache: no clip is loaded
    data::ClipLoader loader(index, lo);
    std::unique_ptr<train::Stage2Model> vae_model;
    if (stage2) vae_model = std::make_unique<train::Stage2Model>(cfg, index);
    train::StepModel& step_model = stage2 ? static_cast<train::StepModel&>(*vae_model) : model;
    train::RunPhaseOptions ro;
    ro.phase = p.name;
    ro.phase_begin = phase_begin;
    ro.resume = args.has("resume") || phase_begin > 0;
    ro.max_steps = steps_left;
    ro.comm = &comm;
    ro.deterministic = args.has("deterministic");
    const train::PhaseOutcome o = train::run_phase(step_model, loader, *p.config, cfg.train, run_dir ? &*run_dir : nullptr,
                                                    checkpoints_dir, state, ro);
    std::printf("pony train: %s: %lld steps, iteration %lld, last loss %.5g%s\n", p.name,
                static_cast<long long>(o.steps), static_cast<long long>(o.iter), o.last_loss,
                o.interrupted ? " (interrupted)" : "");
    if (o.interrupted) return 130;
    if (steps_left > 0) {
      steps_left -= o.steps;
      if (steps_left <= 0) break;
    }
  }
  std::printf("pony train: run in %s\n", std::filesystem::path(*out).string().c_str());
  return 0;
}

}  // namespace pony::cli

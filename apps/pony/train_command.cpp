// train_command.cpp: `pony train`: the pretrain and stage-1 phases of the reconstruction model on a
// dataset in DATA.md's layout, into a run directory (config.json, log.jsonl, checkpoints/, plots/,
// vis/). The phases share one iteration counter; --resume continues from the last complete
// checkpoint (core/train/checkpoints.h). Ctrl-C writes a checkpoint and exits cleanly.
#include <cstdio>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"
#include "core/config/run_config.h"
#include "core/data/clip_loader.h"
#include "core/data/dataset_scan.h"
#include "core/train/phase_driver.h"
#include "core/train/ponymation_step.h"
#include "core/train/run_dir.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony train (--preset paper|cpu|tiny | --config FILE) --data DIR --out RUN\n"
      "                  [--phase all|pretrain|stage1] [--resume] [--steps N] [--skip-bad]\n"
      "Trains the reconstruction model: `pretrain` on single frames, then `stage1` on T-frame clips\n"
      "(REFERENCE.md sections 0-10; the motion VAE's stage 2 is not built yet).\n\n"
      "  --preset NAME   a named configuration (paper = the reference's numbers, cpu, tiny)\n"
      "  --config FILE   a JSON configuration laid over the defaults (\"preset\": NAME inside\n"
      "                  starts from that preset); unknown keys are errors naming the field\n"
      "  --data DIR      the dataset (DIR/train/<sequence>/<id>_rgb.png, ...)\n"
      "  --out RUN       the run directory (created; an existing run needs --resume)\n"
      "  --phase P       all (default: pretrain then stage1), pretrain or stage1\n"
      "  --resume        continue the run in RUN from its last complete checkpoint; the config\n"
      "                  may differ only in logging, checkpoint and iteration counts\n"
      "  --steps N       stop after N optimizer steps of this call (and write a checkpoint)\n"
      "  --skip-bad      skip bad frames of the dataset (reported) instead of failing\n");
}

}  // namespace

int train_main(const std::vector<std::string>& argv) {
  for (const auto& a : argv)
    if (a == "--help" || a == "-h") {
      print_help();
      return 0;
    }
  Args args(argv, {"resume", "skip-bad"}, {"preset", "config", "data", "out", "phase", "steps"}, "train");
  PONY_CHECK(args.positional().empty(), "pony train: unexpected argument '",
             args.positional().empty() ? "" : args.positional()[0], "' (see pony train --help)");
  PONY_CHECK(args.has("preset") != args.has("config"), "pony train: give exactly one of --preset and --config");
  const auto data_dir = args.get("data"), out = args.get("out");
  PONY_CHECK(data_dir && out, "pony train: --data and --out are required (see --help)");
  const std::string phase = args.get("phase").value_or("all");
  PONY_CHECK(phase == "all" || phase == "pretrain" || phase == "stage1", "pony train: --phase '", phase,
             "' (expected all, pretrain or stage1; stage2 is not built yet)");
  const int64_t steps = args.get_int("steps", -1);
  PONY_CHECK(!args.has("steps") || steps >= 1, "pony train: --steps must be at least 1");

  const config::RunConfig cfg =
      args.has("preset") ? config::preset_config(*args.get("preset")) : config::load_config_file(*args.get("config"));
  data::ScanOptions so;
  so.skip_bad = args.has("skip-bad");
  so.features_optional = cfg.loss.feature == 0;
  const data::DatasetIndex index = data::scan_dataset(*data_dir, "train", so);
  if (!index.problems.empty())
    std::fprintf(stderr, "pony train: skipped bad input:\n%s\n", data::format_problems(index.problems).c_str());

  const std::string config_json = config::to_json(cfg);
  train::RunDir run = args.has("resume") ? train::RunDir::resume(*out, config_json) : train::RunDir::create(*out, config_json);
  train::PonymationModel model(cfg, /*dino_tokens=*/false);
  train::TrainState state;
  state.rng = Rng(cfg.train.seed);

  struct Phase {
    const char* name;
    const config::PhaseConfig* config;
  };
  const Phase phases[] = {{"pretrain", &cfg.train.pretrain}, {"stage1", &cfg.train.stage1}};
  int64_t begin = 0;
  int64_t steps_left = steps;
  for (const Phase& p : phases) {
    const int64_t phase_begin = begin;
    begin += p.config->iterations;
    if (phase != "all" && phase != p.name) continue;
    if (p.config->iterations == 0) continue;
    data::ClipLoader loader(index, train::phase_loader_options(*p.config, cfg.train, cfg.render.image_size));
    train::RunPhaseOptions ro;
    ro.phase = p.name;
    ro.phase_begin = phase_begin;
    ro.resume = args.has("resume") || phase_begin > 0;
    ro.max_steps = steps_left;
    const train::PhaseOutcome o = train::run_phase(model, loader, *p.config, cfg.train, run, state, ro);
    std::printf("pony train: %s: %lld steps, iteration %lld, last loss %.5g%s\n", p.name,
                static_cast<long long>(o.steps), static_cast<long long>(o.iter), o.last_loss,
                o.interrupted ? " (interrupted)" : "");
    if (o.interrupted) return 130;
    if (steps_left > 0) {
      steps_left -= o.steps;
      if (steps_left <= 0) break;
    }
  }
  std::printf("pony train: run in %s\n", run.root().string().c_str());
  return 0;
}

}  // namespace pony::cli

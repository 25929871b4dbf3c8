// bench_animate.cpp: animate and animate_finetune100, what `pony animate` does for one 256x256
// image with the bundled model (models/horse-cpu and its example image, found through
// PONY_SOURCE_DIR): load the model, reconstruct, sample motion, export glb, mp4 and PNG frames;
// the second also fine-tunes the texture field for 100 Adam steps, as the paper does. Each timed
// run loads the model afresh (fine-tuning changes it). In ms; issue 8's goals: 2 s and 10 s on
// 2 cores. No peer: the reference's figure ("within seconds", under 10 s with fine-tuning) is on
// a GPU and has no CPU counterpart.
#include <unistd.h>

#include <filesystem>
#include <string>

#include "bench/bench.h"
#include "core/infer/animate.h"
#include "core/train/predict_frames.h"

namespace pony::bench {

namespace {

namespace fs = std::filesystem;

Result run_animate(const Context& ctx, const char* name, int finetune, double goal_ms) {
  Result r;
  r.name = name;
  r.unit = "ms";
  r.better = "lower";
  r.peer = "none (the reference animates on a GPU; no CPU figure exists)";
  r.peer_source = "none";
  r.goal = "<= " + std::to_string(int(goal_ms)) + " ms";
  const fs::path model = fs::path(PONY_SOURCE_DIR) / "models" / "horse-cpu";
  const fs::path example = model / "example";
  infer::AnimateInputs in;
  in.image = example / "horse_persian_rgb.png";
  in.mask = example / "horse_persian_mask.png";
  if (!fs::exists(model / "model.safetensors") || !fs::exists(in.image)) {
    r.note = "not measured: the bundled model " + model.string() + " or its example image is missing";
    return r;
  }
  infer::AnimateOptions o;
  o.out_dir = fs::temp_directory_path() / ("pony_bench_" + std::string(name) + "_" + std::to_string(getpid()));
  o.finetune = finetune;
  TimingOptions t = ctx.timing;
  t.repeat = 3;  // each run takes seconds
  t.warmup_reps = 1;
  t.warmup_seconds = 0;
  infer::AnimateReport last;
  const Timing tm = time_runs(t, [&] {
    train::LoadedModel m = train::load_model(model);
    last = infer::animate(*m.model, m.iter, in, o, [](const std::string&) {});
  });
  std::error_code ec;
  fs::remove_all(o.out_dir, ec);
  r.value = r.median_ms = tm.median_s * 1e3;
  r.min_ms = tm.min_s * 1e3;
  r.reps = tm.reps;
  r.goal_met = r.value <= goal_ms;
  for (const auto& [stage, s] : last.seconds) r.extra[stage + "_ms"] = s * 1e3;
  r.note = std::to_string(last.frames) + " motion frames + " + std::to_string(last.turntable_frames) +
           " turntable frames at " + std::to_string(last.video_size) + " px; extra: the last run's stages (model "
           "loading is the rest of the total)";
  return r;
}

}  // namespace

Result bench_animate(const Context& ctx) { return run_animate(ctx, "animate", 0, 2000); }
Result bench_animate_finetune100(const Context& ctx) { return run_animate(ctx, "animate_finetune100", 100, 10000); }

}  // namespace pony::bench

// sample_command.cpp: `pony sample`: motion sequences sampled from a trained model's stage-2
// VAE, each written as angles JSON and as an animated .glb on the category's mean shape
// (core/infer/motion_export.h), plus samples.json listing them.
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"
#include "core/infer/motion_export.h"
#include "core/train/predict_frames.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony sample --model RUN|CHECKPOINT --n N --frames T --out DIR [--seed S] [--fps F] [--scale 1.5]\n"
      "                   [--strip PX]\n"
      "Samples N motion sequences of T frames from the model's motion VAE (z = scale * N(0, I)) and\n"
      "writes DIR/sample_<i>.json (bone angles per frame, radians), DIR/sample_<i>.glb (the\n"
      "category's mean shape, skinned and animated) and DIR/samples.json listing them. T longer than\n"
      "the VAE's training window chains windows with optimised transition latents.\n\n"
      "  --model M    a run directory, its checkpoints/ folder, checkpoints/last or a checkpoint\n"
      "               (it must hold the stage-2 VAE: train stage 2 first)\n"
      "  --n N        number of sequences (default 1)\n"
      "  --frames T   frames per sequence (default: the VAE's window, train.stage2.frames)\n"
      "  --out DIR    output directory (created)\n"
      "  --seed S     sampling seed (default 0); the same seed writes the same bytes\n"
      "  --fps F      animation frame rate (default 10)\n"
      "  --scale X    latent scale (default: the config's vae.sample_scale, 1.5)\n"
      "  --strip PX   also write DIR/sample_<i>.png: the frames side by side, PX square, rendered\n"
      "               from the reference's default view (REFERENCE.md section 8), framed on the animal\n");
}

}  // namespace

int sample_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  Args args(argv, {}, {"model", "n", "frames", "out", "seed", "fps", "scale", "strip"}, "sample");
  args.reject_positional();
  const auto model_path = args.get("model"), out = args.get("out");
  PONY_CHECK(model_path && out, "pony sample: --model and --out are required (see --help)");
  infer::SampleOptions o;
  o.count = args.get_int("n", 1);
  const int seed = args.get_int("seed", 0);
  PONY_CHECK(seed >= 0, "pony sample: --seed ", seed, ", expected a non-negative integer");
  o.seed = uint64_t(seed);
  o.fps = args.get_double("fps", 10);
  PONY_CHECK(o.fps > 0, "pony sample: --fps ", o.fps, ", expected a positive number");
  if (args.has("scale")) {
    o.scale = args.get_double("scale", 1.5);
    PONY_CHECK(o.scale > 0, "pony sample: --scale ", o.scale, ", expected a positive number");
  }

  o.strip_size = args.get_int("strip", 0);
  train::LoadedModel m = train::load_model(*model_path);
  infer::check_has_vae(*m.model, m.checkpoint.string());
  o.frames = args.get_int("frames", m.model->config().train.stage2.frames);
  std::fprintf(stderr, "pony sample: model %s (iteration %lld)\n", m.checkpoint.string().c_str(),
               static_cast<long long>(m.iter));
  const infer::SampleReport r = infer::write_samples(*m.model, o, *out, m.checkpoint.string());
  for (const auto& s : r.samples) std::printf("%s/%s %s/%s\n", out->c_str(), s.json.c_str(), out->c_str(), s.glb.c_str());
  std::fprintf(stderr, "pony sample: %zu sequences of %d frames%s -> %s/samples.json\n", r.samples.size(), o.frames,
               r.chained ? " (chained VAE windows)" : "", out->c_str());
  return 0;
}

}  // namespace pony::cli

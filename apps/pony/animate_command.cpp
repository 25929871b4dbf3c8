// animate_command.cpp: `pony animate`: one image -> the reconstructed, textured animal animated by
// motion from the model's VAE: animation.glb, animation.mp4, frames/*.png and animate.json
// (core/infer/animate.h). Bad inputs (files, options) exit 2 naming what is wrong.
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"
#include "core/infer/animate.h"
#include "core/train/predict_frames.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony animate --model RUN|CHECKPOINT --image IMG --out DIR [--mask M] [--features F]\n"
      "                    [--box x0,y0,w,h] [--frames T | --seconds S] [--fps 10] [--finetune K]\n"
      "                    [--lr 1e-3] [--seed 0] [--size 256] [--turntable N] [--chain-steps 100]\n"
      "Reconstructs the animal in IMG (shape, texture, light, viewpoint, pose), optionally fine-tunes\n"
      "the texture field on it, samples motion from the model's motion VAE and writes\n"
      "DIR/animation.glb (skinned, animated, vertex-coloured), DIR/animation.mp4 (the input camera,\n"
      "then a turntable), DIR/frames/frame_<t>.png (input camera) and DIR/animate.json (timings).\n\n"
      "  --model M      a run directory, its checkpoints/ folder, checkpoints/last or a checkpoint\n"
      "                 (it must hold the stage-2 VAE)\n"
      "  --image IMG    RGB image, taken as already cropped around the animal unless --box is given\n"
      "  --mask M       instance mask of the same size (foreground > 229); without it the mask is\n"
      "                 estimated from the model's own reconstruction. Only fine-tuning reads it\n"
      "  --features F   feat16 PNG of the image (the conv encoder's input); default <prefix>_feat16.png\n"
      "                 beside a <prefix>_rgb.* image, else neutral features (said so)\n"
      "  --box B        crop x0,y0,w,h in image pixels (resized to the model's image size)\n"
      "  --frames T     motion frames (default: the VAE's window, train.stage2.frames)\n"
      "  --seconds S    motion length in seconds at --fps (instead of --frames)\n"
      "  --fps F        frame rate of the glb and the mp4 (default 10)\n"
      "  --finetune K   Adam iterations on the texture field only (paper: 100)\n"
      "  --lr X         fine-tuning learning rate (default 1e-3, the reference's)\n"
      "  --seed S       motion seed (default 0)\n"
      "  --size PX      video and PNG size, even (default 256)\n"
      "  --turntable N  turntable frames after the input-camera frames (default T; 0: none)\n"
      "  --chain-steps N  Adam steps per join when T exceeds the VAE's window (default 100)\n");
}

std::array<double, 4> parse_box(const std::string& s) {
  std::array<double, 4> b{};
  std::stringstream in(s);
  std::string part;
  int n = 0;
  while (std::getline(in, part, ',')) {
    PONY_CHECK(n < 4, "pony animate: --box '", s, "' expects 4 numbers x0,y0,w,h");
    size_t used = 0;
    try {
      b[size_t(n)] = std::stod(part, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    PONY_CHECK(used == part.size() && used > 0 && std::isfinite(b[size_t(n)]), "pony animate: --box '", s, "': '", part,
               "' is not a number");
    ++n;
  }
  PONY_CHECK(n == 4, "pony animate: --box '", s, "' expects 4 numbers x0,y0,w,h");
  return b;
}

}  // namespace

int animate_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  Args args(argv, {},
            {"model", "image", "mask", "features", "box", "out", "frames", "seconds", "fps", "finetune", "lr", "seed",
             "size", "turntable", "chain-steps"},
            "animate");
  args.reject_positional();
  const auto model_path = args.get("model"), image = args.get("image"), out = args.get("out");
  PONY_CHECK(model_path && image && out, "pony animate: --model, --image and --out are required (see --help)");
  PONY_CHECK(!(args.has("frames") && args.has("seconds")), "pony animate: give --frames or --seconds, not both");

  infer::AnimateInputs in;
  in.image = *image;
  if (auto m = args.get("mask")) in.mask = *m;
  if (auto f = args.get("features")) in.features = *f;
  if (auto b = args.get("box")) in.box = parse_box(*b);
  infer::AnimateOptions o;
  o.out_dir = *out;
  o.frames = args.get_int("frames", 0);
  PONY_CHECK(!args.has("frames") || o.frames >= 1, "pony animate: --frames ", o.frames, ", expected at least 1");
  o.seconds = args.get_double("seconds", 0);
  PONY_CHECK(!args.has("seconds") || o.seconds > 0, "pony animate: --seconds ", o.seconds,
             ", expected a positive number");
  o.fps = args.get_double("fps", 10);
  o.finetune = args.get_int("finetune", 0);
  o.finetune_lr = args.get_double("lr", 1e-3);
  PONY_CHECK(o.finetune_lr > 0, "pony animate: --lr ", o.finetune_lr, ", expected a positive number");
  const int seed = args.get_int("seed", 0);
  PONY_CHECK(seed >= 0, "pony animate: --seed ", seed, ", expected a non-negative integer");
  o.seed = uint64_t(seed);
  o.video_size = args.get_int("size", 256);
  o.turntable_frames = args.get_int("turntable", -1);
  PONY_CHECK(!args.has("turntable") || o.turntable_frames >= 0, "pony animate: --turntable ", o.turntable_frames,
             ", expected 0 or more");
  o.chain_steps = args.get_int("chain-steps", 100);
  PONY_CHECK(o.chain_steps >= 0, "pony animate: --chain-steps ", o.chain_steps, ", expected 0 or more");
  // The inputs are checked before the model loads, so a typo fails at once.
  PONY_CHECK(std::filesystem::exists(in.image), "pony animate: image ", in.image.string(), " does not exist");
  if (in.mask)
    PONY_CHECK(std::filesystem::exists(*in.mask), "pony animate: mask ", in.mask->string(), " does not exist");
  if (in.features)
    PONY_CHECK(std::filesystem::exists(*in.features), "pony animate: feature image ", in.features->string(),
               " does not exist");

  train::LoadedModel m = train::load_model(*model_path);
  std::fprintf(stderr, "pony animate: model %s (iteration %lld)\n", m.checkpoint.string().c_str(),
               static_cast<long long>(m.iter));
  PONY_CHECK(m.model->has_vae(), "pony animate: model ", m.checkpoint.string(),
             " has no motion VAE (no vae.* parameters): train stage 2 first (pony train --phase stage2)");
  const infer::AnimateReport r = infer::animate(*m.model, m.iter, in, o);
  std::string timings;
  for (const auto& [stage, s] : r.seconds) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%s%s %.2f s", timings.empty() ? "" : ", ", stage.c_str(), s);
    timings += buf;
  }
  if (r.finetune.iterations > 0)
    std::fprintf(stderr, "pony animate: finetune %d iterations: rgb loss %.5f -> %.5f on %lld pixels\n",
                 r.finetune.iterations, r.finetune.loss_before, r.finetune.loss_after,
                 static_cast<long long>(r.finetune.pixels));
  std::fprintf(stderr, "pony animate: %d frames (+%d turntable), mask %s, video %s; %s\n", r.frames, r.turntable_frames,
               r.mask_source.c_str(), r.video_codec.c_str(), timings.c_str());
  for (const auto& f : r.files) std::printf("%s/%s\n", out->c_str(), f.c_str());
  return 0;
}

}  // namespace pony::cli

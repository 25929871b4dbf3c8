// eval_command.cpp: `pony eval`: a trained model's reconstructions of a dataset split scored
// against the synthetic ground truth (core/eval): mask IoU, keypoint-transfer PCK@0.1, velocity
// error and 3D keypoint error (after joint-to-keypoint maps fitted on the training split), and
// azimuth error, written atomically as metrics.json. With --motion also the motion chamfer
// distance and motion strength of the motion VAE and of three baselines (core/eval/motion_eval.h).
#include <cstdio>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"
#include "core/data/dataset_format.h"
#include "core/eval/eval_types.h"
#include "core/eval/metrics_json.h"
#include "core/eval/motion_eval.h"
#include "core/train/predict_frames.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony eval --model RUN|CHECKPOINT --data DIR --out metrics.json [--split test]\n"
      "                 [--motion [--samples N] [--seed S] [--frames T] [--strength-samples K]]\n"
      "                 [--fit-angles STEPS [--fit-lr LR] [--fit-camera LR]]\n"
      "Reconstructs every frame of the split and of the training split (which fits the joint-to-\n"
      "keypoint maps of the velocity and 3D errors) and writes metrics.json with mask_iou, pck,\n"
      "velocity_error, kp3d_error, azimuth_error_deg, angles (how much the predicted body and leg\n"
      "bones move over each sequence, degrees; null while articulation is off) and the counts used.\n\n"
      "  --model M   a run directory, its checkpoints/ folder, checkpoints/last or a checkpoint\n"
      "  --data DIR  a dataset with ground truth (_gt.json, as pony synth writes)\n"
      "  --split S   the evaluated split (default test)\n"
      "  --out F     the metrics file (written atomically)\n"
      "  --motion    also mcd, mcd_static, mcd_random, mcd_recon (px^2 of a 256-px crop) and\n"
      "              motion_strength (+ _static, _random, _recon; px at 256x256) of the motion VAE,\n"
      "              and recon_angles (how much the stage-1 reconstructions' body and leg bones move,\n"
      "              degrees); the model must hold the VAE (stage 2), else exit 2\n"
      "  --samples N generated sequences per generator (default 100)\n"
      "  --seed S    sampling seed (default 0)\n"
      "  --frames T  window length (default: the shortest test sequence, at most 10)\n"
      "  --strength-samples K  rendered sequences per generator for motion strength (default 16)\n"
      "  --fit-angles STEPS  articulation headroom, a diagnostic: each evaluated frame's bone angles\n"
      "              are fitted to its own mask, features and colours by STEPS Adam steps on the\n"
      "              training losses, the model fixed, within the network's angle constraints (the\n"
      "              training split, which fits the keypoint maps, is predicted as usual); the\n"
      "              metrics then say what a better articulation network could reach with this shape\n"
      "  --fit-lr LR Adam's step on the raw angles (default 0.3; tanh(0.1 raw) x 60 degrees)\n"
      "  --fit-camera LR  also fit a correction of each frame's camera (rotation about the object,\n"
      "              translation) at Adam's step LR (radians, scene units; e.g. 0.01): what a better\n"
      "              viewpoint and articulation could reach with this shape, near the chosen view\n");
}

}  // namespace

int eval_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    print_help();
    return 0;
  }
  Args args(argv, {"motion"},
            {"model", "data", "out", "split", "samples", "seed", "frames", "strength-samples", "fit-angles", "fit-lr",
             "fit-camera"},
            "eval");
  args.reject_positional();
  const auto model_path = args.get("model"), data_dir = args.get("data"), out = args.get("out");
  PONY_CHECK(model_path && data_dir && out, "pony eval: --model, --data and --out are required (see --help)");
  const std::string split = args.get("split").value_or("test");
  PONY_CHECK(split == "train" || split == "test", "pony eval: --split must be train or test, got '", split, "'");
  const bool motion = args.has("motion");
  PONY_CHECK(motion || !(args.has("samples") || args.has("seed") || args.has("frames") || args.has("strength-samples")),
             "pony eval: --samples, --seed, --frames and --strength-samples need --motion");
  train::PredictOptions fit;
  fit.fit_angle_steps = args.get_int("fit-angles", 0);
  fit.fit_angle_lr = args.get_double("fit-lr", fit.fit_angle_lr);
  PONY_CHECK(fit.fit_angle_steps >= 0 && fit.fit_angle_steps <= 100000, "pony eval: --fit-angles ",
             fit.fit_angle_steps, ", expected 0 to 100000");
  PONY_CHECK(fit.fit_angle_lr > 0 && fit.fit_angle_lr < 1e3, "pony eval: --fit-lr ", fit.fit_angle_lr,
             ", expected a positive step below 1000");
  PONY_CHECK(args.has("fit-angles") || !args.has("fit-lr"), "pony eval: --fit-lr needs --fit-angles");
  fit.fit_camera_lr = args.get_double("fit-camera", 0);
  PONY_CHECK(args.has("fit-angles") || !args.has("fit-camera"), "pony eval: --fit-camera needs --fit-angles");
  PONY_CHECK(!args.has("fit-camera") || (fit.fit_camera_lr > 0 && fit.fit_camera_lr < 10), "pony eval: --fit-camera ",
             fit.fit_camera_lr, ", expected a positive step below 10");
  PONY_CHECK(!(motion && fit.fit_angle_steps > 0), "pony eval: --fit-angles and --motion do not combine");
  eval::MotionEvalOptions motion_options;
  motion_options.samples = args.get_int("samples", motion_options.samples);
  motion_options.frames = args.get_int("frames", motion_options.frames);
  motion_options.strength_samples = args.get_int("strength-samples", motion_options.strength_samples);
  if (const auto seed = args.get("seed")) {
    const int s = args.get_int("seed", 0);
    PONY_CHECK(s >= 0, "pony eval: --seed ", *seed, ", expected a non-negative integer");
    motion_options.seed = uint64_t(s);
  }
  PONY_CHECK(motion_options.samples >= 1, "pony eval: --samples ", motion_options.samples, ", expected at least 1");
  PONY_CHECK(motion_options.frames == 0 || motion_options.frames >= 2, "pony eval: --frames ", motion_options.frames,
             ", expected at least 2");
  PONY_CHECK(motion_options.strength_samples >= 1, "pony eval: --strength-samples ", motion_options.strength_samples,
             ", expected at least 1");

  // Ground truth first: a dataset without it fails before any model work.
  const std::vector<eval::FrameTruth> truths = eval::load_split_truth(*data_dir, split);
  const std::vector<eval::FrameTruth> train_truths = eval::load_split_truth(*data_dir, "train");
  train::LoadedModel m = train::load_model(*model_path);
  std::fprintf(stderr, "pony eval: model %s (iteration %lld)\n", m.checkpoint.string().c_str(),
               static_cast<long long>(m.iter));
  // Before any prediction work: --motion samples the stage-2 VAE.
  PONY_CHECK(!motion || m.model->has_vae(), "pony eval --motion: checkpoint ", m.checkpoint.string(),
             " has no motion VAE (no vae.* parameters); train stage 2 first");
  const auto train_predictions = train::predict_split(*m.model, m.iter, *data_dir, "train");
  const auto predictions = train::predict_split(*m.model, m.iter, *data_dir, split, fit);
  const eval::EvalReport report = eval::evaluate(train_predictions, train_truths, predictions, truths, {}, split);
  if (motion) {
    const eval::MotionEvalResult mr = eval::evaluate_motion(*m.model, m.iter, *data_dir, split, train_predictions,
                                                            train_truths, motion_options, m.checkpoint.string());
    const std::string text = eval::add_motion_metrics(eval::metrics_to_json(report), mr, motion_options);
    data::write_text_atomic(*out, text);
    std::printf("%s", text.c_str());
    return 0;
  }
  eval::write_metrics_json(*out, report);
  std::printf("%s", eval::metrics_to_json(report).c_str());
  return 0;
}

}  // namespace pony::cli

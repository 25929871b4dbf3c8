// eval_command.cpp: `pony eval`: a trained model's reconstructions of a dataset split scored
// against the synthetic ground truth (core/eval): mask IoU, keypoint-transfer PCK@0.1, velocity
// error and 3D keypoint error (after joint-to-keypoint maps fitted on the training split), and
// azimuth error, written atomically as metrics.json.
#include <cstdio>
#include <string>
#include <vector>

#include "autodiff/error.h"
#include "cli.h"
#include "core/eval/eval_types.h"
#include "core/eval/metrics_json.h"
#include "core/train/predict_frames.h"

namespace pony::cli {

namespace {

void print_help() {
  std::printf(
      "usage: pony eval --model RUN|CHECKPOINT --data DIR --out metrics.json [--split test]\n"
      "Reconstructs every frame of the split and of the training split (which fits the joint-to-\n"
      "keypoint maps of the velocity and 3D errors) and writes metrics.json with mask_iou, pck,\n"
      "velocity_error, kp3d_error, azimuth_error_deg and the counts used.\n\n"
      "  --model M   a run directory, its checkpoints/ folder, checkpoints/last or a checkpoint\n"
      "  --data DIR  a dataset with ground truth (_gt.json, as pony synth writes)\n"
      "  --split S   the evaluated split (default test)\n"
      "  --out F     the metrics file (written atomically)\n");
}

}  // namespace

int eval_main(const std::vector<std::string>& argv) {
  for (const auto& a : argv)
    if (a == "--help" || a == "-h") {
      print_help();
      return 0;
    }
  Args args(argv, {}, {"model", "data", "out", "split"}, "eval");
  PONY_CHECK(args.positional().empty(), "pony eval: unexpected argument '",
             args.positional().empty() ? "" : args.positional()[0], "' (see pony eval --help)");
  const auto model_path = args.get("model"), data_dir = args.get("data"), out = args.get("out");
  PONY_CHECK(model_path && data_dir && out, "pony eval: --model, --data and --out are required (see --help)");
  const std::string split = args.get("split").value_or("test");
  PONY_CHECK(split == "train" || split == "test", "pony eval: --split must be train or test, got '", split, "'");

  // Ground truth first: a dataset without it fails before any model work.
  const std::vector<eval::FrameTruth> truths = eval::load_split_truth(*data_dir, split);
  const std::vector<eval::FrameTruth> train_truths = eval::load_split_truth(*data_dir, "train");
  train::LoadedModel m = train::load_model(*model_path);
  std::fprintf(stderr, "pony eval: model %s (iteration %lld)\n", m.checkpoint.string().c_str(),
               static_cast<long long>(m.iter));
  const auto train_predictions = train::predict_split(*m.model, m.iter, *data_dir, "train");
  const auto predictions = train::predict_split(*m.model, m.iter, *data_dir, split);
  const eval::EvalReport report = eval::evaluate(train_predictions, train_truths, predictions, truths, {}, split);
  eval::write_metrics_json(*out, report);
  std::printf("%s", eval::metrics_to_json(report).c_str());
  return 0;
}

}  // namespace pony::cli

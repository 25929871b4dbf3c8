// metrics_json.cpp: evaluate() and metrics.json (metrics_json.h).
#include "core/eval/metrics_json.h"

#include <cmath>
#include <map>

#include <nlohmann/json.hpp>

#include "autodiff/error.h"

namespace pony::eval {

EvalReport evaluate(const std::vector<FramePrediction>& train_predictions, const std::vector<FrameTruth>& train_truths,
                    const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                    const EvalOptions& options, const std::string& split) {
  EvalReport r;
  r.split = split;
  const std::vector<FramePrediction> test = align_predictions(predictions, truths);
  r.frames = int(truths.size());
  for (const FrameTruth& t : truths) r.sequences.push_back(t.sequence);
  r.mask = mean_mask_iou(test, truths, options.mask);
  r.pck = keypoint_transfer_pck(test, truths, options.pck);
  r.azimuth = azimuth_error(test, truths);
  r.angles = prediction_angle_stats(test);
  if (!train_predictions.empty()) {
    const std::vector<FramePrediction> train = align_predictions(train_predictions, train_truths);
    r.train_frames = int(train_truths.size());
    r.kp3d = keypoint_3d_error(train, train_truths, test, truths, options.kp3d);
    r.velocity = velocity_error(train, train_truths, test, truths, options.velocity);
  }
  return r;
}

namespace {
// {sequence: {"frames", "mask_iou", "azimuth_error_deg", "velocity_steps", "velocity_error",
// "velocity_magnitude_ratio"}}: means over the sequence's frames (velocity: over its used steps;
// null without any).
nlohmann::json per_sequence_json(const EvalReport& r) {
  struct Sums {
    int frames = 0, steps = 0;
    double iou = 0, azimuth = 0, velocity = 0, magnitude = 0;
  };
  std::map<std::string, Sums> sums;
  for (size_t i = 0; i < r.sequences.size(); ++i) {
    Sums& s = sums[r.sequences[i]];
    ++s.frames;
    if (r.mask) s.iou += r.mask->per_frame.at(i);
    if (r.azimuth) s.azimuth += r.azimuth->error_per_frame.at(i);
  }
  if (r.velocity)
    for (size_t k = 0; k < r.velocity->step_errors.size(); ++k) {
      Sums& s = sums[r.sequences.at(size_t(r.velocity->step_frames[k]))];
      ++s.steps;
      s.velocity += r.velocity->step_errors[k];
      s.magnitude += r.velocity->step_magnitude_ratios[k];
    }
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [sequence, s] : sums)
    out[sequence] = {{"frames", s.frames},
                     {"mask_iou", r.mask ? nlohmann::json(s.iou / s.frames) : nlohmann::json(nullptr)},
                     {"azimuth_error_deg", r.azimuth ? nlohmann::json(s.azimuth / s.frames) : nlohmann::json(nullptr)},
                     {"velocity_steps", s.steps},
                     {"velocity_error", s.steps > 0 ? nlohmann::json(s.velocity / s.steps) : nlohmann::json(nullptr)},
                     {"velocity_magnitude_ratio",
                      s.steps > 0 ? nlohmann::json(s.magnitude / s.steps) : nlohmann::json(nullptr)}};
  return out;
}
}  // namespace

std::string metrics_to_json(const EvalReport& r) {
  using nlohmann::json;
  auto value = [](bool has, double v) { return has && std::isfinite(v) ? json(v) : json(nullptr); };
  json j;
  j["split"] = r.split;
  j["mask_iou"] = value(r.mask.has_value(), r.mask ? r.mask->mean : 0);
  j["pck"] = value(r.pck.has_value(), r.pck ? r.pck->pck : 0);
  j["velocity_error"] = value(r.velocity.has_value(), r.velocity ? r.velocity->error : 0);
  j["kp3d_error"] = value(r.kp3d.has_value(), r.kp3d ? r.kp3d->error : 0);
  j["azimuth_error_deg"] = value(r.azimuth.has_value(), r.azimuth ? r.azimuth->error_deg : 0);
  json c;
  c["frames"] = r.frames;
  c["train_frames"] = r.train_frames;
  c["mask_frames_rendered"] = r.mask ? r.mask->rendered : 0;
  c["pck_pairs"] = r.pck ? r.pck->pairs : 0;
  c["pck_keypoint_pairs"] = r.pck ? r.pck->keypoint_pairs : 0;
  c["pck_keypoint_types"] = r.pck ? r.pck->keypoint_types : 0;
  c["velocity_steps"] = r.velocity ? r.velocity->steps : 0;
  c["velocity_skipped"] = r.velocity ? r.velocity->skipped : 0;
  c["velocity_min_displacement"] = r.velocity ? r.velocity->min_displacement : 0;
  c["kp3d_frames"] = r.kp3d ? r.kp3d->frames : 0;
  c["azimuth_frames"] = r.azimuth ? r.azimuth->frames : 0;
  j["counts"] = c;
  json per = json::object();
  for (int k = 0; k < data::kNumKeypoints; ++k)
    per[data::kKeypointNames[size_t(k)]] = value(r.pck.has_value(), r.pck ? r.pck->per_keypoint[size_t(k)] : 0);
  j["pck_per_keypoint"] = per;
  j["per_sequence"] = per_sequence_json(r);
  j["angles"] = r.angles ? json::parse(angle_stats_json(*r.angles)) : json(nullptr);
  j["definitions"] = {
      {"mask_iou", "mean over frames of IoU(rendered > 229, ground-truth mask > 229)"},
      {"pck", "keypoint transfer, nearest visible source vertex (Embree) projected in the target; error / max side of "
              "the target's 17-keypoint box < 0.1; mean over keypoint types"},
      {"velocity_error", "mean over consecutive frames of |d_hat - d| / |d| of 2D keypoint displacements, joints mapped "
                         "by a sum-to-one linear map fitted on the training split; steps with RMS displacement below "
                         "counts.velocity_min_displacement image sizes skipped"},
      {"kp3d_error", "mean keypoint distance after Umeyama similarity alignment of the mapped 3D joints, in body "
                     "lengths (median |nose - root_of_tail| of the sequence)"},
      {"azimuth_error_deg", "mean |predicted - ground-truth camera yaw around the animal|, wrapped to [0, 180]"},
      {"angles", "the predicted bone angles per group (8 body bones; the 4 legs' top, middle and foot bones) and Euler "
                 "axis (x is a leg's sagittal swing): std_deg, the standard deviation over a sequence's frames, and "
                 "mean_abs_deg, the mean |angle|, in degrees, averaged over the group's bones and the sequences; "
                 "for the leg groups also swing_in_phase_std_deg and swing_anti_phase_std_deg, the standard "
                 "deviations of (a + b) / 2 and (a - b) / 2 of the x angles of each left/right pair (front, hind); "
                 "null while articulation is off"}};
  return j.dump(2) + "\n";
}

void write_metrics_json(const std::filesystem::path& path, const EvalReport& report) {
  data::write_text_atomic(path, metrics_to_json(report));
}

}  // namespace pony::eval

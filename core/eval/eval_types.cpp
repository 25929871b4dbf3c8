// eval_types.cpp: loading a split's ground truth and matching predictions to it.
#include "core/eval/eval_types.h"

#include <cmath>
#include <map>
#include <utility>

#include "autodiff/error.h"
#include "core/data/dataset_scan.h"

namespace pony::eval {

std::string frame_key(const std::string& sequence, int64_t frame) { return sequence + "/" + std::to_string(frame); }

std::vector<FrameTruth> load_split_truth(const std::filesystem::path& root, const std::string& split) {
  data::ScanOptions options;
  options.features_optional = true;
  options.on_warning = [](const std::string&) {};
  const data::DatasetIndex index = data::scan_dataset(root, split, options);
  std::vector<FrameTruth> out;
  for (const data::Sequence& seq : index.sequences)
    for (const data::FrameFiles& f : seq.frames) {
      if (f.gt.empty()) continue;
      FrameTruth t;
      t.sequence = seq.name;
      t.id = f.id;
      t.gt = data::read_ground_truth(f.gt);
      t.frame = t.gt.frame;
      PONY_CHECK(t.gt.keypoints_2d.size() == size_t(data::kNumKeypoints) &&
                     t.gt.keypoints_3d.size() == size_t(data::kNumKeypoints),
                 "load_split_truth: ", f.gt.string(), ": keypoints_2d/keypoints_3d hold ", t.gt.keypoints_2d.size(), "/",
                 t.gt.keypoints_3d.size(), " entries, expected ", data::kNumKeypoints);
      t.mask_path = f.mask;
      t.mask = data::read_image_grey(f.mask);
      PONY_CHECK(t.mask.rows == t.gt.image_size && t.mask.cols == t.gt.image_size, "load_split_truth: ",
                 f.mask.string(), " is ", t.mask.cols, "x", t.mask.rows, " but its _gt.json says image_size ",
                 t.gt.image_size);
      out.push_back(std::move(t));
    }
  PONY_CHECK(!out.empty(), "load_split_truth: ", (root / split).string(), " has no frame with a _gt.json");
  return out;
}

std::vector<FramePrediction> align_predictions(const std::vector<FramePrediction>& predictions,
                                               const std::vector<FrameTruth>& truths) {
  std::map<std::pair<std::string, int64_t>, size_t> by_key;
  for (size_t i = 0; i < predictions.size(); ++i) {
    const auto key = std::make_pair(predictions[i].sequence, predictions[i].frame);
    PONY_CHECK(by_key.emplace(key, i).second, "align_predictions: two predictions for frame ",
               frame_key(key.first, key.second));
  }
  std::vector<FramePrediction> out;
  out.reserve(truths.size());
  for (const FrameTruth& t : truths) {
    auto it = by_key.find({t.sequence, t.frame});
    PONY_CHECK(it != by_key.end(), "align_predictions: no prediction for ground-truth frame ",
               frame_key(t.sequence, t.frame));
    out.push_back(predictions[it->second]);
    by_key.erase(it);
  }
  PONY_CHECK(by_key.empty(), "align_predictions: prediction for ", frame_key(by_key.begin()->first.first,
             by_key.begin()->first.second), " has no ground truth (", by_key.size(), " such predictions)");
  return out;
}

void check_aligned(const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                   const char* what) {
  PONY_CHECK(predictions.size() == truths.size(), what, ": ", predictions.size(), " predictions for ", truths.size(),
             " ground-truth frames");
  for (size_t i = 0; i < truths.size(); ++i)
    PONY_CHECK(predictions[i].sequence == truths[i].sequence && predictions[i].frame == truths[i].frame, what,
               ": prediction ", i, " is frame ", frame_key(predictions[i].sequence, predictions[i].frame),
               " but ground truth ", i, " is ", frame_key(truths[i].sequence, truths[i].frame),
               " (use align_predictions)");
}

void check_prediction(const FramePrediction& p, const char* what, bool need_joints) {
  const std::string key = frame_key(p.sequence, p.frame);
  PONY_CHECK(!p.vertices_cam.empty() && p.vertices_cam.size() % 3 == 0, what, ": prediction ", key,
             ": vertices_cam holds ", p.vertices_cam.size(), " values, expected a non-empty multiple of 3 ([V,3])");
  PONY_CHECK(!p.faces.empty() && p.faces.size() % 3 == 0, what, ": prediction ", key, ": faces holds ", p.faces.size(),
             " indices, expected a non-empty multiple of 3 ([F,3])");
  const int64_t V = int64_t(p.vertices_cam.size() / 3);
  for (size_t i = 0; i < p.faces.size(); ++i)
    PONY_CHECK(p.faces[i] >= 0 && p.faces[i] < V, what, ": prediction ", key, ": faces[", i, "] = ", p.faces[i],
               " not in [0, ", V, ")");
  for (size_t i = 0; i < p.vertices_cam.size(); ++i)
    PONY_CHECK(std::isfinite(p.vertices_cam[i]), what, ": prediction ", key, ": vertices_cam[", i, "] is not finite");
  PONY_CHECK(p.fov_y_deg > 0 && p.fov_y_deg < 180, what, ": prediction ", key, ": fov_y_deg ", p.fov_y_deg,
             " not in (0, 180)");
  PONY_CHECK(p.image_size > 0, what, ": prediction ", key, ": image_size ", p.image_size, " must be positive");
  if (need_joints) {
    PONY_CHECK(!p.joints_cam.empty() && p.joints_cam.size() % 3 == 0, what, ": prediction ", key,
               ": joints_cam holds ", p.joints_cam.size(), " values, expected a non-empty multiple of 3 ([J,3])");
    for (size_t i = 0; i < p.joints_cam.size(); ++i)
      PONY_CHECK(std::isfinite(p.joints_cam[i]), what, ": prediction ", key, ": joints_cam[", i, "] is not finite");
  }
}

}  // namespace pony::eval

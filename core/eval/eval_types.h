// eval_types.h: the records the metrics of core/eval compare: one predicted frame (what the model
// gives, in its own camera) and one ground-truth frame (a frame of a DATA.md split with _gt.json).
//
// Conventions: camera coordinates have OpenGL axes (x right, y up, looking down -z); pixels are
// DATA.md's (continuous, (0, 0) the top-left corner of the S x S crop, centres at +0.5).
// Shapes: vertices_cam [V,3], faces [F,3] (indices into the vertices), joints_cam [J,3], all
// row-major. A prediction is matched to its truth by (sequence, frame), where `sequence` is the
// sequence directory name and `frame` the "frame" field of _gt.json (also the box's frame id).
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/data/dataset_format.h"

namespace pony::eval {

struct FramePrediction {
  std::string sequence;
  int64_t frame = 0;
  std::vector<float> vertices_cam;  // [V,3] posed mesh, camera coordinates
  std::vector<int32_t> faces;       // [F,3]
  double fov_y_deg = 25;            // vertical fov of the predicted camera
  int image_size = 256;             // the crop the prediction is rendered into
  cv::Mat mask;                     // optional CV_8UC1 image_size^2 coverage mask (255 = covered)
  std::vector<float> joints_cam;    // [J,3] posed bone joints (or bone midpoints)
  double azimuth_deg = 0;           // predicted camera yaw around the animal (azimuth.h)
  std::vector<float> angles;        // [20,3] bone angles in radians; empty while articulation is off
};

struct FrameTruth {
  std::string sequence;  // directory name
  std::string id;        // the <id> file prefix
  int64_t frame = 0;     // gt.frame
  data::GroundTruth gt;
  cv::Mat mask;          // CV_8UC1 as stored (foreground > data::kMaskForegroundByte)
  std::filesystem::path mask_path;
};

// Every frame with ground truth of root/split, in sequence then frame order (data::scan_dataset;
// features are not needed). Throws pony::Error naming the file when a _gt.json or mask is
// unreadable, when a ground truth does not hold 17 keypoints, or when the split has no ground truth.
std::vector<FrameTruth> load_split_truth(const std::filesystem::path& root, const std::string& split);

// The predictions reordered to match `truths` one to one. Throws pony::Error naming the
// (sequence, frame) of a truth without prediction, of a prediction without truth, or of a duplicate.
std::vector<FramePrediction> align_predictions(const std::vector<FramePrediction>& predictions,
                                               const std::vector<FrameTruth>& truths);

// Throws pony::Error (naming `what`, the index and both keys) unless predictions[i] and truths[i]
// have the same (sequence, frame) for every i and the counts agree.
void check_aligned(const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                   const char* what);

// Throws pony::Error naming `what` and the frame unless the prediction's arrays are well formed
// (non-empty vertices and faces, sizes multiples of 3, indices in range, finite values, fov in
// (0, 180), image_size > 0; joints only when need_joints).
void check_prediction(const FramePrediction& p, const char* what, bool need_joints);

// "sequence/frame", for messages.
std::string frame_key(const std::string& sequence, int64_t frame);

}  // namespace pony::eval

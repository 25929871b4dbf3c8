// keypoint_transfer.h: keypoint-transfer PCK (REFERENCE.md section 11) between frames of one split.
//
// Definition, for a (source, target) pair of different frames and a keypoint type k visible in
// both ground truths (keypoints_2d[k][2] = 1):
//   - v* = the source prediction's visible vertex (MeshCamera::visible_vertices: Embree ray cast
//     from the camera centre) whose projection is nearest, in crop pixels, to the source's
//     ground-truth keypoint k;
//   - the transferred point is v*'s projection in the target prediction (the same vertex index);
//   - error = |transferred - target keypoint k| / max(w, h), where (w, h) is the extent of the
//     target's ground-truth keypoint box: the bounding box of all 17 keypoints_2d of the target
//     (visible or not, since the synthetic truth projects every keypoint; the analogue of the
//     PASCAL object box of the reference, pad = 0);
//   - correct when error < threshold (0.1). A source prediction with no visible vertex, or a
//     transferred vertex behind the target camera, counts as wrong.
// Pairs are drawn uniformly, with replacement, from ordered pairs of distinct frames of the split
// (std::mt19937_64 seeded with `seed`, std::uniform_int_distribution). PCK = the mean over
// keypoint types (with at least one counted pair) of the fraction correct for that type.
// Source and target meshes must share the vertex indexing (one template mesh, as the model's).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "core/data/dataset_format.h"
#include "core/eval/eval_types.h"

namespace pony::eval {

// Index of the visible vertex whose projection (uv [V,2]) is nearest to (u, v); -1 if none is
// visible. Ties go to the lower index.
int64_t nearest_visible_vertex(const std::vector<double>& uv, const std::vector<uint8_t>& visible, double u, double v);

// max(w, h) of the bounding box of keypoints (u, v, visible) in pixels; throws naming `what`
// when the box is degenerate (all keypoints at one point) or a value is not finite.
double keypoint_box_size(const std::vector<std::array<double, 3>>& keypoints, const char* what);

struct PckOptions {
  int pairs = 10000;
  uint64_t seed = 0;
  double threshold = 0.1;
};

struct PckResult {
  double pck = 0;
  std::array<double, data::kNumKeypoints> per_keypoint{};  // fraction correct; NaN: no counted pair
  std::array<int64_t, data::kNumKeypoints> counted{};      // visible-in-both pairs per type
  int pairs = 0;                                           // pairs drawn
  int64_t keypoint_pairs = 0;                              // sum of `counted`
  int keypoint_types = 0;                                  // types averaged into pck
  int frames = 0;
};

// predictions[i] must be truths[i]'s frame (check_aligned); at least 2 frames; every prediction
// has the same number of vertices. Throws pony::Error naming what is wrong.
PckResult keypoint_transfer_pck(const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                                const PckOptions& options = {});

}  // namespace pony::eval

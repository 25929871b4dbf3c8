// keypoint_transfer.cpp: keypoint-transfer PCK (keypoint_transfer.h). The nearest visible vertex
// depends only on the source frame and keypoint type, so it is found once per frame, not per pair.
#include "core/eval/keypoint_transfer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "autodiff/error.h"
#include "core/eval/mesh_camera.h"

namespace pony::eval {

int64_t nearest_visible_vertex(const std::vector<double>& uv, const std::vector<uint8_t>& visible, double u, double v) {
  PONY_CHECK(uv.size() == 2 * visible.size(), "nearest_visible_vertex: uv holds ", uv.size(), " values for ",
             visible.size(), " visibility flags (expected [V,2] and [V])");
  int64_t best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < visible.size(); ++i) {
    if (!visible[i]) continue;
    const double du = uv[2 * i] - u, dv = uv[2 * i + 1] - v, d = du * du + dv * dv;
    if (d < best_d) {
      best_d = d;
      best = int64_t(i);
    }
  }
  return best;
}

double keypoint_box_size(const std::vector<std::array<double, 3>>& keypoints, const char* what) {
  PONY_CHECK(!keypoints.empty(), what, ": no keypoints for the box");
  double u0 = std::numeric_limits<double>::infinity(), v0 = u0, u1 = -u0, v1 = -u0;
  for (size_t k = 0; k < keypoints.size(); ++k) {
    PONY_CHECK(std::isfinite(keypoints[k][0]) && std::isfinite(keypoints[k][1]), what, ": keypoints_2d[", k,
               "] is not finite");
    u0 = std::min(u0, keypoints[k][0]);
    u1 = std::max(u1, keypoints[k][0]);
    v0 = std::min(v0, keypoints[k][1]);
    v1 = std::max(v1, keypoints[k][1]);
  }
  const double s = std::max(u1 - u0, v1 - v0);
  PONY_CHECK(s > 0, what, ": the keypoint box is degenerate (all keypoints at one pixel)");
  return s;
}

PckResult keypoint_transfer_pck(const std::vector<FramePrediction>& predictions, const std::vector<FrameTruth>& truths,
                                const PckOptions& options) {
  check_aligned(predictions, truths, "keypoint_transfer_pck");
  PONY_CHECK(truths.size() >= 2, "keypoint_transfer_pck: need at least 2 frames for pairs, got ", truths.size());
  PONY_CHECK(options.pairs > 0, "keypoint_transfer_pck: pairs ", options.pairs, " must be positive");
  PONY_CHECK(options.threshold > 0, "keypoint_transfer_pck: threshold ", options.threshold, " must be positive");
  constexpr int K = data::kNumKeypoints;
  const size_t n = truths.size();
  const size_t V = predictions[0].vertices_cam.size() / 3;

  // Per frame: vertex projections, the nearest visible vertex of each keypoint, the box size.
  std::vector<std::vector<double>> uv(n);
  std::vector<std::array<int64_t, K>> nearest(n);
  std::vector<double> box(n);
  for (size_t i = 0; i < n; ++i) {
    const FramePrediction& p = predictions[i];
    const FrameTruth& t = truths[i];
    const std::string key = frame_key(t.sequence, t.frame);
    check_prediction(p, "keypoint_transfer_pck", false);
    PONY_CHECK(p.vertices_cam.size() / 3 == V, "keypoint_transfer_pck: prediction ", key, " has ",
               p.vertices_cam.size() / 3, " vertices but ", frame_key(predictions[0].sequence, predictions[0].frame),
               " has ", V, " (transfer needs one vertex indexing)");
    PONY_CHECK(t.gt.keypoints_2d.size() == size_t(K), "keypoint_transfer_pck: ground truth ", key, " holds ",
               t.gt.keypoints_2d.size(), " keypoints_2d, expected ", K);
    PONY_CHECK(p.image_size == t.gt.image_size, "keypoint_transfer_pck: prediction ", key, " has image_size ",
               p.image_size, " but its ground truth ", t.gt.image_size);
    const MeshCamera mesh(p.vertices_cam, p.faces, p.fov_y_deg, p.image_size);
    uv[i] = mesh.projections();
    const std::vector<uint8_t> visible = mesh.visible_vertices();
    for (int k = 0; k < K; ++k)
      nearest[i][size_t(k)] = nearest_visible_vertex(uv[i], visible, t.gt.keypoints_2d[size_t(k)][0],
                                                     t.gt.keypoints_2d[size_t(k)][1]);
    const std::string what = "keypoint_transfer_pck: ground truth " + key;
    box[i] = keypoint_box_size(t.gt.keypoints_2d, what.c_str());
  }

  PckResult r;
  r.frames = int(n);
  r.pairs = options.pairs;
  std::array<int64_t, K> correct{};
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<size_t> pick_source(0, n - 1), pick_other(0, n - 2);
  for (int pair = 0; pair < options.pairs; ++pair) {
    const size_t s = pick_source(rng);
    size_t t = pick_other(rng);
    if (t >= s) ++t;
    const auto& ks = truths[s].gt.keypoints_2d;
    const auto& kt = truths[t].gt.keypoints_2d;
    for (int k = 0; k < K; ++k) {
      if (ks[size_t(k)][2] < 0.5 || kt[size_t(k)][2] < 0.5) continue;
      ++r.counted[size_t(k)];
      const int64_t v = nearest[s][size_t(k)];
      if (v < 0) continue;
      const double u = uv[t][size_t(2 * v)], w = uv[t][size_t(2 * v + 1)];
      if (!std::isfinite(u)) continue;
      const double err = std::hypot(u - kt[size_t(k)][0], w - kt[size_t(k)][1]) / box[t];
      if (err < options.threshold) ++correct[size_t(k)];
    }
  }
  double sum = 0;
  for (int k = 0; k < K; ++k) {
    r.keypoint_pairs += r.counted[size_t(k)];
    if (r.counted[size_t(k)] == 0) {
      r.per_keypoint[size_t(k)] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    r.per_keypoint[size_t(k)] = double(correct[size_t(k)]) / double(r.counted[size_t(k)]);
    sum += r.per_keypoint[size_t(k)];
    ++r.keypoint_types;
  }
  PONY_CHECK(r.keypoint_types > 0, "keypoint_transfer_pck: no keypoint was visible in both frames of any of the ",
             options.pairs, " pairs");
  r.pck = sum / r.keypoint_types;
  return r;
}

}  // namespace pony::eval

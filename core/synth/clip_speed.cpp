// clip_speed.cpp: the paw-based ground speed estimate of clip_speed.h.
#include "core/synth/clip_speed.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace pony::data {

namespace {

constexpr double kContactTolerance = 0.006;  // of the rest height
constexpr double kMinContact = 0.25;        // of the loop
constexpr double kMaxForward = 0.02;        // body lengths per second of net forward paw motion

int keypoint_index(const char* name) {
  for (int k = 0; k < kNumKeypoints; ++k)
    if (std::string(kKeypointNames[size_t(k)]) == name) return k;
  return -1;
}

}  // namespace

ClipSpeedEstimate estimate_clip_ground_speed(const AnimalRig& rig, const MotionClip& clip) {
  ClipSpeedEstimate est;
  if (clip.num_frames < 2 || clip.duration_ms() <= 0 || clip.num_bones != rig.num_bones() || rig.num_vertices() == 0)
    return est;
  int paws[4];
  const char* names[4] = {"left_front_paw", "right_front_paw", "left_back_paw", "right_back_paw"};
  for (int i = 0; i < 4; ++i)
    if ((paws[i] = keypoint_index(names[i])) < 0) return est;

  // Body axes: canonical_rotation rows map model space to (lateral, up, head).
  const auto& R = rig.canonical_rotation;
  double lo_y = std::numeric_limits<double>::infinity(), hi_y = -lo_y, lo_z = lo_y, hi_z = -lo_y;
  for (int64_t v = 0; v < rig.num_vertices(); ++v) {
    const float* p = &rig.positions[size_t(3 * v)];
    const double y = R[3] * p[0] + R[4] * p[1] + R[5] * p[2], z = R[6] * p[0] + R[7] * p[1] + R[8] * p[2];
    lo_y = std::min(lo_y, y), hi_y = std::max(hi_y, y), lo_z = std::min(lo_z, z), hi_z = std::max(hi_z, z);
  }
  const double height = hi_y - lo_y, length = hi_z - lo_z;
  if (!(height > 0) || !(length > 0)) return est;

  // Paw (height, head-axis position) per sample over one loop; sample n equals sample 0.
  const int n = 2 * (clip.num_frames - 1);
  const double dt_ms = clip.duration_ms() / n;
  std::vector<std::array<std::array<double, 2>, 4>> paw(size_t(n) + 1);
  for (int s = 0; s <= n; ++s) {
    const auto kps = pose_keypoints(rig, skinning_matrices(rig, clip.sample(s == n ? 0.0 : s * dt_ms)));
    for (int i = 0; i < 4; ++i) {
      const auto& p = kps[size_t(paws[i])];
      paw[size_t(s)][size_t(i)] = {R[3] * p[0] + R[4] * p[1] + R[5] * p[2], R[6] * p[0] + R[7] * p[1] + R[8] * p[2]};
    }
  }
  // Per paw: its lowest height over the loop; it is planted over a step when it stays near that.
  double ground[4];
  for (int i = 0; i < 4; ++i) {
    ground[i] = std::numeric_limits<double>::infinity();
    for (const auto& s : paw) ground[i] = std::min(ground[i], s[size_t(i)][0]);
  }
  est.ground_height = *std::min_element(ground, ground + 4);
  std::vector<double> speeds[4];
  int contact_steps = 0;
  for (int s = 0; s < n; ++s) {
    bool any = false;
    for (int i = 0; i < 4; ++i) {
      const auto& a = paw[size_t(s)][size_t(i)];
      const auto& b = paw[size_t(s + 1)][size_t(i)];
      if (std::max(a[0], b[0]) - ground[i] > kContactTolerance * height) continue;
      speeds[i].push_back(-(b[1] - a[1]) / (dt_ms * 1e-3));
      any = true;
    }
    contact_steps += any;
  }
  est.contact_fraction = double(contact_steps) / n;
  if (est.contact_fraction < kMinContact) return est;
  // Per paw the median, then the mean over the paws that touch down (see clip_speed.h).
  double sum = 0;
  int planted_paws = 0;
  for (auto& v : speeds) {
    if (v.empty()) continue;
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
    sum += v[v.size() / 2];
    ++planted_paws;
  }
  const double speed = sum / planted_paws;
  if (!std::isfinite(speed) || speed < -kMaxForward * length) return est;
  est.ground_speed = std::max(0.0, speed);
  est.ok = true;
  return est;
}

}  // namespace pony::data

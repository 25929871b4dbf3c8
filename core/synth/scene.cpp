// scene.cpp: drawing a sequence's scene and the root motion of scene.h.
//
// Camera azimuths are drawn so that the animal is mostly seen from the side and three-quarter
// views (as in casual footage); the static camera is set across the animal's path so that it
// walks through the frame. Every draw comes from one pony::Rng seeded by the sequence, in a fixed
// order, so a scene is a pure function of (options, clips, seed).
#include "core/synth/scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "autodiff/error.h"

namespace pony::data {

namespace {

double draw(Rng& rng, const Range& r) { return rng.uniform(r.lo, r.hi); }
int draw_index(Rng& rng, size_t n) { return int(std::min<uint64_t>(rng.next_u64() % n, n - 1)); }

// A clip index, still clips weighted by `still_weight` against 1 for the others (uniform when
// every clip has weight 0).
size_t draw_clip(Rng& rng, const std::vector<std::string>& clips, double still_weight) {
  std::vector<double> w(clips.size());
  double total = 0;
  for (size_t i = 0; i < clips.size(); ++i) total += w[i] = is_still_clip(clips[i]) ? still_weight : 1.0;
  const double u = rng.uniform();
  if (!(total > 0)) return std::min(size_t(u * double(clips.size())), clips.size() - 1);
  double acc = 0;
  for (size_t i = 0; i < clips.size(); ++i)
    if (w[i] > 0 && u * total < (acc += w[i])) return i;
  for (size_t i = clips.size(); i-- > 0;)
    if (w[i] > 0) return i;
  return 0;
}

Eigen::Matrix3d yaw_matrix(double h) {
  return Eigen::AngleAxisd(h, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

}  // namespace

const char* camera_mode_name(CameraMode m) {
  switch (m) {
    case CameraMode::kOrbit: return "orbit";
    case CameraMode::kFollow: return "follow";
    case CameraMode::kStatic: return "static";
  }
  return "?";
}

const char* background_kind_name(BackgroundKind k) {
  switch (k) {
    case BackgroundKind::kSolid: return "solid";
    case BackgroundKind::kNoise: return "noise";
    case BackgroundKind::kImage: return "image";
  }
  return "?";
}

double gait_speed(const std::string& clip) {
  // Order matters: "trot" before "walk" would not matter, but "gallop" must win over "run" etc.
  static const std::pair<const char*, double> kSpeeds[] = {
      {"gallop", 3.2}, {"canter", 2.0}, {"run", 2.6}, {"trot", 1.3}, {"walk", 0.6},
      {"graze", 0.08}, {"eat", 0.0},   {"idle", 0.0}, {"stand", 0.0}, {"death", 0.0}};
  for (const auto& [name, speed] : kSpeeds)
    if (clip.find(name) != std::string::npos) return speed;
  return 0.3;
}

bool is_still_clip(const std::string& clip) {
  for (const char* name : {"idle", "graze", "eat", "stand", "rest"})
    if (clip.find(name) != std::string::npos) return true;
  return false;
}

Scene draw_scene(const SceneOptions& o, const std::vector<std::vector<std::string>>& clips_per_asset,
                 uint64_t sequence_seed) {
  PONY_CHECK(!clips_per_asset.empty(), "draw_scene: no assets");
  PONY_CHECK(!o.camera_modes.empty() && !o.backgrounds.empty(), "draw_scene: no camera modes or backgrounds to draw from");
  PONY_CHECK(o.still_clip_weight >= 0 && std::isfinite(o.still_clip_weight), "draw_scene: still_clip_weight ",
             o.still_clip_weight, " is not >= 0");
  Rng rng(sequence_seed);
  Scene s;
  s.seed = sequence_seed;
  s.asset = draw_index(rng, clips_per_asset.size());
  const auto& clips = clips_per_asset[size_t(s.asset)];
  PONY_CHECK(!clips.empty(), "draw_scene: asset ", s.asset, " has no clips");
  s.clip = clips[draw_clip(rng, clips, o.still_clip_weight)];
  s.clip_seed = rng.next_u64();
  s.clip_offset_ms = rng.uniform(0, 4000);

  s.camera = o.camera_modes[size_t(draw_index(rng, o.camera_modes.size()))];
  s.distance = draw(rng, o.distance);
  s.elevation_deg = draw(rng, o.elevation_deg);
  s.fov_deg = draw(rng, o.fov_deg);
  const double side = rng.uniform() < 0.5 ? -1.0 : 1.0;
  s.target_height = rng.uniform(0.4, 0.6);
  switch (s.camera) {
    case CameraMode::kOrbit:
      s.azimuth_deg = rng.uniform(0, 360);
      s.azimuth_rate_deg = side * rng.uniform(15, 45);
      break;
    case CameraMode::kFollow:
      s.azimuth_deg = side * rng.uniform(60, 160);  // beside to behind
      s.azimuth_rate_deg = rng.uniform(3, 12);
      break;
    case CameraMode::kStatic:
      s.azimuth_deg = side * rng.uniform(55, 125);  // across the path
      s.azimuth_rate_deg = 0;
      break;
  }
  s.heading_rad = rng.uniform(-M_PI, M_PI);
  s.yaw_rate = rng.uniform(-0.15, 0.15);
  s.clip_rate = rng.uniform(0.85, 1.15);
  s.speed = gait_speed(s.clip) * s.clip_rate;

  s.background = o.backgrounds[size_t(draw_index(rng, o.backgrounds.size()))];
  for (auto& c : s.background_colour) c = uint8_t(rng.uniform(20, 235));
  if (s.background == BackgroundKind::kImage) {
    PONY_CHECK(o.num_background_images > 0, "draw_scene: image backgrounds requested but no images given");
    s.background_image = draw_index(rng, size_t(o.num_background_images));
  }
  // Light from above, anywhere around.
  const double la = rng.uniform(0, 2 * M_PI), le = rng.uniform(20, 75) * M_PI / 180;
  s.light_direction = {std::cos(le) * std::sin(la), std::sin(le), std::cos(le) * std::cos(la)};
  s.ambient = draw(rng, o.ambient);
  s.diffuse = std::max(0.0, (1.05 - s.ambient) * rng.uniform(0.85, 1.15));
  s.coat_seed = rng.next_u64();
  return s;
}

BodyFrame body_frame(const AnimalRig& rig) {
  PONY_CHECK(rig.num_vertices() > 0, "body_frame: rig '", rig.name, "' has no vertices");
  Eigen::Matrix3d R;
  for (int i = 0; i < 9; ++i) R(i / 3, i % 3) = rig.canonical_rotation[size_t(i)];
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (int64_t v = 0; v < rig.num_vertices(); ++v) {
    const Eigen::Vector3d p = R * Eigen::Vector3d(rig.positions[size_t(3 * v)], rig.positions[size_t(3 * v + 1)],
                                                  rig.positions[size_t(3 * v + 2)]);
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  BodyFrame b;
  b.length = std::max(1e-6, hi.z() - lo.z());
  b.height = std::max(1e-6, hi.y() - lo.y());
  b.model_to_body.topLeftCorner<3, 3>() = R;
  b.model_to_body.topRightCorner<3, 1>() = Eigen::Vector3d(-0.5 * (lo.x() + hi.x()), -lo.y(), -0.5 * (lo.z() + hi.z()));
  return b;
}

double root_speed(const Scene& s, const BodyFrame& body, double ground_speed) {
  return ground_speed / body.length * s.clip_rate;
}

double clip_time_ms(const Scene& s, double t) { return s.clip_offset_ms + 1000.0 * t * s.clip_rate; }

double root_heading(const Scene& s, double t) { return s.heading_rad + s.yaw_rate * t; }

Eigen::Vector3d root_position(const Scene& s, const BodyFrame& body, double t) {
  const double v = s.speed * body.length, h0 = s.heading_rad, w = s.yaw_rate;
  // Integral of v (sin h(t), 0, cos h(t)) with h(t) = h0 + w t.
  if (std::abs(w) < 1e-9) return {v * t * std::sin(h0), 0, v * t * std::cos(h0)};
  return {v / w * (std::cos(h0) - std::cos(h0 + w * t)), 0, v / w * (std::sin(h0 + w * t) - std::sin(h0))};
}

Eigen::Matrix4d root_transform(const Scene& s, const BodyFrame& body, double t) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = yaw_matrix(root_heading(s, t));
  m.topRightCorner<3, 1>() = root_position(s, body, t);
  return m * body.model_to_body;
}

}  // namespace pony::data

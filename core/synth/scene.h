// scene.h: the random scene of one synthetic sequence (asset, clip, camera mode and path
// parameters, background, light, root motion), drawn from SceneOptions by a generator seeded per
// sequence, and the animal's root motion over time.
//
// Root speed: draw_scene sets a provisional speed from the gait_speed table; the driver replaces it
// by the clip's ground speed (asset_source.h) times clip_rate, the playback rate of the clip, so
// that planted paws stay put while the clip plays faster or slower.
//
// Units: distances are in body lengths of the asset (its rest-pose extent along the head axis),
// so that one set of options suits a 0.5 m dog and a 6 m giraffe; angles in degrees; times in s.
// World: y up, ground at y = 0; heading h points the animal's head along (sin h, 0, cos h).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "autodiff/tensor.h"
#include "core/data/animal_rig.h"

namespace pony::data {

enum class CameraMode { kOrbit, kFollow, kStatic };
enum class BackgroundKind { kSolid, kNoise, kImage };
const char* camera_mode_name(CameraMode mode);
const char* background_kind_name(BackgroundKind kind);

struct Range {
  double lo = 0, hi = 0;
};

struct SceneOptions {
  std::vector<CameraMode> camera_modes{CameraMode::kOrbit, CameraMode::kFollow, CameraMode::kStatic};
  Range distance{2.2, 3.5};     // camera to animal (static: to the middle of its path), body lengths
  Range elevation_deg{3, 30};   // camera above the horizon of the target
  Range fov_deg{20, 40};        // vertical fov of the full-frame camera
  Range ambient{0.35, 0.65};    // light: ambient in this range, diffuse = (1.05 - ambient) * U(0.85, 1.15)
  std::vector<BackgroundKind> backgrounds{BackgroundKind::kSolid, BackgroundKind::kNoise};
  int num_background_images = 0;  // images available for kImage
  // Idle and graze clips (is_still_clip) are drawn this many times as often as a locomotion clip.
  double still_clip_weight = 1.0 / 3;
  int frames = 16;
  double fps = 10;
};

struct Scene {
  uint64_t seed = 0;  // of the sequence; sub-generators (clip variation, noise) derive from it
  int asset = 0;      // index into the split's assets
  std::string clip;
  uint64_t clip_seed = 0;
  double clip_offset_ms = 0;  // start phase in the clip
  double clip_rate = 1;       // clip time per scene time

  CameraMode camera = CameraMode::kOrbit;
  double distance = 3, elevation_deg = 15, fov_deg = 30;
  double azimuth_deg = 90;        // camera around the target, relative to the animal's heading at t = 0
  double azimuth_rate_deg = 0;    // orbit: sweep rate (deg/s); follow: amplitude of a slow sway
  double target_height = 0.5;     // aim point above the ground, in units of the rest-pose height

  double heading_rad = 0, yaw_rate = 0;  // animal's heading and its turn rate (rad/s)
  double speed = 0;                      // forward speed, body lengths per second (see above)

  BackgroundKind background = BackgroundKind::kSolid;
  std::array<uint8_t, 3> background_colour{128, 128, 128};
  int background_image = -1;
  std::array<double, 3> light_direction{0, 1, 0};  // unit, toward the light, world
  double ambient = 0.5, diffuse = 0.5;
  uint64_t coat_seed = 0;  // picks the asset's texture variant, where it has several
};

// Forward speed of a gait in body lengths per second (walk 0.6, trot 1.3, canter 2.0, gallop 3.2,
// graze 0.08, idle 0; matched on the clip name, e.g. "horse_walk_fast" -> walk).
double gait_speed(const std::string& clip_name);
// Clips that stand (nearly) still: names holding idle, graze, eat, stand or rest.
bool is_still_clip(const std::string& clip_name);

// Draws a scene. clips_per_asset[a] lists the clips asset a can play (non-empty).
Scene draw_scene(const SceneOptions& options, const std::vector<std::vector<std::string>>& clips_per_asset,
                 uint64_t sequence_seed);

// The asset's size, from its rest pose.
struct BodyFrame {
  double length = 1;  // rest extent along the head axis (metres of the asset)
  double height = 1;  // rest extent along y
  Eigen::Matrix4d model_to_body = Eigen::Matrix4d::Identity();  // head along +z, centred over the origin, feet on y = 0
};
BodyFrame body_frame(const AnimalRig& rig);

// The root speed (body lengths per second) for a clip with this ground speed (model units per
// second at clip_rate 1): what keeps planted paws from sliding at the scene's clip_rate.
double root_speed(const Scene& scene, const BodyFrame& body, double ground_speed);
// The clip time (ms) at scene time t (s).
double clip_time_ms(const Scene& scene, double t);

// Root position on the ground (metres) and heading at time t.
Eigen::Vector3d root_position(const Scene& scene, const BodyFrame& body, double t);
double root_heading(const Scene& scene, double t);
// World-from-model transform of the animal at time t.
Eigen::Matrix4d root_transform(const Scene& scene, const BodyFrame& body, double t);

}  // namespace pony::data

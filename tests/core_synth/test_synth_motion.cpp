// test_synth_motion.cpp: root motion without foot sliding (the clip's ground speed: procedural
// gaits exactly, 0 A.D. clips estimated from the paws), and the clip mix of draw_scene.
//
// Foot slide: the paw keypoints of a whole sequence are followed in the world at 200 Hz; a stance
// is a run of samples with the paw within a small height of its lowest point, and its slide the
// largest horizontal distance the paw gets from where the stance began. The animal goes straight
// (yaw_rate 0): turning swings planted paws about the root, a slide of its own that speed cannot fix.
// The 0 A.D. tests skip when scripts/fetch-0ad has not filled the cache.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>

#include "core/synth/asset_source.h"
#include "core/synth/clip_speed.h"
#include "core/synth/gaits.h"
#include "core/synth/procedural_animal.h"
#include "core/synth/scene.h"
#include "core/zeroad/zeroad_animal.h"

namespace {

using namespace pony::data;

const int kPaws[4] = {7, 10, 13, 16};  // left_front, right_front, left_back, right_back (DATA.md order)

struct Slide {
  double max_slide = 0;   // largest distance of a planted paw from where its stance began, model units
  double mean_slide = 0;  // distance from touchdown to lift-off, mean over the stances, model units
  double travelled = 0;   // of the root, body lengths
  int stances = 0;
};

Slide planted_slide(const AnimalRig& rig, const MotionClip& clip, const Scene& scene, double seconds,
                    double tolerance) {
  const BodyFrame body = body_frame(rig);
  const int n = int(seconds * 200);
  std::vector<std::array<Eigen::Vector3d, 4>> paws(size_t(n) + 1);
  for (int s = 0; s <= n; ++s) {
    const double t = s / 200.0;
    const auto kps = pose_keypoints(rig, skinning_matrices(rig, clip.sample(clip_time_ms(scene, t))));
    const Eigen::Matrix4d m = root_transform(scene, body, t);
    for (int i = 0; i < 4; ++i) {
      const auto& p = kps[size_t(kPaws[i])];
      paws[size_t(s)][size_t(i)] = m.topLeftCorner<3, 3>() * Eigen::Vector3d(p[0], p[1], p[2]) + m.topRightCorner<3, 1>();
    }
  }
  Slide out;
  double net_sum = 0;
  auto horizontal = [](const Eigen::Vector3d& d) { return std::hypot(d.x(), d.z()); };
  for (int i = 0; i < 4; ++i) {
    double ground = 1e300;  // per paw: an artist's front and hind hooves rest at slightly different heights
    for (const auto& p : paws) ground = std::min(ground, p[size_t(i)].y());
    int start = -1;
    for (int s = 0; s <= n + 1; ++s) {
      const bool planted = s <= n && paws[size_t(s)][size_t(i)].y() - ground <= tolerance;
      if (!planted) {
        if (start >= 0) net_sum += horizontal(paws[size_t(s - 1)][size_t(i)] - paws[size_t(start)][size_t(i)]);
        start = -1;
        continue;
      }
      if (start < 0) {
        start = s;
        ++out.stances;
      }
      out.max_slide = std::max(out.max_slide, horizontal(paws[size_t(s)][size_t(i)] - paws[size_t(start)][size_t(i)]));
    }
  }
  out.mean_slide = out.stances ? net_sum / out.stances : 0;
  out.travelled = root_position(scene, body, seconds).norm() / body.length;
  return out;
}

Scene straight_scene(double clip_rate) {
  Scene s;
  s.heading_rad = 0.7;
  s.yaw_rate = 0;
  s.clip_rate = clip_rate;
  s.clip_offset_ms = 123;
  return s;
}

TEST(ClipSpeed, PawEstimateMatchesTheProceduralGaitSpeed) {
  for (uint64_t seed : {1ull, 2ull, 7ull}) {
    const AnimalRig rig = make_procedural_animal(seed);
    for (const std::string gait : {"walk", "trot", "canter", "gallop", "graze", "idle"}) {
      SCOPED_TRACE(rig.name + " " + gait);
      const GaitInfo info = gait_info(rig, gait, seed);
      const ClipSpeedEstimate e = estimate_clip_ground_speed(rig, make_gait_clip(rig, gait, seed));
      ASSERT_TRUE(e.ok) << "contact " << e.contact_fraction;
      if (gait == "idle") {
        EXPECT_LT(e.ground_speed, 1e-3 * body_frame(rig).length);
        EXPECT_EQ(info.ground_speed, 0);
      } else {
        EXPECT_GT(info.ground_speed, 0);
        EXPECT_NEAR(e.ground_speed, info.ground_speed, 0.03 * info.ground_speed);
      }
    }
  }
  // Lifting the whole animal high in every other frame leaves no paw on the ground for a quarter
  // of the loop (states are model-space, so every bone moves): no estimate.
  const AnimalRig rig = make_procedural_animal(1);
  MotionClip clip = make_gait_clip(rig, "walk", 1);
  for (size_t i = 0; i < clip.states.size(); ++i)
    if ((i / size_t(clip.num_bones)) % 2) clip.states[i].t[1] += 5.0f;
  EXPECT_FALSE(estimate_clip_ground_speed(rig, clip).ok);
}

// Procedural gaits at their ground speed. X = 2% of the gait's stride: a planted paw moves one
// stride back relative to the body, so a root speed off by e slides it by about e * stride (the
// table speeds the renderer used before slid them by 37-127% of the stride). What remains at the
// exact speed, about 1%, is the start and end of the swing that lie within the stance tolerance
// (0.1% of the body height) of the ground.
TEST(FootSlide, ProceduralPawsStayPlantedAtTheGroundSpeed) {
  const auto source = make_procedural_source("quadruped");
  for (uint64_t seed : {3ull, 11ull}) {
    const AnimalRig rig = source->load({"", seed});
    const BodyFrame body = body_frame(rig);
    for (const std::string gait : {"walk", "trot", "canter", "gallop"}) {
      SCOPED_TRACE(rig.name + " " + gait);
      const MotionClip clip = source->clip(rig, {rig.name, seed}, gait, seed);
      const GroundSpeed g = source->ground_speed(rig, {rig.name, seed}, gait, seed, clip);
      EXPECT_EQ(g.from, "gait");
      const double stride = gait_info(rig, gait, seed).stride;
      Scene now = straight_scene(1.1), before = straight_scene(1.0);
      now.speed = root_speed(now, body, g.speed);
      before.speed = gait_speed(gait);
      const double tol = 1e-3 * body.height;
      const Slide a = planted_slide(rig, clip, now, 12.0, tol), b = planted_slide(rig, clip, before, 12.0, tol);
      std::printf("[slide] %-15s %-6s stride %.3f  slide now %.4f (%.1f%%)  before %.4f (%.1f%%)  over %.1f body lengths\n",
                  rig.name.c_str(), gait.c_str(), stride, a.max_slide, 100 * a.max_slide / stride, b.max_slide,
                  100 * b.max_slide / stride, a.travelled);
      EXPECT_GT(a.travelled, 3.0);
      EXPECT_GT(a.stances, 8);
      EXPECT_LT(a.max_slide, 0.02 * stride);
    }
  }
}

// The 0 A.D. horse: estimated speeds order the gaits, idle stands still, and planted hooves move
// little. The artist's hooves do not move back at one speed while planted (the hind ones faster
// than the front ones, and each slows through its stance), so no root speed holds every hoof: the
// best constant speed (scanned) still leaves a mean stance slide of 6-19% of the stride (the
// hoof's range along the body over the loop; the 9-frame gallop is the worst). So X = 25% of the stride for the mean slide from
// touchdown to lift-off, and the estimate must come within 25% of the best speed's slide; the
// table speeds slid the walk's hooves by 65% of the stride.
TEST(FootSlide, ZeroAdHorsePawsStayPlanted) {
  const auto cache = zeroad_cache_dir();
  if (!zeroad_cache_ready(cache)) GTEST_SKIP() << "0 A.D. cache missing: run scripts/fetch-0ad";
  const auto source = make_zeroad_source(cache);
  const AssetRef ref{"horse", 0};
  const AnimalRig rig = source->load(ref);
  const BodyFrame body = body_frame(rig);
  double last = -1;
  for (const std::string name : {"horse_idle_01", "horse_walk", "horse_trot", "horse_gallop"}) {
    SCOPED_TRACE(name);
    const MotionClip clip = source->clip(rig, ref, name, 0);
    const GroundSpeed g = source->ground_speed(rig, ref, name, 0, clip);
    EXPECT_EQ(g.from, "paws");
    EXPECT_GT(g.speed, last);
    last = g.speed;
    if (name == "horse_idle_01") {
      EXPECT_LT(g.speed / body.length, 0.05);
      continue;
    }
    double zlo = 1e300, zhi = -1e300;
    for (int f = 0; f < clip.num_frames; ++f) {
      const auto kps = pose_keypoints(rig, skinning_matrices(rig, clip.sample(f * clip.frame_ms)));
      const double z = rig.to_canonical(kps[size_t(kPaws[0])])[2] / rig.canonical_scale;
      zlo = std::min(zlo, z), zhi = std::max(zhi, z);
    }
    const double stride = zhi - zlo;
    Scene now = straight_scene(0.9), before = straight_scene(1.0);
    now.speed = root_speed(now, body, g.speed);
    before.speed = gait_speed(name);
    const double tol = 0.01 * body.height, seconds = 10;
    const Slide a = planted_slide(rig, clip, now, seconds, tol), b = planted_slide(rig, clip, before, seconds, tol);
    double best = 1e300, best_factor = 0;
    for (double f = 0.5; f <= 2.0 + 1e-9; f += 0.1) {
      Scene q = now;
      q.speed = root_speed(q, body, f * g.speed);
      const double m = planted_slide(rig, clip, q, seconds, tol).mean_slide;
      if (m < best) best = m, best_factor = f;
    }
    std::printf("[slide] horse %-13s %.2f body lengths/s (table %.2f), stride %.3f: mean stance slide %.1f%% of the "
                "stride (table speed %.1f%%, best speed %.1f%% at %.1fx), largest %.1f%% (table %.1f%%), over %.1f "
                "body lengths\n",
                name.c_str(), g.speed / body.length, gait_speed(name), stride, 100 * a.mean_slide / stride,
                100 * b.mean_slide / stride, 100 * best / stride, best_factor, 100 * a.max_slide / stride,
                100 * b.max_slide / stride, a.travelled);
    EXPECT_GT(a.travelled, 3.0);
    EXPECT_GT(a.stances, 8);
    EXPECT_LT(a.mean_slide, 0.25 * stride);
    EXPECT_LE(a.mean_slide, 1.25 * best);
  }
}

TEST(Scene, StillClipsAreDrawnAThirdAsOften) {
  const std::vector<std::vector<std::string>> clips = {{"horse_walk", "horse_idle_01", "graze", "trot"}};
  SceneOptions o;
  auto still_share = [&](const SceneOptions& opts) {
    int still = 0;
    const int n = 6000;
    for (int i = 0; i < n; ++i) still += is_still_clip(draw_scene(opts, clips, uint64_t(i) * 7919 + 1).clip);
    return double(still) / n;
  };
  // Two still clips of weight 1/3 against two of weight 1: 2/3 / (2 + 2/3) = 1/4.
  EXPECT_NEAR(still_share(o), 0.25, 0.02);
  o.still_clip_weight = 1;
  EXPECT_NEAR(still_share(o), 0.5, 0.025);
  o.still_clip_weight = 0;
  EXPECT_EQ(still_share(o), 0.0);
  EXPECT_TRUE(is_still_clip("horse_idle_rest_a"));
  EXPECT_FALSE(is_still_clip("horse_gallop"));
}

TEST(Scene, MixedBackgroundsWithImagesAreEquallyLikely) {
  SceneOptions o;
  o.backgrounds = {BackgroundKind::kSolid, BackgroundKind::kNoise, BackgroundKind::kImage};
  o.num_background_images = 3;
  int counts[3] = {0, 0, 0}, image_counts[3] = {0, 0, 0};
  const int n = 6000;
  for (int i = 0; i < n; ++i) {
    const Scene s = draw_scene(o, {{"walk"}}, uint64_t(i) + 1000);
    ++counts[int(s.background)];
    if (s.background == BackgroundKind::kImage) ++image_counts[s.background_image];
  }
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(counts[k] / double(n), 1.0 / 3, 0.025) << background_kind_name(BackgroundKind(k));
    EXPECT_NEAR(image_counts[k] / double(counts[2]), 1.0 / 3, 0.05);
  }
}

}  // namespace

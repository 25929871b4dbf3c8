// Tests of make_gait_clip: every gait loops, the walk's footfall order, the gallop's flight, paws
// planted at the ground speed gait_info reports, nothing sinks into the ground, and skinning keeps
// the mesh coherent.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>

#include "autodiff/error.h"
#include "core/synth/gaits.h"
#include "core/synth/procedural_animal.h"

namespace pony::data {
namespace {

int keypoint(const char* name) {
  for (int k = 0; k < kNumKeypoints; ++k)
    if (std::string(kKeypointNames[k]) == name) return k;
  ADD_FAILURE() << "no keypoint " << name;
  return 0;
}
const char* kPaws[4] = {"left_back_paw", "left_front_paw", "right_back_paw", "right_front_paw"};  // LH LF RH RF

std::vector<RigidTransform> frame(const MotionClip& clip, int f) {
  return {clip.states.begin() + int64_t(f) * clip.num_bones, clip.states.begin() + int64_t(f + 1) * clip.num_bones};
}

double state_distance(const std::vector<RigidTransform>& a, const std::vector<RigidTransform>& b) {
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    for (int k = 0; k < 3; ++k) d = std::max(d, double(std::fabs(a[i].t[k] - b[i].t[k])));
    double dot = 0;
    for (int k = 0; k < 4; ++k) dot += double(a[i].q[k]) * b[i].q[k];
    const double s = dot < 0 ? -1 : 1;  // q and -q are the same rotation
    for (int k = 0; k < 4; ++k) d = std::max(d, std::fabs(a[i].q[k] - s * b[i].q[k]));
  }
  return d;
}

TEST(Gaits, NamesAndErrors) {
  const std::vector<std::string> expected{"walk", "trot", "canter", "gallop", "graze", "idle"};
  EXPECT_EQ(gait_names(), expected);
  const AnimalRig rig = make_procedural_animal(1);
  EXPECT_THROW(make_gait_clip(rig, "moonwalk", 1), pony::Error);
  EXPECT_THROW(make_gait_clip(rig, "walk", 1, 0.0), pony::Error);
  AnimalRig other = rig;
  other.bone_names[0] = "pelvis";  // not a procedural skeleton
  EXPECT_THROW(make_gait_clip(other, "walk", 1), pony::Error);
}

TEST(Gaits, EveryGaitLoopsAndIsDeterministic) {
  for (uint64_t seed : {0u, 9u}) {
    const AnimalRig rig = make_procedural_animal(seed);
    for (const auto& gait : gait_names()) {
      const MotionClip clip = make_gait_clip(rig, gait, seed);
      ASSERT_EQ(clip.num_bones, rig.num_bones());
      ASSERT_GE(clip.num_frames, 3) << gait;
      EXPECT_EQ(clip.name, gait);
      // The last frame is computed (not copied) at phase 1 and must equal the first.
      EXPECT_LT(state_distance(frame(clip, 0), frame(clip, clip.num_frames - 1)), 1e-5) << gait;
      EXPECT_LT(state_distance(clip.sample(0), clip.sample(clip.duration_ms())), 1e-5) << gait;
      // Across the seam the motion is no jerkier than elsewhere: the step into the loop point is
      // like its neighbours.
      double worst = 0;
      for (int f = 0; f + 1 < clip.num_frames; ++f) worst = std::max(worst, state_distance(frame(clip, f), frame(clip, f + 1)));
      const double seam = state_distance(clip.sample(clip.duration_ms() - 0.5 * clip.frame_ms), clip.sample(0.5 * clip.frame_ms));
      EXPECT_LE(seam, worst * 1.0001 + 1e-6) << gait;
      const MotionClip again = make_gait_clip(rig, gait, seed);
      EXPECT_EQ(state_distance(frame(clip, 1), frame(again, 1)), 0) << gait;
      for (const auto& s : clip.states) {
        double n = 0;
        for (float q : s.q) n += double(q) * q;
        ASSERT_NEAR(n, 1, 1e-5);
      }
    }
  }
}

// Fundamental-frequency phase of each paw's forward motion over one loop.
std::array<double, 4> paw_phases(const AnimalRig& rig, const MotionClip& clip) {
  std::array<std::complex<double>, 4> c{};
  const int n = clip.num_frames - 1;  // the last frame repeats the first
  for (int f = 0; f < n; ++f) {
    const auto kp = pose_keypoints(rig, skinning_matrices(rig, frame(clip, f)));
    for (int l = 0; l < 4; ++l) c[size_t(l)] += double(kp[keypoint(kPaws[l])][2]) * std::polar(1.0, -2 * M_PI * f / n);
  }
  std::array<double, 4> lag{};
  for (int l = 0; l < 4; ++l) {
    double d = -(std::arg(c[size_t(l)]) - std::arg(c[0])) / (2 * M_PI);
    lag[size_t(l)] = d - std::floor(d);
  }
  return lag;
}

TEST(Gaits, WalkFootfallOrder) {
  for (uint64_t seed : {2u, 11u, 23u}) {
    const AnimalRig rig = make_procedural_animal(seed);
    const auto lag = paw_phases(rig, make_gait_clip(rig, "walk", seed));
    EXPECT_NEAR(lag[1], 0.25, 0.03) << "LF follows LH by a quarter cycle; seed " << seed;
    EXPECT_NEAR(lag[2], 0.5, 0.03) << "RH; seed " << seed;
    EXPECT_NEAR(lag[3], 0.75, 0.03) << "RF; seed " << seed;
  }
  const AnimalRig rig = make_procedural_animal(5);
  const auto trot = paw_phases(rig, make_gait_clip(rig, "trot", 5));
  EXPECT_NEAR(std::min(trot[3], 1 - trot[3]), 0, 0.03) << "trot: LH with RF";
  EXPECT_NEAR(trot[1], 0.5, 0.03) << "trot: LF with RH";
  EXPECT_NEAR(trot[2], 0.5, 0.03);
}

TEST(Gaits, GallopHasAFlightPhaseAndWalkDoesNot) {
  for (uint64_t seed : {1u, 8u, 30u}) {
    const AnimalRig rig = make_procedural_animal(seed);
    const double lift = 1e-3 / rig.canonical_scale;
    auto flight_frames = [&](const std::string& gait) {
      const MotionClip clip = make_gait_clip(rig, gait, seed);
      int frames = 0;
      for (int f = 0; f < clip.num_frames; ++f) {
        const auto kp = pose_keypoints(rig, skinning_matrices(rig, frame(clip, f)));
        bool all_up = true;
        for (const char* paw : kPaws) all_up = all_up && kp[keypoint(paw)][1] > lift;
        frames += all_up;
      }
      return frames;
    };
    EXPECT_GT(flight_frames("gallop"), 0) << seed;
    EXPECT_EQ(flight_frames("walk"), 0) << seed;
    EXPECT_EQ(flight_frames("idle"), 0) << seed;
  }
}

TEST(Gaits, PlantedPawsMoveBackAtTheGroundSpeed) {
  for (const char* gait : {"walk", "trot", "gallop"}) {
    const AnimalRig rig = make_procedural_animal(6);
    const MotionClip clip = make_gait_clip(rig, gait, 6);
    const GaitInfo info = gait_info(rig, gait, 6);
    EXPECT_NEAR(info.period_ms, clip.duration_ms(), 1e-6);
    ASSERT_GT(info.ground_speed, 0) << gait;
    int planted = 0;
    std::vector<std::array<std::array<float, 3>, kNumKeypoints>> kps;
    for (int f = 0; f < clip.num_frames; ++f) kps.push_back(pose_keypoints(rig, skinning_matrices(rig, frame(clip, f))));
    for (int f = 0; f + 1 < clip.num_frames; ++f)
      for (const char* paw : kPaws) {
        const auto &a = kps[size_t(f)][keypoint(paw)], &b = kps[size_t(f + 1)][keypoint(paw)];
        if (std::fabs(a[1]) > 1e-5 || std::fabs(b[1]) > 1e-5) continue;
        ++planted;
        EXPECT_NEAR((b[2] - a[2]) / (clip.frame_ms * 1e-3), -info.ground_speed, 1e-3 * info.ground_speed + 1e-4) << gait;
      }
    EXPECT_GT(planted, 4) << gait;
  }
  const AnimalRig rig = make_procedural_animal(6);
  EXPECT_EQ(gait_info(rig, "idle", 6).ground_speed, 0);
}

// Nothing sinks into the ground and the skinned mesh stays coherent in every frame of every gait.
TEST(Gaits, PosedMeshStaysAboveGroundAndCoherent) {
  for (uint64_t seed : {0u, 3u, 14u, 27u}) {
    const AnimalRig rig = make_procedural_animal(seed);
    const double length = 2 / rig.canonical_scale;  // rest extent along the body axis
    std::vector<double> rest_edge;
    for (int64_t f = 0; f < rig.num_faces(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int a = rig.faces[3 * f + k], b = rig.faces[3 * f + (k + 1) % 3];
        double d2 = 0;
        for (int q = 0; q < 3; ++q) d2 += std::pow(rig.positions[3 * a + q] - rig.positions[3 * b + q], 2);
        rest_edge.push_back(std::sqrt(d2));
      }
    for (const auto& gait : gait_names()) {
      const MotionClip clip = make_gait_clip(rig, gait, seed);
      double low = 1e9, stretch = 0;
      for (int f = 0; f < clip.num_frames; f += 2) {
        const auto p = pose_vertices(rig, skinning_matrices(rig, frame(clip, f)));
        for (size_t i = 1; i < p.size(); i += 3) low = std::min(low, double(p[i]));
        size_t e = 0;
        for (int64_t t = 0; t < rig.num_faces(); ++t)
          for (int k = 0; k < 3; ++k, ++e) {
            const int a = rig.faces[3 * t + k], b = rig.faces[3 * t + (k + 1) % 3];
            double d2 = 0;
            for (int q = 0; q < 3; ++q) d2 += std::pow(p[3 * a + q] - p[3 * b + q], 2);
            // Stretch relative to the edge, or to a small fraction of the body for tiny pole edges.
            stretch = std::max(stretch, (std::sqrt(d2) - rest_edge[e]) / std::max(rest_edge[e], 0.01 * length));
          }
      }
      EXPECT_GT(low, -0.005 * length) << gait << " seed " << seed;
      // Linear blend skinning stretches the outside of a bent joint: a knee of radius r bent by
      // 90 degrees over a blend window of 2w ~ 2r lengthens it by about r pi/2 / 2r * 1.5 (the
      // smoothstep's peak slope) ~ 120%. Tearing or a wrong bone would stretch edges far more.
      EXPECT_LT(stretch, 1.5) << gait << " seed " << seed << ": an edge grew to more than 2.5 times its length";
    }
  }
}

}  // namespace
}  // namespace pony::data

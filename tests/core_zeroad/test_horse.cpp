// test_horse.cpp: the real 0 A.D. horse from the cache (skipped when scripts/fetch-0ad has not
// run): counts, skeleton order, texture, keypoint placement, and a coherent skinned walk.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "autodiff/error.h"
#include "core/zeroad/pmd.h"
#include "core/zeroad/psa.h"
#include "core/zeroad/skeleton_xml.h"
#include "core/zeroad/zeroad_animal.h"

namespace pony::data {
namespace {

namespace fs = std::filesystem;

#define REQUIRE_CACHE()                                                                        \
  const fs::path cache = zeroad_cache_dir();                                                   \
  if (!zeroad_cache_ready(cache)) GTEST_SKIP() << "0 A.D. cache missing: run scripts/fetch-0ad"

int keypoint(const char* name) {
  for (int k = 0; k < kNumKeypoints; ++k)
    if (std::string(kKeypointNames[k]) == name) return k;
  ADD_FAILURE() << "no keypoint " << name;
  return 0;
}

struct Box {
  std::array<float, 3> lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
  void add(const float* p) {
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
  }
  float extent(int a) const { return hi[a] - lo[a]; }
};

Box box_of(const std::vector<float>& positions) {
  Box b;
  for (size_t i = 0; i < positions.size(); i += 3) b.add(&positions[i]);
  return b;
}

TEST(Horse, FilesHaveTheExpectedCounts) {
  REQUIRE_CACHE();
  const PmdMesh mesh = read_pmd(cache / "art/meshes/skeletal/horse.dae.cached.pmd");
  EXPECT_EQ(mesh.num_vertices(), 1013);
  EXPECT_EQ(mesh.num_faces(), 1682);
  EXPECT_EQ(mesh.bones.size(), 49u);
  const PsaAnimation walk = read_psa(cache / "art/animation/quadraped/horse_walk.dae.cached.psa");
  EXPECT_EQ(walk.num_frames, 49);
  EXPECT_EQ(walk.num_bones, 49);
  EXPECT_NEAR(walk.frame_ms, 33.3, 0.05);
  const ZeroAdSkeletonFile skeleton = read_skeleton_xml(cache / "art/skeletons/horse.xml");
  ASSERT_EQ(skeleton.standard.size(), 1u);
  EXPECT_EQ(skeleton.standard[0].bone_names.size(), 49u);
  EXPECT_EQ(skeleton.mappings.at("Horse").at("Horse_Head"), "head");
}

TEST(Horse, BoneOrderIsTheStandardSkeletonsPreOrder) {
  REQUIRE_CACHE();
  const AnimalRig rig = load_zeroad_animal(cache, "horse");
  ASSERT_EQ(rig.num_bones(), 49);
  EXPECT_EQ(rig.bone_names[0], "root");
  EXPECT_EQ(rig.bone_names[7], "head");
  // Named bones sit where the names say, in the canonical frame: the head in front and high, the
  // tail behind, hooves on the ground, and every child joint near its chain (a wrong order would
  // scatter them).
  auto c = [&](const char* name) {
    for (int b = 0; b < rig.num_bones(); ++b)
      if (rig.bone_names[b] == name) return rig.to_canonical(rig.bone_rest[b].t);
    ADD_FAILURE() << "no bone " << name;
    return std::array<float, 3>{};
  };
  EXPECT_GT(c("head")[2], 0.6f);
  EXPECT_LT(c("tail_base")[2], -0.3f);
  EXPECT_GT(c("head")[1], c("spine1")[1]);
  for (const char* hoof : {"l_hoof", "r_hoof", "l_hoof_back", "r_hoof_back"}) EXPECT_LT(c(hoof)[1], c("belly")[1] - 0.5f) << hoof;
  EXPECT_GT(c("l_hoof")[2], c("l_hoof_back")[2]);
  // The artist's left is the animal's left (canonical +x) once the mirror is undone.
  for (const char* left : {"l_upperarm", "l_hand", "l_thigh", "l_foot", "l_ear"}) EXPECT_GT(c(left)[0], 0.05f) << left;
  for (const char* right : {"r_upperarm", "r_hand", "r_thigh", "r_foot", "r_ear"}) EXPECT_LT(c(right)[0], -0.05f) << right;
}

TEST(Horse, RigMeshTextureAndCanonicalFrame) {
  REQUIRE_CACHE();
  const AnimalRig rig = load_zeroad_animal(cache, "horse");
  EXPECT_EQ(rig.num_vertices(), 1013);
  EXPECT_EQ(rig.num_faces(), 1682);
  EXPECT_EQ(rig.source, "0ad");
  EXPECT_EQ(rig.species, "horse");
  ASSERT_EQ(rig.texture.type(), CV_8UC3);
  EXPECT_EQ(rig.texture.cols, 512);
  EXPECT_EQ(rig.texture.rows, 256);
  ASSERT_EQ(rig.uvs.size(), size_t(2 * rig.num_vertices()));
  for (float t : rig.uvs) EXPECT_TRUE(t >= 0 && t <= 1);
  const Box b = box_of(rig.positions);
  EXPECT_NEAR(b.lo[0], -0.88, 0.01);
  EXPECT_NEAR(b.hi[0], 0.88, 0.01);
  EXPECT_NEAR(b.lo[1], 0.0, 0.01);
  EXPECT_NEAR(b.hi[1], 5.55, 0.01);
  EXPECT_NEAR(b.lo[2], -3.99, 0.01);
  EXPECT_NEAR(b.hi[2], 2.44, 0.01);
  // The head is at model -z: the canonical rotation turns the horse around.
  EXPECT_EQ(rig.canonical_rotation, (std::array<float, 9>{-1, 0, 0, 0, 1, 0, 0, 0, -1}));
  Box cb;
  for (int64_t v = 0; v < rig.num_vertices(); ++v) {
    const auto p = rig.to_canonical({rig.positions[3 * v], rig.positions[3 * v + 1], rig.positions[3 * v + 2]});
    cb.add(p.data());
  }
  EXPECT_NEAR(cb.lo[2], -1, 1e-4);
  EXPECT_NEAR(cb.hi[2], 1, 1e-4);
  // Faces wind counter-clockwise about the outward normal: the enclosed signed volume is positive
  // (0 A.D.'s mirrored files give a negative one).
  double volume = 0;
  for (int64_t f = 0; f < rig.num_faces(); ++f) {
    const float* p[3];
    for (int k = 0; k < 3; ++k) p[k] = &rig.positions[3 * rig.faces[3 * f + k]];
    volume += (p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) - p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
               p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0])) / 6.0;
  }
  EXPECT_GT(volume, 0.1 * b.extent(0) * b.extent(1) * b.extent(2));
  // The texture variants come from the fauna actors; a named one loads, an unknown one throws.
  const auto variants = zeroad_texture_variants(cache, "horse");
  ASSERT_FALSE(variants.empty());
  const AnimalRig other = load_zeroad_animal(cache, "horse", variants.back().first);
  EXPECT_EQ(other.texture.size(), rig.texture.size());
  EXPECT_THROW(load_zeroad_animal(cache, "horse", "no_such_coat"), pony::Error);
}

TEST(Horse, KeypointsArePlausiblyPlaced) {
  REQUIRE_CACHE();
  const AnimalRig rig = load_zeroad_animal(cache, "horse");
  std::array<std::array<float, 3>, kNumKeypoints> k;
  for (int i = 0; i < kNumKeypoints; ++i) k[i] = rig.to_canonical(rig.keypoint_rest[i]);
  const auto& nose = k[keypoint("nose")];
  for (const char* eye : {"left_eye", "right_eye"}) {
    EXPECT_GT(nose[2], k[keypoint(eye)][2] + 0.1f) << eye;
    EXPECT_GT(k[keypoint(eye)][2], k[keypoint("neck")][2]) << eye;
  }
  EXPECT_GT(nose[2], 0.9f);
  EXPECT_NEAR(nose[0], 0, 0.02);
  EXPECT_LT(k[keypoint("root_of_tail")][2], -0.4f);
  EXPECT_NEAR(k[keypoint("root_of_tail")][0], 0, 0.02);
  // Ground in canonical units: the rest pose stands on model y = 0.
  const float ground = rig.to_canonical({0, 0, 0})[1];
  for (const char* paw : {"left_front_paw", "right_front_paw", "left_back_paw", "right_back_paw"})
    EXPECT_LT(k[keypoint(paw)][1] - ground, 0.06f) << paw;
  for (const char* side : {"left", "right"}) {
    const std::string s = side;
    const float sign = s == "left" ? 1.0f : -1.0f;
    for (const char* part : {"_eye", "_shoulder", "_elbow", "_front_paw", "_hip", "_knee", "_back_paw"})
      EXPECT_GT(sign * k[keypoint((s + part).c_str())][0], 0.03f) << s + part;
    EXPECT_GT(k[keypoint((s + "_shoulder").c_str())][1], k[keypoint((s + "_elbow").c_str())][1]);
    EXPECT_GT(k[keypoint((s + "_elbow").c_str())][1], k[keypoint((s + "_front_paw").c_str())][1]);
    EXPECT_GT(k[keypoint((s + "_hip").c_str())][1], k[keypoint((s + "_knee").c_str())][1]);
    EXPECT_GT(k[keypoint((s + "_knee").c_str())][1], k[keypoint((s + "_back_paw").c_str())][1]);
    EXPECT_GT(k[keypoint((s + "_shoulder").c_str())][2], k[keypoint((s + "_hip").c_str())][2]);
  }
  // Left and right mirror each other on this symmetric rig.
  const char* pairs[][2] = {{"left_eye", "right_eye"}, {"left_elbow", "right_elbow"}, {"left_back_paw", "right_back_paw"}};
  for (auto& p : pairs) {
    EXPECT_NEAR(k[keypoint(p[0])][0], -k[keypoint(p[1])][0], 0.02) << p[0];
    EXPECT_NEAR(k[keypoint(p[0])][2], k[keypoint(p[1])][2], 0.02) << p[0];
  }
}

TEST(Horse, WalkIsCoherentAndMovesTheHooves) {
  REQUIRE_CACHE();
  const AnimalRig rig = load_zeroad_animal(cache, "horse");
  const MotionClip walk = load_zeroad_clip(cache, "horse_walk", rig);
  EXPECT_EQ(walk.num_frames, 49);
  EXPECT_NEAR(walk.frame_ms, 33.3, 0.05);
  const Box rest = box_of(rig.positions);
  std::vector<std::pair<int, int>> edges;
  for (int64_t f = 0; f < rig.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) edges.emplace_back(rig.faces[3 * f + k], rig.faces[3 * f + (k + 1) % 3]);
  auto length = [](const std::vector<float>& p, int a, int b) {
    return std::sqrt((p[3 * a] - p[3 * b]) * (p[3 * a] - p[3 * b]) + (p[3 * a + 1] - p[3 * b + 1]) * (p[3 * a + 1] - p[3 * b + 1]) +
                     (p[3 * a + 2] - p[3 * b + 2]) * (p[3 * a + 2] - p[3 * b + 2]));
  };
  const int lf = keypoint("left_front_paw"), rf = keypoint("right_front_paw");
  float lf_lo = 1e30f, lf_hi = -1e30f;
  double phase = 0;  // sum over frames of (left - right) front paw z offsets' product with their mean
  std::vector<float> lz, rz;
  for (int frame = 0; frame < walk.num_frames; ++frame) {
    const std::vector<RigidTransform> states(walk.states.begin() + frame * walk.num_bones,
                                             walk.states.begin() + (frame + 1) * walk.num_bones);
    const auto skinning = skinning_matrices(rig, states);
    const std::vector<float> posed = pose_vertices(rig, skinning);
    const Box b = box_of(posed);
    for (int a = 0; a < 3; ++a) {
      EXPECT_GT(b.extent(a), 0.75f * rest.extent(a)) << "frame " << frame << " axis " << a;
      EXPECT_LT(b.extent(a), 1.25f * rest.extent(a)) << "frame " << frame << " axis " << a;
    }
    // A wrong skinning formula tears the mesh apart (A_b without R_b^-1: the median edge grows by
    // half, under half the edges keep their length); a clip mirrored differently from the rest
    // pose leaves 92%. Linear blend skinning of the chest and groin between the legs stretches a
    // few edges even when correct (98% stay within [2/3, 1.5] on this walk).
    std::vector<float> ratios;
    for (auto [a, c] : edges) ratios.push_back(length(posed, a, c) / std::max(1e-6f, length(rig.positions, a, c)));
    std::sort(ratios.begin(), ratios.end());
    EXPECT_NEAR(ratios[ratios.size() / 2], 1.0f, 0.02f) << "frame " << frame;
    const auto kept = std::count_if(ratios.begin(), ratios.end(), [](float r) { return r >= 2.0f / 3 && r <= 1.5f; });
    EXPECT_GT(double(kept) / double(ratios.size()), 0.96) << "frame " << frame;
    EXPECT_LT(b.lo[1], 0.1f * rest.extent(1)) << "frame " << frame << ": the horse left the ground";
    const auto kp = pose_keypoints(rig, skinning);
    const float z_left = rig.to_canonical(kp[lf])[2], z_right = rig.to_canonical(kp[rf])[2];
    lz.push_back(z_left);
    rz.push_back(z_right);
    lf_lo = std::min(lf_lo, z_left), lf_hi = std::max(lf_hi, z_left);
  }
  // The front hooves swing forward and back, out of phase.
  EXPECT_GT(lf_hi - lf_lo, 0.1f);
  double ml = 0, mr = 0;
  for (size_t i = 0; i < lz.size(); ++i) ml += lz[i] / lz.size(), mr += rz[i] / rz.size();
  for (size_t i = 0; i < lz.size(); ++i) phase += (lz[i] - ml) * (rz[i] - mr);
  EXPECT_LT(phase, 0.0);
}

TEST(Horse, AssetsAndClipsAreListed) {
  REQUIRE_CACHE();
  const auto assets = zeroad_assets(cache, "horse");
  EXPECT_EQ(assets.front(), "horse");
  EXPECT_NE(std::find(assets.begin(), assets.end(), "horse_barb"), assets.end());
  EXPECT_TRUE(std::is_sorted(assets.begin(), assets.end()));
  const auto clips = zeroad_clips(cache, "horse");
  EXPECT_NE(std::find(clips.begin(), clips.end(), "horse_walk"), clips.end());
  EXPECT_NE(std::find(clips.begin(), clips.end(), "horse_gallop"), clips.end());
  // horse_idle_rest_a drives 30 bones, not the horse's 49.
  EXPECT_EQ(std::find(clips.begin(), clips.end(), "horse_idle_rest_a"), clips.end());
  EXPECT_TRUE(std::is_sorted(clips.begin(), clips.end()));
  const AnimalRig rig = load_zeroad_animal(cache, "horse");
  try {
    load_zeroad_clip(cache, "horse_idle_rest_a", rig);
    FAIL() << "a 30-bone clip was accepted for a 49-bone rig";
  } catch (const pony::Error& e) {
    EXPECT_NE(std::string(e.what()).find("horse_idle_rest_a"), std::string::npos);
  }
  for (const std::string& asset : assets) {
    const AnimalRig r = load_zeroad_animal(cache, asset);  // validates
    EXPECT_FALSE(r.texture.empty()) << asset;
  }
}

}  // namespace
}  // namespace pony::data

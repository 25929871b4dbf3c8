// Tests of make_procedural_animal: determinism, validity, the canonical frame, keypoints by
// construction, left/right symmetry, a closed outward mesh and a non-trivial coat.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <numeric>

#include "autodiff/error.h"
#include "core/synth/procedural_animal.h"

namespace pony::data {
namespace {

int keypoint(const char* name) {
  for (int k = 0; k < kNumKeypoints; ++k)
    if (std::string(kKeypointNames[k]) == name) return k;
  ADD_FAILURE() << "no keypoint " << name;
  return 0;
}

TEST(ProceduralAnimal, SameSeedSameRigToTheBit) {
  const AnimalRig a = make_procedural_animal(7), b = make_procedural_animal(7);
  ASSERT_EQ(a.positions.size(), b.positions.size());
  EXPECT_EQ(0, std::memcmp(a.positions.data(), b.positions.data(), a.positions.size() * sizeof(float)));
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(0, std::memcmp(a.uvs.data(), b.uvs.data(), a.uvs.size() * sizeof(float)));
  ASSERT_EQ(a.texture.size(), b.texture.size());
  EXPECT_EQ(0, cv::norm(a.texture, b.texture, cv::NORM_INF));
  EXPECT_EQ(a.bone_names, b.bone_names);
  EXPECT_EQ(0, std::memcmp(a.keypoint_rest.data(), b.keypoint_rest.data(), sizeof(a.keypoint_rest)));
  EXPECT_EQ(a.name, "procedural_7");
  EXPECT_EQ(a.source, "procedural");
}

TEST(ProceduralAnimal, DifferentSeedsDiffer) {
  const AnimalRig a = make_procedural_animal(1), b = make_procedural_animal(2);
  ASSERT_EQ(a.positions.size(), b.positions.size());  // same topology, different shape and coat
  double diff = 0;
  for (size_t i = 0; i < a.positions.size(); ++i) diff = std::max(diff, double(std::fabs(a.positions[i] - b.positions[i])));
  EXPECT_GT(diff, 0.05);
  EXPECT_GT(cv::norm(a.texture, b.texture, cv::NORM_L1), 0);
  EXPECT_NE(a.canonical_scale, b.canonical_scale);
}

TEST(ProceduralAnimal, ValidRigsForTwentySeeds) {
  for (uint64_t seed = 100; seed < 120; ++seed) {
    const AnimalRig rig = make_procedural_animal(seed);
    EXPECT_NO_THROW(rig.validate()) << seed;
    EXPECT_EQ(rig.num_bones(), 26);
    EXPECT_LE(rig.num_faces(), 8000) << "several thousand triangles at most";
    EXPECT_GE(rig.num_faces(), 2000);
    EXPECT_EQ(rig.texture.rows, 256);
    EXPECT_TRUE(rig.colors.empty());
    for (float u : rig.uvs) EXPECT_TRUE(u >= 0 && u <= 1);
    // Rest states are the joints; with identity orientations, skinning the rest pose is exact.
    const auto rest = pose_vertices(rig, skinning_matrices(rig, rig.bone_rest));
    for (size_t i = 0; i < rest.size(); ++i) ASSERT_NEAR(rest[i], rig.positions[i], 1e-5f);
    // Body length (the torso, hip to shoulder joints over 0.58) lies in the documented range.
    int root = -1, chest = -1;
    for (int b = 0; b < rig.num_bones(); ++b) {
      if (rig.bone_names[b] == "root") root = b;
      if (rig.bone_names[b] == "chest") chest = b;
    }
    ASSERT_GE(root, 0);
    ASSERT_GE(chest, 0);
    const double body = (rig.bone_rest[chest].t[2] - rig.bone_rest[root].t[2]) / 0.58;
    EXPECT_GE(body, 1.6 - 1e-4);
    EXPECT_LE(body, 2.6 + 1e-4);
  }
}

TEST(ProceduralAnimal, BadOptionsThrow) {
  ProceduralOptions o;
  o.ring_segments = 7;
  EXPECT_THROW(make_procedural_animal(1, o), pony::Error);
  o.ring_segments = 16, o.texture_size = 4;
  EXPECT_THROW(make_procedural_animal(1, o), pony::Error);
  o.texture_size = 64, o.ring_segments = 8;  // a coarser valid animal
  const AnimalRig coarse = make_procedural_animal(1, o);
  EXPECT_EQ(coarse.texture.rows, 64);
  EXPECT_LT(coarse.num_faces(), make_procedural_animal(1).num_faces());
}

TEST(ProceduralAnimal, CanonicalFrameAndKeypoints) {
  for (uint64_t seed = 0; seed < 12; ++seed) {
    const AnimalRig rig = make_procedural_animal(seed);
    double zlo = 1e9, zhi = -1e9, xlo = 1e9, xhi = -1e9, ylo = 1e9;
    for (int64_t v = 0; v < rig.num_vertices(); ++v) {
      const auto c = rig.to_canonical({rig.positions[3 * v], rig.positions[3 * v + 1], rig.positions[3 * v + 2]});
      zlo = std::min(zlo, double(c[2])), zhi = std::max(zhi, double(c[2]));
      xlo = std::min(xlo, double(c[0])), xhi = std::max(xhi, double(c[0]));
      ylo = std::min(ylo, double(rig.positions[3 * v + 1]));
    }
    EXPECT_NEAR(zlo, -1, 1e-5);
    EXPECT_NEAR(zhi, 1, 1e-5);
    EXPECT_NEAR(xlo, -xhi, 1e-6);    // symmetric about x = 0
    EXPECT_NEAR(ylo, 0, 1e-6);       // standing on y = 0
    std::array<std::array<float, 3>, kNumKeypoints> c;
    for (int k = 0; k < kNumKeypoints; ++k) c[k] = rig.to_canonical(rig.keypoint_rest[k]);
    const int nose = keypoint("nose");
    for (int k = 0; k < kNumKeypoints; ++k)
      if (k != nose) {
        EXPECT_LT(c[k][2], c[nose][2]) << kKeypointNames[k] << " seed " << seed;
      }
    EXPECT_GT(c[nose][2], 0.9) << "the nose is the front of the animal";
    EXPECT_LT(c[keypoint("root_of_tail")][2], 0) << "the tail is at the back";
    for (const char* paw : {"left_front_paw", "right_front_paw", "left_back_paw", "right_back_paw"})
      EXPECT_NEAR(rig.keypoint_rest[keypoint(paw)][1], 0, 1e-5) << paw;
    for (int k = 0; k < kNumKeypoints; ++k) {
      const std::string name = kKeypointNames[k];
      if (name.rfind("left_", 0) != 0) continue;
      const int r = keypoint(("right_" + name.substr(5)).c_str());
      EXPECT_GT(c[k][0], 0) << name;
      EXPECT_LT(c[r][0], 0) << name;
      EXPECT_EQ(rig.keypoint_rest[k][0], -rig.keypoint_rest[r][0]) << name;  // exact mirror images
      EXPECT_EQ(rig.keypoint_rest[k][1], rig.keypoint_rest[r][1]) << name;
      EXPECT_EQ(rig.keypoint_rest[k][2], rig.keypoint_rest[r][2]) << name;
    }
    // Keypoints sit where they are documented: above/below each other along the legs.
    EXPECT_GT(c[keypoint("left_shoulder")][1], c[keypoint("left_elbow")][1]);
    EXPECT_GT(c[keypoint("left_elbow")][1], c[keypoint("left_front_paw")][1]);
    EXPECT_GT(c[keypoint("left_hip")][1], c[keypoint("left_knee")][1]);
    EXPECT_GT(c[keypoint("left_eye")][1], c[keypoint("left_front_paw")][1]);
  }
}

TEST(ProceduralAnimal, EyesAndNoseLieOnTheMesh) {
  const AnimalRig rig = make_procedural_animal(3);
  for (const char* name : {"left_eye", "right_eye", "nose"}) {
    const auto& k = rig.keypoint_rest[keypoint(name)];
    double best = 1e9;
    for (int64_t v = 0; v < rig.num_vertices(); ++v) {
      double d2 = 0;
      for (int a = 0; a < 3; ++a) d2 += std::pow(rig.positions[3 * v + a] - k[a], 2);
      best = std::min(best, d2);
    }
    EXPECT_LT(std::sqrt(best), 1e-6) << name;
  }
}

// Every part is a closed surface (each directed edge has exactly one reverse twin) wound so that
// its signed volume is positive (normals outward).
TEST(ProceduralAnimal, ClosedOutwardSurfaces) {
  for (uint64_t seed : {0u, 5u}) {
    const AnimalRig rig = make_procedural_animal(seed);
    std::map<std::pair<int, int>, int> edges;
    const int64_t nf = rig.num_faces();
    for (int64_t f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) ++edges[{rig.faces[3 * f + k], rig.faces[3 * f + (k + 1) % 3]}];
    for (const auto& [e, count] : edges) {
      ASSERT_EQ(count, 1) << "edge used twice in the same direction";
      ASSERT_EQ(edges.count({e.second, e.first}), 1u) << "open edge " << e.first << "-" << e.second;
    }
    // Components by union-find; the signed volume of each must be positive.
    std::vector<int> up(size_t(rig.num_vertices()));
    std::iota(up.begin(), up.end(), 0);
    std::function<int(int)> find = [&](int v) { return up[size_t(v)] == v ? v : up[size_t(v)] = find(up[size_t(v)]); };
    for (int64_t f = 0; f < nf; ++f)
      for (int k = 1; k < 3; ++k) up[size_t(find(rig.faces[3 * f]))] = find(rig.faces[3 * f + k]);
    std::map<int, double> volume;
    for (int64_t f = 0; f < nf; ++f) {
      const float* a = &rig.positions[3 * size_t(rig.faces[3 * f])];
      const float* b = &rig.positions[3 * size_t(rig.faces[3 * f + 1])];
      const float* c = &rig.positions[3 * size_t(rig.faces[3 * f + 2])];
      const double det = double(a[0]) * (double(b[1]) * c[2] - double(b[2]) * c[1]) -
                         double(a[1]) * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
                         double(a[2]) * (double(b[0]) * c[1] - double(b[1]) * c[0]);
      volume[find(rig.faces[3 * f])] += det / 6;
    }
    EXPECT_EQ(volume.size(), 10u) << "torso, neck, head, 2 ears, tail, 4 legs";
    for (const auto& [root, v] : volume) EXPECT_GT(v, 0) << "component " << root << " seed " << seed;
  }
}

TEST(ProceduralAnimal, SkinWeightsFollowTheChains) {
  const AnimalRig rig = make_procedural_animal(4);
  // Every bone drives some vertex, joints blend at most two neighbouring bones, and a blended
  // vertex's bones are parent and child.
  std::vector<int> used(size_t(rig.num_bones()), 0);
  for (int64_t v = 0; v < rig.num_vertices(); ++v) {
    const auto& j = rig.joints[size_t(v)];
    const auto& w = rig.weights[size_t(v)];
    for (int k = 0; k < 4; ++k)
      if (j[k] >= 0 && w[k] > 0) ++used[size_t(j[k])];
    if (j[1] >= 0) {
      EXPECT_TRUE(rig.bone_parent[size_t(j[1])] == j[0] || rig.bone_parent[size_t(j[0])] == j[1]) << v;
      EXPECT_EQ(j[2], -1);
    }
  }
  for (int b = 0; b < rig.num_bones(); ++b) EXPECT_GT(used[size_t(b)], 0) << rig.bone_names[b];
}

TEST(ProceduralAnimal, CoatHasStructure) {
  for (uint64_t seed = 0; seed < 6; ++seed) {
    const AnimalRig rig = make_procedural_animal(seed);
    cv::Scalar mean, dev;
    cv::meanStdDev(rig.texture, mean, dev);
    EXPECT_GT(dev[0] + dev[1] + dev[2], 6) << "a coat with points, belly, noise and eyes is not flat; seed " << seed;
    // The hoof texels (bottom of the paws) are dark.
    const int paw = keypoint("left_front_paw");
    double best = 1e9;
    int64_t nearest = 0;
    for (int64_t v = 0; v < rig.num_vertices(); ++v) {
      double d2 = 0;
      for (int a = 0; a < 3; ++a) d2 += std::pow(rig.positions[3 * v + a] - rig.keypoint_rest[paw][a], 2);
      if (d2 < best) best = d2, nearest = v;
    }
    const int tx = std::min(rig.texture.cols - 1, int(rig.uvs[2 * nearest] * rig.texture.cols));
    const int ty = std::min(rig.texture.rows - 1, int(rig.uvs[2 * nearest + 1] * rig.texture.rows));
    const auto px = rig.texture.at<cv::Vec3b>(ty, tx);
    EXPECT_LT(px[0] + px[1] + px[2], 3 * 80) << "seed " << seed;
  }
}

}  // namespace
}  // namespace pony::data

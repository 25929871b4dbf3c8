// motion_export_test.cpp: core/infer/motion_export.h on tiny models with random weights, saved
// and loaded through the checkpoint code: `pony sample`'s files (angles JSON within the
// constraints, a .glb with a 21-joint skin and one rotation channel per bone, T keys each),
// chained long motions, posing, determinism, and the refusals.
#include <gtest/gtest.h>
#include <tiny_gltf.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "autodiff/error.h"
#include "core/infer/motion_export.h"
#include "core/train/predict_frames.h"
#include "render/skeleton_angles.h"
#include "tiny_checkpoint.h"

namespace fs = std::filesystem;
using namespace pony;

namespace {

fs::path scratch() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("pony_infer_test_" + std::to_string(getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

class Env : public ::testing::Environment {
 public:
  void TearDown() override { fs::remove_all(scratch()); }
};
const auto* const env = ::testing::AddGlobalTestEnvironment(new Env);

// One saved-and-loaded tiny model with the VAE, shared by the tests (loading is the code path
// under test; building it once keeps the folder fast).
train::LoadedModel& vae_model() {
  static train::LoadedModel m = [] {
    test::save_tiny_model(scratch() / "run_vae", true);
    return train::load_model(scratch() / "run_vae");
  }();
  return m;
}

std::string read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(read_file(p)); }

// Checks a sample_<i>.json: T x 20 x 3 finite angles within the VAE's constraints.
void check_angles_json(const nlohmann::json& j, int T, const MotionVaeOptions& vo) {
  ASSERT_EQ(j.at("frames").get<int>(), T);
  ASSERT_EQ(j.at("units"), "radians");
  ASSERT_EQ(j.at("bones").size(), size_t(kNumBones));
  const Tensor lim = angle_constraint_scale(vo.constraints);
  const auto& a = j.at("angles");
  ASSERT_EQ(a.size(), size_t(T));
  int moving = 0;
  for (int t = 0; t < T; ++t) {
    ASSERT_EQ(a[size_t(t)].size(), size_t(kNumBones));
    for (int b = 0; b < kNumBones; ++b) {
      ASSERT_EQ(a[size_t(t)][size_t(b)].size(), 3u);
      for (int k = 0; k < 3; ++k) {
        const double v = a[size_t(t)][size_t(b)][size_t(k)].get<double>();
        ASSERT_TRUE(std::isfinite(v));
        EXPECT_LE(std::abs(v), double(lim[b * 3 + k]) * (1 + 1e-6)) << "t " << t << " bone " << b << " axis " << k;
        moving += v != 0;
      }
    }
  }
  EXPECT_GT(moving, 0) << "every angle is zero";
}

}  // namespace

TEST(MotionExport, LoadedModelHasTheVae) {
  train::LoadedModel& m = vae_model();
  ASSERT_TRUE(m.model->has_vae());
  EXPECT_EQ(m.iter, 40);
}

TEST(MotionExport, SampleWritesAnglesGlbAndList) {
  train::LoadedModel& m = vae_model();
  const fs::path out = scratch() / "sample_basic";
  infer::SampleOptions o;
  o.count = 2;
  o.frames = 4;  // the tiny preset's stage-2 window: one decode
  o.seed = 11;
  o.fps = 12;
  const infer::SampleReport r = infer::write_samples(*m.model, o, out, m.checkpoint.string());
  EXPECT_FALSE(r.chained);
  EXPECT_EQ(r.window, m.model->config().train.stage2.frames);
  ASSERT_EQ(r.samples.size(), 2u);

  const nlohmann::json list = read_json(out / "samples.json");
  ASSERT_EQ(list.at("samples").size(), 2u);
  EXPECT_EQ(list.at("model"), m.checkpoint.string());
  const infer::RiggedMesh mean = infer::mean_shape(*m.model);
  for (int i = 0; i < 2; ++i) {
    const auto& e = list["samples"][size_t(i)];
    EXPECT_EQ(e.at("json"), "sample_" + std::to_string(i) + ".json");
    const nlohmann::json j = read_json(out / e.at("json").get<std::string>());
    check_angles_json(j, 4, m.model->vae().options());
    EXPECT_DOUBLE_EQ(j.at("fps").get<double>(), 12);
    for (int b = 0; b < kNumBones; ++b) {
      EXPECT_EQ(j["bones"][size_t(b)]["parent"].get<int>(), mean.skeleton.parent[size_t(b)]);
      EXPECT_EQ(j["bones"][size_t(b)]["name"], infer::bone_names()[size_t(b)]);
    }

    tinygltf::Model g;
    tinygltf::TinyGLTF loader;
    std::string err, warn;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&g, &err, &warn, (out / e.at("glb").get<std::string>()).string())) << err;
    ASSERT_EQ(g.skins.size(), 1u);
    EXPECT_EQ(g.skins[0].joints.size(), size_t(kNumBones + 1));  // 20 bones + the root
    // The skin's joints carry the bones' names, in the angles JSON's order.
    for (int j = 0; j < kNumBones; ++j)
      EXPECT_EQ(g.nodes[size_t(g.skins[0].joints[size_t(j)])].name, infer::bone_names()[size_t(j)]) << "joint " << j;
    ASSERT_EQ(g.meshes.size(), 1u);
    const auto& prim = g.meshes[0].primitives.at(0);
    EXPECT_EQ(g.accessors[size_t(prim.attributes.at("POSITION"))].count, size_t(mean.vertices.shape()[0]));
    EXPECT_TRUE(prim.attributes.count("COLOR_0"));
    EXPECT_TRUE(prim.attributes.count("JOINTS_0") && prim.attributes.count("WEIGHTS_0"));
    ASSERT_EQ(g.animations.size(), 1u);
    // One rotation channel per bone (the skin's first 20 joints), each with T keys at t / fps.
    std::set<int> bone_nodes(g.skins[0].joints.begin(), g.skins[0].joints.begin() + kNumBones);
    std::multiset<int> rotated;
    for (const auto& ch : g.animations[0].channels) {
      if (ch.target_path != "rotation" || !bone_nodes.count(ch.target_node)) continue;
      rotated.insert(ch.target_node);
      const auto& s = g.animations[0].samplers[size_t(ch.sampler)];
      const auto& in = g.accessors[size_t(s.input)];
      EXPECT_EQ(in.count, 4u);
      ASSERT_EQ(in.maxValues.size(), 1u);
      EXPECT_NEAR(in.maxValues[0], 3.0 / 12.0, 1e-6);
      EXPECT_EQ(g.accessors[size_t(s.output)].count, 4u);
    }
    EXPECT_EQ(rotated.size(), size_t(kNumBones));
    EXPECT_EQ(std::set<int>(rotated.begin(), rotated.end()), bone_nodes);
  }
}

TEST(MotionExport, LongMotionsChainWindows) {
  train::LoadedModel& m = vae_model();
  const fs::path out = scratch() / "sample_long";
  infer::SampleOptions o;
  o.count = 1;
  o.frames = 7;  // > the window of 4: three windows overlapping by 2 make 8 frames, cut to 7
  o.seed = 2;
  o.chain_steps = 20;
  const infer::SampleReport r = infer::write_samples(*m.model, o, out, m.checkpoint.string());
  EXPECT_TRUE(r.chained);
  ASSERT_EQ(r.samples.size(), 1u);
  ASSERT_EQ(r.samples[0].join_before.size(), 2u);
  for (size_t k = 0; k < 2; ++k) EXPECT_LE(r.samples[0].join_after[k], r.samples[0].join_before[k]);
  check_angles_json(read_json(out / "sample_0.json"), 7, m.model->vae().options());
  const nlohmann::json list = read_json(out / "samples.json");
  EXPECT_TRUE(list.at("chained").get<bool>());
  EXPECT_EQ(list["samples"][0].at("join_after").size(), 2u);
}

TEST(MotionExport, SameSeedSameBytes) {
  train::LoadedModel& m = vae_model();
  infer::SampleOptions o;
  o.count = 2;
  o.frames = 4;
  o.seed = 5;
  infer::write_samples(*m.model, o, scratch() / "seed_a", m.checkpoint.string());
  infer::write_samples(*m.model, o, scratch() / "seed_b", m.checkpoint.string());
  o.seed = 6;
  infer::write_samples(*m.model, o, scratch() / "seed_c", m.checkpoint.string());
  for (const char* f : {"sample_0.json", "sample_0.glb", "sample_1.json", "sample_1.glb", "samples.json"}) {
    const std::string a = read_file(scratch() / "seed_a" / f);
    ASSERT_FALSE(a.empty()) << f;
    EXPECT_EQ(a, read_file(scratch() / "seed_b" / f)) << f;
  }
  EXPECT_NE(read_file(scratch() / "seed_a" / "sample_0.json"), read_file(scratch() / "seed_c" / "sample_0.json"));
}

TEST(MotionExport, MeanShapeIsTheUnjitteredFineMesh) {
  train::LoadedModel& m = vae_model();
  const infer::RiggedMesh mean = infer::mean_shape(*m.model);
  Tape tape;
  NoGradGuard ng;
  const BaseMesh base = m.model->shape().base.extract(tape, m.model->shape().options().schedule.grid_res, 0.0);
  const Tensor bv = base.vertices.value();
  ASSERT_EQ(mean.vertices.shape(), bv.shape());
  for (int64_t i = 0; i < bv.numel(); ++i) ASSERT_EQ(mean.vertices[i], bv[i]);
  EXPECT_EQ(mean.faces, base.faces);
  const int64_t V = bv.shape()[0];
  ASSERT_EQ(mean.colors.shape(), Shape({V, 3}));
  for (int64_t i = 0; i < mean.colors.numel(); ++i) {
    EXPECT_GE(mean.colors[i], 0);
    EXPECT_LE(mean.colors[i], 1);
  }
  ASSERT_EQ(mean.weights.shape(), Shape({V, kNumBones}));
  for (int64_t v = 0; v < V; ++v) {
    double s = 0;
    for (int j = 0; j < kNumBones; ++j) s += mean.weights[v * kNumBones + j];
    ASSERT_NEAR(s, 1, 1e-5) << v;
  }
  // Legs attached: each quadrant's top leg bone hangs from a body bone.
  for (int q = 0; q < 4; ++q) EXPECT_GE(mean.skeleton.parent[size_t(leg_bone(q, 2))], 0) << q;
  // The texture field reads the feature: a non-zero one changes the colours.
  const Tensor f = Tensor::full(Shape{m.model->appearance().options().feature_dim}, real(3));
  const Tensor c = infer::texture_colors(*m.model, mean.vertices, f);
  double diff = 0;
  for (int64_t i = 0; i < c.numel(); ++i) diff += std::abs(double(c[i]) - double(mean.colors[i]));
  EXPECT_GT(diff, 0);
}

TEST(MotionExport, PosingWithZeroAnglesReturnsTheRestMesh) {
  train::LoadedModel& m = vae_model();
  const infer::RiggedMesh mean = infer::mean_shape(*m.model);
  const int64_t V = mean.vertices.shape()[0];
  Tensor angles(Shape{3, kNumBones, 3});
  // Frame 1 bends one front leg at its top bone; frames 0 and 2 stay at rest.
  const int top = leg_bone(0, 2);
  angles[(1 * kNumBones + top) * 3 + 0] = real(0.8);
  const Tensor posed = infer::pose_rigged(mean, angles);
  ASSERT_EQ(posed.shape(), Shape({3, V, 3}));
  double moved = 0, far_moved = 0;
  for (int64_t i = 0; i < V * 3; ++i) {
    EXPECT_NEAR(posed[i], mean.vertices[i], 1e-5) << i;
    EXPECT_NEAR(posed[2 * V * 3 + i], mean.vertices[i], 1e-5) << i;
  }
  for (int64_t v = 0; v < V; ++v) {
    double d = 0;
    for (int k = 0; k < 3; ++k) d += std::pow(double(posed[(V + v) * 3 + k]) - double(mean.vertices[v * 3 + k]), 2);
    d = std::sqrt(d);
    moved = std::max(moved, d);
    // Vertices that the bent leg's bones do not weigh on stay put.
    double w = 0;
    for (int k = 0; k < 3; ++k) w += mean.weights[v * kNumBones + leg_bone(0, k)];
    if (w < 1e-6) far_moved = std::max(far_moved, d);
  }
  EXPECT_GT(moved, 1e-2);
  EXPECT_LT(far_moved, 1e-4);
}

TEST(MotionExport, RigMeshWorksOnAnyMesh) {
  // The helpers are general (pony animate rigs a reconstructed instance): a raised copy of the
  // mean shape gets its own skeleton, raised with it (the bone heuristic is relative in y; its
  // quadrants and x = 0 spine are absolute in x and z, and the C + 0.5 offset is not scaled).
  train::LoadedModel& m = vae_model();
  const infer::RiggedMesh mean = infer::mean_shape(*m.model);
  Tensor big = mean.vertices;
  for (int64_t i = 1; i < big.numel(); i += 3) big[i] += real(0.75);
  SkeletonOptions so = m.model->shape().options().skeleton;
  so.attach_legs = true;
  const infer::RiggedMesh r = infer::rig_mesh(big, mean.faces, so);
  for (int64_t i = 0; i < r.skeleton.bones.numel(); ++i)
    EXPECT_NEAR(r.skeleton.bones[i], mean.skeleton.bones[i] + (i % 3 == 1 ? 0.75 : 0.0), 1e-5) << i;
  EXPECT_EQ(r.skeleton.parent, mean.skeleton.parent);
  EXPECT_THROW(infer::rig_mesh(big, {0, 1, int32_t(big.shape()[0])}, so), Error);
  const GltfExport e = infer::rigged_export(r, Tensor(Shape{2, kNumBones, 3}), 10, "big");
  EXPECT_EQ(e.angles.shape(), Shape({2, kNumBones, 3}));
  EXPECT_TRUE(e.skeleton.has_value());
  EXPECT_EQ(infer::mean_shape_export(*m.model).angles.numel(), 0);
}

TEST(MotionExport, AnglesJsonRefusesBadInput) {
  const auto& names = infer::bone_names();
  const std::vector<int> parents(kNumBones, -1);
  Tensor a(Shape{2, kNumBones, 3});
  EXPECT_NO_THROW(infer::angles_to_json(a, names, parents, 10));
  const nlohmann::json j = nlohmann::json::parse(infer::angles_to_json(a, names, parents, 10));
  EXPECT_EQ(j["angles"].size(), 2u);
  EXPECT_THROW(infer::angles_to_json(a, std::span(names).first(19), parents, 10), Error);
  EXPECT_THROW(infer::angles_to_json(a, names, parents, 0), Error);
  a[7] = std::nanf("");
  try {
    infer::angles_to_json(a, names, parents, 10);
    ADD_FAILURE() << "a NaN angle was written";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 0, bone 2, axis 1"), std::string::npos) << e.what();
  }
}

TEST(MotionExport, ModelWithoutVaeIsRefusedNamingTheCheckpoint) {
  const fs::path file = test::save_tiny_model(scratch() / "run_novae", false);
  train::LoadedModel m = train::load_model(scratch() / "run_novae");
  ASSERT_FALSE(m.model->has_vae());
  const fs::path out = scratch() / "novae_out";
  try {
    infer::write_samples(*m.model, {}, out, m.checkpoint.string());
    ADD_FAILURE() << "a model without a VAE was sampled";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(m.checkpoint.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("stage 2"), std::string::npos) << msg;
  }
  EXPECT_FALSE(fs::exists(out)) << "a refused sample left its output directory";
  EXPECT_EQ(fs::canonical(m.checkpoint), fs::canonical(file));
}

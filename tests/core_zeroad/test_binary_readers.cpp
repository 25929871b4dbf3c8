// test_binary_readers.cpp: PMD and PSA readers on synthetic files with known contents: exact
// decodes, and pony::Error naming the file and the offset for every truncation and corruption.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

#include "autodiff/error.h"
#include "core/zeroad/pmd.h"
#include "core/zeroad/psa.h"
#include "test_bytes.h"

namespace pony::data {
namespace {

using test::Bytes;

// Offsets in the tiny PMD below.
constexpr size_t kVertexStart = 20, kVertexBytes = 52, kFaceCountAt = 176, kBoneCountAt = 186, kPropCountAt = 246;

Bytes tiny_pmd() {
  Bytes d;
  d.str("PSMD");
  d.u32(4);
  d.u32(0);  // data size, patched below
  d.u32(3);  // vertices
  d.u32(1);  // UV sets
  for (int v = 0; v < 3; ++v) {
    d.f32(float(v)), d.f32(2.0f * v + 0.5f), d.f32(-float(v));
    d.f32(0), d.f32(1), d.f32(0);
    d.f32(0.25f * v), d.f32(0.5f);
    d.u8(0), d.u8(1), d.u8(255), d.u8(255);
    d.f32(0.75f), d.f32(0.25f), d.f32(0), d.f32(0);
  }
  d.u32(1);
  d.u16(0), d.u16(1), d.u16(2);
  d.u32(2);
  d.f32(1), d.f32(2), d.f32(3), d.f32(0), d.f32(0), d.f32(0), d.f32(1);
  d.f32(0), d.f32(1), d.f32(0), d.f32(0), d.f32(0.6f), d.f32(0), d.f32(0.8f);
  d.u32(1);
  d.u32(4);
  d.str("head");
  d.f32(0.5f), d.f32(0), d.f32(0), d.f32(0), d.f32(0), d.f32(0), d.f32(1);
  d.u8(1);
  d.put_u32(8, uint32_t(d.b.size() - 12));
  return d;
}

// Runs fn, expects pony::Error whose message holds every one of `parts`.
void expect_error(const std::function<void()>& fn, std::initializer_list<std::string> parts, const std::string& context) {
  try {
    fn();
  } catch (const pony::Error& e) {
    const std::string what = e.what();
    for (const std::string& p : parts) EXPECT_NE(what.find(p), std::string::npos) << context << ": '" << what << "' lacks '" << p << "'";
    return;
  } catch (const std::exception& e) {
    ADD_FAILURE() << context << ": threw a non-pony exception: " << e.what();
    return;
  }
  ADD_FAILURE() << context << ": did not throw";
}

TEST(Pmd, TinyFileDecodesExactly) {
  const Bytes d = tiny_pmd();
  ASSERT_EQ(d.b.size(), 287u);
  const PmdMesh m = parse_pmd(d.b.data(), d.b.size(), "tiny.pmd");
  ASSERT_EQ(m.num_vertices(), 3);
  ASSERT_EQ(m.num_faces(), 1);
  ASSERT_EQ(m.num_uv_sets, 1);
  for (int v = 0; v < 3; ++v) {
    EXPECT_EQ(m.positions[3 * v + 0], float(v));
    EXPECT_EQ(m.positions[3 * v + 1], 2.0f * v + 0.5f);
    EXPECT_EQ(m.positions[3 * v + 2], -float(v));
    EXPECT_EQ(m.normals[3 * v + 1], 1.0f);
    EXPECT_EQ(m.uvs[2 * v], 0.25f * v);
    EXPECT_EQ(m.uvs[2 * v + 1], 0.5f);
    EXPECT_EQ(m.bone_ids[v][0], 0);
    EXPECT_EQ(m.bone_ids[v][1], 1);
    EXPECT_EQ(m.bone_ids[v][2], 255);
    EXPECT_EQ(m.weights[v][0], 0.75f);
    EXPECT_EQ(m.weights[v][1], 0.25f);
  }
  EXPECT_EQ(m.faces, (std::vector<int32_t>{0, 1, 2}));
  ASSERT_EQ(m.bones.size(), 2u);
  EXPECT_EQ(m.bones[0].t, (std::array<float, 3>{1, 2, 3}));
  EXPECT_EQ(m.bones[0].q, (std::array<float, 4>{0, 0, 0, 1}));
  EXPECT_NEAR(m.bones[1].q[1], 0.6f, 1e-7);
  EXPECT_NEAR(m.bones[1].q[3], 0.8f, 1e-7);
  ASSERT_EQ(m.prop_points.size(), 1u);
  EXPECT_EQ(m.prop_points[0].name, "head");
  EXPECT_EQ(m.prop_points[0].bone, 1);
  EXPECT_EQ(m.prop_points[0].transform.t[0], 0.5f);
}

TEST(Pmd, EveryTruncationThrowsNamingFileAndOffset) {
  const Bytes d = tiny_pmd();
  for (size_t n = 0; n < d.b.size(); ++n) {
    // As cut (the data size then disagrees) and with the data size patched to the cut length, so
    // that the count-versus-remaining checks are reached too.
    Bytes cut;
    cut.b.assign(d.b.begin(), d.b.begin() + long(n));
    expect_error([&] { parse_pmd(cut.b.data(), cut.b.size(), "tiny.pmd"); }, {"tiny.pmd", "offset"}, "cut at " + std::to_string(n));
    if (n >= 12) {
      cut.put_u32(8, uint32_t(n - 12));
      expect_error([&] { parse_pmd(cut.b.data(), cut.b.size(), "tiny.pmd"); }, {"tiny.pmd", "offset"},
                   "patched cut at " + std::to_string(n));
    }
  }
}

TEST(Pmd, TruncatedVertexBlockNamesTheCount) {
  Bytes d = tiny_pmd();
  const size_t n = kVertexStart + kVertexBytes + 40;  // inside vertex 1's weights
  d.b.resize(n);
  d.put_u32(8, uint32_t(n - 12));
  // The vertex block is checked as a whole first.
  expect_error([&] { parse_pmd(d.b.data(), d.b.size(), "tiny.pmd"); }, {"tiny.pmd", "truncated at offset 20", "3 vertices"}, "vertex block");
}

TEST(Pmd, CorruptHeadersAndCountsThrow) {
  auto expect_bad = [](const std::function<void(Bytes&)>& corrupt, std::initializer_list<std::string> parts, const std::string& what) {
    Bytes d = tiny_pmd();
    corrupt(d);
    expect_error([&] { parse_pmd(d.b.data(), d.b.size(), "tiny.pmd"); }, parts, what);
  };
  expect_bad([](Bytes& d) { d.b[0] = 'X'; }, {"tiny.pmd", "magic", "offset 0"}, "magic");
  expect_bad([](Bytes& d) { d.put_u32(4, 3); }, {"tiny.pmd", "version 3", "offset 4"}, "version");
  expect_bad([](Bytes& d) { d.put_u32(8, 5); }, {"tiny.pmd", "data size", "offset 8"}, "data size");
  expect_bad([](Bytes& d) { d.put_u32(12, 0xFFFFFFFFu); }, {"tiny.pmd", "truncated at offset 20", "vertices"}, "vertex count");
  expect_bad([](Bytes& d) { d.put_u32(16, 1000); }, {"tiny.pmd", "UV set count", "offset 16"}, "uv sets");
  expect_bad([](Bytes& d) { d.put_u32(kFaceCountAt, 1000000); }, {"tiny.pmd", "faces", "offset 180"}, "face count");
  expect_bad([](Bytes& d) { d.b[kFaceCountAt + 4 + 2] = 3; }, {"tiny.pmd", "face 0 index 3", "offset 182"}, "face index");
  expect_bad([](Bytes& d) { d.put_u32(kBoneCountAt, 300); }, {"tiny.pmd", "bone count 300", "offset 186"}, "bone count");
  expect_bad([](Bytes& d) { d.b[kVertexStart + kVertexBytes + 33] = 7; },
             {"tiny.pmd", "vertex 1 bone id 7", "offset " + std::to_string(kVertexStart + kVertexBytes + 33)}, "bone id");
  expect_bad([](Bytes& d) { d.put_f32(kVertexStart + 4, std::numeric_limits<float>::quiet_NaN()); },
             {"tiny.pmd", "vertex 0 position", "not finite", "offset 24"}, "nan");
  expect_bad([](Bytes& d) { d.put_f32(kBoneCountAt + 4 + 24, 2.0f); }, {"tiny.pmd", "bone 0 rotation", "unit quaternion"}, "quat");
  expect_bad([](Bytes& d) { d.put_u32(kPropCountAt, 9); }, {"tiny.pmd", "prop points", "offset 250"}, "prop count");
  expect_bad([](Bytes& d) { d.b.back() = 5; }, {"tiny.pmd", "prop point 0 bone 5", "offset 286"}, "prop bone");
  expect_bad([](Bytes& d) { d.u32(0); d.put_u32(8, uint32_t(d.b.size() - 12)); }, {"tiny.pmd", "unexpected bytes", "offset 287"}, "trailing");
}

Bytes tiny_psa() {
  Bytes d;
  d.str("PSSA");
  d.u32(1);
  d.u32(0);
  d.u32(4);
  d.str("walk");
  d.f32(33.3f);
  d.u32(2);  // bones
  d.u32(3);  // frames
  for (int f = 0; f < 3; ++f)
    for (int b = 0; b < 2; ++b) {
      d.f32(float(f)), d.f32(float(b)), d.f32(0.5f);
      d.f32(0), d.f32(0), d.f32(b ? 0.6f : 0.0f), d.f32(b ? 0.8f : 1.0f);
    }
  d.put_u32(8, uint32_t(d.b.size() - 12));
  return d;
}

TEST(Psa, TinyFileDecodesExactly) {
  const Bytes d = tiny_psa();
  const PsaAnimation a = parse_psa(d.b.data(), d.b.size(), "tiny.psa");
  EXPECT_EQ(a.name, "walk");
  EXPECT_EQ(a.frame_ms, 33.3f);
  ASSERT_EQ(a.num_bones, 2);
  ASSERT_EQ(a.num_frames, 3);
  ASSERT_EQ(a.states.size(), 6u);
  for (int f = 0; f < 3; ++f)
    for (int b = 0; b < 2; ++b) {
      const RigidTransform& s = a.states[f * 2 + b];
      EXPECT_EQ(s.t, (std::array<float, 3>{float(f), float(b), 0.5f}));
      EXPECT_NEAR(s.q[2], b ? 0.6f : 0.0f, 1e-7);
      EXPECT_NEAR(s.q[3], b ? 0.8f : 1.0f, 1e-7);
    }
}

TEST(Psa, EveryTruncationThrowsNamingFileAndOffset) {
  const Bytes d = tiny_psa();
  for (size_t n = 0; n < d.b.size(); ++n) {
    Bytes cut;
    cut.b.assign(d.b.begin(), d.b.begin() + long(n));
    expect_error([&] { parse_psa(cut.b.data(), cut.b.size(), "tiny.psa"); }, {"tiny.psa", "offset"}, "cut at " + std::to_string(n));
    if (n >= 12) {
      cut.put_u32(8, uint32_t(n - 12));
      expect_error([&] { parse_psa(cut.b.data(), cut.b.size(), "tiny.psa"); }, {"tiny.psa", "offset"}, "patched cut at " + std::to_string(n));
    }
  }
}

TEST(Psa, CorruptHeadersAndCountsThrow) {
  auto expect_bad = [](const std::function<void(Bytes&)>& corrupt, std::initializer_list<std::string> parts, const std::string& what) {
    Bytes d = tiny_psa();
    corrupt(d);
    expect_error([&] { parse_psa(d.b.data(), d.b.size(), "tiny.psa"); }, parts, what);
  };
  expect_bad([](Bytes& d) { d.b[3] = 'Z'; }, {"tiny.psa", "magic", "offset 0"}, "magic");
  expect_bad([](Bytes& d) { d.put_u32(4, 2); }, {"tiny.psa", "version 2", "offset 4"}, "version");
  expect_bad([](Bytes& d) { d.put_u32(12, 1u << 30); }, {"tiny.psa", "truncated at offset 16", "name"}, "name length");
  expect_bad([](Bytes& d) { d.put_f32(20, -1.0f); }, {"tiny.psa", "frame length", "offset 20"}, "frame length");
  expect_bad([](Bytes& d) { d.put_u32(28, 1000); }, {"tiny.psa", "1000 frames", "offset 32"}, "frame count");
  expect_bad([](Bytes& d) { d.put_f32(32 + 28 + 12, 3.0f); }, {"tiny.psa", "frame 0 bone 1 rotation", "offset 72"}, "quat");
}

TEST(ReadFiles, MissingFileNamesThePath) {
  expect_error([] { read_pmd("/nonexistent/dir/horse.pmd"); }, {"/nonexistent/dir/horse.pmd"}, "missing pmd");
  expect_error([] { read_psa("/nonexistent/dir/walk.psa"); }, {"/nonexistent/dir/walk.psa"}, "missing psa");
}

}  // namespace
}  // namespace pony::data

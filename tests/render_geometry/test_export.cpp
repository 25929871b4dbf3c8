// test_export.cpp: OBJ / PLY round trips through OpenMesh (positions, faces, colours, normals,
// non-manifold input), and the glTF round trip: the .glb is read back with tinygltf, glTF's
// skinning formula (joint matrix = global(joint) * inverseBind, v' = sum of the top-4 weights) is
// applied at every frame, and the result must match our LBS with the same top-4 weights and the
// rigid root pose within 1e-4.
#include <gtest/gtest.h>

#include <tiny_gltf.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include "autodiff/ops.h"
#include "geometry_test_util.h"
#include "render/export_gltf.h"
#include "render/export_mesh.h"
#include "render/mesh_topology.h"
#include "render/skeleton.h"
#include "render/skeleton_angles.h"
#include "render/skinning.h"

using namespace pony;
namespace fs = std::filesystem;

namespace {

fs::path scratch_dir() {
  fs::path d = fs::temp_directory_path() / ("pony_export_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

const test::TestMesh& quadruped() {
  static const test::TestMesh m = test::extract_quadruped(64);
  return m;
}

Tensor vertex_colors(const Tensor& v) {
  const int64_t V = v.numel() / 3;
  Tensor c(Shape{V, 3});
  for (int64_t i = 0; i < V; ++i)
    for (int k = 0; k < 3; ++k) c[3 * i + k] = real(0.5 + 0.5 * std::sin(2.0 * v[3 * i + k] + k));
  return c;
}

// Reads accessor `index` as doubles (float or unsigned byte/short components).
std::vector<double> read_accessor(const tinygltf::Model& m, int index, int* ncomp = nullptr) {
  const tinygltf::Accessor& a = m.accessors[size_t(index)];
  const tinygltf::BufferView& bv = m.bufferViews[size_t(a.bufferView)];
  const unsigned char* base = m.buffers[size_t(bv.buffer)].data.data() + bv.byteOffset + a.byteOffset;
  const int n = tinygltf::GetNumComponentsInType(uint32_t(a.type));
  const int csize = tinygltf::GetComponentSizeInBytes(uint32_t(a.componentType));
  const size_t stride = bv.byteStride ? bv.byteStride : size_t(n * csize);
  std::vector<double> out;
  for (size_t i = 0; i < a.count; ++i)
    for (int k = 0; k < n; ++k) {
      const unsigned char* p = base + i * stride + size_t(k * csize);
      switch (a.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: { float f; std::memcpy(&f, p, 4); out.push_back(f); break; }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: out.push_back(*p); break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { uint16_t s; std::memcpy(&s, p, 2); out.push_back(s); break; }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { uint32_t s; std::memcpy(&s, p, 4); out.push_back(s); break; }
        default: ADD_FAILURE() << "unexpected component type";
      }
    }
  if (ncomp) *ncomp = n;
  return out;
}

Eigen::Matrix4d trs(const std::vector<double>& t, const std::vector<double>& q, const std::vector<double>& s) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (q.size() == 4) R = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
  Eigen::Vector3d sc(1, 1, 1);
  if (s.size() == 3) sc = Eigen::Vector3d(s[0], s[1], s[2]);
  M.topLeftCorner<3, 3>() = R * sc.asDiagonal();
  if (t.size() == 3) M.topRightCorner<3, 1>() = Eigen::Vector3d(t[0], t[1], t[2]);
  return M;
}

// glTF's skinning of the first mesh at every key frame of the first animation: [T][V*3].
std::vector<std::vector<double>> gltf_skinned_frames(const tinygltf::Model& m) {
  const tinygltf::Primitive& prim = m.meshes[0].primitives[0];
  const std::vector<double> pos = read_accessor(m, prim.attributes.at("POSITION"));
  const std::vector<double> joints = read_accessor(m, prim.attributes.at("JOINTS_0"));
  const std::vector<double> weights = read_accessor(m, prim.attributes.at("WEIGHTS_0"));
  const tinygltf::Skin& skin = m.skins[0];
  const std::vector<double> ibm = read_accessor(m, skin.inverseBindMatrices);
  std::map<int, int> parent;
  for (size_t n = 0; n < m.nodes.size(); ++n)
    for (int c : m.nodes[n].children) parent[c] = int(n);
  const tinygltf::Animation& anim = m.animations[0];
  const std::vector<double> times = read_accessor(m, anim.samplers[0].input);
  std::vector<std::vector<double>> frames;
  for (size_t f = 0; f < times.size(); ++f) {
    // Node TRS at key f (sampling exactly at a key time gives the key's value).
    std::vector<std::vector<double>> T(m.nodes.size()), R(m.nodes.size()), S(m.nodes.size());
    for (size_t n = 0; n < m.nodes.size(); ++n) {
      T[n] = m.nodes[n].translation;
      R[n] = m.nodes[n].rotation;
      S[n] = m.nodes[n].scale;
    }
    for (const auto& ch : anim.channels) {
      const auto& smp = anim.samplers[size_t(ch.sampler)];
      int nc = 0;
      const std::vector<double> out = read_accessor(m, smp.output, &nc);
      const std::vector<double> in = read_accessor(m, smp.input);
      EXPECT_EQ(smp.interpolation, "LINEAR");
      EXPECT_EQ(in[f], times[f]);
      std::vector<double> v(out.begin() + long(f) * nc, out.begin() + long(f + 1) * nc);
      (ch.target_path == "rotation" ? R : ch.target_path == "translation" ? T : S)[size_t(ch.target_node)] = v;
    }
    std::vector<Eigen::Matrix4d> global(m.nodes.size());
    std::vector<char> done(m.nodes.size(), 0);
    std::function<Eigen::Matrix4d(int)> g = [&](int n) -> Eigen::Matrix4d {
      if (!done[size_t(n)]) {
        const Eigen::Matrix4d local = trs(T[size_t(n)], R[size_t(n)], S[size_t(n)]);
        global[size_t(n)] = parent.count(n) ? Eigen::Matrix4d(g(parent[n]) * local) : local;
        done[size_t(n)] = 1;
      }
      return global[size_t(n)];
    };
    const Eigen::Matrix4d mesh_inv = g(0).inverse();  // node 0 holds the mesh
    std::vector<Eigen::Matrix4d> jm(skin.joints.size());
    for (size_t k = 0; k < skin.joints.size(); ++k) {
      Eigen::Matrix4d inv;
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) inv(r, c) = ibm[16 * k + size_t(4 * c + r)];  // column-major
      jm[k] = mesh_inv * g(skin.joints[k]) * inv;
    }
    std::vector<double> posed(pos.size());
    for (size_t i = 0; i < pos.size() / 3; ++i) {
      Eigen::Matrix4d S4 = Eigen::Matrix4d::Zero();
      for (int q = 0; q < 4; ++q) S4 += weights[4 * i + size_t(q)] * jm[size_t(joints[4 * i + size_t(q)])];
      const Eigen::Vector4d p = S4 * Eigen::Vector4d(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2], 1);
      for (int k = 0; k < 3; ++k) posed[3 * i + size_t(k)] = p[k];
    }
    frames.push_back(posed);
  }
  return frames;
}

Tensor euler_rotations(const Tensor& ang) {  // [T,3] -> [T,3,3]
  Tape t;
  return euler_xyz_to_matrix(t.constant(ang)).value();
}

}  // namespace

TEST(ExportMesh, PlyAndObjRoundTrip) {
  const test::TestMesh& m = quadruped();
  const Tensor colors = vertex_colors(m.vertices);
  Tape t;
  const fs::path dir = scratch_dir();
  for (const char* name : {"quadruped.ply", "quadruped.obj", "quadruped_ascii.ply"}) {
    const std::string path = (dir / name).string();
    MeshWriteOptions opt;
    opt.binary = std::string(name) != "quadruped_ascii.ply";
    EXPECT_EQ(write_mesh_file(path, m.vertices, m.faces, colors, Tensor(), opt), 0);
    EXPECT_FALSE(fs::exists(path + ".tmp"));
    const MeshFile back = read_mesh_file(path);
    ASSERT_EQ(back.vertices.shape(), m.vertices.shape()) << name;
    for (int64_t i = 0; i < m.vertices.numel(); ++i) EXPECT_NEAR(back.vertices[i], m.vertices[i], 1e-6) << name;
    EXPECT_EQ(back.faces, m.faces) << name;
    ASSERT_EQ(back.colors.shape(), colors.shape()) << name;
    for (int64_t i = 0; i < colors.numel(); ++i) EXPECT_NEAR(back.colors[i], colors[i], 0.5 / 255 + 1e-6) << name;
  }
  EXPECT_THROW(write_mesh_file((dir / "x.stl").string(), m.vertices, m.faces), Error);
}

TEST(ExportMesh, NormalsAndNonManifoldFaces) {
  // Three triangles on one edge (0, 1): OpenMesh rejects the third; it is kept on copies.
  Tensor v(Shape{5, 3}, {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1});
  const std::vector<int32_t> f = {0, 1, 2, 1, 0, 3, 0, 1, 4};
  Tensor n(Shape{5, 3}, {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 1, 0});
  const std::string path = (scratch_dir() / "fan.ply").string();
  EXPECT_EQ(write_mesh_file(path, v, f, Tensor(), n), 3);
  const MeshFile back = read_mesh_file(path);
  EXPECT_EQ(back.faces.size(), 9u);
  EXPECT_EQ(back.vertices.shape(), Shape({8, 3}));
  ASSERT_EQ(back.normals.shape(), Shape({8, 3}));
  EXPECT_EQ(back.normals[3 * 4 + 1], 1);
}

TEST(ExportGltf, SkinnedAnimationRoundTrip) {
  const test::TestMesh& m = quadruped();
  const int64_t V = m.vertices.numel() / 3;
  const Skeleton sk = estimate_skeletons(m.vertices)[0];
  const RestPose rest = rest_pose(std::span<const Skeleton>(&sk, 1));
  const Tensor weights = skinning_weights(m.vertices.data(), V, sk);
  const Tensor top4 = dense_weights(top_k_weights(weights, 4), kNumBones);

  const int64_t T = 12;
  Rng rng(42);
  Tensor raw = Tensor::randn(Shape{T, kNumBones, 3}, rng, real(6));
  AngleConstraints c;
  c.extra_constraints = false;
  Tape t;
  const Tensor angles = constrain_bone_angles(t.constant(raw), c).value();
  const Tensor root_rot = euler_rotations(Tensor::uniform(Shape{T, 3}, rng, real(-0.8), real(0.8)));
  const Tensor root_tr = Tensor::uniform(Shape{T, 3}, rng, real(-1), real(1));

  GltfExport e;
  e.name = "quadruped";
  e.vertices = m.vertices;
  e.faces = m.faces;
  e.colors = vertex_colors(m.vertices);
  e.skeleton = sk;
  e.weights = weights;
  e.angles = angles;
  e.root_rotation = root_rot;
  e.root_translation = root_tr;
  e.fps = 10;
  const std::string path = (scratch_dir() / "quadruped.glb").string();
  write_glb(path, e);
  ASSERT_TRUE(fs::exists(path));
  {
    std::ifstream is(path, std::ios::binary);
    char magic[4];
    uint32_t version = 0;
    is.read(magic, 4);
    is.read(reinterpret_cast<char*>(&version), 4);
    EXPECT_EQ(std::string(magic, 4), "glTF");
    EXPECT_EQ(version, 2u);
  }

  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path)) << err;
  EXPECT_TRUE(err.empty()) << err;
  EXPECT_EQ(model.asset.version, "2.0");
  ASSERT_EQ(model.skins.size(), 1u);
  EXPECT_EQ(model.skins[0].joints.size(), size_t(kNumBones + 1));
  ASSERT_EQ(model.animations.size(), 1u);
  EXPECT_EQ(model.animations[0].channels.size(), size_t(kNumBones + 2));
  const std::vector<double> times = read_accessor(model, model.animations[0].samplers[0].input);
  ASSERT_EQ(times.size(), size_t(T));
  EXPECT_NEAR(times[5], 0.5, 1e-7);

  const std::vector<std::vector<double>> frames = gltf_skinned_frames(model);
  ASSERT_EQ(frames.size(), size_t(T));
  double worst = 0;
  for (int64_t f = 0; f < T; ++f) {
    Tape tf;
    Tensor af(Shape{1, kNumBones, 3}, std::span<const real>(angles.data() + f * kNumBones * 3, kNumBones * 3));
    Var posed = linear_blend_skinning(tf.constant(af), tf.constant(m.vertices), top4, rest);
    Var rigid = apply_rigid_pose(posed, tf.constant(Tensor(Shape{1, 3, 3}, std::span<const real>(root_rot.data() + 9 * f, 9))),
                                 tf.constant(Tensor(Shape{1, 3}, std::span<const real>(root_tr.data() + 3 * f, 3))));
    for (int64_t i = 0; i < V * 3; ++i) worst = std::max(worst, std::abs(frames[size_t(f)][size_t(i)] - rigid.data()[i]));
  }
  std::printf("glTF round trip: %lld frames x %lld vertices, max |glTF - LBS| = %.2e\n", (long long)T, (long long)V, worst);
  EXPECT_LT(worst, 1e-4);
}

TEST(ExportGltf, StaticMeshAndErrors) {
  const test::TestMesh& m = quadruped();
  GltfExport e;
  e.vertices = m.vertices;
  e.faces = m.faces;
  const std::string path = (scratch_dir() / "static.glb").string();
  write_glb(path, e);
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path)) << err;
  EXPECT_TRUE(model.skins.empty());
  const std::vector<double> idx = read_accessor(model, model.meshes[0].primitives[0].indices);
  ASSERT_EQ(idx.size(), m.faces.size());
  for (size_t i = 0; i < idx.size(); ++i) EXPECT_EQ(int32_t(idx[i]), m.faces[i]);
  GltfExport bad = e;
  bad.angles = Tensor(Shape{2, kNumBones, 3});
  EXPECT_THROW(write_glb(path, bad), Error);  // an animation without a skeleton
  bad = e;
  bad.faces.push_back(0);
  EXPECT_THROW(write_glb(path, bad), Error);
}

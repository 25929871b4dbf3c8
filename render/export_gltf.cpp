// export_gltf.cpp: the .glb writer; see export_gltf.h. Everything is assembled in double and
// stored as float32 (glTF has no double attributes).
#include "render/export_gltf.h"

#include <tiny_gltf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "autodiff/error.h"
#include "render/skinning.h"
#include "render/skinning_kernels.h"

PONY_NS_BEGIN

namespace {

using Mat3 = std::array<double, 9>;  // row-major
using Quat = std::array<double, 4>;  // x, y, z, w (glTF order)

constexpr int kArrayBuffer = 34962;         // GL_ARRAY_BUFFER
constexpr int kElementArrayBuffer = 34963;  // GL_ELEMENT_ARRAY_BUFFER

Mat3 mat_mul(const Mat3& a, const Mat3& b) {
  Mat3 c{};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      for (int q = 0; q < 3; ++q) c[3 * r + q] += a[3 * r + k] * b[3 * k + q];
  return c;
}

Mat3 transpose(const Mat3& a) {
  return {a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]};
}

// Shepperd's method: the largest of w, x, y, z first, for accuracy.
Quat quat_from_matrix(const Mat3& m) {
  const double tr = m[0] + m[4] + m[8];
  Quat q;
  if (tr > m[0] && tr > m[4] && tr > m[8]) {
    const double s = std::sqrt(1 + tr) * 2;
    q = {(m[7] - m[5]) / s, (m[2] - m[6]) / s, (m[3] - m[1]) / s, s / 4};
  } else if (m[0] > m[4] && m[0] > m[8]) {
    const double s = std::sqrt(1 + m[0] - m[4] - m[8]) * 2;
    q = {s / 4, (m[1] + m[3]) / s, (m[2] + m[6]) / s, (m[7] - m[5]) / s};
  } else if (m[4] > m[8]) {
    const double s = std::sqrt(1 + m[4] - m[0] - m[8]) * 2;
    q = {(m[1] + m[3]) / s, s / 4, (m[5] + m[7]) / s, (m[2] - m[6]) / s};
  } else {
    const double s = std::sqrt(1 + m[8] - m[0] - m[4]) * 2;
    q = {(m[2] + m[6]) / s, (m[5] + m[7]) / s, s / 4, (m[3] - m[1]) / s};
  }
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& x : q) x /= n;
  return q;
}

// Keeps q on the hemisphere of prev so that slerp takes the short way.
void align(Quat& q, const Quat* prev) {
  if (!prev) {
    if (q[3] < 0)
      for (double& x : q) x = -x;
    return;
  }
  const double d = q[0] * (*prev)[0] + q[1] * (*prev)[1] + q[2] * (*prev)[2] + q[3] * (*prev)[3];
  if (d < 0)
    for (double& x : q) x = -x;
}

struct Frame {  // a rest frame as rotation + origin, double
  Mat3 R;
  std::array<double, 3> P;
};

Frame bone_frame(const Skeleton& s, int j) {
  real f[12];
  bone_rest_frame(s.start(j), s.end(j), f);
  Frame fr;
  for (int i = 0; i < 9; ++i) fr.R[size_t(i)] = f[i];
  for (int i = 0; i < 3; ++i) fr.P[size_t(i)] = f[9 + i];
  return fr;
}

// Appends raw bytes to the buffer (4-byte aligned) and a bufferView over them; returns its index.
int add_view(tinygltf::Model& m, const void* data, size_t bytes, int target) {
  auto& buf = m.buffers[0].data;
  while (buf.size() % 4) buf.push_back(0);
  tinygltf::BufferView bv;
  bv.buffer = 0;
  bv.byteOffset = buf.size();
  bv.byteLength = bytes;
  if (target) bv.target = target;
  const auto* p = static_cast<const unsigned char*>(data);
  buf.insert(buf.end(), p, p + bytes);
  m.bufferViews.push_back(bv);
  return int(m.bufferViews.size() - 1);
}

template <class T>
int add_accessor(tinygltf::Model& m, const std::vector<T>& values, int component, int type, int ncomp, int target,
                 bool minmax = false, bool normalized = false) {
  tinygltf::Accessor a;
  a.bufferView = add_view(m, values.data(), values.size() * sizeof(T), target);
  a.byteOffset = 0;
  a.componentType = component;
  a.type = type;
  a.count = values.size() / size_t(ncomp);
  a.normalized = normalized;
  if (minmax && !values.empty()) {
    a.minValues.assign(size_t(ncomp), 1e300);
    a.maxValues.assign(size_t(ncomp), -1e300);
    for (size_t i = 0; i < values.size(); ++i) {
      const size_t c = i % size_t(ncomp);
      a.minValues[c] = std::min(a.minValues[c], double(values[i]));
      a.maxValues[c] = std::max(a.maxValues[c], double(values[i]));
    }
  }
  m.accessors.push_back(a);
  return int(m.accessors.size() - 1);
}

std::vector<float> to_float(const Tensor& t) {
  std::vector<float> v(static_cast<size_t>(t.numel()));
  for (int64_t i = 0; i < t.numel(); ++i) v[size_t(i)] = float(t[i]);
  return v;
}

// Area-weighted vertex normals with the (0, 0, 1) fallback, as mesh_normals.h.
std::vector<float> rest_normals(const Tensor& vertices, const std::vector<int32_t>& faces) {
  const int64_t V = vertices.shape()[0];
  std::vector<double> s(static_cast<size_t>(3 * V), 0.0);
  const real* p = vertices.data();
  for (size_t f = 0; f < faces.size(); f += 3) {
    const real* a = p + 3 * faces[f];
    const real* b = p + 3 * faces[f + 1];
    const real* c = p + 3 * faces[f + 2];
    const double e1[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
    const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
    const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    for (int k = 0; k < 3; ++k)
      for (int q = 0; q < 3; ++q) s[size_t(3 * faces[f + size_t(k)] + q)] += n[q];
  }
  std::vector<float> out(static_cast<size_t>(3 * V));
  for (int64_t i = 0; i < V; ++i) {
    const double* v = s.data() + 3 * i;
    const double sq = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    for (int k = 0; k < 3; ++k)
      out[size_t(3 * i + k)] = sq > 1e-20 ? float(v[k] / std::sqrt(sq)) : (k == 2 ? 1.0f : 0.0f);
  }
  return out;
}

void check_inputs(const GltfExport& d) {
  const char* op = "write_glb";
  PONY_CHECK(d.vertices.ndim() == 2 && d.vertices.shape()[1] == 3 && d.vertices.shape()[0] > 0, op, ": vertices ",
             d.vertices.shape().str(), ", expected [V,3] with V > 0");
  const int64_t V = d.vertices.shape()[0];
  PONY_CHECK(d.faces.size() % 3 == 0 && !d.faces.empty(), op, ": ", d.faces.size(), " face indices, expected 3F > 0");
  for (size_t i = 0; i < d.faces.size(); ++i)
    PONY_CHECK(d.faces[i] >= 0 && d.faces[i] < V, op, ": face ", i / 3, " has vertex ", d.faces[i], " outside [0, ", V, ")");
  for (const Tensor* t : {&d.colors, &d.normals})
    PONY_CHECK(t->numel() == 0 || t->shape() == Shape({V, 3}), op, ": per-vertex colours/normals ", t->shape().str(),
               " vs ", V, " vertices");
  if (!d.skeleton) {
    PONY_CHECK(d.angles.numel() == 0, op, ": an animation needs a skeleton");
    return;
  }
  PONY_CHECK(d.weights.shape() == Shape({V, kNumBones}), op, ": weights ", d.weights.shape().str(), ", expected [", V,
             ", ", kNumBones, "]");
  PONY_CHECK(d.bone_names.empty() || d.bone_names.size() == size_t(kNumBones), op, ": ", d.bone_names.size(),
             " bone names, expected ", kNumBones, " or none");
  if (d.angles.numel() == 0) return;
  PONY_CHECK(d.angles.ndim() == 3 && d.angles.shape()[1] == kNumBones && d.angles.shape()[2] == 3, op, ": angles ",
             d.angles.shape().str(), ", expected [T,20,3]");
  const int64_t T = d.angles.shape()[0];
  PONY_CHECK(d.root_rotation.numel() == 0 || d.root_rotation.shape() == Shape({T, 3, 3}), op, ": root rotation ",
             d.root_rotation.shape().str(), " vs ", T, " frames: expected [T,3,3]");
  PONY_CHECK(d.root_translation.numel() == 0 || d.root_translation.shape() == Shape({T, 3}), op, ": root translation ",
             d.root_translation.shape().str(), " vs ", T, " frames: expected [T,3]");
  PONY_CHECK(d.fps > 0, op, ": fps ", d.fps, " must be positive");
}

}  // namespace

void write_glb(const std::string& path, const GltfExport& d) {
  check_inputs(d);
  const int64_t V = d.vertices.shape()[0];
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "Ponymation-C++";
  {
    tinygltf::Value::Object extras;
    extras["units"] = tinygltf::Value(std::string(
        "model units, written as metres; the reference's canonical space (SDF grid spans [-3.5, 3.5])"));
    extras["axes"] = tinygltf::Value(std::string("+Y up, right-handed, body along z (glTF convention)"));
    extras["colors"] = tinygltf::Value(std::string("COLOR_0 linear RGB in [0, 1]"));
    m.asset.extras = tinygltf::Value(extras);
  }
  m.buffers.resize(1);
  m.scenes.resize(1);
  m.defaultScene = 0;

  // Mesh.
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] =
      add_accessor(m, to_float(d.vertices), TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 3, kArrayBuffer, true);
  prim.attributes["NORMAL"] = add_accessor(m, d.normals.numel() ? to_float(d.normals) : rest_normals(d.vertices, d.faces),
                                           TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 3, kArrayBuffer);
  if (d.colors.numel()) {
    std::vector<float> c = to_float(d.colors);
    for (float& x : c) x = std::clamp(x, 0.0f, 1.0f);
    prim.attributes["COLOR_0"] = add_accessor(m, c, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, 3, kArrayBuffer);
  }
  std::vector<uint32_t> idx(d.faces.begin(), d.faces.end());
  prim.indices = add_accessor(m, idx, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, 1, kElementArrayBuffer);
  {
    tinygltf::Material mat;
    mat.name = d.name + "_material";
    mat.pbrMetallicRoughness.baseColorFactor = {1, 1, 1, 1};
    mat.pbrMetallicRoughness.metallicFactor = 0;
    mat.pbrMetallicRoughness.roughnessFactor = 1;
    mat.doubleSided = true;
    m.materials.push_back(mat);
    prim.material = 0;
  }

  tinygltf::Node mesh_node;
  mesh_node.name = d.name;
  mesh_node.mesh = 0;
  m.scenes[0].nodes.push_back(0);

  if (d.skeleton) {
    const Skeleton& s = *d.skeleton;
    const int J = kNumBones;
    const int root = 1, bone0 = 2;  // node indices
    // Skin attributes: top-4 weights.
    const TopWeights top = top_k_weights(d.weights, 4);
    std::vector<uint8_t> joints(top.joints.begin(), top.joints.end());
    std::vector<float> weights(top.weights.size());
    for (size_t i = 0; i < weights.size(); ++i) weights[i] = float(top.weights[i]);
    for (int64_t i = 0; i < V; ++i) {  // renormalise in float, as validators check the float sum
      float* w = weights.data() + 4 * i;
      const float sum = w[0] + w[1] + w[2] + w[3];
      for (int q = 0; q < 4; ++q) w[q] /= sum;
    }
    prim.attributes["JOINTS_0"] =
        add_accessor(m, joints, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, TINYGLTF_TYPE_VEC4, 4, kArrayBuffer);
    prim.attributes["WEIGHTS_0"] =
        add_accessor(m, weights, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC4, 4, kArrayBuffer);

    std::vector<Frame> fr(static_cast<size_t>(J));
    for (int j = 0; j < J; ++j) fr[size_t(j)] = bone_frame(s, j);
    // Rest-relative rotations rot(L_j) and translations.
    std::vector<Mat3> rel(static_cast<size_t>(J));
    tinygltf::Node root_node;
    root_node.name = "root";
    m.nodes.push_back(mesh_node);
    m.nodes.push_back(root_node);
    for (int j = 0; j < J; ++j) {
      const int p = s.parent[size_t(j)];
      tinygltf::Node n;
      n.name = d.bone_names.empty() ? "bone_" + std::to_string(j) : d.bone_names[size_t(j)];
      std::array<double, 3> t;
      if (p < 0) {
        rel[size_t(j)] = fr[size_t(j)].R;
        t = fr[size_t(j)].P;
      } else {
        const Mat3 RpT = transpose(fr[size_t(p)].R);
        rel[size_t(j)] = mat_mul(RpT, fr[size_t(j)].R);
        const double dp[3] = {fr[size_t(j)].P[0] - fr[size_t(p)].P[0], fr[size_t(j)].P[1] - fr[size_t(p)].P[1],
                              fr[size_t(j)].P[2] - fr[size_t(p)].P[2]};
        for (int r = 0; r < 3; ++r) t[size_t(r)] = RpT[size_t(3 * r)] * dp[0] + RpT[size_t(3 * r + 1)] * dp[1] + RpT[size_t(3 * r + 2)] * dp[2];
      }
      const Quat q = quat_from_matrix(rel[size_t(j)]);
      n.rotation = {q[0], q[1], q[2], q[3]};
      n.translation = {t[0], t[1], t[2]};
      m.nodes.push_back(n);
    }
    for (int j = 0; j < J; ++j) {
      const int p = s.parent[size_t(j)];
      m.nodes[size_t(p < 0 ? root : bone0 + p)].children.push_back(bone0 + j);
    }
    m.scenes[0].nodes.push_back(root);

    // Skin: the bones, then the root; inverse bind matrices M_j^-1 (column-major).
    tinygltf::Skin skin;
    skin.name = d.name + "_skeleton";
    skin.skeleton = root;
    std::vector<float> ibm;
    ibm.reserve(size_t(16 * (J + 1)));
    for (int j = 0; j <= J; ++j) {
      double M[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  // column-major
      if (j < J) {
        const Frame& f = fr[size_t(j)];
        // [R^T | -R^T P]: element (r, c) at M[c * 4 + r].
        for (int r = 0; r < 3; ++r) {
          double tr = 0;
          for (int c = 0; c < 3; ++c) {
            M[c * 4 + r] = f.R[size_t(3 * c + r)];
            tr -= f.R[size_t(3 * c + r)] * f.P[size_t(c)];
          }
          M[12 + r] = tr;
        }
      }
      for (double x : M) ibm.push_back(float(x));
      skin.joints.push_back(j < J ? bone0 + j : root);
    }
    skin.inverseBindMatrices = add_accessor(m, ibm, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_MAT4, 16, 0);
    m.skins.push_back(skin);
    m.nodes[0].skin = 0;

    // Animation.
    if (d.angles.numel()) {
      const int64_t T = d.angles.shape()[0];
      tinygltf::Animation anim;
      anim.name = d.name + "_motion";
      std::vector<float> times(static_cast<size_t>(T));
      for (int64_t f = 0; f < T; ++f) times[size_t(f)] = float(double(f) / d.fps);
      const int input = add_accessor(m, times, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_SCALAR, 1, 0, true);
      auto add_channel = [&](int node, const char* prop, const std::vector<float>& values, int type, int ncomp) {
        tinygltf::AnimationSampler smp;
        smp.input = input;
        smp.output = add_accessor(m, values, TINYGLTF_COMPONENT_TYPE_FLOAT, type, ncomp, 0);
        smp.interpolation = "LINEAR";
        anim.samplers.push_back(smp);
        tinygltf::AnimationChannel ch;
        ch.sampler = int(anim.samplers.size() - 1);
        ch.target_node = node;
        ch.target_path = prop;
        anim.channels.push_back(ch);
      };
      for (int j = 0; j < J; ++j) {
        std::vector<float> rot;
        rot.reserve(size_t(4 * T));
        Quat prev{};
        for (int64_t f = 0; f < T; ++f) {
          real Rot[9];
          skin::euler_xyz_matrix(d.angles.data() + (f * J + j) * 3, Rot);
          Mat3 R;
          for (int i = 0; i < 9; ++i) R[size_t(i)] = Rot[i];
          Quat q = quat_from_matrix(mat_mul(rel[size_t(j)], R));
          align(q, f ? &prev : nullptr);
          prev = q;
          for (double x : q) rot.push_back(float(x));
        }
        add_channel(bone0 + j, "rotation", rot, TINYGLTF_TYPE_VEC4, 4);
      }
      std::vector<float> rt, rr;
      Quat prev{};
      for (int64_t f = 0; f < T; ++f) {
        for (int k = 0; k < 3; ++k) rt.push_back(d.root_translation.numel() ? float(d.root_translation[f * 3 + k]) : 0.0f);
        Mat3 R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
        if (d.root_rotation.numel())
          for (int i = 0; i < 9; ++i) R[size_t(i)] = d.root_rotation[f * 9 + i];
        Quat q = quat_from_matrix(R);
        align(q, f ? &prev : nullptr);
        prev = q;
        for (double x : q) rr.push_back(float(x));
      }
      add_channel(root, "translation", rt, TINYGLTF_TYPE_VEC3, 3);
      add_channel(root, "rotation", rr, TINYGLTF_TYPE_VEC4, 4);
      m.animations.push_back(anim);
    }
  } else {
    m.nodes.push_back(mesh_node);
  }
  tinygltf::Mesh mesh;
  mesh.name = d.name;
  mesh.primitives.push_back(prim);
  m.meshes.push_back(mesh);

  const std::filesystem::path target(path);
  const std::string tmp = target.string() + ".tmp";
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToFile(&m, tmp, true, true, false, true)) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw_error("write_glb: tinygltf failed to write ", path);
  }
  std::filesystem::rename(tmp, target);
}

PONY_NS_END

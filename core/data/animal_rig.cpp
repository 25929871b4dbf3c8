// animal_rig.cpp: rigid-transform algebra, rig validation, the canonical frame, clip sampling and
// 0 A.D.-style linear blend skinning (see animal_rig.h).
#include "core/data/animal_rig.h"

#include <cmath>
#include <limits>

#include "autodiff/error.h"

namespace pony::data {

Mat4 to_matrix(const RigidTransform& tr) {
  const float x = tr.q[0], y = tr.q[1], z = tr.q[2], w = tr.q[3];
  return {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),     tr.t[0],
          2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),     tr.t[1],
          2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y), tr.t[2],
          0,                       0,                       0,                       1};
}

Mat4 mat4_mul(const Mat4& a, const Mat4& b) {
  Mat4 c{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      float s = 0;
      for (int k = 0; k < 4; ++k) s += a[i * 4 + k] * b[k * 4 + j];
      c[i * 4 + j] = s;
    }
  return c;
}

Mat4 mat4_rigid_inverse(const Mat4& m) {
  Mat4 r = mat4_identity();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r[i * 4 + j] = m[j * 4 + i];
  for (int i = 0; i < 3; ++i) r[i * 4 + 3] = -(r[i * 4 + 0] * m[3] + r[i * 4 + 1] * m[7] + r[i * 4 + 2] * m[11]);
  return r;
}

Mat4 mat4_identity() { return {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; }

std::array<float, 3> transform_point(const Mat4& m, const std::array<float, 3>& p) {
  return {m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3], m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7],
          m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11]};
}

RigidTransform interpolate(const RigidTransform& a, const RigidTransform& b, float alpha) {
  RigidTransform r;
  for (int i = 0; i < 3; ++i) r.t[i] = a.t[i] + alpha * (b.t[i] - a.t[i]);
  double dot = 0;
  for (int i = 0; i < 4; ++i) dot += double(a.q[i]) * b.q[i];
  const double sign = dot < 0 ? -1.0 : 1.0;  // shortest arc
  dot = std::fabs(dot);
  double wa, wb;
  if (dot > 0.9995) {  // nearly parallel: normalised lerp
    wa = 1 - alpha, wb = alpha;
  } else {
    const double theta = std::acos(dot);
    wa = std::sin((1 - alpha) * theta) / std::sin(theta);
    wb = std::sin(alpha * theta) / std::sin(theta);
  }
  double q[4], norm2 = 0;
  for (int i = 0; i < 4; ++i) q[i] = wa * a.q[i] + wb * sign * b.q[i], norm2 += q[i] * q[i];
  const double inv = 1.0 / std::sqrt(norm2);
  for (int i = 0; i < 4; ++i) r.q[i] = float(q[i] * inv);
  return r;
}

void AnimalRig::validate() const {
  const std::string who = "animal rig '" + name + "'";
  PONY_CHECK(positions.size() % 3 == 0 && !positions.empty(), who, ": positions must be a non-empty [V,3] list");
  PONY_CHECK(faces.size() % 3 == 0 && !faces.empty(), who, ": faces must be a non-empty [F,3] list");
  const int64_t v = num_vertices();
  for (float p : positions) PONY_CHECK(std::isfinite(p), who, ": positions hold a non-finite value");
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < v, who, ": faces[", i / 3, "] indexes vertex ", faces[i], " of ", v);
  if (!texture.empty()) {
    PONY_CHECK(texture.type() == CV_8UC3, who, ": texture must be 8-bit RGB");
    PONY_CHECK(int64_t(uvs.size()) == 2 * v, who, ": uvs must be [V,2] with a texture, got ", uvs.size(), " values");
  } else {
    PONY_CHECK(int64_t(colors.size()) == 3 * v, who, ": colors must be [V,3] without a texture, got ", colors.size());
  }
  const int b = num_bones();
  PONY_CHECK(b > 0, who, ": has no bones");
  PONY_CHECK(int(bone_parent.size()) == b && int(bone_rest.size()) == b, who,
             ": bone_names, bone_parent and bone_rest sizes differ");
  for (int i = 0; i < b; ++i)
    PONY_CHECK(bone_parent[i] >= -1 && bone_parent[i] < i, who, ": bone ", i, " (", bone_names[i], ") has parent ",
               bone_parent[i], "; parents must come before children");
  PONY_CHECK(int64_t(joints.size()) == v && int64_t(weights.size()) == v, who, ": joints and weights must be [V,4]");
  auto check_skin = [&](const std::array<int, 4>& j, const std::array<float, 4>& w, const std::string& what) {
    float sum = 0;
    for (int k = 0; k < 4; ++k) {
      PONY_CHECK(j[k] >= -1 && j[k] < b, who, ": ", what, " uses bone ", j[k], " of ", b);
      PONY_CHECK(std::isfinite(w[k]) && w[k] >= 0 && (j[k] >= 0 || w[k] == 0), who, ": ", what, " has a bad weight");
      sum += w[k];
    }
    PONY_CHECK(std::fabs(sum - 1) < 1e-3f, who, ": ", what, " weights sum to ", sum, ", not 1");
  };
  for (int64_t i = 0; i < v; ++i) check_skin(joints[i], weights[i], "vertex " + std::to_string(i));
  for (int k = 0; k < kNumKeypoints; ++k)
    check_skin(keypoint_joints[k], keypoint_weights[k], std::string("keypoint ") + kKeypointNames[k]);
  PONY_CHECK(std::isfinite(canonical_scale) && canonical_scale > 0, who, ": canonical_scale must be positive");
}

void AnimalRig::fit_canonical_frame() {
  // Bounding box in the rotated frame, so that "z spans [-1, 1]" holds after the rotation.
  canonical_centre = {0, 0, 0};
  canonical_scale = 1;
  std::array<float, 3> lo{}, hi{};
  lo.fill(std::numeric_limits<float>::max());
  hi.fill(-std::numeric_limits<float>::max());
  for (int64_t i = 0; i < num_vertices(); ++i) {
    const auto c = to_canonical({positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]});
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], c[a]), hi[a] = std::max(hi[a], c[a]);
  }
  // centre_rotated = R * centre, so centre = R^T * centre_rotated.
  std::array<float, 3> mid{};
  for (int a = 0; a < 3; ++a) mid[a] = 0.5f * (lo[a] + hi[a]);
  const auto& r = canonical_rotation;
  for (int a = 0; a < 3; ++a) canonical_centre[a] = r[0 * 3 + a] * mid[0] + r[1 * 3 + a] * mid[1] + r[2 * 3 + a] * mid[2];
  const float half_z = 0.5f * (hi[2] - lo[2]);
  PONY_CHECK(half_z > 0, "animal rig '", name, "': the rest pose has no extent along the body axis");
  canonical_scale = 1.0f / half_z;
}

std::array<float, 3> AnimalRig::to_canonical(const std::array<float, 3>& p) const {
  const float d[3] = {p[0] - canonical_centre[0], p[1] - canonical_centre[1], p[2] - canonical_centre[2]};
  const auto& r = canonical_rotation;
  return {canonical_scale * (r[0] * d[0] + r[1] * d[1] + r[2] * d[2]),
          canonical_scale * (r[3] * d[0] + r[4] * d[1] + r[5] * d[2]),
          canonical_scale * (r[6] * d[0] + r[7] * d[1] + r[8] * d[2])};
}

std::vector<RigidTransform> MotionClip::sample(double t_ms) const {
  PONY_CHECK(num_frames > 0 && int64_t(states.size()) == int64_t(num_frames) * num_bones, "motion clip '", name,
             "' has ", states.size(), " states for ", num_frames, " frames of ", num_bones, " bones");
  std::vector<RigidTransform> out(num_bones);
  if (num_frames == 1 || duration_ms() <= 0) {
    std::copy(states.begin(), states.begin() + num_bones, out.begin());
    return out;
  }
  double t = std::fmod(t_ms, duration_ms());
  if (t < 0) t += duration_ms();
  const double f = t / frame_ms;
  const int i0 = std::min(int(f), num_frames - 1);
  const int i1 = std::min(i0 + 1, num_frames - 1);
  const float alpha = float(f - i0);
  for (int b = 0; b < num_bones; ++b)
    out[b] = interpolate(states[int64_t(i0) * num_bones + b], states[int64_t(i1) * num_bones + b], alpha);
  return out;
}

std::vector<Mat4> skinning_matrices(const AnimalRig& rig, const std::vector<RigidTransform>& states) {
  PONY_CHECK(int(states.size()) == rig.num_bones(), "animal rig '", rig.name, "': ", states.size(),
             " bone states for ", rig.num_bones(), " bones");
  std::vector<Mat4> out(states.size());
  for (size_t b = 0; b < states.size(); ++b)
    out[b] = mat4_mul(to_matrix(states[b]), mat4_rigid_inverse(to_matrix(rig.bone_rest[b])));
  return out;
}

namespace {
std::array<float, 3> skin_point(const float* p, const std::array<int, 4>& j, const std::array<float, 4>& w,
                                const std::vector<Mat4>& skinning) {
  std::array<float, 3> out{0, 0, 0};
  for (int k = 0; k < 4; ++k) {
    if (j[k] < 0 || w[k] == 0) continue;
    const auto q = transform_point(skinning[j[k]], {p[0], p[1], p[2]});
    for (int a = 0; a < 3; ++a) out[a] += w[k] * q[a];
  }
  return out;
}
}  // namespace

std::vector<float> pose_vertices(const AnimalRig& rig, const std::vector<Mat4>& skinning) {
  std::vector<float> out(rig.positions.size());
  for (int64_t i = 0; i < rig.num_vertices(); ++i) {
    const auto q = skin_point(&rig.positions[3 * i], rig.joints[i], rig.weights[i], skinning);
    for (int a = 0; a < 3; ++a) out[3 * i + a] = q[a];
  }
  return out;
}

std::array<std::array<float, 3>, kNumKeypoints> pose_keypoints(const AnimalRig& rig, const std::vector<Mat4>& skinning) {
  std::array<std::array<float, 3>, kNumKeypoints> out{};
  for (int k = 0; k < kNumKeypoints; ++k)
    out[k] = skin_point(rig.keypoint_rest[k].data(), rig.keypoint_joints[k], rig.keypoint_weights[k], skinning);
  return out;
}

}  // namespace pony::data

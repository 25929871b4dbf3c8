// eval_test_util.h: a scratch directory, and predictions rebuilt from a synthetic frame's ground
// truth (the procedural rig posed by the _gt.json bone worlds, seen by the ground-truth camera).
#pragma once
#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <unistd.h>

#include "tests/common/temp_dir.h"

#include <Eigen/Dense>

#include "core/data/animal_rig.h"
#include "core/eval/azimuth.h"
#include "core/eval/eval_types.h"
#include "core/synth/procedural_animal.h"

namespace eval_test {
using ScratchDir = pony::test::TempDir;

inline Eigen::Matrix4d mat4(const std::array<double, 16>& m) {
  Eigen::Matrix4d out;
  for (int i = 0; i < 16; ++i) out(i / 4, i % 4) = m[size_t(i)];
  return out;
}

inline const pony::data::AnimalRig& procedural_rig(const std::string& name) {
  static std::map<std::string, pony::data::AnimalRig> rigs;
  auto it = rigs.find(name);
  if (it != rigs.end()) return it->second;
  const std::string prefix = "procedural_";
  if (name.rfind(prefix, 0) != 0) throw std::runtime_error("not a procedural asset: " + name);
  pony::data::AnimalRig rig = pony::data::make_procedural_animal(std::stoull(name.substr(prefix.size())));
  return rigs.emplace(name, std::move(rig)).first->second;
}

// The prediction a perfect model would make for this frame: the rig skinned with the bone worlds
// (v = sum_b w_b world_b R_b^-1 v_rest) in the ground-truth camera, joints at the bone origins,
// and the azimuth of the rig's canonical frame as the model would compute it from its pose.
inline pony::eval::FramePrediction prediction_from_truth(const pony::eval::FrameTruth& t) {
  using namespace pony::data;
  const AnimalRig& rig = procedural_rig(t.gt.asset);
  const Eigen::Matrix4d w2c = mat4(t.gt.w2c);
  std::vector<Eigen::Matrix4d> skin(size_t(rig.num_bones()));
  for (int b = 0; b < rig.num_bones(); ++b) {
    Eigen::Matrix4d r;
    const Mat4 rest = to_matrix(rig.bone_rest[size_t(b)]);
    for (int i = 0; i < 16; ++i) r(i / 4, i % 4) = rest[size_t(i)];
    skin[size_t(b)] = w2c * mat4(t.gt.bones[size_t(b)].world) * r.inverse();
  }
  pony::eval::FramePrediction p;
  p.sequence = t.sequence;
  p.frame = t.frame;
  p.fov_y_deg = t.gt.fov_y_deg;
  p.image_size = t.gt.image_size;
  p.faces = rig.faces;
  p.vertices_cam.resize(rig.positions.size());
  for (int64_t v = 0; v < rig.num_vertices(); ++v) {
    const Eigen::Vector4d x(rig.positions[size_t(3 * v)], rig.positions[size_t(3 * v + 1)],
                            rig.positions[size_t(3 * v + 2)], 1);
    Eigen::Vector4d q = Eigen::Vector4d::Zero();
    for (int k = 0; k < 4; ++k) {
      const int j = rig.joints[size_t(v)][size_t(k)];
      if (j >= 0) q += double(rig.weights[size_t(v)][size_t(k)]) * (skin[size_t(j)] * x);
    }
    for (int d = 0; d < 3; ++d) p.vertices_cam[size_t(3 * v + d)] = float(q[d]);
  }
  for (const auto& bone : t.gt.bones) {
    const Eigen::Vector4d c = w2c * mat4(bone.world).col(3);
    for (int d = 0; d < 3; ++d) p.joints_cam.push_back(float(c[d]));
  }
  // Canonical frame of the rig in the camera: model = Rc^T canonical / s + centre, camera = skin_root model.
  int root = 0;
  while (rig.bone_parent[size_t(root)] >= 0) ++root;
  const Eigen::Matrix4d model_to_cam = skin[size_t(root)];
  Eigen::Matrix3d Rc;
  for (int i = 0; i < 9; ++i) Rc(i / 3, i % 3) = rig.canonical_rotation[size_t(i)];
  const Eigen::Vector3d centre(rig.canonical_centre[0], rig.canonical_centre[1], rig.canonical_centre[2]);
  const Eigen::Matrix3d R = model_to_cam.topLeftCorner<3, 3>() * Rc.transpose();
  const Eigen::Vector3d tr = model_to_cam.topLeftCorner<3, 3>() * centre + model_to_cam.topRightCorner<3, 1>();
  p.azimuth_deg = pony::eval::azimuth_from_object_pose(R, tr);
  return p;
}

}  // namespace eval_test

// animal_rig.h: a skinned, textured animal and its motion clips, the common currency of the asset
// sources (core/zeroad: 0 A.D. art; core/synth: procedural quadrupeds) and the synthetic renderer.
//
// Skinning is 0 A.D.'s (DATA.md): v' = sum_b w_b * A_b * R_b^-1 * v, where R_b is bone b's rest
// state and A_b its state in the frame, both model-space rigid transforms (translation +
// unit quaternion xyzw). Model space: y up, asset units (treated as metres), the animal standing
// on y = 0 in its rest pose. The canonical frame of DATA.md (x lateral, y up, z toward the head,
// origin at the centre of the rest-pose bounding box, rest pose spanning z in [-1, 1]) is
//   canonical = canonical_scale * canonical_rotation * (p - canonical_centre).
// Shapes: positions [V,3], uvs [V,2], colors [V,3], faces [F,3], joints/weights [V,4] (joint -1 and
// weight 0 for unused slots; weights sum to 1), keypoints as points with their own skin weights.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/data/dataset_format.h"

namespace pony::data {

// A rigid transform: x' = R(q) x + t, q = (x, y, z, w) unit quaternion.
struct RigidTransform {
  std::array<float, 3> t{0, 0, 0};
  std::array<float, 4> q{0, 0, 0, 1};
};
using Mat4 = std::array<float, 16>;  // row-major 4x4

Mat4 to_matrix(const RigidTransform& transform);
Mat4 mat4_mul(const Mat4& a, const Mat4& b);
Mat4 mat4_rigid_inverse(const Mat4& m);  // inverse of a rigid transform
Mat4 mat4_identity();
std::array<float, 3> transform_point(const Mat4& m, const std::array<float, 3>& p);
// Linear in t, shortest-arc slerp in q (a in [0, 1]).
RigidTransform interpolate(const RigidTransform& a, const RigidTransform& b, float alpha);

struct AnimalRig {
  std::string name;     // e.g. "horse_barb", "procedural_0003"
  std::string species;  // e.g. "horse"
  std::string source;   // "0ad" or "procedural"

  // Rest mesh (model space).
  std::vector<float> positions;  // [V,3]
  std::vector<int32_t> faces;    // [F,3]
  std::vector<float> uvs;        // [V,2], v down from the top of `texture`; empty without a texture
  cv::Mat texture;               // CV_8UC3 RGB, empty when the mesh uses `colors`
  std::vector<uint8_t> colors;   // [V,3] RGB vertex colours (used when texture is empty)

  // Skeleton and skin.
  std::vector<std::string> bone_names;
  std::vector<int> bone_parent;             // -1 for roots; parents come before children
  std::vector<RigidTransform> bone_rest;    // R_b, model space
  std::vector<std::array<int, 4>> joints;   // [V]
  std::vector<std::array<float, 4>> weights;  // [V]

  // The 17 keypoints of DATA.md in its order: rest position and skin weights, like vertices.
  std::array<std::array<float, 3>, kNumKeypoints> keypoint_rest{};
  std::array<std::array<int, 4>, kNumKeypoints> keypoint_joints{};
  std::array<std::array<float, 4>, kNumKeypoints> keypoint_weights{};

  // Model space -> canonical frame.
  std::array<float, 3> canonical_centre{0, 0, 0};
  std::array<float, 9> canonical_rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major
  float canonical_scale = 1;

  int64_t num_vertices() const { return int64_t(positions.size() / 3); }
  int64_t num_faces() const { return int64_t(faces.size() / 3); }
  int num_bones() const { return int(bone_names.size()); }

  // Throws pony::Error naming `name` and the field when sizes disagree, an index is out of range,
  // a value is not finite, weights do not sum to 1 (within 1e-3), or parents come after children.
  void validate() const;
  // Sets canonical_centre and canonical_scale from the rest-pose bounding box (rotation kept).
  void fit_canonical_frame();
  std::array<float, 3> to_canonical(const std::array<float, 3>& model_point) const;
};

// A motion clip: per frame, the model-space state A_b of every bone.
struct MotionClip {
  std::string name;      // e.g. "walk", "gallop"
  double frame_ms = 33.3;  // time between frames
  int num_frames = 0;
  int num_bones = 0;
  std::vector<RigidTransform> states;  // [num_frames * num_bones]

  double duration_ms() const { return frame_ms * (num_frames > 1 ? num_frames - 1 : 0); }
  // Bone states at time t (ms), looping over the clip, interpolated between frames.
  std::vector<RigidTransform> sample(double t_ms) const;
};

// Skinning matrices A_b R_b^-1 of one frame: [B] row-major 4x4.
std::vector<Mat4> skinning_matrices(const AnimalRig& rig, const std::vector<RigidTransform>& states);
// Posed vertex positions [V,3] (model space) and keypoints [17,3] for one frame.
std::vector<float> pose_vertices(const AnimalRig& rig, const std::vector<Mat4>& skinning);
std::array<std::array<float, 3>, kNumKeypoints> pose_keypoints(const AnimalRig& rig, const std::vector<Mat4>& skinning);

}  // namespace pony::data

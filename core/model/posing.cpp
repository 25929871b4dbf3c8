// posing.cpp: per-sequence skeletons and LBS over the N frames (see posing.h).
#include "core/model/posing.h"

#include <algorithm>

#include "autodiff/ops.h"

PONY_NS_BEGIN

PosingState estimate_posing(const Tensor& instance, int B, int T, const SkeletonOptions& options) {
  const Shape& s = instance.shape();
  PONY_CHECK(B >= 1 && T >= 1 && s.ndim == 3 && s[0] == int64_t(B) * T && s[2] == 3 && s[1] >= 1,
             "estimate_posing: instance meshes ", s.str(), ", expected [B*T,V,3] with B ", B, ", T ", T, ", V >= 1");
  const int64_t V = s[1], N = s[0];
  PosingState st;
  st.B = B;
  st.T = T;
  Tensor firsts(Shape{B, V, 3});
  for (int b = 0; b < B; ++b)
    std::copy_n(instance.data() + int64_t(b) * T * V * 3, V * 3, firsts.data() + int64_t(b) * V * 3);
  st.skeletons = estimate_skeletons(firsts, options);
  const Tensor w = skinning_weights(firsts, st.skeletons);  // [B,V,J]
  const int64_t J = kNumBones;
  std::vector<Skeleton> per_frame;
  per_frame.reserve(size_t(N));
  st.weights = Tensor(Shape{N, V, J});
  st.rest_bones = Tensor(Shape{N, J, 2, 3});
  for (int b = 0; b < B; ++b)
    for (int t = 0; t < T; ++t) {
      const int64_t n = int64_t(b) * T + t;
      per_frame.push_back(st.skeletons[size_t(b)]);
      std::copy_n(w.data() + int64_t(b) * V * J, V * J, st.weights.data() + n * V * J);
      std::copy_n(st.skeletons[size_t(b)].bones.data(), J * 6, st.rest_bones.data() + n * J * 6);
    }
  st.rest = rest_pose(per_frame);
  return st;
}

PosedMeshes pose_meshes(Var deformation, Var instance, Var angles, const PosingState& st) {
  const int64_t N = int64_t(st.B) * st.T;
  PONY_CHECK(instance.valid() && instance.ndim() == 3 && instance.shape()[0] == N && instance.shape()[2] == 3 &&
                 st.weights.ndim() == 3 && instance.shape()[1] == st.weights.shape()[1],
             "pose_meshes: instance ", instance.valid() ? instance.shape().str() : std::string("(empty)"),
             ", expected [", N, ",", st.weights.ndim() == 3 ? st.weights.shape()[1] : 0,
             ",3] as the posing state was estimated on");
  PosedMeshes out;
  out.deformation = deformation;
  out.instance = instance;
  if (!angles.valid()) {
    out.posed = instance;
    out.bones = instance.tape->constant(st.rest_bones);
    return out;
  }
  PONY_CHECK(angles.ndim() == 3 && angles.shape()[0] == N && angles.shape()[1] == kNumBones && angles.shape()[2] == 3,
             "pose_meshes: angles ", angles.shape().str(), ", expected [", N, ",", kNumBones, ",3]");
  out.angles = angles;
  out.posed = linear_blend_skinning(angles, instance, st.weights, st.rest);
  out.bones = pose_bones(bone_transforms(angles, st.rest), st.rest);
  return out;
}

PONY_NS_END

// skinning.h: linear blend skinning of REFERENCE.md section 6.2: rest frames, skinning weights,
// bone world transforms composed along the kinematic chains, and the fused LBS op.
//
// Rest frame of bone i: M_i = [R_i | P_i], P_i the start joint, R_i's columns (right, up, fwd)
// with fwd = normalize(end - start), up = normalize(fwd x (1,0,0)), right = up x fwd. (A bone
// parallel to x would make `up` undefined; it falls back to fwd x (0,1,0), and a zero-length bone
// to fwd = (0,0,1): the reference has no such guard.) Rotations are XYZ Euler angles, world
// transforms T_j = prod over the chain root..j of M_i Rot_i M_i^-1 (skinning_kernels.h).
// Weights: w_ij = softmax_j(-d_ij / 0.05), d_ij = sqrt(|v_i - segment_j|^2 + 1e-6) on the rest
// mesh; they are constants (Tensors), so no gradient reaches them.
// Posed vertex v' = sum_j w_ij T_j v (homogeneous); a root rigid pose is applied afterwards.
// Shapes: angles [B,J,3] (radians); rest vertices [B,V,3] or [V,3] (shared by the batch); weights
// [B,V,J] or [V,J]; transforms [B,J,3,4]; posed bones [B,J,2,3] (start, end).
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "autodiff/tape.h"
#include "render/skeleton.h"

PONY_NS_BEGIN

// Rest frames and kinematic trees of a batch of skeletons, in the layout the ops read.
struct RestPose {
  int64_t batch = 0;
  int joints = 0;
  std::vector<real> frames;     // [B,J,12]: R row-major (columns right, up, fwd), then P
  std::vector<real> bones;      // [B,J,2,3] rest (start, end)
  std::vector<int32_t> parent;  // [B,J], -1 for roots
  std::vector<int32_t> order;   // [B,J], parents before children
};

RestPose rest_pose(std::span<const Skeleton> skeletons);
// The rest frame of one bone segment: R (9, row-major) then P (3).
void bone_rest_frame(const real* start, const real* end, real* frame12);

// Skinning weights [V,J] of one rest mesh, or [B,V,J] for a batch [B,V,3] (one skeleton each).
Tensor skinning_weights(const real* vertices, int64_t num_vertices, const Skeleton& skeleton,
                        real temperature = real(0.05));
Tensor skinning_weights(const Tensor& vertices, std::span<const Skeleton> skeletons, real temperature = real(0.05));

// The k largest weights of each vertex, renormalised to sum 1 (glTF's JOINTS_0 / WEIGHTS_0):
// joints [V*k] (descending weight, ties by lower bone index), weights [V*k].
struct TopWeights {
  int k = 0;
  std::vector<int32_t> joints;
  std::vector<real> weights;
};
TopWeights top_k_weights(const Tensor& weights, int k = 4);  // weights [V,J]
// The dense [V,J] weights that TopWeights stands for (zeros elsewhere).
Tensor dense_weights(const TopWeights& top, int joints);

// World transforms [B,J,3,4] of every bone, one fused op with backward to the angles.
Var bone_transforms(Var angles, const RestPose& rest);
// LBS, one fused op: posed vertices [B,V,3], gradients to the angles and the rest vertices.
// The weights are a constant here (the reference detaches them)...
Var linear_blend_skinning(Var angles, Var rest_vertices, const Tensor& weights, const RestPose& rest);
// ...or a Var, which also receives a gradient if it needs one.
Var linear_blend_skinning(Var angles, Var rest_vertices, Var weights, const RestPose& rest);
// Posed bone segments [B,J,2,3] from bone_transforms' output (built from tape ops).
Var pose_bones(Var transforms, const RestPose& rest);
// Rigid root pose after articulation: v R^T + t for vertices [B,V,3], rotation [B,3,3], translation
// [B,3] (tape ops; also works on posed bones reshaped to [B,2J,3]).
Var apply_rigid_pose(Var vertices, Var rotation, Var translation);

PONY_NS_END

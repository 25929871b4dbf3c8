// posing.h: skeletons, skinning weights and linear blend skinning of a batch of instance meshes
// (REFERENCE.md sections 6.1-6.2), built on render/skeleton.h and render/skinning.h.
//
// The skeleton is estimated once per sequence, without gradient, on the sequence's first frame of
// the instance mesh (every frame of a sequence has the same instance mesh, the deformation being
// averaged), the leg x-margin taken over the B sequences as the reference does over its batch.
// The skinning weights (on that rest mesh) and the rest frames are constants. Each sequence's
// skeleton is repeated for its T frames, so the LBS batch is N = B*T, sequence-major.
// Gradients of the posed vertices reach the angles and the instance vertices, not the weights.
// Shapes: instance [N,V,3]; angles [N,J,3] radians; posed [N,V,3]; bones [N,J,2,3].
#pragma once
#include <vector>

#include "core/model/model_types.h"
#include "render/skeleton.h"
#include "render/skinning.h"

PONY_NS_BEGIN

struct PosingState {
  int B = 0, T = 0;
  std::vector<Skeleton> skeletons;  // [B]
  RestPose rest;                    // N = B*T entries
  Tensor rest_bones;                // [N,J,2,3]
  Tensor weights;                   // [N,V,J]
};

// From the instance meshes' values [N,V,3] (N = B*T).
PosingState estimate_posing(const Tensor& instance, int B, int T, const SkeletonOptions& options = {});

// Fills instance, deformation, angles, posed and bones. Empty angles (articulation off): posed =
// instance and bones = the rest bones (constants).
PosedMeshes pose_meshes(Var deformation, Var instance, Var angles, const PosingState& state);

PONY_NS_END

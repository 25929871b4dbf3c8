// keypoint_visibility.h: whether each keypoint is seen by the crop camera, by an Embree ray cast
// from the camera centre against the posed mesh.
//
// A keypoint is visible when its pixel lies inside the image, it is in front of the camera, and no
// mesh surface lies on the ray from the camera centre to the point `tolerance` short of the
// keypoint. Many keypoints are joints inside the body (hips, shoulders, elbows), so the ray
// always crosses the skin just before reaching them: the tolerance lets the last stretch of skin
// count as "the keypoint's own surface". It is relative to the body: tolerance =
// kKeypointToleranceBodyLengths (0.08) body lengths, about the half-thickness of a leg's top
// or the neck of a quadruped, so a hip on the near side is visible while the far hip (behind
// the whole torso) is not.
#pragma once
#include <array>

#include "core/data/dataset_format.h"
#include "core/synth/pinhole.h"
#include "core/synth/raycast.h"

namespace pony::data {

constexpr double kKeypointToleranceBodyLengths = 0.08;

// keypoints: world positions; returns 1 for visible, 0 otherwise.
std::array<int, kNumKeypoints> keypoint_visibility(const MeshRaycaster& mesh, const PinholeCamera& camera,
                                                   const std::array<std::array<double, 3>, kNumKeypoints>& keypoints,
                                                   double tolerance);

}  // namespace pony::data

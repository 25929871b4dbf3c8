// zeroad_keypoints.h: places the 17 DATA.md keypoints on a 0 A.D. rig from its bone names and
// hierarchy, with mesh landmarks where no joint sits on the keypoint. Works in the rig's rotated
// frame (canonical_rotation applied; x lateral with the animal's left at +x, y up, z toward the
// head), so canonical_rotation must be set first.
//
// Rules (checked on the horse; bone names are matched case-insensitively):
//   head = the bone named "head" (or containing "head"); neck = the topmost ancestor of the head
//   whose name contains "neck" (the joint where the neck leaves the body); root_of_tail = the
//   topmost bone containing "tail".
//   nose = centroid of the head's vertices within 8% of the head length of the foremost one.
//   eyes = among the head's vertices from 15% to 55% of the way from the head joint to the nose
//   tip and in the upper half of that slice, the most lateral one on each side.
//   legs = chains from a sided bone whose parent is unsided down to a leaf that reaches the lower
//   fifth of the body (sides from l_/r_/_l/_r/left/right); front = the pair nearer the head.
//   When the chain's first bone starts on the midline (a scapula/pelvis bone, as on the horse), it
//   is skipped: shoulder/hip = the next joint, elbow/knee = the joint after it (the anatomical
//   elbow and stifle on the horse), paw = the centroid of the leaf (hoof) bone's vertices.
//   Left/right by geometry: the leg pair and eye at +x are the left ones.
// Joint keypoints take weight 1 on the bone that starts there; nose and eyes on the head bone;
// paws on the leaf bone.
#pragma once
#include "core/data/animal_rig.h"

namespace pony::data {

// Throws pony::Error naming the rig and the missing part when a rule finds no bone or vertices.
void place_zeroad_keypoints(AnimalRig& rig);

}  // namespace pony::data

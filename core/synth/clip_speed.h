// clip_speed.h: the ground speed of an in-place looping clip, estimated from its paws, for clips
// that do not say how fast they move (0 A.D.'s: the game moves the unit, the clip steps on the spot).
//
// While a paw is planted it slides backward relative to the body at the speed the body moves over
// the ground; so the backward speed of the paws along the body axis (canonical z, toward the
// head), taken while they are on the ground, is the ground speed. Units: model units per second.
//
// Artists' clips are not exact: the 0 A.D. horse's planted hind hooves move back faster than its
// front ones, so no single speed keeps every hoof still; the estimate averages the paws.
#pragma once
#include "core/data/animal_rig.h"

namespace pony::data {

struct ClipSpeedEstimate {
  bool ok = false;            // enough ground contact to trust the figure
  double ground_speed = 0;    // model units per second, >= 0 (0 for a clip that stands still)
  double contact_fraction = 0;  // share of the loop during which some paw is planted
  double ground_height = 0;   // lowest paw height over the loop, model units
};

// Samples the paw keypoints every half frame over one loop. A paw is planted over a step when it
// stays within 0.6% of the rest height of its own lowest point (tight: the 0 A.D. horse's front
// hooves hover 1-2% above their lowest point for much of a trot stance); the estimate is the mean
// over the paws of the median of each paw's planted backward speeds (a median, since the start
// and end of a swing, still near the ground, move slower than the stance). Fails (ok = false)
// without paws or motion frames, when no paw is planted for a quarter of the loop, or with a net
// forward paw speed beyond 2% of a body length per second.
ClipSpeedEstimate estimate_clip_ground_speed(const AnimalRig& rig, const MotionClip& clip);

}  // namespace pony::data

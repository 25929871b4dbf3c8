// gaits.h: gait generators for the procedural quadrupeds: walk, trot, canter, gallop, graze, idle,
// each a looping MotionClip with per-leg phase offsets, body bob, head and tail motion.
// The clip's bone states are model-space states A_b of the rig's bones (animal_rig.h).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/data/animal_rig.h"

namespace pony::data {

// The gait names, in a fixed order.
const std::vector<std::string>& gait_names();

// One loop (or a few seconds for graze/idle) of `gait` for a rig made by make_procedural_animal,
// sampled at frame_ms; `seed` varies speed, stride and amplitudes. Throws on an unknown gait.
MotionClip make_gait_clip(const AnimalRig& rig, const std::string& gait, uint64_t seed, double frame_ms = 1000.0 / 30);

// What the clip make_gait_clip(rig, gait, seed, frame_ms) does, for the renderer: the animal moves
// in place, so moving the root forward at ground_speed (model units per second, 0 for idle) keeps
// the planted paws from sliding.
struct GaitInfo {
  double period_ms = 0;     // loop length (the clip's duration)
  double duty = 0;          // fraction of a stride cycle a paw is planted
  double stride = 0;        // distance a planted paw travels back relative to the body, model units
  double ground_speed = 0;  // stride / (duty * cycle time)
};
GaitInfo gait_info(const AnimalRig& rig, const std::string& gait, uint64_t seed, double frame_ms = 1000.0 / 30);

}  // namespace pony::data

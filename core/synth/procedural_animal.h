// procedural_animal.h: parametric quadrupeds (torso, neck, head, tail, four three-segment legs)
// with per-instance proportions, a procedural coat, a skeleton with skin weights and the 17
// keypoints placed by construction. Same seed, same animal, to the bit.
#pragma once
#include <cstdint>
#include <string>

#include "core/data/animal_rig.h"

namespace pony::data {

struct ProceduralOptions {
  std::string species = "quadruped";  // recorded in the rig; proportions are drawn per seed
  int texture_size = 256;             // side of the procedural coat texture
  int ring_segments = 16;             // mesh resolution around each limb/body tube
};

// A complete, validated rig (source "procedural", name "procedural_<seed>").
AnimalRig make_procedural_animal(uint64_t seed, const ProceduralOptions& options = {});

}  // namespace pony::data

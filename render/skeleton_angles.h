// skeleton_angles.h: the bone-angle constraints of REFERENCE.md section 6.3, applied to the raw
// outputs of the articulation network and of the motion VAE:
//   1. tanh(raw * 0.1) in (-1, 1);
//   2. constrain_legs: leg bones 8..19 have y and z scaled by 0.3;
//   3. extra_constraints: leg bones y, z by 0.3 again; foot bones 8, 11, 14, 17 y, z by 0.05 more;
//      the other leg bones (9, 10, 12, 13, 15, 16, 18, 19) y, z set to 0;
//   4. times 60 degrees in radians.
// Steps 2-4 are one constant per (bone, axis), so the whole map is tanh(0.1 raw) * scale.
// Shapes: raw [..., 20, 3] -> angles [..., 20, 3] in radians.
#pragma once
#include "autodiff/tape.h"

PONY_NS_BEGIN

struct AngleConstraints {
  bool constrain_legs = true;
  bool extra_constraints = true;  // the reference default; false in the horse training configs
};

// The per-(bone, axis) factor applied after tanh, radians: [20,3].
Tensor angle_constraint_scale(const AngleConstraints& c = {});
Var constrain_bone_angles(Var raw, const AngleConstraints& c = {});

PONY_NS_END

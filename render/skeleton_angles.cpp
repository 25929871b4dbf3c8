// skeleton_angles.cpp: see skeleton_angles.h. Built from tape ops (mul_scalar, tanh, broadcast mul).
#include "render/skeleton_angles.h"

#include <numbers>

#include "autodiff/error.h"
#include "autodiff/ops.h"
#include "render/skeleton.h"

PONY_NS_BEGIN

Tensor angle_constraint_scale(const AngleConstraints& c) {
  Tensor s(Shape{kNumBones, 3});
  const double deg60 = std::numbers::pi / 3;
  for (int b = 0; b < kNumBones; ++b) {
    const bool leg = b >= 8;
    const bool foot = leg && (b - 8) % 3 == 0;
    double yz = 1;
    if (leg && c.constrain_legs) yz *= 0.3;
    if (leg && c.extra_constraints) yz = foot ? yz * 0.3 * 0.05 : 0.0;
    s[b * 3 + 0] = real(deg60);
    s[b * 3 + 1] = real(deg60 * yz);
    s[b * 3 + 2] = real(deg60 * yz);
  }
  return s;
}

Var constrain_bone_angles(Var raw, const AngleConstraints& c) {
  PONY_CHECK(raw.valid() && raw.ndim() >= 2 && raw.shape()[-1] == 3 && raw.shape()[-2] == kNumBones,
             "constrain_bone_angles: raw ", raw.valid() ? raw.shape().str() : std::string("(empty)"),
             ", expected [..., 20, 3]");
  return mul(tanh(mul(raw, real(0.1))), raw.tape->constant(angle_constraint_scale(c)));
}

PONY_NS_END

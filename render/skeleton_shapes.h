// skeleton_shapes.h: an analytic quadruped-shaped SDF (SDF > 0 inside) for tests, benchmarks and
// synthetic data: an ellipsoid body along z, four capsule legs, a neck capsule, an ellipsoid head
// toward +z and a thin tail toward -z. Parts are joined by max (union of positive regions); each
// part's value is a scaled distance, not an exact SDF, but its sign and zero set are exact.
// Units are the reference's canonical space (the grid spans [-3.5, 3.5]); y is up, feet at low y.
#pragma once
#include <array>

#include "autodiff/tensor.h"

PONY_NS_BEGIN

struct QuadrupedShape {
  std::array<double, 3> body_center{0, 0.55, 0}, body_axes{0.5, 0.45, 1.3};
  double leg_radius = 0.16;
  double hip_x = 0.3, hip_y = 0.35, hip_z = 0.85;   // hips at (+-hip_x, hip_y, +-hip_z)
  double foot_x = 0.36, foot_y = -1.1, foot_z = 0.92;  // foot centres at (+-foot_x, foot_y, +-foot_z)
  std::array<double, 3> neck_start{0, 0.75, 1.05}, neck_end{0, 1.45, 1.55};
  double neck_radius = 0.2;
  std::array<double, 3> head_center{0, 1.55, 1.85}, head_axes{0.22, 0.22, 0.4};
  std::array<double, 3> tail_start{0, 0.7, -1.2}, tail_end{0, 0.2, -1.9};
  double tail_radius = 0.07;
};

double quadruped_sdf(const double p[3], const QuadrupedShape& s = {});
// The SDF at every row of points [N,3] -> [N].
Tensor quadruped_sdf(const Tensor& points, const QuadrupedShape& s = {});

PONY_NS_END

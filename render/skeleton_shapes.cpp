// skeleton_shapes.cpp: see skeleton_shapes.h.
#include "render/skeleton_shapes.h"

#include <algorithm>
#include <cmath>

#include "autodiff/error.h"

PONY_NS_BEGIN

namespace {

double ellipsoid(const double p[3], const std::array<double, 3>& c, const std::array<double, 3>& a) {
  double q = 0;
  for (int k = 0; k < 3; ++k) q += (p[k] - c[k]) * (p[k] - c[k]) / (a[k] * a[k]);
  return (1 - std::sqrt(q)) * std::min({a[0], a[1], a[2]});
}

double capsule(const double p[3], const std::array<double, 3>& a, const std::array<double, 3>& b, double r) {
  double ab[3], ap[3], dd = 0, t = 0;
  for (int k = 0; k < 3; ++k) {
    ab[k] = b[k] - a[k];
    ap[k] = p[k] - a[k];
    dd += ab[k] * ab[k];
    t += ab[k] * ap[k];
  }
  t = std::clamp(t / dd, 0.0, 1.0);
  double d2 = 0;
  for (int k = 0; k < 3; ++k) d2 += (ap[k] - t * ab[k]) * (ap[k] - t * ab[k]);
  return r - std::sqrt(d2);
}

}  // namespace

double quadruped_sdf(const double p[3], const QuadrupedShape& s) {
  double v = ellipsoid(p, s.body_center, s.body_axes);
  for (int sx : {-1, 1})
    for (int sz : {-1, 1}) {
      const std::array<double, 3> hip{sx * s.hip_x, s.hip_y, sz * s.hip_z};
      const std::array<double, 3> foot{sx * s.foot_x, s.foot_y, sz * s.foot_z};
      v = std::max(v, capsule(p, hip, foot, s.leg_radius));
    }
  v = std::max(v, capsule(p, s.neck_start, s.neck_end, s.neck_radius));
  v = std::max(v, ellipsoid(p, s.head_center, s.head_axes));
  v = std::max(v, capsule(p, s.tail_start, s.tail_end, s.tail_radius));
  return v;
}

Tensor quadruped_sdf(const Tensor& points, const QuadrupedShape& s) {
  PONY_CHECK(points.ndim() == 2 && points.shape()[1] == 3, "quadruped_sdf: points ", points.shape().str(),
             ", expected [N,3]");
  const int64_t n = points.shape()[0];
  Tensor out(Shape{n});
  for (int64_t i = 0; i < n; ++i) {
    const double p[3] = {points[3 * i], points[3 * i + 1], points[3 * i + 2]};
    out[i] = real(quadruped_sdf(p, s));
  }
  return out;
}

PONY_NS_END

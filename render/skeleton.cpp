// skeleton.cpp: the bone heuristic; see skeleton.h. Serial over vertices (a few passes over a
// mesh of ~10^4-10^5 vertices, once per batch element and step), in double for the sums.
#include "render/skeleton.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "autodiff/error.h"

PONY_NS_BEGIN

namespace {

struct P3 {
  double x, y, z;
};

P3 lerp(const P3& a, const P3& b, double t) {
  return {a.x * (1 - t) + b.x * t, a.y * (1 - t) + b.y * t, a.z * (1 - t) + b.z * t};
}

double quantile_sorted(const std::vector<double>& s, double q) {
  const double pos = q * double(s.size() - 1);
  const size_t lo = size_t(std::floor(pos)), hi = std::min(lo + 1, s.size() - 1);
  return s[lo] + (s[hi] - s[lo]) * (pos - double(lo));
}

void set_bone(Skeleton& s, int b, const P3& start, const P3& end) {
  real* d = s.bones.data() + 6 * b;
  d[0] = real(start.x), d[1] = real(start.y), d[2] = real(start.z);
  d[3] = real(end.x), d[4] = real(end.y), d[5] = real(end.z);
}

}  // namespace

real leg_x_margin(const real* v, int64_t n) {
  PONY_CHECK(n > 0, "leg_x_margin: no vertices");
  std::vector<double> x(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) x[size_t(i)] = v[3 * i];
  std::sort(x.begin(), x.end());
  return real(0.2 * (quantile_sorted(x, 0.95) - quantile_sorted(x, 0.05)));
}

Skeleton estimate_skeleton(const real* v, int64_t V, real x_margin, const SkeletonOptions& opt) {
  PONY_CHECK(V > 0, "estimate_skeleton: empty mesh");
  if (!opt.auto_leg_attachment)
    for (int b : opt.legs_to_body)
      PONY_CHECK(b >= 0 && b < kNumBodyBones, "estimate_skeleton: legs_to_body entry ", b, " is not a body bone (0..7)");
  auto vert = [&](int64_t i) { return P3{double(v[3 * i]), double(v[3 * i + 1]), double(v[3 * i + 2])}; };

  P3 mean{0, 0, 0};
  for (int64_t i = 0; i < V; ++i) {
    mean.x += v[3 * i];
    mean.y += v[3 * i + 1];
    mean.z += v[3 * i + 2];
  }
  mean = {mean.x / double(V), mean.y / double(V), mean.z / double(V)};

  // Body end points among the upper vertices ("z_minmax_y+").
  int64_t ia = -1, ib = -1;
  for (int64_t i = 0; i < V; ++i) {
    if (!(double(v[3 * i + 1]) > mean.y - 0.5)) continue;
    if (ia < 0 || v[3 * i + 2] > v[3 * ia + 2]) ia = i;
    if (ib < 0 || v[3 * i + 2] < v[3 * ib + 2]) ib = i;
  }
  PONY_CHECK(ia >= 0, "estimate_skeleton: no vertex above mean_y - 0.5 (non-finite mesh?)");
  P3 A = vert(ia), B = vert(ib), C = mean;
  A.x = 0;
  B.x = 0;
  C.x = 0;
  C.y += 0.5;
  P3 J[9];
  for (int k = 0; k <= 4; ++k) J[k] = lerp(A, C, k / 4.0);
  for (int k = 5; k <= 8; ++k) J[k] = lerp(C, B, (k - 4) / 4.0);

  Skeleton s;
  for (int b = 0; b < 4; ++b) set_bone(s, b, J[b + 1], J[b]);  // b0 = J1->J0 ... b3 = J4->J3
  for (int b = 4; b < 8; ++b) set_bone(s, b, J[11 - b], J[12 - b]);  // b4 = J7->J8 ... b7 = J4->J5
  const int body_parent[8] = {1, 2, 3, -1, 5, 6, 7, -1};
  for (int b = 0; b < 8; ++b) s.parent[size_t(b)] = body_parent[b];

  // Feet: lowest vertex per quadrant.
  const double m = x_margin;
  for (int q = 0; q < 4; ++q) {
    const bool right = q < 2, front = q == 0 || q == 3;
    auto in_side = [&](int64_t i) { return right ? double(v[3 * i]) > m : double(v[3 * i]) < -m; };
    auto in_quadrant = [&](int64_t i) { return in_side(i) && (front ? v[3 * i + 2] > 0 : v[3 * i + 2] < 0); };
    int64_t foot = -1;
    for (int pass = 0; pass < 3 && foot < 0; ++pass)
      for (int64_t i = 0; i < V; ++i) {
        const bool ok = pass == 0 ? in_quadrant(i) : pass == 1 ? in_side(i) : true;
        if (ok && (foot < 0 || v[3 * i + 1] < v[3 * foot + 1])) foot = i;
      }
    s.foot_vertex[size_t(q)] = foot;
  }
  // Attachment body bones.
  std::array<int, 4> att = opt.legs_to_body;
  if (opt.auto_leg_attachment) {
    auto nearest = [&](int64_t foot) {
      int best = 0;
      double bd = std::numeric_limits<double>::infinity();
      for (int b = 0; b < kNumBodyBones; ++b) {
        const double d = std::abs(double(s.end(b)[2]) - double(v[3 * foot + 2]));
        if (d < bd) bd = d, best = b;
      }
      return best;
    };
    att[0] = nearest(s.foot_vertex[0]);
    att[1] = nearest(s.foot_vertex[1]);
    att[2] = att[1];
    att[3] = att[0];
  }
  s.leg_attachment = att;
  for (int q = 0; q < 4; ++q) {
    const P3 foot = vert(s.foot_vertex[size_t(q)]);
    const real* e = s.end(att[size_t(q)]);
    const P3 top{double(e[0]), double(e[1]), double(e[2])};
    P3 j[4];
    for (int k = 0; k < 4; ++k) j[k] = lerp(foot, top, k / 3.0);
    for (int k = 0; k < 3; ++k) set_bone(s, leg_bone(q, k), j[k + 1], j[k]);
    s.parent[size_t(leg_bone(q, 0))] = leg_bone(q, 1);
    s.parent[size_t(leg_bone(q, 1))] = leg_bone(q, 2);
    s.parent[size_t(leg_bone(q, 2))] = opt.attach_legs ? att[size_t(q)] : -1;
  }
  return s;
}

std::vector<Skeleton> estimate_skeletons(const Tensor& vertices, const SkeletonOptions& opt) {
  const Shape& sh = vertices.shape();
  PONY_CHECK((sh.ndim == 2 || sh.ndim == 3) && sh[-1] == 3, "estimate_skeletons: vertices ", sh.str(),
             ", expected [V,3] or [B,V,3]");
  const int64_t B = sh.ndim == 3 ? sh[0] : 1, V = sh[-2];
  const real m = leg_x_margin(vertices.data(), B * V);
  std::vector<Skeleton> out;
  out.reserve(size_t(B));
  for (int64_t b = 0; b < B; ++b) out.push_back(estimate_skeleton(vertices.data() + b * V * 3, V, m, opt));
  return out;
}

std::vector<int> bone_chain(const Skeleton& s, int bone) {
  PONY_CHECK(bone >= 0 && bone < kNumBones, "bone_chain: bone ", bone, " out of range");
  std::vector<int> chain;
  for (int b = bone; b >= 0 && int(chain.size()) <= kNumBones; b = s.parent[size_t(b)]) chain.push_back(b);
  PONY_CHECK(int(chain.size()) <= kNumBones, "bone_chain: the parent links of bone ", bone, " form a cycle");
  std::reverse(chain.begin(), chain.end());
  return chain;
}

PONY_NS_END

// geometry_cases.cpp: gradient checks of ops_geometry: dot and cross over batch shapes and
// broadcasting patterns, normalize on both sides of its eps clamp, Euler angles over (-pi, pi),
// non-unit quaternions, and look_at_rotation with yaw-only and general forward vectors.
#include <cmath>

#include "autodiff/cases/cases.h"
#include "autodiff/ops_geometry.h"

PONY_NS_BEGIN

namespace {

using Pair = std::pair<Shape, Shape>;

std::string pair_name(const std::string& op, const Shape& a, const Shape& b) { return op + "/" + a.str() + "x" + b.str(); }

// Rows of `t` (last dim) rescaled to norms drawn from [lo, hi]: keeps them away from zero.
void set_row_norms(Tensor& t, const std::string& name, int index, double lo, double hi) {
  const int64_t m = t.shape()[-1];
  const int64_t rows = t.numel() / m;
  Tensor s = case_uniform(name, index, Shape{rows}, lo, hi);
  for (int64_t r = 0; r < rows; ++r) {
    double n2 = 0;
    for (int64_t k = 0; k < m; ++k) n2 += double(t[r * m + k]) * double(t[r * m + k]);
    const double f = double(s[r]) / std::sqrt(n2);
    for (int64_t k = 0; k < m; ++k) t[r * m + k] = real(double(t[r * m + k]) * f);
  }
}

void add_dot_cases(GradcheckRegistry& r) {
  const Pair pairs[] = {
      {Shape{3}, Shape{3}},           {Shape{2, 3}, Shape{2, 3}}, {Shape{4, 5}, Shape{5}},
      {Shape{5}, Shape{2, 3, 5}},     {Shape{2, 1, 3}, Shape{4, 3}}, {Shape{1}, Shape{3, 1}},
  };
  for (bool keepdim : {false, true})
    for (const auto& [sa, sb] : pairs) {
      const std::string n = pair_name(keepdim ? "dot_keepdim" : "dot", sa, sb);
      r.push_back({n, {case_randn(n, 0, sa), case_randn(n, 1, sb)}, {},
                   [keepdim](Tape&, std::span<const Var> in) { return dot(in[0], in[1], keepdim); }});
    }
  // The same value on both sides: both contributions must accumulate.
  r.push_back({"dot/self[4, 3]", {case_randn("dot/self", 0, Shape{4, 3})}, {},
               [](Tape&, std::span<const Var> in) { return dot(in[0], in[0]); }});
  // A constant operand (no gradient wanted) next to a broadcast one.
  {
    const std::string n = "dot/const_b[2, 4]x[4]";
    r.push_back({n, {case_randn(n, 0, Shape{2, 4}), case_randn(n, 1, Shape{4})}, {true, false},
                 [](Tape&, std::span<const Var> in) { return dot(in[0], in[1]); }});
  }
}

void add_cross_cases(GradcheckRegistry& r) {
  const Pair pairs[] = {
      {Shape{3}, Shape{3}},       {Shape{4, 3}, Shape{4, 3}},       {Shape{2, 4, 3}, Shape{3}},
      {Shape{3}, Shape{5, 3}},    {Shape{2, 1, 3}, Shape{1, 5, 3}},
  };
  for (const auto& [sa, sb] : pairs) {
    const std::string n = pair_name("cross", sa, sb);
    r.push_back({n, {case_randn(n, 0, sa), case_randn(n, 1, sb)}, {},
                 [](Tape&, std::span<const Var> in) { return cross(in[0], in[1]); }});
  }
}

void add_normalize_cases(GradcheckRegistry& r) {
  for (const Shape& s : {Shape{3}, Shape{4, 3}, Shape{2, 3, 5}, Shape{6, 1}}) {
    const std::string n = "normalize/" + s.str();
    Tensor x = case_randn(n, 0, s);
    set_row_norms(x, n, 1, 0.3, 3.0);
    r.push_back({n, {x}, {}, [](Tape&, std::span<const Var> in) { return normalize(in[0]); }});
  }
  // eps = 0.5 with rows on both sides of it (norms in [0.1, 0.4] and [0.6, 2]): the clamped rows
  // are x / eps.
  {
    const std::string n = "normalize_eps/[6, 3]";
    Tensor x = case_randn(n, 0, Shape{6, 3});
    Tensor lo = x.reshaped(Shape{6, 3});
    set_row_norms(x, n, 1, 0.6, 2.0);
    set_row_norms(lo, n, 2, 0.1, 0.4);
    for (int64_t i = 0; i < 9; ++i) x[i] = lo[i];  // first three rows clamped
    r.push_back({n, {x}, {}, [](Tape&, std::span<const Var> in) { return normalize(in[0], real(0.5)); }});
  }
}

void add_rotation_cases(GradcheckRegistry& r) {
  constexpr double kPi = 3.14159265358979323846;
  for (const Shape& s : {Shape{3}, Shape{5, 3}, Shape{2, 3, 3}}) {
    const std::string n = "euler_xyz/" + s.str();
    r.push_back({n, {case_uniform(n, 0, s, -kPi, kPi)}, {},
                 [](Tape&, std::span<const Var> in) { return euler_xyz_to_matrix(in[0]); }});
  }
  for (const Shape& s : {Shape{4}, Shape{6, 4}, Shape{2, 3, 4}}) {
    const std::string n = "quaternion/" + s.str();
    Tensor q = case_randn(n, 0, s);
    set_row_norms(q, n, 1, 0.5, 2.0);  // deliberately not unit length
    r.push_back({n, {q}, {}, [](Tape&, std::span<const Var> in) { return quaternion_to_matrix(in[0]); }});
  }
}

void add_look_at_cases(GradcheckRegistry& r) {
  auto look = [](Tape&, std::span<const Var> in) { return look_at_rotation(in[0], in[1]); };
  // The reference's yaw-only kind: y = 0, one forward vector per azimuth quadrant, world up.
  {
    const std::string n = "look_at/yaw_only[4, 3]x[3]";
    Tensor f = case_uniform(n, 0, Shape{4, 3}, 0.2, 1.5);
    const double sx[4] = {1, -1, -1, 1}, sz[4] = {1, 1, -1, -1};
    for (int k = 0; k < 4; ++k) {
      f[3 * k] = real(sx[k] * double(f[3 * k]));
      f[3 * k + 1] = 0;
      f[3 * k + 2] = real(sz[k] * double(f[3 * k + 2]));
    }
    r.push_back({n, {f, Tensor(Shape{3}, {0, 1, 0})}, {}, look});
  }
  // General directions (with elevation, not unit length) against a tilted, non-unit up.
  const Pair pairs[] = {
      {Shape{3}, Shape{3}},           {Shape{5, 3}, Shape{3}},       {Shape{4, 3}, Shape{4, 3}},
      {Shape{2, 3, 3}, Shape{2, 1, 3}}, {Shape{3}, Shape{2, 3}},
  };
  for (const auto& [sf, su] : pairs) {
    const std::string n = pair_name("look_at", sf, su);
    Tensor f = case_randn(n, 0, sf);
    set_row_norms(f, n, 1, 0.5, 2.0);
    Tensor u = case_randn(n, 2, su, 0.3);
    // up = (0, 1.3, 0) + noise and forward elevation capped near 45 degrees, so that forward stays
    // far from parallel to up (where up x f vanishes).
    for (int64_t i = 0; i < u.numel(); i += 3) u[i + 1] += real(1.3);
    for (int64_t i = 0; i < f.numel(); i += 3) {
      const double h = std::hypot(double(f[i]), double(f[i + 2]));
      if (std::abs(double(f[i + 1])) > h) f[i + 1] = real(0.8 * h * (f[i + 1] > 0 ? 1 : -1));
    }
    r.push_back({n, {f, u}, {}, look});
  }
  // A straight-down-ish camera direction with the up in the x-z plane.
  r.push_back({"look_at/down[3]x[3]", {Tensor(Shape{3}, {0.1, -1.2, 0.3}), Tensor(Shape{3}, {0, 0.2, 1})}, {}, look});
}

}  // namespace

void register_geometry_cases(GradcheckRegistry& r) {
  add_dot_cases(r);
  add_cross_cases(r);
  add_normalize_cases(r);
  add_rotation_cases(r);
  add_look_at_cases(r);
}

PONY_NS_END

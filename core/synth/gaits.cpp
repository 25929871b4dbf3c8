// gaits.cpp: gait generators for the procedural quadrupeds (see gaits.h). A gait is a set of
// periodic functions of the loop phase phi in [0, 1]: body bob, pitch and spine flexion, neck
// and head motion, tail swish as local rotations composed down the chain (forward kinematics),
// and per-leg paw trajectories (planted on y = 0 in stance, lifted and swung forward in swing)
// that a planar inverse kinematics turns into the leg bones' states. All rotations of the body
// and legs are about the lateral axis x, so each leg stays in its plane x = const; only the neck,
// head and tail turn sideways. Every function has an integer frequency in phi, so frame N equals
// frame 0 and the clip loops.
#include "core/synth/gaits.h"

#include <algorithm>
#include <cmath>

#include "autodiff/error.h"
#include "core/synth/procedural_mesh.h"

namespace pony::data {
namespace {

using procedural::Rng;
using procedural::Vec3;

struct Quat {
  double x = 0, y = 0, z = 0, w = 1;
};
Quat mul(const Quat& a, const Quat& b) {
  return {a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y, a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
          a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w, a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z};
}
Vec3 rotate(const Quat& q, const Vec3& v) {
  const Quat p = mul(mul(q, Quat{v[0], v[1], v[2], 0}), Quat{-q.x, -q.y, -q.z, q.w});
  return {p.x, p.y, p.z};
}
Quat axis_angle(const Vec3& axis, double angle) {
  const double n = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
  const double s = std::sin(0.5 * angle) / n;
  return {axis[0] * s, axis[1] * s, axis[2] * s, std::cos(0.5 * angle)};
}
Quat rot_x(double a) { return {std::sin(0.5 * a), 0, 0, std::cos(0.5 * a)}; }
Quat rot_y(double a) { return {0, std::sin(0.5 * a), 0, std::cos(0.5 * a)}; }
Vec3 add(const Vec3& a, const Vec3& b, double s = 1) { return {a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]}; }
Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
// Angle of a vector in the (y, z) plane, measured from +y toward +z: the sense of rot_x.
double ang(const Vec3& v) { return std::atan2(v[2], v[1]); }
double wrap(double a) { return std::remainder(a, 2 * M_PI); }
double frac(double x) { return x - std::floor(x); }
double bump(double u) { return 0.5 * (1 - std::cos(2 * M_PI * u)); }  // 0 at both ends with zero slope

struct Leg {
  int bone[4];   // upper, lower, foot, hoof
  int parent;    // chest or root
  Vec3 rest[5];  // upper, lower, foot, hoof joints and the hoof bottom
  bool front, left;
  double l1, l2, sigma;  // upper and lower lengths; side of the knee
};

struct Skeleton {
  int root, lumbar, thoracic, chest, neck1, neck2, head, tail[3];
  Leg legs[4];  // front_left, front_right, back_left, back_right
  std::vector<Vec3> joint;
  double leg_height = 1, body_length = 2;
};

Skeleton read_skeleton(const AnimalRig& rig) {
  auto find = [&](const std::string& name) {
    for (int b = 0; b < rig.num_bones(); ++b)
      if (rig.bone_names[b] == name) return b;
    pony::throw_error("make_gait_clip: rig '", rig.name, "' has no bone '", name,
                      "' (gaits need a rig made by make_procedural_animal)");
  };
  Skeleton s;
  for (const auto& r : rig.bone_rest) s.joint.push_back({r.t[0], r.t[1], r.t[2]});
  s.root = find("root"), s.lumbar = find("spine_lumbar"), s.thoracic = find("spine_thoracic"), s.chest = find("chest");
  s.neck1 = find("neck_1"), s.neck2 = find("neck_2"), s.head = find("head");
  for (int k = 0; k < 3; ++k) s.tail[k] = find("tail_" + std::to_string(k + 1));
  const char* legs[4] = {"front_left", "front_right", "back_left", "back_right"};
  const char* paws[4] = {"left_front_paw", "right_front_paw", "left_back_paw", "right_back_paw"};
  const char* segs[4] = {"upper", "lower", "foot", "hoof"};
  for (int l = 0; l < 4; ++l) {
    Leg& leg = s.legs[l];
    for (int k = 0; k < 4; ++k) leg.bone[k] = find(std::string(legs[l]) + "_" + segs[k]), leg.rest[k] = s.joint[size_t(leg.bone[k])];
    int paw = -1;
    for (int k = 0; k < kNumKeypoints; ++k)
      if (std::string(kKeypointNames[k]) == paws[l]) paw = k;
    const auto& p = rig.keypoint_rest[size_t(paw)];
    leg.rest[4] = {p[0], p[1], p[2]};
    leg.parent = rig.bone_parent[size_t(leg.bone[0])];
    leg.front = l < 2, leg.left = l % 2 == 0;
    const Vec3 a = sub(leg.rest[1], leg.rest[0]), b = sub(leg.rest[2], leg.rest[1]), c = sub(leg.rest[2], leg.rest[0]);
    leg.l1 = std::hypot(a[1], a[2]), leg.l2 = std::hypot(b[1], b[2]);
    leg.sigma = wrap(ang(a) - ang(c)) >= 0 ? 1.0 : -1.0;
    PONY_CHECK(leg.l1 > 0 && leg.l2 > 0 && leg.rest[0][1] > leg.rest[4][1], "make_gait_clip: rig '", rig.name, "': leg ",
               legs[l], " is degenerate");
  }
  s.leg_height = s.legs[2].rest[0][1];
  s.body_length = std::fabs(s.joint[size_t(s.chest)][2] - s.joint[size_t(s.root)][2]) / 0.58;
  return s;
}

struct GaitParams {
  double period_ms = 1000;
  int cycles = 1;      // stride cycles per loop
  bool legs_still = false;
  double duty = 0.6;
  double phase[4] = {0, 0, 0, 0};  // footfall phase per leg: front_left, front_right, back_left, back_right
  double stride = 0, lift = 0;
  double bob = 0, crouch = 0;  // vertical bob amplitude; constant lowering (bent legs reach further)
  int bob_freq = 2;
  double pitch = 0, pitch_phase = 0, pitch_bias = 0, spine = 0, spine_phase = 0;
  double nod = 0;
  int nod_freq = 2;
  double lower = 0;  // head lowering (graze): fraction of the full lowering
  double nibble = 0;
  int nibble_freq = 6;
  double yaw = 0;  // head turn (idle)
  double tail = 0, tail_lift = 0;
  int tail_freq = 1;
  double breath = 0;
  int breath_freq = 3;
  double flex_front = 0, flex_back = 0, flex_hoof = 0;  // cannon and hoof flexion at mid-swing
};

const std::vector<std::string> kGaits = {"walk", "trot", "canter", "gallop", "graze", "idle"};

GaitParams draw_params(const Skeleton& sk, const std::string& gait, uint64_t seed) {
  uint64_t salt = 1469598103934665603ull;
  for (char c : gait) salt = (salt ^ uint8_t(c)) * 1099511628211ull;
  Rng rng(seed * 0x9E3779B97F4A7C15ull ^ salt);
  const double h = sk.leg_height;
  const double time_scale = std::sqrt(h / 1.2) * rng.uniform(0.88, 1.12);  // bigger animals step slower
  const double amp = rng.uniform(0.8, 1.2);
  GaitParams g;
  auto set_phases = [&](double lf, double rf, double lh, double rh) {
    g.phase[0] = lf, g.phase[1] = rf, g.phase[2] = lh, g.phase[3] = rh;
  };
  if (gait == "walk") {
    g.period_ms = 1150 * time_scale;
    g.duty = 0.65;
    set_phases(0.25, 0.75, 0.0, 0.5);  // LH 0, LF .25, RH .5, RF .75
    g.stride = 0.55 * h, g.lift = 0.12 * h;
    g.bob = 0.015 * h, g.bob_freq = 2, g.pitch = 0.01;
    g.nod = 0.06 * amp, g.nod_freq = 2;
    g.tail = 0.08 * amp;
    g.flex_front = 0.7, g.flex_back = 0.35, g.flex_hoof = 0.4;
  } else if (gait == "trot") {
    g.period_ms = 750 * time_scale;
    g.duty = 0.45;
    set_phases(0.5, 0.0, 0.0, 0.5);  // diagonal pairs: LH+RF, RH+LF
    g.stride = 0.7 * h, g.lift = 0.2 * h;
    g.bob = 0.03 * h, g.bob_freq = 2, g.crouch = 0.02 * h;
    g.nod = 0.04 * amp, g.nod_freq = 2;
    g.tail = 0.1 * amp, g.tail_lift = 0.15;
    g.flex_front = 1.2, g.flex_back = 0.5, g.flex_hoof = 0.6;
  } else if (gait == "canter") {
    g.period_ms = 650 * time_scale;
    g.duty = 0.38;
    set_phases(0.3, 0.6, 0.0, 0.3);  // 3 beats: LH, then RH+LF, then RF
    g.stride = 0.85 * h, g.lift = 0.22 * h;
    g.bob = 0.04 * h, g.bob_freq = 1, g.crouch = 0.03 * h;
    g.pitch = 0.06 * amp, g.pitch_phase = 0.5 * M_PI;
    g.spine = 0.05 * amp;
    g.nod = 0.1 * amp, g.nod_freq = 1;
    g.tail = 0.12 * amp, g.tail_lift = 0.25;
    g.flex_front = 1.3, g.flex_back = 0.6, g.flex_hoof = 0.6;
  } else if (gait == "gallop") {
    g.period_ms = 500 * time_scale;
    g.duty = 0.3;
    set_phases(0.35, 0.45, 0.0, 0.1);  // 4 beats LH, RH, LF, RF, then the flight
    g.stride = 1.1 * h, g.lift = 0.25 * h;
    g.bob = 0.05 * h, g.bob_freq = 1, g.crouch = 0.05 * h;
    g.pitch = 0.07 * amp, g.pitch_phase = 0.5 * M_PI;
    g.spine = 0.12 * amp, g.spine_phase = 0;
    g.nod = 0.12 * amp, g.nod_freq = 1;
    g.tail = 0.15 * amp, g.tail_lift = 0.35;
    g.flex_front = 1.5, g.flex_back = 0.7, g.flex_hoof = 0.7;
  } else if (gait == "graze") {
    g.period_ms = 6000 * rng.uniform(0.85, 1.15);
    g.duty = 0.85;
    set_phases(0.25, 0.75, 0.0, 0.5);  // one slow walking step per leg per loop
    g.stride = 0.12 * h, g.lift = 0.06 * h;
    g.bob = 0.005 * h, g.bob_freq = 2;
    g.lower = 1;
    g.nibble = 0.08 * amp, g.nibble_freq = 6 + rng.index(3);
    g.tail = 0.15 * amp, g.tail_freq = 3;
    g.flex_front = 0.3, g.flex_back = 0.2, g.flex_hoof = 0.15;
  } else if (gait == "idle") {
    g.period_ms = 5000 * rng.uniform(0.85, 1.15);
    g.legs_still = true;
    g.breath = 0.012 * amp, g.breath_freq = 3 + rng.index(2);
    g.bob = 0.004 * h, g.bob_freq = g.breath_freq;
    g.yaw = (rng.uniform() < 0.5 ? -1 : 1) * rng.uniform(0.2, 0.45);
    g.nod = 0.05 * amp, g.nod_freq = 2;
    g.tail = 0.2 * amp, g.tail_freq = 3 + rng.index(3);
  } else {
    std::string known;
    for (const auto& k : kGaits) known += (known.empty() ? "" : ", ") + k;
    pony::throw_error("make_gait_clip: unknown gait '", gait, "' (known: ", known, ")");
  }
  g.stride *= rng.uniform(0.85, 1.1);
  return g;
}

struct State {
  Vec3 t;
  Quat q;
};

class Poser {
 public:
  Poser(const AnimalRig& rig, const Skeleton& sk, const GaitParams& g) : rig_(rig), sk_(sk), g_(g) {
    // The swish axis of each tail bone: across its rest direction, in the sagittal plane.
    for (int k = 0; k < 3; ++k) {
      const Vec3 next = k < 2 ? sk.joint[size_t(sk.tail[k + 1])] : add(sk.joint[size_t(sk.tail[2])], sub(sk.joint[size_t(sk.tail[2])], sk.joint[size_t(sk.tail[1])]));
      const Vec3 d = sub(next, sk.joint[size_t(sk.tail[k])]);
      tail_axis_[k] = {0, -d[2], d[1]};  // d x (1, 0, 0)
    }
  }

  // Bone states at loop phase phi; `overreach` is set when a planted paw could not be reached.
  std::vector<State> pose(double phi, double lower, bool* overreach) const {
    const int nb = rig_.num_bones();
    std::vector<Quat> local(static_cast<size_t>(nb));
    const double w = 2 * M_PI * phi;
    const double c = g_.cycles;
    Vec3 offset{0, -g_.crouch - g_.bob * 0.5 * (1 - std::cos(g_.bob_freq * w)), 0};
    local[size_t(sk_.root)] = rot_x(g_.pitch_bias + g_.pitch * std::sin(c * w + g_.pitch_phase));
    const double flex = g_.spine * std::sin(c * w + g_.spine_phase);
    local[size_t(sk_.lumbar)] = rot_x(flex);
    local[size_t(sk_.thoracic)] = mul(rot_x(-0.6 * flex), rot_x(g_.breath * std::sin(g_.breath_freq * w)));
    const double nod = g_.nod * std::sin(g_.nod_freq * w);
    const double nibble = -g_.nibble * bump(frac(g_.nibble_freq * phi));  // lifts the muzzle only
    const double yaw = g_.yaw * std::sin(w);
    // Lowering bends the neck down and the poll back up, so the face ends near vertical.
    local[size_t(sk_.neck1)] = mul(rot_y(0.5 * yaw), rot_x(lower * 0.8 + nod));
    local[size_t(sk_.neck2)] = mul(rot_y(0.3 * yaw), rot_x(lower * 0.65 + 0.5 * nod));
    local[size_t(sk_.head)] = mul(rot_y(0.2 * yaw), rot_x(-lower * 0.6 + nibble - 0.3 * nod));
    for (int k = 0; k < 3; ++k) {
      const double swish = g_.tail * (0.6 + 0.4 * k) * std::sin(g_.tail_freq * w - 0.7 * k);
      local[size_t(sk_.tail[k])] = mul(rot_x(k == 0 ? -g_.tail_lift : 0.0), axis_angle(tail_axis_[k], swish));
    }

    std::vector<State> st(static_cast<size_t>(nb));
    for (int b = 0; b < nb; ++b) {
      const int p = rig_.bone_parent[size_t(b)];
      if (p < 0) {
        st[size_t(b)] = {add(sk_.joint[size_t(b)], offset), local[size_t(b)]};
      } else {
        const State& ps = st[size_t(p)];
        st[size_t(b)] = {add(ps.t, rotate(ps.q, sub(sk_.joint[size_t(b)], sk_.joint[size_t(p)]))), mul(ps.q, local[size_t(b)])};
      }
    }
    // Pitch and spine flexion must not lift a hip or shoulder above its rest height, where the
    // planted legs could not reach the ground: lower the whole body by the excess.
    double rise = 0;
    for (const Leg& leg : sk_.legs) {
      const State& ps = st[size_t(leg.parent)];
      const Vec3 top = add(ps.t, rotate(ps.q, sub(leg.rest[0], sk_.joint[size_t(leg.parent)])));
      rise = std::max(rise, top[1] - leg.rest[0][1]);
    }
    for (State& s : st) s.t[1] -= rise;
    for (int l = 0; l < 4; ++l) solve_leg(sk_.legs[l], g_.phase[l], phi, st, overreach);
    return st;
  }

 private:
  void solve_leg(const Leg& leg, double footfall, double phi, std::vector<State>& st, bool* overreach) const {
    double dz = 0, lift = 0, flex = 0;
    bool stance = true;
    if (!g_.legs_still) {
      const double p = frac(g_.cycles * phi - footfall), D = g_.duty, S = g_.stride;
      if (p < D) {
        dz = 0.5 * S - S * p / D;  // planted: the paw slides back at the body's speed
      } else {
        stance = false;
        const double u = (p - D) / (1 - D), m = -S * (1 - D) / D;  // Hermite, matching the stance speed
        const double u2 = u * u, u3 = u2 * u;
        dz = (2 * u3 - 3 * u2 + 1) * (-0.5 * S) + (u3 - 2 * u2 + u) * m + (-2 * u3 + 3 * u2) * (0.5 * S) + (u3 - u2) * m;
        lift = g_.lift * bump(u);
        flex = bump(u);
      }
    }
    const Vec3* r = leg.rest;
    const State& parent = st[size_t(leg.parent)];
    const Vec3 S = add(parent.t, rotate(parent.q, sub(r[0], sk_.joint[size_t(leg.parent)])));
    // Hock/wrist target for a paw lifted by `up` with the swing flexion `fl`.
    auto wrist_target = [&](double up, double fl, Quat& qh, Quat& qc) {
      const Vec3 paw = add(r[4], Vec3{0, up, dz});
      const double leg_angle = wrap(ang(sub(paw, S)) - ang(sub(r[4], r[0])));
      qh = rot_x(g_.flex_hoof * fl);
      qc = rot_x(leg_angle + (leg.front ? g_.flex_front : g_.flex_back) * fl);
      const Vec3 F = add(paw, rotate(qh, sub(r[3], r[4])));
      return sub(F, rotate(qc, sub(r[3], r[2])));
    };
    Quat qh, qc;
    const Vec3 Wt = wrist_target(lift, flex, qh, qc);
    // Two-bone IK in the leg's plane; the knee bends to the side it bends at rest.
    const Vec3 v = sub(Wt, S);
    const double d = std::hypot(v[1], v[2]);
    const double dmax = (leg.l1 + leg.l2) * (1 - 1e-6);
    double dmin = std::fabs(leg.l1 - leg.l2) + 1e-6;
    if (!stance) {
      // In swing the knee folds no tighter than a chord of 0.62 (l1 + l2) (tighter folds tear
      // the skinning), but never reaches further than the planted paw would, so the lifted paw
      // stays above the ground.
      Quat h0, c0;
      const Vec3 v0 = sub(wrist_target(0, 0, h0, c0), S);
      dmin = std::max(dmin, std::min(0.62 * (leg.l1 + leg.l2), std::hypot(v0[1], v0[2])));
    }
    if (stance && d > dmax * (1 - 1e-4) && overreach) *overreach = true;
    const double dc = std::clamp(d, dmin, dmax);
    const double ca = std::clamp((leg.l1 * leg.l1 + dc * dc - leg.l2 * leg.l2) / (2 * leg.l1 * dc), -1.0, 1.0);
    const double e_ang = ang(v) + leg.sigma * std::acos(ca);
    const Vec3 E = add(S, Vec3{0, std::cos(e_ang), std::sin(e_ang)}, leg.l1);
    const Vec3 W = add(S, Vec3{0, v[1] / d, v[2] / d}, dc);
    const Quat qu = rot_x(wrap(ang(sub(E, S)) - ang(sub(r[1], r[0]))));
    const Quat ql = rot_x(wrap(ang(sub(W, E)) - ang(sub(r[2], r[1]))));
    const Vec3 Fa = add(W, rotate(qc, sub(r[3], r[2])));
    st[size_t(leg.bone[0])] = {S, qu};
    st[size_t(leg.bone[1])] = {E, ql};
    st[size_t(leg.bone[2])] = {W, qc};
    st[size_t(leg.bone[3])] = {Fa, qh};
  }

  const AnimalRig& rig_;
  const Skeleton& sk_;
  const GaitParams& g_;
  Vec3 tail_axis_[3];
};

std::vector<RigidTransform> to_transforms(const std::vector<State>& st) {
  std::vector<RigidTransform> out(st.size());
  for (size_t b = 0; b < st.size(); ++b) {
    Quat q = st[b].q;
    const double n = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    if (q.w < 0) q = {-q.x, -q.y, -q.z, -q.w};
    out[b].t = {float(st[b].t[0]), float(st[b].t[1]), float(st[b].t[2])};
    out[b].q = {float(q.x / n), float(q.y / n), float(q.z / n), float(q.w / n)};
  }
  return out;
}

// The lowest point of the neck and head (LBS of their vertices) standing still with the head
// lowered by `lower`.
double head_low_point(const AnimalRig& rig, const Skeleton& sk, GaitParams g, double lower) {
  g.legs_still = true, g.nibble = 0, g.bob = 0, g.nod = 0, g.yaw = 0, g.pitch = 0, g.spine = 0, g.breath = 0;
  const Poser poser(rig, sk, g);
  const auto skin = skinning_matrices(rig, to_transforms(poser.pose(0, lower, nullptr)));
  double low = 1e300;
  for (int64_t v = 0; v < rig.num_vertices(); ++v) {
    const int b = rig.joints[size_t(v)][0];
    if (b != sk.neck1 && b != sk.neck2 && b != sk.head) continue;
    double y = 0;
    for (int k = 0; k < 4; ++k) {
      const int j = rig.joints[size_t(v)][k];
      if (j < 0) continue;
      const auto p = transform_point(skin[size_t(j)], {rig.positions[3 * v], rig.positions[3 * v + 1], rig.positions[3 * v + 2]});
      y += rig.weights[size_t(v)][k] * p[1];
    }
    low = std::min(low, y);
  }
  return low;
}

struct Built {
  MotionClip clip;
  GaitParams params;
};

Built build(const AnimalRig& rig, const std::string& gait, uint64_t seed, double frame_ms) {
  PONY_CHECK(frame_ms > 0 && std::isfinite(frame_ms), "make_gait_clip: frame_ms must be positive, got ", frame_ms);
  const Skeleton sk = read_skeleton(rig);
  GaitParams g = draw_params(sk, gait, seed);
  const int frames = std::max(2, int(std::lround(g.period_ms / frame_ms)));

  // Grazing: lower the head until the muzzle is just above the ground (bob included); when the
  // neck is too short for that, also tip the front of the body down and bend the legs.
  double lower = 0;
  if (g.lower > 0) {
    const double clearance = 0.015 * sk.body_length + g.bob;
    // Largest t in [0, 1] whose low point stays above the clearance: first crossing, then bisection.
    auto search = [&](auto&& low_point) {
      if (low_point(1.0) >= clearance) return 1.0;
      double lo = 0, hi = 1;
      for (int s = 1; s <= 12; ++s)
        if (low_point(s / 12.0) < clearance) {
          lo = (s - 1) / 12.0, hi = s / 12.0;
          break;
        }
      for (int it = 0; it < 25; ++it) {
        const double mid = 0.5 * (lo + hi);
        (low_point(mid) >= clearance ? lo : hi) = mid;
      }
      return lo;
    };
    const double full = 1.2;  // lowering scale: the neck base turns 0.8 of it, the mid-neck 0.65
    lower = full * search([&](double t) { return head_low_point(rig, sk, g, full * t); });
    if (lower >= full) {
      const GaitParams base = g;
      auto tipped = [&](double t) {
        GaitParams q = base;
        q.pitch_bias = 0.25 * t, q.crouch += 0.1 * sk.leg_height * t;
        return q;
      };
      const double t = search([&](double t) { return head_low_point(rig, sk, tipped(t), full); });
      g = tipped(t);
    }
  }

  // Shorten the stride until every planted paw is reachable in every frame.
  MotionClip clip;
  for (int attempt = 0; attempt < 40; ++attempt) {
    const Poser poser(rig, sk, g);
    clip = MotionClip{};
    clip.name = gait;
    clip.frame_ms = frame_ms;
    clip.num_frames = frames + 1;
    clip.num_bones = rig.num_bones();
    bool overreach = false;
    for (int f = 0; f <= frames; ++f) {
      const auto st = to_transforms(poser.pose(double(f) / frames, lower, &overreach));
      clip.states.insert(clip.states.end(), st.begin(), st.end());
    }
    if (!overreach || g.stride <= 0) break;
    g.stride *= 0.92;
  }
  g.period_ms = frames * frame_ms;
  return {std::move(clip), g};
}

}  // namespace

const std::vector<std::string>& gait_names() { return kGaits; }

MotionClip make_gait_clip(const AnimalRig& rig, const std::string& gait, uint64_t seed, double frame_ms) {
  return build(rig, gait, seed, frame_ms).clip;
}

GaitInfo gait_info(const AnimalRig& rig, const std::string& gait, uint64_t seed, double frame_ms) {
  const Built b = build(rig, gait, seed, frame_ms);
  GaitInfo info;
  info.period_ms = b.params.period_ms;
  info.duty = b.params.duty;
  info.stride = b.params.legs_still ? 0.0 : b.params.stride;
  info.ground_speed = info.stride * b.params.cycles / (b.params.duty * b.params.period_ms * 1e-3);
  return info;
}

}  // namespace pony::data

// procedural_animal.cpp: draws a quadruped's proportions from the seed, lays out its skeleton in
// model space (y up, z toward the head, the animal's left at +x, standing on y = 0), sweeps a
// tube around each body part, paints the coat and places the 17 keypoints (see
// procedural_animal.h). Rest orientations of all bones are the identity, so a bone's local axes
// are the model axes at rest and the gaits can rotate "about the lateral axis" directly.
#include "core/synth/procedural_animal.h"

#include <algorithm>
#include <cmath>

#include "autodiff/error.h"
#include "core/synth/procedural_mesh.h"
#include "core/synth/procedural_texture.h"

namespace pony::data {
namespace {

using procedural::MeshBuilder;
using procedural::PartKind;
using procedural::Rng;
using procedural::TubePoint;
using procedural::TubeSpec;
using procedural::Vec3;

// Proportions drawn per instance; lengths in model units, angles in radians.
struct Proportions {
  double body_length;   // rump to chest, 1.6 - 2.6
  double stocky;        // 0 thin .. 1 stocky
  double girth;         // torso vertical half-height
  double width;         // torso lateral half-width
  double hind_height;   // hip joint height
  double front_height;  // shoulder joint height
  double neck_length, neck_angle;
  double head_length, head_height, head_width, head_angle;
  double ear_length;
  double tail_length, tail_radius, tail_angle, tail_tuft;
  double leg_upper_radius, leg_lower_radius;
};

double lerp(double a, double b, double t) { return a + (b - a) * t; }

Proportions draw_proportions(Rng& rng) {
  Proportions p;
  p.body_length = rng.uniform(1.6, 2.6);
  const double L = p.body_length;
  p.stocky = rng.uniform();
  p.girth = L * (lerp(0.13, 0.2, p.stocky) + rng.uniform(-0.01, 0.01));
  p.width = p.girth * rng.uniform(0.75, 0.95);
  p.hind_height = L * rng.uniform(0.5, 0.95);
  p.front_height = p.hind_height * rng.uniform(0.97, 1.12);
  p.neck_length = L * rng.uniform(0.3, 0.55);
  p.neck_angle = rng.uniform(25, 60) * M_PI / 180;
  p.head_length = L * rng.uniform(0.2, 0.3);
  p.head_height = p.head_length * rng.uniform(0.2, 0.27);
  p.head_width = p.head_height * rng.uniform(0.7, 0.85);
  p.head_angle = rng.uniform(30, 55) * M_PI / 180;  // below the horizontal
  p.ear_length = p.head_length * rng.uniform(0.18, 0.3);
  p.tail_length = L * rng.uniform(0.2, 0.6);
  p.tail_radius = L * lerp(0.022, 0.036, p.stocky);
  p.tail_angle = rng.uniform(10, 40) * M_PI / 180;
  p.tail_tuft = rng.uniform(0.5, 1.4);
  p.leg_upper_radius = p.girth * lerp(0.38, 0.5, p.stocky);
  p.leg_lower_radius = L * lerp(0.022, 0.036, p.stocky);
  return p;
}

enum Bone : int {
  kRoot, kLumbar, kThoracic, kChest, kNeck1, kNeck2, kHead, kTail1, kTail2, kTail3,
  kFrontLeftUpper, kFrontRightUpper = kFrontLeftUpper + 4, kBackLeftUpper = kFrontRightUpper + 4,
  kBackRightUpper = kBackLeftUpper + 4, kNumBones = kBackRightUpper + 4
};
constexpr const char* kSegmentNames[4] = {"upper", "lower", "foot", "hoof"};

Vec3 add(const Vec3& a, const Vec3& b, double s = 1) { return {a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]}; }
Vec3 dir_yz(double angle_up) { return {0, std::sin(angle_up), std::cos(angle_up)}; }  // forward, tilted up

// uv rectangles, inset so that bilinear filtering stays inside each one.
std::array<double, 4> rect(double u0, double v0, double u1, double v1, int size) {
  const double m = 1.5 / size;
  return {u0 + m, v0 + m, u1 - m, v1 - m};
}

}  // namespace

AnimalRig make_procedural_animal(uint64_t seed, const ProceduralOptions& options) {
  PONY_CHECK(options.ring_segments >= 6 && options.ring_segments <= 64 && options.ring_segments % 2 == 0,
             "make_procedural_animal: ring_segments must be even and in [6, 64], got ", options.ring_segments);
  PONY_CHECK(options.texture_size >= 16 && options.texture_size <= 4096,
             "make_procedural_animal: texture_size must be in [16, 4096], got ", options.texture_size);
  Rng rng(seed * 0x2545F4914F6CDD1Dull + 0x1234567ull);
  const Proportions pr = draw_proportions(rng);
  const procedural::CoatStyle coat = procedural::draw_coat(rng);
  const int n = options.ring_segments, ts = options.texture_size;
  const double L = pr.body_length, at = pr.girth, bt = pr.width, h = pr.hind_height, hf = pr.front_height;

  AnimalRig rig;
  rig.name = "procedural_" + std::to_string(seed);
  rig.species = options.species;
  rig.source = "procedural";

  // Skeleton. The torso's centreline rises from the hips to the withers when the front legs are longer.
  const double z_hip = -0.3 * L, z_sh = 0.28 * L;
  auto torso_y = [&](double z) { return lerp(h, hf, (z + 0.5 * L) / L) + 0.25 * at; };
  std::vector<Vec3> J(kNumBones);
  std::vector<int> parent(kNumBones, -1);
  std::vector<std::string> names(kNumBones);
  J[kRoot] = {0, torso_y(z_hip), z_hip};
  J[kLumbar] = {0, torso_y(-0.1 * L), -0.1 * L};
  J[kThoracic] = {0, torso_y(0.1 * L), 0.1 * L};
  J[kChest] = {0, torso_y(z_sh), z_sh};
  const double z_n1 = 0.5 * L - 0.45 * at;
  J[kNeck1] = {0, torso_y(z_n1) + 0.35 * at, z_n1};
  const Vec3 dn = dir_yz(pr.neck_angle), dn_up = {0, std::cos(pr.neck_angle), -std::sin(pr.neck_angle)};
  J[kNeck2] = add(add(J[kNeck1], dn, 0.5 * pr.neck_length), dn_up, 0.04 * pr.neck_length);
  J[kHead] = add(J[kNeck1], dn, pr.neck_length);
  const Vec3 T0 = {0, torso_y(-0.5 * L) + 0.55 * at, -0.5 * L + 0.3 * at};
  auto tail_dir = [](double down) { return Vec3{0, -std::sin(down), -std::cos(down)}; };
  J[kTail1] = T0;
  J[kTail2] = add(T0, tail_dir(pr.tail_angle), 0.3 * pr.tail_length);
  J[kTail3] = add(J[kTail2], tail_dir(pr.tail_angle + 0.6), 0.35 * pr.tail_length);
  const Vec3 tail_tip = add(J[kTail3], tail_dir(pr.tail_angle + 0.95), 0.35 * pr.tail_length);
  const char* body_names[kFrontLeftUpper] = {"root", "spine_lumbar", "spine_thoracic", "chest", "neck_1",
                                             "neck_2", "head", "tail_1", "tail_2", "tail_3"};
  const int body_parent[kFrontLeftUpper] = {-1, kRoot, kLumbar, kThoracic, kChest, kNeck1, kNeck2, kRoot, kTail1, kTail2};
  for (int b = 0; b < kFrontLeftUpper; ++b) names[b] = body_names[b], parent[b] = body_parent[b];

  // Left legs (joint, joint, joint, fetlock, then the hoof bottom); the right legs mirror them.
  const double x_front = std::max(0.55 * bt, 1.1 * pr.leg_upper_radius * 0.8);
  const double x_back = std::max(0.6 * bt, 1.1 * pr.leg_upper_radius * 0.85);
  const Vec3 S{x_front, hf, z_sh};
  const std::array<Vec3, 5> front{S, Vec3{x_front, 0.62 * hf, z_sh - 0.14 * hf}, Vec3{x_front, 0.30 * hf, z_sh - 0.04 * hf},
                                  Vec3{x_front, 0.09 * hf, z_sh - 0.04 * hf}, Vec3{x_front, 0.0, z_sh - 0.01 * hf}};
  const Vec3 Hp{x_back, h, z_hip};
  const std::array<Vec3, 5> back{Hp, Vec3{x_back, 0.66 * h, z_hip + 0.12 * h}, Vec3{x_back, 0.33 * h, z_hip - 0.10 * h},
                                 Vec3{x_back, 0.09 * h, z_hip - 0.08 * h}, Vec3{x_back, 0.0, z_hip - 0.05 * h}};
  auto mirror = [](Vec3 p) { return Vec3{-p[0], p[1], p[2]}; };
  for (int leg = 0; leg < 4; ++leg) {
    const int first = kFrontLeftUpper + 4 * leg;
    const bool is_front = leg < 2, is_left = leg % 2 == 0;
    const auto& chain = is_front ? front : back;
    for (int s = 0; s < 4; ++s) {
      names[first + s] = std::string(is_front ? "front_" : "back_") + (is_left ? "left_" : "right_") + kSegmentNames[s];
      parent[first + s] = s == 0 ? (is_front ? kChest : kRoot) : first + s - 1;
      J[first + s] = is_left ? chain[s] : mirror(chain[s]);
    }
  }
  rig.bone_names = names;
  rig.bone_parent = parent;
  for (const Vec3& j : J) rig.bone_rest.push_back(RigidTransform{{float(j[0]), float(j[1]), float(j[2])}, {0, 0, 0, 1}});

  // Mesh.
  MeshBuilder mesh;
  {  // torso
    TubeSpec t;
    t.name = "torso";
    t.kind = PartKind::kTorso;
    const double zs[6] = {-0.5, -0.35, -0.15, 0.05, 0.25, 0.5}, as[6] = {0.8, 0.98, 0.95, 1.0, 1.08, 0.95},
                 bs[6] = {0.85, 1.0, 0.95, 1.0, 0.95, 0.8}, dy[6] = {0.05, 0.05, -0.03, -0.03, 0.02, 0.0};
    for (int k = 0; k < 6; ++k) t.points.push_back({{0, torso_y(zs[k] * L) + dy[k] * at, zs[k] * L}, as[k] * at, bs[k] * bt});
    t.rings = 26;
    t.cap_start = 0.75 * at, t.cap_end = 0.7 * at;
    t.bones = {kRoot, kLumbar, kThoracic, kChest};
    t.joints = {J[kLumbar], J[kThoracic], J[kChest]};
    t.blend = 0.12 * L;
    t.uv_rect = rect(0, 0, 1, 0.34, ts);
    mesh.add_tube(t, n);
  }
  const double ah = pr.head_height, bh = pr.head_width, Lh = pr.head_length;
  {  // neck, from deep in the chest into the head
    TubeSpec t;
    t.name = "neck";
    t.kind = PartKind::kNeck;
    const double a0 = 0.72 * at, b0 = 0.6 * bt, a1 = 0.8 * ah, b1 = 0.8 * bh;
    t.points = {{add(J[kNeck1], dn, -0.7 * at), a0, b0},
                {J[kNeck1], 0.62 * at, 0.55 * bt},
                {J[kNeck2], lerp(0.62 * at, a1, 0.6), lerp(0.55 * bt, b1, 0.6)},
                {J[kHead], a1, b1},
                {add(J[kHead], dn, 0.3 * ah), 0.9 * a1, 0.9 * b1}};
    t.rings = 14;
    t.cap_start = 0.5 * a0, t.cap_end = 0.6 * a1;
    t.bones = {kChest, kNeck1, kNeck2, kHead};
    t.joints = {J[kNeck1], J[kNeck2], J[kHead]};
    t.blend = 0.15 * pr.neck_length;
    t.joint_blend = {0.6 * at, t.blend, t.blend};  // the neck base turns far when grazing
    t.uv_rect = rect(0, 0.34, 0.5, 0.54, ts);
    mesh.add_tube(t, n);
  }
  const Vec3 dh = {0, -std::sin(pr.head_angle), std::cos(pr.head_angle)};
  const Vec3 dh_up = {0, std::cos(pr.head_angle), std::sin(pr.head_angle)};
  const Vec3 nose = add(J[kHead], dh, Lh);
  int head_part = 0;
  {  // head, from behind the poll to the snout tip
    TubeSpec t;
    t.name = "head";
    t.kind = PartKind::kHead;
    t.points = {{add(J[kHead], dh, -0.35 * ah), 0.8 * ah, 0.85 * bh},
                {add(J[kHead], dh, 0.15 * Lh), ah, bh},
                {add(J[kHead], dh, 0.5 * Lh), 0.8 * ah, 0.75 * bh},
                {add(J[kHead], dh, 0.8 * Lh), 0.62 * ah, 0.55 * bh},
                {nose, 0.55 * ah, 0.5 * bh}};
    t.rings = 14;
    t.cap_start = 0.7 * ah, t.cap_end = 0.45 * ah;
    t.bones = {kNeck2, kHead};
    t.joints = {J[kHead]};
    t.blend = 0.25 * ah;
    t.uv_rect = rect(0.5, 0.34, 1, 0.54, ts);
    head_part = mesh.add_tube(t, n);
  }
  {  // ears, standing up and back from the top of the head
    TubeSpec t;
    t.name = "ear_left";
    t.kind = PartKind::kEar;
    const double le = pr.ear_length;
    Vec3 base = add(add(J[kHead], dh, 0.05 * Lh), dh_up, 0.8 * ah);
    base[0] = 0.45 * bh;
    Vec3 de = add(Vec3{0, 0, 0}, dh_up, 0.95);
    de = add(de, dh, -0.35);
    const double dl = std::hypot(de[1], de[2]);
    de = {0, de[1] / dl, de[2] / dl};
    t.points = {{add(base, de, -0.3 * le), 0.22 * le, 0.12 * le},
                {add(base, de, 0.4 * le), 0.25 * le, 0.13 * le},
                {add(base, de, le), 0.07 * le, 0.05 * le}};
    t.rings = 6;
    t.cap_start = 0.15 * le, t.cap_end = 0.2 * le;
    t.bones = {kHead};
    t.blend = 0.1 * le;
    t.uv_rect = rect(0.85, 0.54, 1, 1, ts);
    const int left = mesh.add_tube(t, n);
    std::vector<int> same(kNumBones);
    for (int b = 0; b < kNumBones; ++b) same[b] = b;
    mesh.add_mirror(left, same, "ear_right");
  }
  {  // tail
    TubeSpec t;
    t.name = "tail";
    t.kind = PartKind::kTail;
    const double r = pr.tail_radius;
    t.points = {{add(T0, tail_dir(pr.tail_angle), -0.12 * pr.tail_length), r, r},
                {T0, r, r},
                {J[kTail2], 0.8 * r, 0.8 * r},
                {J[kTail3], 0.65 * r, 0.65 * r},
                {tail_tip, pr.tail_tuft * 0.7 * r, pr.tail_tuft * 0.7 * r}};
    t.rings = 10;
    t.cap_start = 0.8 * r, t.cap_end = std::max(0.5 * r, pr.tail_tuft * 0.9 * r);
    t.bones = {kRoot, kTail1, kTail2, kTail3};
    t.joints = {J[kTail1], J[kTail2], J[kTail3]};
    t.blend = 0.08 * pr.tail_length;
    t.uv_rect = rect(0.7, 0.54, 0.85, 1, ts);
    mesh.add_tube(t, n);
  }
  const double ru = pr.leg_upper_radius, rl = pr.leg_lower_radius;
  for (int leg = 0; leg < 2; ++leg) {  // left front, left back; then their mirrors
    const bool is_front = leg == 0;
    const auto& c = is_front ? front : back;
    const int first = is_front ? kFrontLeftUpper : kBackLeftUpper;
    const double hh = is_front ? hf : h;
    auto mid = [](const Vec3& a, const Vec3& b) { return Vec3{a[0], 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])}; };
    TubeSpec t;
    t.name = is_front ? "leg_front_left" : "leg_back_left";
    t.kind = is_front ? PartKind::kFrontLeg : PartKind::kBackLeg;
    const Vec3 top = add(c[0], Vec3{0, 1, 0}, 0.55 * at);
    const double knee = is_front ? 0.6 : 0.65, shank = is_front ? 1.25 : 1.5;
    t.points = {{top, 1.05 * ru, 0.9 * ru},
                {c[0], ru, 0.85 * ru},
                {mid(c[0], c[1]), 0.85 * ru, 0.75 * ru},
                {c[1], knee * ru, 0.55 * ru},
                {mid(c[1], c[2]), std::max(shank * rl, 0.45 * ru), std::max(shank * rl, 0.4 * ru)},
                {c[2], 1.3 * rl, 1.2 * rl},
                {mid(c[2], c[3]), rl, 0.95 * rl},
                {c[3], 1.2 * rl, 1.1 * rl},
                {mid(c[3], c[4]), 1.35 * rl, 1.25 * rl},
                {c[4], 1.4 * rl, 1.3 * rl}};
    t.rings = 24;
    t.cap_start = ru, t.cap_end = 0.35 * rl;
    t.bones = {is_front ? int(kChest) : int(kRoot), first, first + 1, first + 2, first + 3};
    t.joints = {c[0], c[1], c[2], c[3]};
    t.blend = 0.09 * hh;
    t.joint_blend = {0.5 * at, t.blend, t.blend, t.blend};  // the hip or shoulder swings widest
    t.uv_rect = is_front ? rect(0, 0.54, 0.35, 1, ts) : rect(0.35, 0.54, 0.7, 1, ts);
    const int left = mesh.add_tube(t, n);
    std::vector<int> to_right(kNumBones);
    for (int b = 0; b < kNumBones; ++b) to_right[b] = (b >= first && b < first + 4) ? b + 4 : b;
    mesh.add_mirror(left, to_right, is_front ? "leg_front_right" : "leg_back_right");
  }

  // Keypoints: eyes are mesh vertices on the head's side, so that they lie on the surface.
  const auto& hp = mesh.parts[size_t(head_part)];
  const double eye_arc = 0.35 * ah + 0.32 * Lh;
  int eye_ring = 0;
  for (int r = 0; r < int(hp.ring_arc.size()); ++r)
    if (std::fabs(hp.ring_arc[r] - eye_arc) < std::fabs(hp.ring_arc[eye_ring] - eye_arc)) eye_ring = r;
  const int eye_seg = std::max(1, int(std::lround(n * 3.0 / 16)));
  const int left_eye_v = hp.ring_vertex(eye_ring, n - eye_seg);  // sin < 0 there: x > 0, the left side
  const int nose_v = hp.end_pole();
  struct Key {
    Vec3 p;
    int bone;
  };
  auto key_at = [&](const char* name) -> int {
    for (int k = 0; k < kNumKeypoints; ++k)
      if (std::string(kKeypointNames[k]) == name) return k;
    pony::throw_error("make_procedural_animal: no keypoint named ", name);
  };
  auto set_key = [&](const char* name, const Vec3& p, const std::array<int, 4>& j, const std::array<float, 4>& w) {
    const int k = key_at(name);
    rig.keypoint_rest[k] = {float(p[0]), float(p[1]), float(p[2])};
    rig.keypoint_joints[k] = j;
    rig.keypoint_weights[k] = w;
  };
  auto rigid = [](int bone) { return std::array<int, 4>{bone, -1, -1, -1}; };
  const std::array<float, 4> one{1, 0, 0, 0};
  const Vec3 eye = mesh.vertex(left_eye_v);
  set_key("left_eye", eye, mesh.joints[size_t(left_eye_v)], mesh.weights[size_t(left_eye_v)]);
  set_key("right_eye", mirror(eye), mesh.joints[size_t(left_eye_v)], mesh.weights[size_t(left_eye_v)]);
  set_key("nose", mesh.vertex(nose_v), mesh.joints[size_t(nose_v)], mesh.weights[size_t(nose_v)]);
  set_key("neck", J[kNeck1], rigid(kNeck1), one);
  set_key("root_of_tail", J[kTail1], rigid(kTail1), one);
  const char* front_keys[3] = {"shoulder", "elbow", "front_paw"};
  const char* back_keys[3] = {"hip", "knee", "back_paw"};
  const int seg_of_key[3] = {0, 1, 3};  // the paw sits on the hoof bone, at the bottom of the foot
  const int point_of_key[3] = {0, 1, 4};
  for (int side = 0; side < 2; ++side) {
    const std::string prefix = side == 0 ? "left_" : "right_";
    for (int k = 0; k < 3; ++k) {
      const Vec3 pf = front[size_t(point_of_key[k])], pb = back[size_t(point_of_key[k])];
      set_key((prefix + front_keys[k]).c_str(), side == 0 ? pf : mirror(pf),
              rigid(kFrontLeftUpper + 4 * side + seg_of_key[k]), one);
      set_key((prefix + back_keys[k]).c_str(), side == 0 ? pb : mirror(pb),
              rigid(kBackLeftUpper + 4 * side + seg_of_key[k]), one);
    }
  }

  // Coat.
  procedural::CoatGeometry g;
  g.body_length = L;
  g.leg_height = h;
  g.points_height = h * lerp(0.22, 0.42, rng.uniform());
  g.hoof_height = 0.08 * h;
  g.belly_y = torso_y(0) - 0.45 * at;
  g.belly_band = 0.25 * at;
  g.left_eye = eye;
  g.nose = mesh.vertex(nose_v);
  g.eye_radius = 0.16 * ah;
  g.muzzle_radius = 0.55 * ah;
  rig.texture = procedural::paint_coat(mesh, coat, g, ts);

  rig.positions.assign(mesh.positions.begin(), mesh.positions.end());
  rig.uvs.assign(mesh.uvs.begin(), mesh.uvs.end());
  rig.faces = mesh.faces;
  rig.joints = mesh.joints;
  rig.weights = mesh.weights;
  rig.fit_canonical_frame();
  rig.validate();
  return rig;
}

}  // namespace pony::data

// zeroad_keypoints.cpp: the keypoint placement rules of zeroad_keypoints.h.
#include "core/zeroad/zeroad_keypoints.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

#include "autodiff/error.h"

namespace pony::data {
namespace {

using Vec3 = std::array<float, 3>;

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// +1 left marker, -1 right marker, 0 none (l_x, x_l, x_l_y, x.l, left).
bool has_side_letter(const std::string& n, char c) {
  const size_t size = n.size();
  if (size >= 2 && n[0] == c && n[1] == '_') return true;
  if (size >= 2 && n[size - 1] == c && (n[size - 2] == '_' || n[size - 2] == '.')) return true;
  for (size_t i = 1; i + 1 < size; ++i)
    if (n[i] == c && n[i - 1] == '_' && n[i + 1] == '_') return true;
  return false;
}

int side_marker(const std::string& name) {
  const std::string n = lower(name);
  if (n.find("left") != std::string::npos || has_side_letter(n, 'l')) return 1;
  if (n.find("right") != std::string::npos || has_side_letter(n, 'r')) return -1;
  return 0;
}

struct Context {
  const AnimalRig& rig;
  std::vector<Vec3> joint;                  // rotated rest position of each bone's head
  std::vector<Vec3> vertex;                 // rotated rest vertices
  std::vector<int> dominant;                // per vertex, bone with the largest weight
  std::vector<std::vector<int>> children;
  std::vector<bool> phantom;                // exporter placeholders: at the origin, no vertices
  float y_lo = 0, y_hi = 0;

  explicit Context(const AnimalRig& r) : rig(r) {
    const auto& R = rig.canonical_rotation;
    auto rot = [&](const Vec3& p) {
      return Vec3{R[0] * p[0] + R[1] * p[1] + R[2] * p[2], R[3] * p[0] + R[4] * p[1] + R[5] * p[2],
                  R[6] * p[0] + R[7] * p[1] + R[8] * p[2]};
    };
    const int B = rig.num_bones();
    children.resize(B);
    std::vector<int> influence(B, 0);
    for (int b = 0; b < B; ++b) {
      joint.push_back(rot(rig.bone_rest[b].t));
      if (rig.bone_parent[b] >= 0) children[rig.bone_parent[b]].push_back(b);
    }
    y_lo = std::numeric_limits<float>::max();
    y_hi = -y_lo;
    for (int64_t v = 0; v < rig.num_vertices(); ++v) {
      vertex.push_back(rot({rig.positions[3 * v], rig.positions[3 * v + 1], rig.positions[3 * v + 2]}));
      y_lo = std::min(y_lo, vertex.back()[1]);
      y_hi = std::max(y_hi, vertex.back()[1]);
      int best = -1;
      float best_w = 0;
      for (int k = 0; k < 4; ++k)
        if (rig.joints[v][k] >= 0 && rig.weights[v][k] > best_w) best = rig.joints[v][k], best_w = rig.weights[v][k];
      dominant.push_back(best);
      for (int k = 0; k < 4; ++k)
        if (rig.joints[v][k] >= 0 && rig.weights[v][k] > 0) ++influence[rig.joints[v][k]];
    }
    for (int b = 0; b < B; ++b) {
      const Vec3& t = rig.bone_rest[b].t;
      phantom.push_back(influence[b] == 0 && t[0] == 0 && t[1] == 0 && t[2] == 0);
    }
  }

  std::vector<int> vertices_of(int bone) const {
    std::vector<int> out;
    for (size_t v = 0; v < dominant.size(); ++v)
      if (dominant[v] == bone) out.push_back(int(v));
    return out;
  }

  int depth(int b) const {
    int d = 0;
    while (rig.bone_parent[b] >= 0) b = rig.bone_parent[b], ++d;
    return d;
  }

  // Lowest joint y in b's subtree, ignoring placeholders.
  float lowest(int b) const {
    float y = phantom[b] ? std::numeric_limits<float>::max() : joint[b][1];
    for (int c : children[b]) y = std::min(y, lowest(c));
    return y;
  }

  // b, then repeatedly the child whose subtree reaches lowest, down to a leaf.
  std::vector<int> chain_down(int b) const {
    std::vector<int> chain{b};
    for (;;) {
      int next = -1;
      float best = std::numeric_limits<float>::max();
      for (int c : children[chain.back()])
        if (!phantom[c] && lowest(c) < best) best = lowest(c), next = c;
      if (next < 0) return chain;
      chain.push_back(next);
    }
  }
};

Vec3 centroid(const Context& ctx, const std::vector<int>& vertices) {
  Vec3 c{0, 0, 0};
  for (int v : vertices)
    for (int k = 0; k < 3; ++k) c[k] += ctx.vertex[v][k];
  for (float& x : c) x /= float(vertices.size());
  return c;
}

struct Leg {
  std::vector<int> chain;
  float x = 0, z = 0;  // of the first joint off the midline
};

}  // namespace

void place_zeroad_keypoints(AnimalRig& rig) {
  const Context ctx(rig);
  const int B = rig.num_bones();
  const std::string& who = rig.name;

  int head = -1;
  for (int b = 0; b < B; ++b)
    if (lower(rig.bone_names[b]) == "head") head = b;
  for (int b = 0; b < B && head < 0; ++b)
    if (lower(rig.bone_names[b]).find("head") != std::string::npos && side_marker(rig.bone_names[b]) == 0) head = b;
  PONY_CHECK(head >= 0, "0 A.D. animal '", who, "': no bone named 'head' for the eye and nose keypoints");
  int neck = -1;
  for (int b = rig.bone_parent[head]; b >= 0; b = rig.bone_parent[b])
    if (lower(rig.bone_names[b]).find("neck") != std::string::npos) neck = b;
  PONY_CHECK(neck >= 0, "0 A.D. animal '", who, "': no 'neck' bone above the head");
  int tail = -1;
  for (int b = 0; b < B; ++b)
    if (lower(rig.bone_names[b]).find("tail") != std::string::npos && !ctx.phantom[b] &&
        (tail < 0 || ctx.depth(b) < ctx.depth(tail)))
      tail = b;
  PONY_CHECK(tail >= 0, "0 A.D. animal '", who, "': no 'tail' bone for root_of_tail");

  // Head landmarks.
  const std::vector<int> head_vertices = ctx.vertices_of(head);
  PONY_CHECK(head_vertices.size() >= 8, "0 A.D. animal '", who, "': the head bone drives only ", head_vertices.size(),
             " vertices (need 8 for the eyes and nose)");
  float z_tip = -std::numeric_limits<float>::max();
  for (int v : head_vertices) z_tip = std::max(z_tip, ctx.vertex[v][2]);
  const float z_head = ctx.joint[head][2];
  const float length = z_tip - z_head;
  PONY_CHECK(length > 0, "0 A.D. animal '", who, "': the head's vertices do not extend forward of the head joint");
  std::vector<int> tip, band;
  for (int v : head_vertices) {
    const float z = ctx.vertex[v][2];
    if (z >= z_tip - 0.08f * length) tip.push_back(v);
    if (z >= z_head + 0.15f * length && z <= z_head + 0.55f * length) band.push_back(v);
  }
  PONY_CHECK(!band.empty(), "0 A.D. animal '", who, "': no head vertices where the eyes should be");
  float band_lo = std::numeric_limits<float>::max(), band_hi = -band_lo;
  for (int v : band) band_lo = std::min(band_lo, ctx.vertex[v][1]), band_hi = std::max(band_hi, ctx.vertex[v][1]);
  int eye_left = -1, eye_right = -1;
  for (int v : band) {
    if (ctx.vertex[v][1] < 0.5f * (band_lo + band_hi)) continue;
    if (eye_left < 0 || ctx.vertex[v][0] > ctx.vertex[eye_left][0]) eye_left = v;
    if (eye_right < 0 || ctx.vertex[v][0] < ctx.vertex[eye_right][0]) eye_right = v;
  }
  PONY_CHECK(ctx.vertex[eye_left][0] > 0 && ctx.vertex[eye_right][0] < 0, "0 A.D. animal '", who,
             "': the eye candidates are not on both sides of the head");

  // Legs.
  const float ground = ctx.y_lo + 0.2f * (ctx.y_hi - ctx.y_lo);
  std::vector<Leg> legs;
  for (int b = 0; b < B; ++b) {
    const int p = rig.bone_parent[b];
    if (ctx.phantom[b] || side_marker(rig.bone_names[b]) == 0 || (p >= 0 && side_marker(rig.bone_names[p]) != 0)) continue;
    Leg leg;
    leg.chain = ctx.chain_down(b);
    if (ctx.joint[leg.chain.back()][1] > ground || leg.chain.size() < 3) continue;
    if (std::fabs(ctx.joint[leg.chain[0]][0]) < 0.25f * std::fabs(ctx.joint[leg.chain[1]][0])) leg.chain.erase(leg.chain.begin());
    if (leg.chain.size() < 3) continue;
    leg.x = ctx.joint[leg.chain[0]][0];
    leg.z = ctx.joint[leg.chain[0]][2];
    legs.push_back(leg);
  }
  PONY_CHECK(legs.size() == 4, "0 A.D. animal '", who, "': found ", legs.size(),
             " leg chains (sided bones reaching the ground), expected 4");
  std::sort(legs.begin(), legs.end(), [](const Leg& a, const Leg& b) { return a.z > b.z; });  // front first
  for (int pair = 0; pair < 2; ++pair) {
    if (legs[2 * pair].x < legs[2 * pair + 1].x) std::swap(legs[2 * pair], legs[2 * pair + 1]);  // left (+x) first
    PONY_CHECK(legs[2 * pair].x > 0 && legs[2 * pair + 1].x < 0, "0 A.D. animal '", who, "': the ",
               pair == 0 ? "front" : "back", " legs are not on both sides of the body");
  }

  auto set_joint = [&](int k, int bone) {
    rig.keypoint_rest[k] = rig.bone_rest[bone].t;
    rig.keypoint_joints[k] = {bone, -1, -1, -1};
    rig.keypoint_weights[k] = {1, 0, 0, 0};
  };
  // Landmarks are found in the rotated frame; keypoints are stored in model space (R^T p).
  auto set_point = [&](int k, const Vec3& rotated, int bone) {
    const auto& R = rig.canonical_rotation;
    for (int a = 0; a < 3; ++a) rig.keypoint_rest[k][a] = R[0 * 3 + a] * rotated[0] + R[1 * 3 + a] * rotated[1] + R[2 * 3 + a] * rotated[2];
    rig.keypoint_joints[k] = {bone, -1, -1, -1};
    rig.keypoint_weights[k] = {1, 0, 0, 0};
  };
  set_point(0, ctx.vertex[eye_left], head);
  set_point(1, ctx.vertex[eye_right], head);
  set_point(2, centroid(ctx, tip), head);
  set_joint(3, neck);
  set_joint(4, tail);
  // legs: 0 front left, 1 front right, 2 back left, 3 back right; keypoints 5.. in DATA.md order.
  const int first[4] = {5, 8, 11, 14};
  for (int l = 0; l < 4; ++l) {
    const std::vector<int>& chain = legs[l].chain;
    set_joint(first[l], chain[0]);
    set_joint(first[l] + 1, chain[1]);
    const int leaf = chain.back();
    const std::vector<int> hoof = ctx.vertices_of(leaf);
    if (hoof.empty())
      set_joint(first[l] + 2, leaf);
    else
      set_point(first[l] + 2, centroid(ctx, hoof), leaf);
  }
}

}  // namespace pony::data

// skeleton.h: the quadruped bone heuristic of REFERENCE.md section 6.1 (`estimate_bones`), run
// without gradient on an instance mesh.
//
// 20 bones. Body: A = the max-z vertex and B' = the min-z vertex among vertices with
// y > mean_y - 0.5 (x set to 0), C = the mean vertex with x = 0 and y + 0.5; joints J0..J4 run
// A -> C and J4..J8 run C -> B' (blends 0, 1/4, ...); bones b0 = J1->J0, b1 = J2->J1, b2 = J3->J2,
// b3 = J4->J3, b4 = J7->J8, b5 = J6->J7, b6 = J5->J6, b7 = J4->J5. Roots b3 and b7; chains
// b3 -> b2 -> b1 -> b0 and b7 -> b6 -> b5 -> b4. Legs: quadrants Q0 (x > m, z > 0), Q1 (x > m,
// z < 0), Q2 (x < -m, z < 0), Q3 (x < -m, z > 0) with m = 0.2 (q95(x) - q05(x)); the foot is the
// lowest-y vertex of the quadrant; 4 joints evenly from the foot (blend 0) to the end joint of the
// attachment body bone (blend 1); leg bones L0 = j1->j0 (foot bone), L1 = j2->j1, L2 = j3->j2
// (top), global indices Q0: 8, 9, 10; Q1: 11, 12, 13; Q2: 14, 15, 16; Q3: 17, 18, 19.
// Attachment: Ponymation's fixed [2, 7, 7, 2] (Q0, Q3 at J2; Q1, Q2 at J5), or MagicPony's
// automatic rule (the body bone whose end joint is nearest the foot in z; Q2 copies Q1, Q3
// copies Q0). With attach_legs the top leg bone's parent is the attachment bone (so the leg
// follows it and all its ancestors); without, legs are independent chains (before iteration 60k).
// Ties in arg-max/min take the lowest vertex index. An empty quadrant falls back to the lowest
// vertex on the quadrant's x side, then to the lowest vertex of the mesh (the reference would fail).
// Shapes: vertices [V,3] or [B,V,3] (x lateral, y up, z along the body); bones [20,2,3] as
// (start, end) joint pairs.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "autodiff/tensor.h"

PONY_NS_BEGIN

constexpr int kNumBones = 20;
constexpr int kNumBodyBones = 8;

struct SkeletonOptions {
  std::array<int, 4> legs_to_body = {2, 7, 7, 2};  // body bone per quadrant (its end joint)
  bool auto_leg_attachment = false;                // MagicPony's rule; legs_to_body is then ignored
  bool attach_legs = true;                         // legs descend from their body bone
};

struct Skeleton {
  Tensor bones{Shape{kNumBones, 2, 3}};  // (start, end) per bone
  std::array<int, kNumBones> parent{};   // -1 for roots
  std::array<int, 4> leg_attachment{};   // body bone of each quadrant's leg
  std::array<int64_t, 4> foot_vertex{};  // the vertex each foot joint was placed at
  const real* start(int b) const { return bones.data() + 6 * b; }
  const real* end(int b) const { return bones.data() + 6 * b + 3; }
};

// Bone indices of a quadrant's leg, foot bone first: 8 + 3q, 9 + 3q, 10 + 3q.
inline int leg_bone(int quadrant, int k) { return 8 + 3 * quadrant + k; }

// 0.2 * (q95(x) - q05(x)) over all given vertices (torch.quantile's linear interpolation).
real leg_x_margin(const real* vertices, int64_t count);

// One mesh [V,3] (row-major); x_margin as from leg_x_margin (over the batch, in the reference).
Skeleton estimate_skeleton(const real* vertices, int64_t num_vertices, real x_margin,
                           const SkeletonOptions& options = {});
// Every mesh of a batch [B,V,3] (or one [V,3]), the margin taken over the whole batch.
std::vector<Skeleton> estimate_skeletons(const Tensor& vertices, const SkeletonOptions& options = {});

// Bones from root to `bone` along the parent links (root first).
std::vector<int> bone_chain(const Skeleton& s, int bone);

PONY_NS_END

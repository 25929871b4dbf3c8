// procedural_mesh.h: the mesh builder of the procedural quadrupeds. Every body part is one closed
// tube with an elliptical cross-section swept along a centreline that lies in a plane x = const
// (the sagittal plane or a leg's plane), with rounded ends closed by a pole vertex, skin weights
// blended along a chain of bones, and a rectangle of the coat texture. Left/right parts are exact
// mirror copies (x -> -x), so the rig is left/right symmetric to the bit.
//
// Conventions: model space (y up, z toward the head, the animal's left at +x). Ring vertex i of a
// tube sits at c + a cos(t_i) N + b sin(t_i) B with t_i = 2 pi i / n, N = (0, T.z, -T.y) (the
// "dorsal" side of the tube for a forward-pointing T) and B = (-1, 0, 0); (N, B, T) is
// right-handed, which makes the winding outward. u = |i - n/2| / (n/2) (mirrored around the
// tube, so there is no seam), v runs along the tube; both are mapped into the part's rectangle.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace pony::data::procedural {

using Vec3 = std::array<double, 3>;

// A deterministic generator (splitmix64): same seed, same numbers on every platform.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t next_u64() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next_u64() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int index(int n) { return int(uniform() * n) % n; }

 private:
  uint64_t state_;
};

// A centreline control point: centre and the vertical (a, along N) and lateral (b) half-axes.
struct TubePoint {
  Vec3 c;
  double a = 0, b = 0;
};

enum class PartKind { kTorso, kNeck, kHead, kTail, kEar, kFrontLeg, kBackLeg };

struct TubeSpec {
  std::string name;
  PartKind kind = PartKind::kTorso;
  std::vector<TubePoint> points;   // >= 2, all with the same x; a Catmull-Rom spline runs through them
  int rings = 12;                  // rings between the two poles
  double cap_start = 0.1, cap_end = 0.1;  // arc lengths of the rounded ends
  std::vector<int> bones;          // bones along the tube; bones[0] holds the start
  std::vector<Vec3> joints;        // joint k (between bones[k] and bones[k+1]), projected on the centreline
  double blend = 0.1;              // half-width (arc length) of the weight blend around a joint
  std::vector<double> joint_blend; // per-joint half-widths overriding `blend` (empty: none)
  std::array<double, 4> uv_rect{0, 0, 1, 1};  // u0, v0, u1, v1 of the part's texture rectangle
};

struct Part {
  std::string name;
  PartKind kind = PartKind::kTorso;
  int v0 = 0, v1 = 0;  // vertex range [v0, v1)
  int f0 = 0, f1 = 0;  // face range
  int segments = 0;
  std::vector<double> ring_arc;  // arc position of each ring
  double length = 0;             // centreline arc length
  bool paints = true;            // whether its faces paint the texture (mirror copies do not)
  int ring_vertex(int ring, int seg) const { return v0 + 1 + ring * segments + seg; }
  int start_pole() const { return v0; }
  int end_pole() const { return v1 - 1; }
};

struct MeshBuilder {
  std::vector<double> positions;  // [V,3]
  std::vector<double> uvs;        // [V,2]
  std::vector<int32_t> faces;     // [F,3]
  std::vector<std::array<int, 4>> joints;
  std::vector<std::array<float, 4>> weights;
  std::vector<int> vertex_part;   // index into parts
  std::vector<Part> parts;

  int num_vertices() const { return int(positions.size() / 3); }
  Vec3 vertex(int i) const { return {positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]}; }

  // Appends a tube with `segments` vertices per ring (even, >= 6); returns the part index.
  int add_tube(const TubeSpec& spec, int segments);
  // Appends the mirror image (x -> -x, winding reversed) of part `src`, bones renamed by
  // bone_map[old] = new; returns the part index. The copy shares the source's uvs.
  int add_mirror(int src, const std::vector<int>& bone_map, const std::string& name);
};

}  // namespace pony::data::procedural

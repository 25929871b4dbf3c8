// test_util.h: cameras and scenes shared by the render tests.
#pragma once
#include <cmath>
#include <vector>

#include "autodiff/tensor.h"
#include "render/camera.h"
#include "render/test_meshes.h"

namespace pony::test {

struct Pose {
  double yaw, pitch, dist, tx = 0, ty = 0;
};

// w2c = [Rx(pitch) Ry(yaw) | (tx, ty, -dist)].
inline Tensor w2c_of(const Pose& p) {
  const double cy = std::cos(p.yaw), sy = std::sin(p.yaw), cp = std::cos(p.pitch), sp = std::sin(p.pitch);
  const double R[9] = {cy, 0, sy, sp * sy, cp, -sp * cy, -cp * sy, sp, cp * cy};
  Tensor m(Shape{4, 4});
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[i * 4 + j] = real(R[i * 3 + j]);
  m[3] = real(p.tx);
  m[7] = real(p.ty);
  m[11] = real(-p.dist);
  m[15] = 1;
  return m;
}

inline Tensor mvps_of(const std::vector<Pose>& poses, const Perspective& persp = {}) {
  const Tensor P = perspective_matrix(persp);
  Tensor out(Shape{int64_t(poses.size()), 4, 4});
  for (size_t v = 0; v < poses.size(); ++v) {
    const Tensor w = w2c_of(poses[v]);
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        double s = 0;
        for (int k = 0; k < 4; ++k) s += double(P[i * 4 + k]) * double(w[k * 4 + j]);
        out[int64_t(v) * 16 + i * 4 + j] = real(s);
      }
  }
  return out;
}

inline std::vector<Pose> ring_poses(int n, double dist = 4.0) {
  std::vector<Pose> p;
  for (int i = 0; i < n; ++i) p.push_back({2 * M_PI * i / n + 0.1, 0.35 * std::sin(i), dist, 0.05 * i, -0.03 * i});
  return p;
}

}  // namespace pony::test

// keypoint_visibility.cpp: the ray casts of keypoint_visibility.h.
#include "core/synth/keypoint_visibility.h"

#include <cmath>

namespace pony::data {

std::array<int, kNumKeypoints> keypoint_visibility(const MeshRaycaster& mesh, const PinholeCamera& cam,
                                                   const std::array<std::array<double, 3>, kNumKeypoints>& kps,
                                                   double tolerance) {
  std::array<int, kNumKeypoints> vis{};
  const Eigen::Vector3d eye = cam.centre();
  for (int k = 0; k < kNumKeypoints; ++k) {
    const Eigen::Vector3d p(kps[size_t(k)][0], kps[size_t(k)][1], kps[size_t(k)][2]);
    double depth = 0;
    const Eigen::Vector2d uv = cam.project(p, &depth);
    if (!(depth > 0) || uv.x() < 0 || uv.y() < 0 || uv.x() > cam.width || uv.y() > cam.height) continue;
    const Eigen::Vector3d d = p - eye;
    const double dist = d.norm();
    if (!(dist > 0)) continue;
    const Eigen::Vector3d u = d / dist;
    const float t_far = float(dist - tolerance);
    vis[size_t(k)] = mesh.occluded({float(eye.x()), float(eye.y()), float(eye.z())},
                                   {float(u.x()), float(u.y()), float(u.z())}, 0.0f, t_far)
                         ? 0
                         : 1;
  }
  return vis;
}

}  // namespace pony::data

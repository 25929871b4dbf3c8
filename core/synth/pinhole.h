// pinhole.h: the pinhole cameras of the synthetic renderer, in DATA.md's conventions: w2c maps
// world to camera with OpenGL axes (x right, y up, looking down -z); pixel (0, 0) is the top-left
// corner, centres at +0.5; fov_y is vertical; focal length in pixels F = (H / 2) / tan(fov_y / 2),
// so u = W / 2 + F x / -z and v = H / 2 - F y / -z (for a square crop, project_to_crop's formula).
#pragma once
#include <Eigen/Core>

namespace pony::data {

struct PinholeCamera {
  Eigen::Matrix4d w2c = Eigen::Matrix4d::Identity();
  double fov_y_deg = 25;
  int width = 256, height = 256;

  double focal_px() const;
  Eigen::Vector3d centre() const;  // camera position in the world
  Eigen::Vector3d to_camera(const Eigen::Vector3d& world) const;
  // Pixel of a world point; *depth (if given) is -z in camera space (positive in front).
  Eigen::Vector2d project(const Eigen::Vector3d& world, double* depth = nullptr) const;
};

// World-to-camera of a camera at `eye` looking at `target` with `up` roughly up (OpenGL axes).
Eigen::Matrix4d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up);

// The crop camera: `full` rotated about its centre to look through full-frame pixel (cx, cy), with
// a fov equal to the mean angle the crop subtends between its opposite edge midpoints, rendering
// size x size pixels. It sees approximately the full frame's square crop [cx - side/2, cx +
// side/2] x [cy - side/2, cy + side/2]: exactly at the crop centre; elsewhere the re-pointed
// image plane is tilted against the full one (a perspective warp growing with the crop's distance
// from the principal point; test_core_synth measures it).
PinholeCamera crop_camera(const PinholeCamera& full, double cx, double cy, double side, int size);

}  // namespace pony::data

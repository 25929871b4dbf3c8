// pinhole.cpp: the cameras of pinhole.h.
#include "core/synth/pinhole.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "autodiff/error.h"

namespace pony::data {

double PinholeCamera::focal_px() const { return 0.5 * height / std::tan(fov_y_deg * M_PI / 360.0); }

Eigen::Vector3d PinholeCamera::centre() const {
  const Eigen::Matrix3d R = w2c.topLeftCorner<3, 3>();
  return -R.transpose() * w2c.topRightCorner<3, 1>();
}

Eigen::Vector3d PinholeCamera::to_camera(const Eigen::Vector3d& p) const {
  return w2c.topLeftCorner<3, 3>() * p + w2c.topRightCorner<3, 1>();
}

Eigen::Vector2d PinholeCamera::project(const Eigen::Vector3d& world, double* depth) const {
  const Eigen::Vector3d c = to_camera(world);
  const double d = -c.z();
  if (depth) *depth = d;
  const double F = focal_px();
  return {0.5 * width + F * c.x() / d, 0.5 * height - F * c.y() / d};
}

Eigen::Matrix4d look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d back = (eye - target).normalized();
  Eigen::Vector3d right = up.cross(back);
  PONY_CHECK(right.norm() > 1e-9 && (eye - target).norm() > 1e-12, "look_at: view direction parallel to up or eye == target");
  right.normalize();
  const Eigen::Vector3d cam_up = back.cross(right);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.block<1, 3>(0, 0) = right.transpose();
  m.block<1, 3>(1, 0) = cam_up.transpose();
  m.block<1, 3>(2, 0) = back.transpose();
  m.block<3, 1>(0, 3) = -m.topLeftCorner<3, 3>() * eye;
  return m;
}

PinholeCamera crop_camera(const PinholeCamera& full, double cx, double cy, double side, int size) {
  PONY_CHECK(side > 0 && size > 0, "crop_camera: need side > 0 and size > 0, got ", side, ", ", size);
  const double F = full.focal_px();
  // The ray through the crop centre, in the full camera's frame.
  const Eigen::Vector3d dir((cx - 0.5 * full.width) / F, -(cy - 0.5 * full.height) / F, -1.0);
  const Eigen::Matrix4d rel = look_at(Eigen::Vector3d::Zero(), dir, Eigen::Vector3d::UnitY());
  PinholeCamera c;
  c.w2c = rel * full.w2c;
  // Off the principal axis a crop subtends a smaller angle than at the centre: take the mean of
  // the angles between the rays through its opposite edge midpoints (vertical and horizontal).
  auto ray = [&](double u, double v) {
    return Eigen::Vector3d((u - 0.5 * full.width) / F, -(v - 0.5 * full.height) / F, -1.0).normalized();
  };
  const double h = 0.5 * side;
  const double a_v = std::acos(std::clamp(ray(cx, cy - h).dot(ray(cx, cy + h)), -1.0, 1.0));
  const double a_h = std::acos(std::clamp(ray(cx - h, cy).dot(ray(cx + h, cy)), -1.0, 1.0));
  c.fov_y_deg = (a_v + a_h) * 0.5 * 180.0 / M_PI;
  PONY_CHECK(c.fov_y_deg > 0 && c.fov_y_deg < 170, "crop_camera: crop of ", side, " px gives fov ", c.fov_y_deg, " deg");
  c.width = c.height = size;
  return c;
}

}  // namespace pony::data

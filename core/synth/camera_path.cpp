// camera_path.cpp: the camera paths of camera_path.h.
#include "core/synth/camera_path.h"

#include <algorithm>
#include <cmath>

#include "autodiff/error.h"

namespace pony::data {

namespace {

constexpr double kDeg = M_PI / 180.0;

Eigen::Vector3d offset(double azimuth_rad, double elevation_rad, double dist) {
  return dist * Eigen::Vector3d(std::cos(elevation_rad) * std::sin(azimuth_rad), std::sin(elevation_rad),
                                std::cos(elevation_rad) * std::cos(azimuth_rad));
}

}  // namespace

PinholeCamera full_frame_camera(const Scene& s, const BodyFrame& body, const CameraPathOptions& o, int frame) {
  PONY_CHECK(o.fps > 0 && o.frames > 0 && o.full_width > 0 && o.full_height > 0, "full_frame_camera: bad options");
  const double t = frame / o.fps;
  const double L = body.length;
  const Eigen::Vector3d up(0, s.target_height * body.height, 0);
  const double el = s.elevation_deg * kDeg;
  PinholeCamera c;
  c.fov_y_deg = s.fov_deg;
  c.width = o.full_width;
  c.height = o.full_height;
  Eigen::Vector3d eye, target;
  switch (s.camera) {
    case CameraMode::kOrbit: {
      target = root_position(s, body, t) + up;
      const double az = root_heading(s, 0) + (s.azimuth_deg + s.azimuth_rate_deg * t) * kDeg;
      eye = target + offset(az, el, s.distance * L);
      break;
    }
    case CameraMode::kFollow: {
      target = root_position(s, body, t) + up;
      const double sway = s.azimuth_rate_deg * std::sin(2 * M_PI * t / 7.0);
      const double az = root_heading(s, t) + (s.azimuth_deg + sway) * kDeg;
      eye = target + offset(az, el, s.distance * L);
      break;
    }
    case CameraMode::kStatic: {
      const double T = (o.frames - 1) / o.fps;
      const Eigen::Vector3d a = root_position(s, body, 0), b = root_position(s, body, T);
      target = 0.5 * (a + b) + up;
      // Far enough that the path's ends plus half a body stay inside the horizontal fov.
      const double half_h = std::atan(std::tan(0.5 * s.fov_deg * kDeg) * o.full_width / o.full_height);
      const double reach = 0.5 * (b - a).norm() + 0.6 * L;
      const double dist = std::max(s.distance * L, 1.15 * reach / std::tan(half_h));
      const double az = root_heading(s, 0.5 * T) + s.azimuth_deg * kDeg;
      eye = target + offset(az, el, dist);
      break;
    }
  }
  c.w2c = look_at(eye, target, Eigen::Vector3d::UnitY());
  return c;
}

}  // namespace pony::data

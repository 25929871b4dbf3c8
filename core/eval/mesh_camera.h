// mesh_camera.h: a predicted mesh seen by its own pinhole camera (the camera at the origin of
// camera coordinates, OpenGL axes), with Embree 3 ray queries: vertex projection to crop pixels,
// vertex visibility from the camera centre, and a supersampled coverage mask.
//
// Pixels follow DATA.md: u = (f x / -z + 1) S / 2, v = (1 - f y / -z) S / 2, f = 1 / tan(fov_y / 2).
// Shapes: vertices [V,3] float, faces [F,3] int32; projections [V,2] double (u, v).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

struct RTCSceneTy;

namespace pony::eval {

// Pixel of a camera point; throws pony::Error naming `what` when the point is not in front (z >= 0).
std::array<double, 2> project_camera_point(const double p[3], double fov_y_deg, int size, const char* what);

class MeshCamera {
 public:
  // The mesh is copied. Throws pony::Error for an empty mesh or an index out of range.
  MeshCamera(const std::vector<float>& vertices_cam, const std::vector<int32_t>& faces, double fov_y_deg, int size);
  ~MeshCamera();
  MeshCamera(const MeshCamera&) = delete;
  MeshCamera& operator=(const MeshCamera&) = delete;

  int64_t num_vertices() const { return int64_t(vertices_.size() / 3); }
  // (u, v) of every vertex [V,2]; vertices behind the camera get NaN.
  const std::vector<double>& projections() const { return uv_; }

  // A vertex is visible when it is in front of the camera, projects inside the image, and no
  // surface lies on the segment from the camera centre to it, except its last
  // kVisibilityEpsilon fraction (the vertex's own faces meet the ray there). [V] of 0/1.
  static constexpr float kVisibilityEpsilon = 1e-3f;
  std::vector<uint8_t> visible_vertices() const;

  // Coverage of each pixel by spp x spp rays through the sub-pixel centres (i + (a + 0.5) / spp),
  // stored as round(255 * covered / spp^2), like the synthetic renderer's masks. CV_8UC1 S x S.
  cv::Mat coverage_mask(int spp) const;

 private:
  bool occluded(const float dir[3], float t_far) const;
  bool hit(const float dir[3]) const;

  std::vector<float> vertices_;
  std::vector<double> uv_;
  double fov_y_deg_;
  int size_;
  RTCSceneTy* scene_ = nullptr;
};

}  // namespace pony::eval

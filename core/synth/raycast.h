// raycast.h: ray queries against one triangle mesh through Embree 3 (keypoint visibility, and the
// tests' independent check of the rasterizer). Positions [V,3] float, faces [F,3] int32; the
// mesh is copied, so the caller's buffers may go away. Barycentrics follow Embree: a hit point is
// (1 - u - v) p0 + u p1 + v p2 of face `face`.
#pragma once
#include <array>
#include <cstdint>

struct RTCSceneTy;

namespace pony::data {

class MeshRaycaster {
 public:
  MeshRaycaster(const float* positions, int64_t num_vertices, const int32_t* faces, int64_t num_faces);
  ~MeshRaycaster();
  MeshRaycaster(const MeshRaycaster&) = delete;
  MeshRaycaster& operator=(const MeshRaycaster&) = delete;

  struct Hit {
    bool hit = false;
    float t = 0;
    int32_t face = -1;
    float u = 0, v = 0;
  };
  // Nearest hit along origin + t dir for t in [t_near, t_far]; dir need not be unit (t scales).
  Hit intersect(const std::array<float, 3>& origin, const std::array<float, 3>& dir, float t_near, float t_far) const;
  // Whether anything lies on the segment t in [t_near, t_far].
  bool occluded(const std::array<float, 3>& origin, const std::array<float, 3>& dir, float t_near, float t_far) const;

 private:
  RTCSceneTy* scene_ = nullptr;
};

}  // namespace pony::data

// mesh_camera.cpp: the Embree scene of mesh_camera.h. One Embree device serves the process; scenes
// use robust intersection so rays through shared edges do not slip between triangles.
#include "core/eval/mesh_camera.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

#include "autodiff/error.h"

namespace pony::eval {

namespace {

RTCDevice shared_device() {
  static RTCDevice device = [] {
    RTCDevice d = rtcNewDevice("threads=1,user_threads=0");
    PONY_CHECK(d != nullptr, "MeshCamera: rtcNewDevice failed (error ", int(rtcGetDeviceError(nullptr)), ")");
    return d;
  }();
  return device;
}

double focal(double fov_y_deg) { return 1.0 / std::tan(fov_y_deg * M_PI / 360.0); }

}  // namespace

std::array<double, 2> project_camera_point(const double p[3], double fov_y_deg, int size, const char* what) {
  PONY_CHECK(p[2] < 0 && std::isfinite(p[0]) && std::isfinite(p[1]), what, ": camera point (", p[0], ", ", p[1], ", ",
             p[2], ") is not in front of the camera (expected finite x, y and z < 0)");
  const double f = focal(fov_y_deg);
  return {(f * p[0] / -p[2] + 1) * size / 2, (1 - f * p[1] / -p[2]) * size / 2};
}

MeshCamera::MeshCamera(const std::vector<float>& vertices, const std::vector<int32_t>& faces, double fov_y_deg,
                       int size)
    : vertices_(vertices), fov_y_deg_(fov_y_deg), size_(size) {
  const int64_t V = int64_t(vertices.size() / 3), F = int64_t(faces.size() / 3);
  PONY_CHECK(V > 0 && F > 0 && vertices.size() % 3 == 0 && faces.size() % 3 == 0, "MeshCamera: bad mesh (",
             vertices.size(), " vertex values, ", faces.size(), " face indices; expected [V,3] and [F,3], non-empty)");
  PONY_CHECK(fov_y_deg > 0 && fov_y_deg < 180 && size > 0, "MeshCamera: fov_y_deg ", fov_y_deg, " or size ", size,
             " out of range");
  for (size_t i = 0; i < faces.size(); ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, "MeshCamera: faces[", i, "] = ", faces[i], " not in [0, ", V, ")");
  const double f = focal(fov_y_deg);
  uv_.resize(size_t(2 * V));
  for (int64_t v = 0; v < V; ++v) {
    const float* p = &vertices[size_t(3 * v)];
    if (p[2] < 0) {
      uv_[size_t(2 * v)] = (f * p[0] / -p[2] + 1) * size / 2;
      uv_[size_t(2 * v + 1)] = (1 - f * p[1] / -p[2]) * size / 2;
    } else {
      uv_[size_t(2 * v)] = uv_[size_t(2 * v + 1)] = std::numeric_limits<double>::quiet_NaN();
    }
  }
  RTCDevice device = shared_device();
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), size_t(V)));
  auto* ib = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), size_t(F)));
  PONY_CHECK(vb && ib, "MeshCamera: Embree buffer allocation failed");
  std::copy(vertices.begin(), vertices.end(), vb);
  for (size_t i = 0; i < faces.size(); ++i) ib[i] = uint32_t(faces[i]);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(scene);
  scene_ = reinterpret_cast<RTCSceneTy*>(scene);
}

MeshCamera::~MeshCamera() {
  if (scene_) rtcReleaseScene(reinterpret_cast<RTCScene>(scene_));
}

bool MeshCamera::occluded(const float dir[3], float t_far) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray{};
  ray.dir_x = dir[0];
  ray.dir_y = dir[1];
  ray.dir_z = dir[2];
  ray.tnear = 0;
  ray.tfar = t_far;
  ray.mask = 0xFFFFFFFFu;
  rtcOccluded1(reinterpret_cast<RTCScene>(scene_), &context, &ray);
  return ray.tfar < 0 && std::isinf(ray.tfar);
}

bool MeshCamera::hit(const float dir[3]) const { return occluded(dir, std::numeric_limits<float>::infinity()); }

std::vector<uint8_t> MeshCamera::visible_vertices() const {
  const int64_t V = num_vertices();
  std::vector<uint8_t> out(size_t(V), 0);
  for (int64_t v = 0; v < V; ++v) {
    const double u = uv_[size_t(2 * v)], w = uv_[size_t(2 * v + 1)];
    if (!(u >= 0 && u <= size_ && w >= 0 && w <= size_)) continue;  // also rejects NaN (behind)
    out[size_t(v)] = occluded(&vertices_[size_t(3 * v)], 1.0f - kVisibilityEpsilon) ? 0 : 1;
  }
  return out;
}

cv::Mat MeshCamera::coverage_mask(int spp) const {
  PONY_CHECK(spp >= 1 && spp <= 16, "MeshCamera::coverage_mask: spp ", spp, " not in [1, 16]");
  const int S = size_;
  cv::Mat mask(S, S, CV_8UC1, cv::Scalar(0));
  const double f = focal(fov_y_deg_);
  auto rows = [&](int r0, int r1) {
    for (int j = r0; j < r1; ++j)
      for (int i = 0; i < S; ++i) {
        int covered = 0;
        for (int b = 0; b < spp; ++b)
          for (int a = 0; a < spp; ++a) {
            const double u = i + (a + 0.5) / spp, v = j + (b + 0.5) / spp;
            const float dir[3] = {float((2 * u / S - 1) / f), float((1 - 2 * v / S) / f), -1.0f};
            covered += hit(dir) ? 1 : 0;
          }
        mask.at<uint8_t>(j, i) = uint8_t(std::lround(255.0 * covered / (spp * spp)));
      }
  };
  const int threads = std::max(1, std::min(int(std::thread::hardware_concurrency()), 4));
  std::vector<std::thread> pool;
  const int step = (S + threads - 1) / threads;
  for (int t = 0; t < threads; ++t) {
    const int r0 = t * step, r1 = std::min(S, r0 + step);
    if (r0 < r1) pool.emplace_back(rows, r0, r1);
  }
  for (auto& th : pool) th.join();
  return mask;
}

}  // namespace pony::eval

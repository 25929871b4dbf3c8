// raycast.cpp: the Embree scene of raycast.h. One Embree device serves the process; scenes are
// built with robust intersection (no cracks between triangles) and may be queried from many threads.
#include "core/synth/raycast.h"

#include <embree3/rtcore.h>

#include <cmath>
#include <limits>

#include "autodiff/error.h"

namespace pony::data {

namespace {

RTCDevice shared_device() {
  // Embree's own build threads would compete with the pool that renders frames in parallel.
  static RTCDevice device = [] {
    RTCDevice d = rtcNewDevice("threads=1,user_threads=0");
    PONY_CHECK(d != nullptr, "MeshRaycaster: rtcNewDevice failed (error ", int(rtcGetDeviceError(nullptr)), ")");
    return d;
  }();
  return device;
}

}  // namespace

MeshRaycaster::MeshRaycaster(const float* positions, int64_t V, const int32_t* faces, int64_t F) {
  PONY_CHECK(V > 0 && F > 0, "MeshRaycaster: empty mesh (", V, " vertices, ", F, " faces)");
  for (int64_t i = 0; i < F * 3; ++i)
    PONY_CHECK(faces[i] >= 0 && faces[i] < V, "MeshRaycaster: face index ", faces[i], " at ", i, " not in [0, ", V, ")");
  RTCDevice device = shared_device();
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), size_t(V)));
  auto* ib = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), size_t(F)));
  PONY_CHECK(vb && ib, "MeshRaycaster: Embree buffer allocation failed");
  for (int64_t i = 0; i < V * 3; ++i) vb[i] = positions[i];
  for (int64_t i = 0; i < F * 3; ++i) ib[i] = uint32_t(faces[i]);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(scene);
  scene_ = reinterpret_cast<RTCSceneTy*>(scene);
}

MeshRaycaster::~MeshRaycaster() {
  if (scene_) rtcReleaseScene(reinterpret_cast<RTCScene>(scene_));
}

MeshRaycaster::Hit MeshRaycaster::intersect(const std::array<float, 3>& o, const std::array<float, 3>& d, float t_near,
                                            float t_far) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh{};
  rh.ray.org_x = o[0];
  rh.ray.org_y = o[1];
  rh.ray.org_z = o[2];
  rh.ray.dir_x = d[0];
  rh.ray.dir_y = d[1];
  rh.ray.dir_z = d[2];
  rh.ray.tnear = t_near;
  rh.ray.tfar = t_far;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(reinterpret_cast<RTCScene>(scene_), &context, &rh);
  Hit h;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
  h.hit = true;
  h.t = rh.ray.tfar;
  h.face = int32_t(rh.hit.primID);
  h.u = rh.hit.u;
  h.v = rh.hit.v;
  return h;
}

bool MeshRaycaster::occluded(const std::array<float, 3>& o, const std::array<float, 3>& d, float t_near,
                             float t_far) const {
  if (!(t_far > t_near)) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray{};
  ray.org_x = o[0];
  ray.org_y = o[1];
  ray.org_z = o[2];
  ray.dir_x = d[0];
  ray.dir_y = d[1];
  ray.dir_z = d[2];
  ray.tnear = t_near;
  ray.tfar = t_far;
  ray.mask = 0xFFFFFFFFu;
  rtcOccluded1(reinterpret_cast<RTCScene>(scene_), &context, &ray);
  // Embree marks an occluded ray by setting tfar to -inf.
  return ray.tfar < 0 && std::isinf(ray.tfar);
}

}  // namespace pony::data

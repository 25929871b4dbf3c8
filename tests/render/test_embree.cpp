// test_embree.cpp: coverage, face ids and depth of rasterize against an independent Embree ray
// cast of the same mesh and camera: a 10k-face closed, self-occluding mesh at 256x256, several
// poses; at least 99.9% of pixel centres must agree (differences only where a centre lies within
// rounding of an edge).
#include <embree3/rtcore.h>
#include <gtest/gtest.h>

#include <cmath>

#include "render/camera.h"
#include "render/rasterize.h"
#include "test_util.h"

namespace pony {
namespace {

struct EmbreeScene {
  RTCDevice dev = nullptr;
  RTCScene scene = nullptr;
  explicit EmbreeScene(const TriMesh& m) {
    dev = rtcNewDevice(nullptr);
    scene = rtcNewScene(dev);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    const int64_t V = m.vertices.shape()[0], F = m.num_faces();
    float* vb = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), size_t(V)));
    for (int64_t i = 0; i < V * 3; ++i) vb[i] = float(m.vertices[i]);
    unsigned* ib = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), size_t(F)));
    for (int64_t i = 0; i < F * 3; ++i) ib[i] = unsigned(m.faces[size_t(i)]);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
  }
  ~EmbreeScene() {
    rtcReleaseScene(scene);
    rtcReleaseDevice(dev);
  }
};

TEST(Embree, RasterAgreesWithRayCast) {
  const TriMesh m = make_torus(100, 50, 1.0, 0.4, 0.25);  // 10,000 faces, closed
  ASSERT_EQ(m.num_faces(), 10000);
  EmbreeScene es(m);
  const int S = 256;
  const Perspective persp{};
  const Tensor P = perspective_matrix(persp);
  const double th = std::tan(persp.fov_y_deg * M_PI / 360.0);
  const std::vector<test::Pose> poses = {{0.3, 0.5, 4.0}, {1.7, -0.3, 3.2, 0.2, -0.1}, {-2.4, 1.2, 5.0, -0.3, 0.2}};
  Tape t;
  Var clip = project_vertices(t.constant(m.vertices), t.constant(test::mvps_of(poses)));
  Var rast = rasterize(clip, m.faces, {S, S, 1});
  int64_t agree = 0, total = 0, covered = 0;
  double worst_depth = 0;
  for (size_t v = 0; v < poses.size(); ++v) {
    const Tensor w = test::w2c_of(poses[v]);
    // Camera centre -R^T t and the ray direction R^T d for d in camera space.
    double org[3];
    for (int k = 0; k < 3; ++k) {
      org[k] = 0;
      for (int i = 0; i < 3; ++i) org[k] -= double(w[i * 4 + k]) * double(w[i * 4 + 3]);
    }
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        const double dc[3] = {pixel_center_ndc(x, S) * th * persp.aspect, -pixel_center_ndc(y, S) * th, -1.0};
        RTCRayHit rh;
        rh.ray.org_x = float(org[0]);
        rh.ray.org_y = float(org[1]);
        rh.ray.org_z = float(org[2]);
        float dir[3];
        for (int k = 0; k < 3; ++k) dir[k] = float(w[0 * 4 + k] * dc[0] + w[1 * 4 + k] * dc[1] + w[2 * 4 + k] * dc[2]);
        rh.ray.dir_x = dir[0];
        rh.ray.dir_y = dir[1];
        rh.ray.dir_z = dir[2];
        rh.ray.tnear = float(persp.near);
        rh.ray.tfar = float(persp.far);
        rh.ray.mask = ~0u;
        rh.ray.flags = 0;
        rh.ray.time = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        RTCIntersectContext ctx;
        rtcInitIntersectContext(&ctx);
        rtcIntersect1(es.scene, &ctx, &rh);
        const int embree_face = rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1 : int(rh.hit.primID);
        const real* r = rast.data() + ((int64_t(v) * S + y) * S + x) * 4;
        const int ours = rast_face(r);
        ++total;
        covered += ours >= 0;
        if (ours != embree_face) continue;
        ++agree;
        if (ours >= 0) {
          // Our depth is z/w; the camera depth along -z is w = m11 / (z/w + m10) (tfar has |d_z| = 1).
          const double wz = double(P[11]) / (double(r[2]) + double(P[10]));
          worst_depth = std::max(worst_depth, std::abs(wz - double(rh.ray.tfar)) / double(rh.ray.tfar));
        }
      }
  }
  const double frac = double(agree) / double(total);
  std::printf("embree agreement %.5f%% of %lld pixel centres (%lld covered), worst relative depth error %.2e\n",
              100 * frac, (long long)total, (long long)covered, worst_depth);
  EXPECT_GT(covered, total / 10);
  EXPECT_GE(frac, 0.999);
  EXPECT_LT(worst_depth, 1e-3);
}

}  // namespace
}  // namespace pony

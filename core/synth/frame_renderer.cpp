// frame_renderer.cpp: the renderer of frame_renderer.h. Clip coordinates are computed in double
// with render/camera.h's projection matrix and handed to the rasterizer as a tape constant; the
// per-sample shading reads the rast buffer directly (a deferred pass written as one loop).
#include "core/synth/frame_renderer.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

#include "autodiff/error.h"
#include "autodiff/tape.h"
#include "autodiff/thread_pool.h"
#include "core/data/dataset_format.h"
#include "render/camera.h"
#include "render/rasterize.h"

namespace pony::data {

namespace {

using Vec3 = std::array<float, 3>;

inline Vec3 vload(const float* p) { return {p[0], p[1], p[2]}; }

// Area-weighted vertex normals, accumulated in face order.
std::vector<float> vertex_normals(const std::vector<float>& pos, const std::vector<int32_t>& faces) {
  std::vector<float> n(pos.size(), 0.0f);
  for (size_t f = 0; f + 2 < faces.size(); f += 3) {
    const float* a = &pos[size_t(faces[f]) * 3];
    const float* b = &pos[size_t(faces[f + 1]) * 3];
    const float* c = &pos[size_t(faces[f + 2]) * 3];
    const float e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const float e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const float cr[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    for (int k = 0; k < 3; ++k)
      for (int d = 0; d < 3; ++d) n[size_t(faces[f + size_t(k)]) * 3 + size_t(d)] += cr[d];
  }
  for (size_t v = 0; v < n.size(); v += 3) {
    const float l = std::sqrt(n[v] * n[v] + n[v + 1] * n[v + 1] + n[v + 2] * n[v + 2]);
    if (l > 0)
      for (int d = 0; d < 3; ++d) n[v + size_t(d)] /= l;
  }
  return n;
}

// Bilinear texture lookup with wrap-around; uv with v down from the top row.
inline void sample_texture(const cv::Mat& tex, float u, float v, float out[3]) {
  const int W = tex.cols, H = tex.rows;
  const float x = u * W - 0.5f, y = v * H - 0.5f;
  const float fx0 = std::floor(x), fy0 = std::floor(y);
  const float tx = x - fx0, ty = y - fy0;
  auto wrap = [](int i, int n) { return ((i % n) + n) % n; };
  const int x0 = wrap(int(fx0), W), x1 = wrap(int(fx0) + 1, W);
  const int y0 = wrap(int(fy0), H), y1 = wrap(int(fy0) + 1, H);
  const uint8_t* r0 = tex.ptr<uint8_t>(y0);
  const uint8_t* r1 = tex.ptr<uint8_t>(y1);
  for (int c = 0; c < 3; ++c) {
    const float top = r0[3 * x0 + c] * (1 - tx) + r0[3 * x1 + c] * tx;
    const float bot = r1[3 * x0 + c] * (1 - tx) + r1[3 * x1 + c] * tx;
    out[c] = top * (1 - ty) + bot * ty;
  }
}

// Rasterizes the mesh at size*spp per axis onto `tape`: [Hs,Ws,4] (b0, b1, z/w, face + 1), valid
// until the tape is cleared.
const float* rasterize_mesh(Tape& tape, const std::vector<real>& clip, const std::vector<int32_t>& faces, int size,
                            int spp) {
  const int64_t V = int64_t(clip.size() / 4);
  Var cv = tape.constant(Shape{1, V, 4}, clip.data());
  RasterOptions ro;
  ro.width = ro.height = size;
  ro.spp = spp;
  ro.backend = RasterBackend::kCpu;
  return rasterize(cv, std::span<const int32_t>(faces.data(), faces.size()), ro).data();
}

// Round to nearest for values >= 0 (lround's cost shows in profiles of the per-pixel loops).
inline uint8_t to_byte(float x) { return uint8_t(std::min(255.0f, x + 0.5f)); }

}  // namespace

std::vector<float> canonical_rest_positions(const AnimalRig& rig) {
  std::vector<float> out(rig.positions.size());
  for (int64_t v = 0; v < rig.num_vertices(); ++v) {
    const auto p = rig.to_canonical(vload(&rig.positions[size_t(3 * v)]));
    for (int d = 0; d < 3; ++d) out[size_t(3 * v + d)] = p[size_t(d)];
  }
  return out;
}

RenderedFrame render_frame(const AnimalRig& rig, const std::vector<float>& world, const std::vector<float>& canon,
                           const PinholeCamera& cam, const Light& light, const cv::Mat& background, int spp) {
  const int S = cam.width;
  const int64_t V = rig.num_vertices(), F = rig.num_faces();
  PONY_CHECK(cam.width == cam.height && S > 0, "render_frame: the crop camera must be square, got ", cam.width, "x",
             cam.height);
  PONY_CHECK(spp >= 1 && spp <= 8, "render_frame: spp ", spp, " not in [1, 8]");
  PONY_CHECK(int64_t(world.size()) == 3 * V && int64_t(canon.size()) == 3 * V, "render_frame: rig '", rig.name,
             "' has ", V, " vertices but world/canonical positions hold ", world.size(), "/", canon.size(), " values");
  PONY_CHECK(background.type() == CV_8UC3 && background.rows == S && background.cols == S,
             "render_frame: background must be ", S, "x", S, " CV_8UC3");
  const bool textured = !rig.texture.empty();
  PONY_CHECK(textured ? rig.uvs.size() == size_t(2 * V) : rig.colors.size() == size_t(3 * V), "render_frame: rig '",
             rig.name, "' needs uvs [V,2] with its texture or colors [V,3]");

  // Clip coordinates, with near/far planes bracketing the mesh.
  double dmin = std::numeric_limits<double>::infinity(), dmax = 0;
  std::vector<double> cam_pts(size_t(3 * V));
  for (int64_t v = 0; v < V; ++v) {
    const Eigen::Vector3d c =
        cam.to_camera(Eigen::Vector3d(world[size_t(3 * v)], world[size_t(3 * v + 1)], world[size_t(3 * v + 2)]));
    for (int d = 0; d < 3; ++d) cam_pts[size_t(3 * v + d)] = c[d];
    dmin = std::min(dmin, -c.z());
    dmax = std::max(dmax, -c.z());
  }
  Perspective persp;
  persp.fov_y_deg = cam.fov_y_deg;
  persp.near = std::max(1e-4, 0.5 * std::max(dmin, 0.0));
  persp.far = std::max(persp.near * 2, 2 * dmax + 1e-3);
  const Tensor Pm = perspective_matrix(persp);
  std::vector<real> clip(size_t(4 * V));
  for (int64_t v = 0; v < V; ++v) {
    const double* c = &cam_pts[size_t(3 * v)];
    for (int r = 0; r < 4; ++r)
      clip[size_t(4 * v + r)] = real(double(Pm[r * 4]) * c[0] + double(Pm[r * 4 + 1]) * c[1] +
                                     double(Pm[r * 4 + 2]) * c[2] + double(Pm[r * 4 + 3]));
  }

  // One tape per thread, reused frame to frame (its arena keeps the rast buffers' memory).
  NoGradGuard no_grad;
  thread_local Tape tape;
  tape.clear();
  const float* rast = rasterize_mesh(tape, clip, rig.faces, S, spp);

  // Per-face: does its front face the camera (two-sided lighting flips the back).
  const Eigen::Vector3d eye = cam.centre();
  std::vector<uint8_t> front(static_cast<size_t>(F), 0);
  for (int64_t f = 0; f < F; ++f) {
    const float* a = &world[size_t(rig.faces[size_t(3 * f)]) * 3];
    const float* b = &world[size_t(rig.faces[size_t(3 * f + 1)]) * 3];
    const float* c = &world[size_t(rig.faces[size_t(3 * f + 2)]) * 3];
    const Eigen::Vector3d e1(b[0] - a[0], b[1] - a[1], b[2] - a[2]), e2(c[0] - a[0], c[1] - a[1], c[2] - a[2]);
    front[size_t(f)] = e1.cross(e2).dot(eye - Eigen::Vector3d(a[0], a[1], a[2])) >= 0;
  }
  const std::vector<float> normals = vertex_normals(world, rig.faces);
  const float lx = float(light.direction[0]), ly = float(light.direction[1]), lz = float(light.direction[2]);
  const float ka = float(light.ambient), kd = float(light.diffuse);

  RenderedFrame out;
  out.rgb.create(S, S, CV_8UC3);
  out.mask.create(S, S, CV_8UC1);
  const int Ws = S * spp;
  const float inv_n = 1.0f / float(spp * spp);
  ThreadPool::global().parallel_for(0, S, 8, [&](int64_t y0, int64_t y1) {
    for (int64_t y = y0; y < y1; ++y) {
      const uint8_t* bg = background.ptr<uint8_t>(int(y));
      uint8_t* orow = out.rgb.ptr<uint8_t>(int(y));
      uint8_t* mrow = out.mask.ptr<uint8_t>(int(y));
      for (int x = 0; x < S; ++x) {
        float acc[3] = {0, 0, 0};
        int covered = 0;
        for (int sy = 0; sy < spp; ++sy)
          for (int sx = 0; sx < spp; ++sx) {
            const float* r = &rast[(size_t(y * spp + sy) * size_t(Ws) + size_t(x * spp + sx)) * 4];
            const int f = int(r[3]) - 1;
            if (f < 0) {
              for (int c = 0; c < 3; ++c) acc[c] += bg[3 * x + c];
              continue;
            }
            ++covered;
            const float b[3] = {r[0], r[1], 1 - r[0] - r[1]};
            const int32_t* fv = &rig.faces[size_t(3 * f)];
            float n[3] = {0, 0, 0};
            for (int k = 0; k < 3; ++k)
              for (int d = 0; d < 3; ++d) n[d] += b[k] * normals[size_t(fv[k]) * 3 + size_t(d)];
            const float nl = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            float ndl = nl > 0 ? (n[0] * lx + n[1] * ly + n[2] * lz) / nl : 0;
            if (!front[size_t(f)]) ndl = -ndl;
            const float shade = ka + kd * std::max(0.0f, ndl);
            float albedo[3];
            if (textured) {
              float u = 0, v = 0;
              for (int k = 0; k < 3; ++k) {
                u += b[k] * rig.uvs[size_t(fv[k]) * 2];
                v += b[k] * rig.uvs[size_t(fv[k]) * 2 + 1];
              }
              sample_texture(rig.texture, u, v, albedo);
            } else {
              for (int d = 0; d < 3; ++d) {
                albedo[d] = 0;
                for (int k = 0; k < 3; ++k) albedo[d] += b[k] * float(rig.colors[size_t(fv[k]) * 3 + size_t(d)]);
              }
            }
            for (int c = 0; c < 3; ++c) acc[c] += std::min(255.0f, albedo[c] * shade);
          }
        for (int c = 0; c < 3; ++c) orow[3 * x + c] = to_byte(acc[c] * inv_n);
        mrow[x] = to_byte(255.0f * float(covered) * inv_n);
      }
    }
  });

  // Features at pixel centres.
  int cstep = spp, coff = spp / 2;
  const float* cr = rast;
  if (spp % 2 == 0) {
    cr = rasterize_mesh(tape, clip, rig.faces, S, 1);
    cstep = 1;
    coff = 0;
  }
  out.features.assign(size_t(S) * size_t(S) * kFeatureChannels, 0.0f);
  const int Wc = S * cstep;
  ThreadPool::global().parallel_for(0, S, 8, [&](int64_t y0, int64_t y1) {
    for (int64_t y = y0; y < y1; ++y)
      for (int x = 0; x < S; ++x) {
        const float* r = cr + (size_t(y * cstep + coff) * size_t(Wc) + size_t(x * cstep + coff)) * 4;
        const int f = int(r[3]) - 1;
        if (f < 0) continue;
        const float b[3] = {r[0], r[1], 1 - r[0] - r[1]};
        const int32_t* fv = &rig.faces[size_t(3 * f)];
        float p[3] = {0, 0, 0};
        for (int k = 0; k < 3; ++k)
          for (int d = 0; d < 3; ++d) p[d] += b[k] * canon[size_t(fv[k]) * 3 + size_t(d)];
        oracle_feature(p, &out.features[(size_t(y) * size_t(S) + size_t(x)) * kFeatureChannels]);
      }
  });
  tape.clear();
  return out;
}

}  // namespace pony::data

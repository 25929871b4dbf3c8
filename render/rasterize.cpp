// rasterize.cpp: the rasterize op: setup and binning (raster_setup), the tile kernel on OpenCL or
// its C++ reference (raster_cpu), and the backward from (b0, b1, z/w) to clip coordinates.
//
// Backward per covered pixel (NDC centre px, py; face vertices k = 0..2 with clip (x, y, z, w)):
//   a_k = x_k - px w_k, c_k = y_k - py w_k, u = a x c, S = sum u, b = u / S,
//   zo = (b.z) / (b.w).
// g_b += g_zo (z - zo w) / (b.w); g_z = g_zo b / (b.w); g_w = -g_zo zo b / (b.w);
// g_u = (g_b - <g_b, b>) / S; g_a = c x g_u; g_c = g_u x a;
// g_x = g_a, g_y = g_c, g_w += -px g_a - py g_c.
#include "render/rasterize.h"

#include <cstring>

#include "autodiff/thread_pool.h"
#include "render/opencl_runtime.h"
#include "render/raster_cpu.h"
#include "render/raster_setup.h"

PONY_NS_BEGIN

namespace {

struct RastAttrs {
  const int32_t* faces;
  int32_t F, views, verts, width, height;
};

void rasterize_backward(Tape& t, const Node& n) {
  real* gc = t.input_grad(n, 0);
  if (!gc) return;
  ProfileScope ps(render_profile().backward);
  const RastAttrs a = Tape::attrs<RastAttrs>(n);
  const real* clip = t.input(n, 0).value;
  const real* rast = n.value;
  const real* g = n.grad;
  const int64_t HW = int64_t(a.width) * a.height;
  ThreadPool::global().parallel_for(0, a.views, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t view = v0; view < v1; ++view) {
      const real* cv = clip + view * a.verts * 4;
      real* gv = gc + view * a.verts * 4;
      for (int64_t p = 0; p < HW; ++p) {
        const int64_t pi = view * HW + p;
        const real* r = rast + pi * 4;
        const int f = rast_face(r);
        if (f < 0) continue;
        const real* gr = g + pi * 4;
        if (gr[0] == 0 && gr[1] == 0 && gr[2] == 0) continue;
        const int y = int(p / a.width), x = int(p % a.width);
        const real px = real(2 * x + 1) / real(a.width) - real(1);
        const real py = real(2 * y + 1) / real(a.height) - real(1);
        const int32_t* fv = a.faces + f * 3;
        const real* q[3] = {cv + fv[0] * 4, cv + fv[1] * 4, cv + fv[2] * 4};
        real A[3], C[3];
        for (int k = 0; k < 3; ++k) {
          A[k] = q[k][0] - px * q[k][3];
          C[k] = q[k][1] - py * q[k][3];
        }
        const real u[3] = {A[1] * C[2] - A[2] * C[1], A[2] * C[0] - A[0] * C[2], A[0] * C[1] - A[1] * C[0]};
        const real S = u[0] + u[1] + u[2];
        if (S == 0) continue;
        // Two divides per pixel, not eight: they dominated this loop.
        const real iS = real(1) / S;
        const real b[3] = {u[0] * iS, u[1] * iS, u[2] * iS};
        const real ibw = real(1) / (b[0] * q[0][3] + b[1] * q[1][3] + b[2] * q[2][3]);
        const real zo = (b[0] * q[0][2] + b[1] * q[1][2] + b[2] * q[2][2]) * ibw;
        real gb[3] = {gr[0], gr[1], 0};
        real gz[3] = {0, 0, 0}, gw[3] = {0, 0, 0};
        if (gr[2] != 0) {
          const real s = gr[2] * ibw;
          for (int k = 0; k < 3; ++k) {
            gb[k] += s * (q[k][2] - zo * q[k][3]);
            gz[k] = s * b[k];
            gw[k] = -s * zo * b[k];
          }
        }
        const real gbb = gb[0] * b[0] + gb[1] * b[1] + gb[2] * b[2];
        const real gu[3] = {(gb[0] - gbb) * iS, (gb[1] - gbb) * iS, (gb[2] - gbb) * iS};
        const real ga[3] = {C[1] * gu[2] - C[2] * gu[1], C[2] * gu[0] - C[0] * gu[2], C[0] * gu[1] - C[1] * gu[0]};
        const real gcc[3] = {gu[1] * A[2] - gu[2] * A[1], gu[2] * A[0] - gu[0] * A[2], gu[0] * A[1] - gu[1] * A[0]};
        for (int k = 0; k < 3; ++k) {
          real* o = gv + fv[k] * 4;
          o[0] += ga[k];
          o[1] += gcc[k];
          o[2] += gz[k];
          o[3] += gw[k] - px * ga[k] - py * gcc[k];
        }
      }
    }
  });
}

void run_raster_cl(const RasterKernelArgs& a, int views, int64_t entries) {
  ClRuntime& rt = ClRuntime::require("rasterize");
  std::lock_guard<std::mutex> lock(rt.launch_mutex());
  const int64_t NF = int64_t(views) * a.F;
  const int64_t T = int64_t(views) * a.grid.tiles();
  ClBuffer fr(rt, a.face_r, sizeof(real) * NF * kRasterFaceReals, false);
  ClBuffer fi(rt, a.face_i, sizeof(int32_t) * NF * kFaceInts, false);
  ClBuffer bo(rt, a.bin_off, sizeof(int32_t) * (T + 1), false);
  ClBuffer bf(rt, a.bin_faces, sizeof(int32_t) * entries, false);
  const int64_t clip_reals = a.cv.view_stride ? a.cv.view_stride * views : int64_t(a.cv.verts) * 4;
  ClBuffer cb(rt, a.cv.clip, sizeof(real) * clip_reals, false);
  ClBuffer fb(rt, a.faces, sizeof(int32_t) * a.F * 3, false);
  const int64_t out_reals = int64_t(views) * a.grid.width * a.grid.height * 4;
  ClBuffer ob(rt, a.out, sizeof(real) * out_reals, true);
  cl_kernel k = rt.kernel("rasterize_tiles");
  cl_args(k, fr, fi, bo, bf, cb, cl_int(a.cv.view_stride), fb, cl_int(a.F), cl_int(a.grid.width),
          cl_int(a.grid.height), cl_int(a.grid.tiles_x), cl_int(a.grid.tiles()), ob);
  cl_run(rt, k, size_t(T));
  ob.sync_to_host();
}

}  // namespace

Var rasterize(Var clip, std::span<const int32_t> faces, const RasterOptions& o) {
  PONY_CHECK(clip.valid(), "rasterize: empty clip variable");
  PONY_CHECK(faces.size() % 3 == 0, "rasterize: faces has ", faces.size(), " indices, not a multiple of 3");
  PONY_CHECK(o.width > 0 && o.height > 0 && o.spp >= 1 && int64_t(o.width) * o.spp <= 16384 &&
                 int64_t(o.height) * o.spp <= 16384,
             "rasterize: bad size ", o.width, "x", o.height, " spp ", o.spp);
  const int64_t F = int64_t(faces.size() / 3);
  check_clip_faces("rasterize", clip.shape(), faces.data(), F);
  const RasterBackend backend = resolve_backend(o.backend, "rasterize");
  Tape& t = *clip.tape;
  const int N = int(clip.shape()[0]), V = int(clip.shape()[1]);
  const TileGrid g = TileGrid::make(o.width * o.spp, o.height * o.spp);
  Var out = t.record("rasterize", Shape{N, g.height, g.width, 4}, {clip}, &rasterize_backward);
  int32_t* fcopy = t.alloc_as<int32_t>(std::max<int64_t>(F * 3, 1));
  if (F > 0) std::memcpy(fcopy, faces.data(), sizeof(int32_t) * size_t(F * 3));  // no null source when empty
  t.attrs<RastAttrs>(out) = {fcopy, int32_t(F), N, V, g.width, g.height};

  RasterKernelArgs a{};
  const ClipView cv{clip.data(), int64_t(V) * 4, N, V};
  Bins bins;
  {
    ProfileScope ps(render_profile().setup_binning);
    a.face_r = t.alloc(std::max<int64_t>(int64_t(N) * F * kRasterFaceReals, 1));
    int32_t* fi = t.alloc_as<int32_t>(std::max<int64_t>(int64_t(N) * F * kFaceInts, 1));
    setup_raster_faces(cv, fcopy, int(F), g, const_cast<real*>(a.face_r), fi);
    a.face_i = fi;
    bins = bin_faces(t, fi, N, int(F), g);
  }
  a.bin_off = bins.offsets;
  a.bin_faces = bins.faces;
  a.cv = cv;
  a.faces = fcopy;
  a.F = int(F);
  a.grid = g;
  a.out = out.data();
  ProfileScope ps(render_profile().rasterize);
  if (backend == RasterBackend::kOpenCL)
    run_raster_cl(a, N, bins.entries);
  else
    rasterize_tiles_cpu(a);
  return out;
}

PONY_NS_END

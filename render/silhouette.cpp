// silhouette.cpp: the soft_silhouette op: setup and grown-box binning, the forward and backward
// tile kernels (silhouette.cl, silhouette_simd.cpp or the reference in raster_cpu.cpp), and the host-side reduction from bin entries to
// vertices and from NDC to clip coordinates (X = x / w: dx = gX / w, dw = -(gX X + gY Y) / w).
#include "render/silhouette.h"

#include <cmath>
#include <cstring>

#include "autodiff/thread_pool.h"
#include "render/opencl_runtime.h"
#include "render/raster_cpu.h"
#include "render/raster_setup.h"
#include "render/silhouette_simd.h"

PONY_NS_BEGIN

namespace {

struct SoftSaved {
  SoftKernelArgs k;
  const int32_t* faces;
  const real* trans;
  int64_t entries;
  int verts;
  RasterBackend backend;
};

struct SoftAttrs {
  const SoftSaved* s;
};

void run_soft_cl(const SoftKernelArgs& a, int64_t entries, bool backward, const real* grad_alpha, const real* trans_in,
                 real* alpha, real* trans, real* entry_grad) {
  ClRuntime& rt = ClRuntime::require("soft_silhouette");
  std::lock_guard<std::mutex> lock(rt.launch_mutex());
  const int64_t NF = int64_t(a.views) * a.F;
  const int64_t T = int64_t(a.views) * a.grid.tiles();
  const int64_t P = int64_t(a.views) * a.grid.width * a.grid.height;
  ClBuffer fs(rt, a.face_s, sizeof(real) * NF * kSoftFaceReals, false);
  ClBuffer fi(rt, a.face_i, sizeof(int32_t) * NF * kFaceInts, false);
  ClBuffer bo(rt, a.bin_off, sizeof(int32_t) * (T + 1), false);
  ClBuffer bf(rt, a.bin_faces, sizeof(int32_t) * entries, false);
  const real inv_sigma = a.inv_sigma, r2 = a.r2;
  if (!backward) {
    ClBuffer ab(rt, alpha, sizeof(real) * P, true);
    ClBuffer lb(rt, trans, sizeof(real) * P, true);
    cl_kernel k = rt.kernel("silhouette_fwd");
    cl_args(k, fs, fi, bo, bf, cl_int(a.F), cl_int(a.grid.width), cl_int(a.grid.height), cl_int(a.grid.tiles_x),
            cl_int(a.grid.tiles()), inv_sigma, r2, ab, lb);
    cl_run(rt, k, size_t(T));
    ab.sync_to_host();
    lb.sync_to_host();
  } else {
    ClBuffer gb(rt, grad_alpha, sizeof(real) * P, false);
    ClBuffer lb(rt, trans_in, sizeof(real) * P, false);
    ClBuffer eb(rt, entry_grad, sizeof(real) * entries * 6, true);
    cl_kernel k = rt.kernel("silhouette_bwd");
    cl_args(k, fs, fi, bo, bf, cl_int(a.F), cl_int(a.grid.width), cl_int(a.grid.height), cl_int(a.grid.tiles_x),
            cl_int(a.grid.tiles()), inv_sigma, r2, gb, lb, eb);
    cl_run(rt, k, size_t(T));
    eb.sync_to_host();
  }
}

void soft_backward(Tape& t, const Node& n) {
  real* gc = t.input_grad(n, 0);
  if (!gc) return;
  ProfileScope ps(render_profile().backward);
  const SoftSaved& s = *Tape::attrs<SoftAttrs>(n).s;
  const SoftKernelArgs& a = s.k;
  real* eg = t.alloc(std::max<int64_t>(s.entries * 6, 1));
  if (s.backend == RasterBackend::kOpenCL)
    run_soft_cl(a, s.entries, true, n.grad, s.trans, nullptr, nullptr, eg);
  else if (s.backend == RasterBackend::kCpuSimd)
    silhouette_bwd_simd(a, n.grad, s.trans, eg);
  else
    silhouette_bwd_cpu(a, n.grad, s.trans, eg);
  const int64_t V = s.verts, T = a.grid.tiles();
  real* gndc = t.alloc(std::max<int64_t>(int64_t(a.views) * V * 2, 1));
  std::memset(gndc, 0, sizeof(real) * size_t(a.views * V * 2));
  const real* clip = t.input(n, 0).value;
  ThreadPool::global().parallel_for(0, a.views, 1, [&](int64_t v0, int64_t v1) {
    for (int64_t view = v0; view < v1; ++view) {
      real* gv = gndc + view * V * 2;
      for (int64_t e = a.bin_off[view * T]; e < a.bin_off[(view + 1) * T]; ++e) {
        const int32_t* fv = s.faces + int64_t(a.bin_faces[e]) * 3;
        const real* ge = eg + e * 6;
        for (int k = 0; k < 3; ++k) {
          gv[int64_t(fv[k]) * 2] += ge[2 * k];
          gv[int64_t(fv[k]) * 2 + 1] += ge[2 * k + 1];
        }
      }
      for (int64_t i = 0; i < V; ++i) {
        const real gX = gv[i * 2], gY = gv[i * 2 + 1];
        if (gX == 0 && gY == 0) continue;
        const real* q = clip + (view * V + i) * 4;
        real* o = gc + (view * V + i) * 4;
        const real iw = real(1) / q[3];
        o[0] += gX * iw;
        o[1] += gY * iw;
        o[3] -= (gX * q[0] + gY * q[1]) * iw * iw;
      }
    }
  });
}

}  // namespace

Var soft_silhouette(Var clip, std::span<const int32_t> faces, const SilhouetteOptions& o) {
  PONY_CHECK(clip.valid(), "soft_silhouette: empty clip variable");
  PONY_CHECK(faces.size() % 3 == 0, "soft_silhouette: faces has ", faces.size(), " indices, not a multiple of 3");
  PONY_CHECK(o.width > 0 && o.height > 0 && o.width <= 16384 && o.height <= 16384, "soft_silhouette: bad size ",
             o.width, "x", o.height);
  PONY_CHECK(o.sigma > 0 && o.eps > 0 && o.eps < 0.5, "soft_silhouette: need sigma > 0 and 0 < eps < 0.5, got ",
             o.sigma, ", ", o.eps);
  const int64_t F = int64_t(faces.size() / 3);
  check_clip_faces("soft_silhouette", clip.shape(), faces.data(), F);
  const RasterBackend backend = resolve_silhouette_backend(o.backend);
  Tape& t = *clip.tape;
  const int N = int(clip.shape()[0]), V = int(clip.shape()[1]);
  const TileGrid g = TileGrid::make(o.width, o.height);
  Var out = t.record("soft_silhouette", Shape{N, g.height, g.width}, {clip}, &soft_backward);
  SoftSaved* s = t.alloc_as<SoftSaved>(1);
  int32_t* fcopy = t.alloc_as<int32_t>(std::max<int64_t>(F * 3, 1));
  std::memcpy(fcopy, faces.data(), sizeof(int32_t) * faces.size());
  const double r2 = std::log(1.0 / o.eps - 1.0) * o.sigma;
  SoftKernelArgs& a = s->k;
  a = SoftKernelArgs{};
  a.views = N;
  a.F = int(F);
  a.grid = g;
  a.inv_sigma = real(1.0 / o.sigma);
  a.r2 = real(r2);
  {
    ProfileScope ps(render_profile().setup_binning);
    real* fs = t.alloc(std::max<int64_t>(int64_t(N) * F * kSoftFaceReals, 1));
    int32_t* fi = t.alloc_as<int32_t>(std::max<int64_t>(int64_t(N) * F * kFaceInts, 1));
    setup_soft_faces(ClipView{clip.data(), int64_t(V) * 4, N, V}, fcopy, int(F), g, std::sqrt(r2), fs, fi);
    const Bins bins = bin_faces(t, fi, N, int(F), g);
    a.face_s = fs;
    a.face_i = fi;
    a.bin_off = bins.offsets;
    a.bin_faces = bins.faces;
    s->entries = bins.entries;
  }
  s->faces = fcopy;
  s->verts = V;
  s->backend = backend;
  real* trans = t.alloc(std::max<int64_t>(out.numel(), 1));
  s->trans = trans;
  {
    ProfileScope ps(render_profile().silhouette);
    if (backend == RasterBackend::kOpenCL)
      run_soft_cl(a, s->entries, false, nullptr, nullptr, out.data(), trans, nullptr);
    else if (backend == RasterBackend::kCpuSimd)
      silhouette_fwd_simd(a, out.data(), trans);
    else
      silhouette_fwd_cpu(a, out.data(), trans);
  }
  t.attrs<SoftAttrs>(out) = {s};
  return out;
}

PONY_NS_END

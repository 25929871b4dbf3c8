// bench_silhouette_main.cpp: times soft_silhouette alone, forward and backward, per backend, on
// the scene of raster_fwd_bwd_256 (a lumpy torus of ~10000 faces, yaw ring of views, sigma 1e-5),
// and prints how far the backends' outputs are apart. Not a test.
// Usage: bench_silhouette [views [cpu|simd|opencl (only that backend and cpu) | kernels]].
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "render/camera.h"
#include "render/opencl_runtime.h"
#include "render/raster_cpu.h"
#include "render/raster_setup.h"
#include "render/silhouette_simd.h"
#include "render/silhouette.h"
#include "render/test_meshes.h"

using namespace pony;

namespace {

double now_ms() {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Run {
  double fwd = 0, bwd = 0, cpu_fwd = 0, cpu_bwd = 0;
  std::vector<real> alpha, grad;
};

Run run(const TriMesh& mesh, const Tensor& mvp, int views, RasterBackend b, int iters) {
  std::vector<double> fw, bw, cf, cb;
  Run out;
  for (int it = 0; it <= iters; ++it) {
    Tape t;
    Var v = t.input(mesh.vertices);
    Var clip = project_vertices(v, t.constant(mvp));
    const std::clock_t c0 = std::clock();
    const double t0 = now_ms();
    Var a = soft_silhouette(clip, mesh.faces, {256, 256, 1e-5, 1e-3, b});
    const double t1 = now_ms();
    Tensor seed(a.shape());
    for (int64_t i = 0; i < seed.numel(); ++i) seed[i] = real(a.data()[i] - 0.3);
    const std::clock_t c1 = std::clock();
    const double t2 = now_ms();
    t.backward(a, seed.data());
    const double t3 = now_ms();
    const std::clock_t c2 = std::clock();
    if (it == 0) continue;
    fw.push_back((t1 - t0) / views);
    bw.push_back((t3 - t2) / views);
    cf.push_back(1000.0 * double(c1 - c0) / CLOCKS_PER_SEC / views);
    cb.push_back(1000.0 * double(c2 - c1) / CLOCKS_PER_SEC / views);
    if (it == iters) {
      out.alpha.assign(a.data(), a.data() + a.numel());
      const Tensor g = v.grad_tensor();
      out.grad.assign(g.data(), g.data() + g.numel());
    }
  }
  auto med = [](std::vector<double> x) {
    std::sort(x.begin(), x.end());
    return x[x.size() / 2];
  };
  out.fwd = med(fw);
  out.bwd = med(bw);
  out.cpu_fwd = med(cf);
  out.cpu_bwd = med(cb);
  return out;
}

// The C++ kernels alone (setup and binning excluded): CPU ms per view, forward and backward.
void time_kernels(const TriMesh& mesh, const Tensor& mvp, int views) {
  Tape t;
  Var clip = project_vertices(t.constant(mesh.vertices), t.constant(mvp));
  const int F = int(mesh.num_faces());
  const TileGrid g = TileGrid::make(256, 256);
  const double sigma = 1e-5, r2 = std::log(1.0 / 1e-3 - 1.0) * sigma;
  std::vector<real> fs(size_t(views) * F * kSoftFaceReals);
  std::vector<int32_t> fi(size_t(views) * F * kFaceInts);
  setup_soft_faces(ClipView{clip.data(), int64_t(mesh.vertices.shape()[0]) * 4, views, int(mesh.vertices.shape()[0])},
                   mesh.faces.data(), F, g, std::sqrt(r2), fs.data(), fi.data());
  const Bins bins = bin_faces(t, fi.data(), views, F, g);
  const SoftKernelArgs a{fs.data(), fi.data(), bins.offsets, bins.faces, views, F, g, real(1 / sigma), real(r2)};
  const size_t P = size_t(views) * 256 * 256;
  std::vector<real> alpha(P), trans(P), ga(P), eg(size_t(bins.entries) * 6);
  for (size_t i = 0; i < P; ++i) ga[i] = real(0.5 - double(i % 7) / 7);
  for (int simd = 0; simd < 2; ++simd) {
    std::vector<double> tf, tb;
    for (int it = 0; it < 6; ++it) {
      const std::clock_t c0 = std::clock();
      simd ? silhouette_fwd_simd(a, alpha.data(), trans.data()) : silhouette_fwd_cpu(a, alpha.data(), trans.data());
      const std::clock_t c1 = std::clock();
      simd ? silhouette_bwd_simd(a, ga.data(), trans.data(), eg.data())
           : silhouette_bwd_cpu(a, ga.data(), trans.data(), eg.data());
      const std::clock_t c2 = std::clock();
      tf.push_back(1000.0 * double(c1 - c0) / CLOCKS_PER_SEC / views);
      tb.push_back(1000.0 * double(c2 - c1) / CLOCKS_PER_SEC / views);
    }
    std::sort(tf.begin(), tf.end());
    std::sort(tb.begin(), tb.end());
    std::printf("kernels %-4s CPU ms/view: forward %.3f, backward %.3f (%lld bin entries per view)\n",
                simd ? "simd" : "cpu", tf[3], tb[3], (long long)(bins.entries / views));
  }
}

}  // namespace

int main(int argc, char** argv) {
  const int views = argc > 1 ? std::atoi(argv[1]) : 10;
  const TriMesh mesh = make_torus(100, 50, 1.0, 0.4, 0.25);
  Tensor mvp(Shape{views, 4, 4});
  const Tensor P = perspective_matrix(Perspective{});
  for (int v = 0; v < views; ++v) {
    const double a = 2 * M_PI * v / views + 0.3, c = std::cos(a), s = std::sin(a);
    const double W[16] = {c, 0, s, 0, 0.2 * s, std::cos(0.2), -0.2 * c, 0, -s, 0.2, c, -6, 0, 0, 0, 1};
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        double x = 0;
        for (int k = 0; k < 4; ++k) x += double(P[i * 4 + k]) * W[k * 4 + j];
        mvp[v * 16 + i * 4 + j] = real(x);
      }
  }
  std::vector<RasterBackend> bs = {RasterBackend::kCpu, RasterBackend::kCpuSimd};
  if (ClRuntime::get()) bs.push_back(RasterBackend::kOpenCL);
  Run ref;
  const std::string only = argc > 2 ? argv[2] : "";
  if (only == "kernels") {
    time_kernels(mesh, mvp, views);
    return 0;
  }
  for (RasterBackend b : bs) {
    if (!only.empty() && only != backend_name(b) && b != RasterBackend::kCpu) continue;
    const Run r = run(mesh, mvp, views, b, 5);
    if (b == RasterBackend::kCpu) ref = r;
    double da = 0, dg = 0, gs = 0;
    for (size_t i = 0; i < r.alpha.size(); ++i) da = std::max(da, double(std::abs(r.alpha[i] - ref.alpha[i])));
    for (size_t i = 0; i < r.grad.size(); ++i) {
      dg = std::max(dg, double(std::abs(r.grad[i] - ref.grad[i])));
      gs = std::max(gs, double(std::abs(ref.grad[i])));
    }
    std::printf("%-7s wall ms/view: forward %.3f, backward %.3f; CPU ms/view: forward %.3f, backward %.3f; "
                "vs cpu: alpha %.2e, grad %.2e (of max %.2e)\n",
                backend_name(b), r.fwd, r.bwd, r.cpu_fwd, r.cpu_bwd, da, dg, gs);
  }
  return 0;
}

// bench_raster.cpp: see bench_raster.h. One untimed warm-up iteration (OpenCL program build, arena
// growth), then `iterations` timed ones on a reused tape; medians are reported.
#include "render/bench_raster.h"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <vector>

#include "autodiff/ops_elementwise.h"
#include "autodiff/ops_loss.h"
#include "render/camera.h"
#include "render/interpolate.h"
#include "render/rasterize.h"
#include "render/shading.h"
#include "render/silhouette.h"
#include "render/test_meshes.h"

PONY_NS_BEGIN

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace

RasterBenchResult bench_raster_fwd_bwd(int views, int size, int faces, RasterBackend backend, int iterations) {
  PONY_CHECK(views > 0 && size > 0 && faces >= 8 && iterations > 0, "bench_raster_fwd_bwd: bad arguments ", views,
             ", ", size, ", ", faces, ", ", iterations);
  // Torus grid nu x nv with 2 nu nv faces and nu = 2 nv.
  const int nv = std::max(2, int(std::lround(std::sqrt(faces / 4.0))));
  const TriMesh mesh = make_torus(2 * nv, nv, 1.0, 0.4, 0.25);
  const int64_t V = mesh.vertices.shape()[0];
  RasterBenchResult res;
  res.views = views;
  res.size = size;
  res.faces = int(mesh.num_faces());
  res.iterations = iterations;
  res.backend = backend_name(resolve_backend(backend, "bench_raster_fwd_bwd"));

  // Per-view inputs: a posed (slightly deformed) copy of the mesh, a yaw-only camera at distance
  // 6 looking at the origin (REFERENCE.md section 5 conventions), a light.
  Tensor posed(Shape{views, V, 3}), w2c(Shape{views, 4, 4}), rot(Shape{views, 3, 3}), campos(Shape{views, 3}),
      light(Shape{views, 5});
  for (int v = 0; v < views; ++v) {
    const double a = 2 * M_PI * v / views + 0.3, c = std::cos(a), s = std::sin(a);
    const double R[9] = {c, 0, s, 0.2 * s, std::cos(0.2), -0.2 * c, -s, 0.2, c};
    for (int64_t i = 0; i < V * 3; ++i)
      posed[int64_t(v) * V * 3 + i] = mesh.vertices[i] * real(1 + 0.02 * std::sin(0.7 * double(i) + v));
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        w2c[v * 16 + i * 4 + j] = real(R[i * 3 + j]);
        rot[v * 9 + i * 3 + j] = real(R[i * 3 + j]);
      }
      campos[v * 3 + i] = real(6.0 * R[6 + i]);  // -R^T t with t = (0, 0, -6)
    }
    w2c[v * 16 + 11] = real(-6.0);
    w2c[v * 16 + 15] = 1;
    const double lx = 0.3, ly = 0.8, lz = 0.5, ln = std::sqrt(lx * lx + ly * ly + lz * lz);
    light[v * 5 + 0] = real(lx / ln);
    light[v * 5 + 1] = real(ly / ln);
    light[v * 5 + 2] = real(lz / ln);
    light[v * 5 + 3] = real(0.3);
    light[v * 5 + 4] = real(0.7);
  }
  Tensor base = mesh.vertices, base_grad(base.shape()), posed_grad(posed.shape());
  Tensor target_rgb(Shape{views, size, size, 3}), target_mask(Shape{views, size, size});
  target_rgb.fill(real(0.5));
  target_mask.fill(real(0.3));
  const RasterOptions ro{size, size, 1, backend};
  const SilhouetteOptions so{size, size, 1e-5, 1e-3, backend};

  Tape tape;
  std::vector<double> total, cpu, bin, ras, itp, sil, shd, bwd;
  int64_t covered = 0;
  for (int it = 0; it <= iterations; ++it) {
    tape.clear();
    reset_render_profile();
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    Var vbase = tape.param(base, base_grad);
    Var vposed = tape.param(posed, posed_grad);
    Var clip = project_vertices(vposed, camera_mvp(tape.constant(w2c), Perspective{}));
    Var rast = rasterize(clip, mesh.faces, ro);
    const PixelList pl = covered_pixels(rast);
    Var canon = interpolate_pixels(vbase, rast, mesh.faces, pl);
    Var pos = interpolate_pixels(vposed, rast, mesh.faces, pl);
    Var ng = gather_face_values(face_normals(vposed, mesh.faces), rast, pl);
    Var ns = interpolate_pixels(vertex_normals(vposed, mesh.faces), rast, mesh.faces, pl);
    Var shading = shade_diffuse(pos, ng, ns, tape.constant(campos), tape.constant(rot), tape.constant(light), pl);
    Var albedo = sigmoid(canon * real(2));  // stand-in for the texture MLP
    Var image = scatter_pixels(albedo * shading, pl);
    Var mask = soft_silhouette(clip, mesh.faces, so);
    Var loss = mse_loss(image, tape.constant(target_rgb)) + mse_loss(mask, tape.constant(target_mask));
    tape.backward(loss);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double cms = 1000.0 * double(std::clock() - c0) / CLOCKS_PER_SEC;
    covered = pl.size();
    if (it == 0) continue;  // warm-up
    const RenderProfile& p = render_profile();
    total.push_back(ms);
    cpu.push_back(cms);
    bin.push_back(p.setup_binning);
    ras.push_back(p.rasterize);
    itp.push_back(p.interpolate);
    sil.push_back(p.silhouette);
    shd.push_back(p.shading);
    bwd.push_back(p.backward);
  }
  const double nvw = views;
  res.ms_per_view = median(total) / nvw;
  res.cpu_ms_per_view = median(cpu) / nvw;
  res.binning = median(bin) / nvw;
  res.rasterize = median(ras) / nvw;
  res.interpolate = median(itp) / nvw;
  res.silhouette = median(sil) / nvw;
  res.shading = median(shd) / nvw;
  res.backward = median(bwd) / nvw;
  res.other = std::max(0.0, res.ms_per_view - res.binning - res.rasterize - res.interpolate - res.silhouette -
                                res.shading - res.backward);
  res.covered_fraction = double(covered) / (double(views) * size * size);
  return res;
}

PONY_NS_END

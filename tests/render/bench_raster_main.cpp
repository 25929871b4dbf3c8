// bench_raster_main.cpp: runs bench_raster_fwd_bwd and prints the figures (a stand-in for
// `pony bench` until the lead wires the benchmark in). Usage: bench_raster [views size faces backend].
#include <cstdio>
#include <cstdlib>
#include <string>

#include "render/bench_raster.h"

int main(int argc, char** argv) {
  using namespace pony;
  const int views = argc > 1 ? std::atoi(argv[1]) : 10;
  const int size = argc > 2 ? std::atoi(argv[2]) : 256;
  const int faces = argc > 3 ? std::atoi(argv[3]) : 10000;
  const std::string b = argc > 4 ? argv[4] : "auto";
  const RasterBackend backend = b == "cpu" ? RasterBackend::kCpu : b == "opencl" ? RasterBackend::kOpenCL : RasterBackend::kAuto;
  const RasterBenchResult r = bench_raster_fwd_bwd(views, size, faces, backend);
  std::printf("raster_fwd_bwd_%d: %d views, %d faces, backend %s, covered %.1f%%\n", size, r.views, r.faces,
              r.backend.c_str(), 100 * r.covered_fraction);
  std::printf("  %.3f ms per view wall, %.3f ms per view CPU time (median of %d)\n", r.ms_per_view, r.cpu_ms_per_view,
              r.iterations);
  std::printf("  split per view: binning %.3f, rasterize %.3f, interpolate %.3f, silhouette %.3f, shading %.3f, "
              "backward %.3f, other %.3f ms\n",
              r.binning, r.rasterize, r.interpolate, r.silhouette, r.shading, r.backward, r.other);
  return 0;
}

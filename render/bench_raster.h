// bench_raster.h: the body of the `raster_fwd_bwd_256` benchmark: the stage-1 rendering path
// (project, rasterize, canonical points and world positions on covered pixels, normals, diffuse
// shading, a stand-in albedo, scatter to the image, soft silhouette, image and mask losses),
// forward and backward, over `views` views of a lumpy closed torus with about `faces` faces,
// seen from a distance where it covers about a third of the image (REFERENCE.md section 14: 20-40%).
#pragma once
#include <string>

#include "autodiff/scalar.h"
#include "render/raster_backend.h"

PONY_NS_BEGIN

struct RasterBenchResult {
  int views = 0, size = 0, faces = 0, iterations = 0;
  std::string backend;
  double ms_per_view = 0;       // median forward+backward wall time of one iteration, divided by views
  double cpu_ms_per_view = 0;   // the same in process CPU time over all threads (robust to a loaded machine)
  double covered_fraction = 0;  // covered pixels / all pixels
  // Cost split, ms per view (medians of the per-iteration counters of render_profile()).
  double binning = 0, rasterize = 0, interpolate = 0, silhouette = 0, shading = 0, backward = 0;
  double other = 0;  // losses, tape bookkeeping, projection: the rest of the total
};

RasterBenchResult bench_raster_fwd_bwd(int views, int size, int faces, RasterBackend backend = RasterBackend::kAuto,
                                       int iterations = 7);

PONY_NS_END

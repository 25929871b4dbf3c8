// raster_backend.h: which implementation runs the render kernels, and the per-stage time counters
// that the benchmark reads.
//
// kAuto uses OpenCL when a device exists and the C++ reference otherwise (no error); the
// environment variable PONY_RASTER_BACKEND=cpu|opencl overrides kAuto (cpu: every op's scalar
// C++ reference, the silhouette's too). kOpenCL without a device throws pony::Error naming the
// op. Both give the same face ids (see raster_cpu.h).
// kCpuSimd is the hand-vectorised C++ path; only the soft silhouette has one (other ops run
// their C++ reference for it). The soft silhouette's kAuto is kCpuSimd, chosen by measurement:
// in raster_fwd_bwd_256 its forward + backward take ~1/3 of the CPU time of the PoCL kernels.
#pragma once
#include <cstdint>

#include "autodiff/scalar.h"

PONY_NS_BEGIN

enum class RasterBackend { kAuto, kOpenCL, kCpu, kCpuSimd };

// kOpenCL or kCpu for a request (kCpuSimd -> kCpu); throws when kOpenCL is requested without a
// device.
RasterBackend resolve_backend(RasterBackend requested, const char* op);
// The soft silhouette's choice: kOpenCL, kCpu (the reference) or kCpuSimd.
RasterBackend resolve_silhouette_backend(RasterBackend requested);
const char* backend_name(RasterBackend b);

// Wall-clock milliseconds spent per stage since the last reset (all threads' work inside one op
// call counts once). Not thread-safe across concurrent renders; meant for benchmarks.
struct RenderProfile {
  double setup_binning = 0;  // face setup and tile binning (hard and soft)
  double rasterize = 0;      // hard raster kernel (forward)
  double interpolate = 0;    // interpolate / gather / scatter forward
  double silhouette = 0;     // soft silhouette forward
  double shading = 0;        // normals and diffuse shading forward
  double backward = 0;       // every render op's backward
};
RenderProfile& render_profile();
void reset_render_profile();

// Adds the lifetime of a scope to one counter.
class ProfileScope {
 public:
  explicit ProfileScope(double& counter);
  ~ProfileScope();
  ProfileScope(const ProfileScope&) = delete;
  ProfileScope& operator=(const ProfileScope&) = delete;

 private:
  double& counter_;
  int64_t start_ns_;
};

PONY_NS_END

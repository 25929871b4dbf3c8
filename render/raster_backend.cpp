// raster_backend.cpp: backend resolution and the stage time counters.
#include "render/raster_backend.h"

#include <chrono>
#include <cstdlib>
#include <string>

#include "autodiff/error.h"
#include "render/opencl_runtime.h"

PONY_NS_BEGIN

namespace {
RenderProfile g_profile;
int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

RasterBackend resolve_backend(RasterBackend requested, const char* op) {
  if (requested == RasterBackend::kAuto) {
    const char* env = std::getenv("PONY_RASTER_BACKEND");
    if (env && std::string(env) == "cpu") return RasterBackend::kCpu;
    if (env && std::string(env) == "opencl") requested = RasterBackend::kOpenCL;
  }
  if (requested == RasterBackend::kOpenCL) {
    ClRuntime::require(op);
    return RasterBackend::kOpenCL;
  }
  if (requested == RasterBackend::kCpu || requested == RasterBackend::kCpuSimd) return RasterBackend::kCpu;
  return ClRuntime::get() ? RasterBackend::kOpenCL : RasterBackend::kCpu;
}

RasterBackend resolve_silhouette_backend(RasterBackend requested) {
  if (requested == RasterBackend::kAuto) {
    const char* env = std::getenv("PONY_RASTER_BACKEND");
    if (env && std::string(env) == "cpu") return RasterBackend::kCpu;
    if (env && std::string(env) == "opencl") requested = RasterBackend::kOpenCL;
  }
  if (requested == RasterBackend::kOpenCL) {
    ClRuntime::require("soft_silhouette");
    return RasterBackend::kOpenCL;
  }
  if (requested == RasterBackend::kCpu) return RasterBackend::kCpu;
  return RasterBackend::kCpuSimd;
}

const char* backend_name(RasterBackend b) {
  switch (b) {
    case RasterBackend::kAuto: return "auto";
    case RasterBackend::kOpenCL: return "opencl";
    case RasterBackend::kCpu: return "cpu";
    case RasterBackend::kCpuSimd: return "simd";
  }
  return "?";
}

RenderProfile& render_profile() { return g_profile; }
void reset_render_profile() { g_profile = RenderProfile{}; }

ProfileScope::ProfileScope(double& counter) : counter_(counter), start_ns_(now_ns()) {}
ProfileScope::~ProfileScope() { counter_ += double(now_ns() - start_ns_) * 1e-6; }

PONY_NS_END

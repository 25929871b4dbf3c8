// info_command.cpp: `pony info`: build type, SIMD flags, thread count, OpenCL platforms and devices.
#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include <cstdio>
#include <string>
#include <vector>

#include "autodiff/thread_pool.h"
#include "cli.h"

namespace pony::cli {

namespace {

std::string simd_flags() {
  std::string s;
#ifdef __AVX512F__
  s += " avx512f";
#endif
#ifdef __AVX512BW__
  s += " avx512bw";
#endif
#ifdef __AVX512VL__
  s += " avx512vl";
#endif
#ifdef __AVX2__
  s += " avx2";
#endif
#ifdef __FMA__
  s += " fma";
#endif
#ifdef __SSE4_2__
  s += " sse4.2";
#endif
  return s.empty() ? " (none beyond the baseline)" : s;
}

std::string platform_str(cl_platform_id p, cl_platform_info what) {
  size_t n = 0;
  if (clGetPlatformInfo(p, what, 0, nullptr, &n) != CL_SUCCESS) return "?";
  std::string s(n, '\0');
  clGetPlatformInfo(p, what, n, s.data(), nullptr);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

std::string device_str(cl_device_id d, cl_device_info what) {
  size_t n = 0;
  if (clGetDeviceInfo(d, what, 0, nullptr, &n) != CL_SUCCESS) return "?";
  std::string s(n, '\0');
  clGetDeviceInfo(d, what, n, s.data(), nullptr);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

}  // namespace

int info_main(const std::vector<std::string>& argv) {
  if (help_requested(argv)) {
    std::printf("usage: pony info\nPrints the build type, SIMD flags, thread count and OpenCL devices.\n");
    return 0;
  }
  Args args(argv, {}, {}, "info");
  args.reject_positional();
#ifdef NDEBUG
  const char* build = "Release";
#else
  const char* build = "Debug";
#endif
  std::printf("ponymation %s\n", PONY_VERSION);
  std::printf("build:    %s, %s, scalar float (gradcheck in double)\n", build, __VERSION__);
  std::printf("simd:    %s\n", simd_flags().c_str());
  std::printf("threads:  %d (PONY_THREADS to change)\n", ThreadPool::global().size());

  cl_uint np = 0;
  cl_int err = clGetPlatformIDs(0, nullptr, &np);
  if (err != CL_SUCCESS || np == 0) {
    std::printf("opencl:   no platform found (error %d); install pocl-opencl-icd (scripts/setup)\n", err);
    return 0;
  }
  std::vector<cl_platform_id> ps(np);
  clGetPlatformIDs(np, ps.data(), nullptr);
  std::printf("opencl:   %u platform(s)\n", np);
  for (cl_uint i = 0; i < np; ++i) {
    std::printf("  platform %u: %s (%s)\n", i, platform_str(ps[i], CL_PLATFORM_NAME).c_str(),
                platform_str(ps[i], CL_PLATFORM_VERSION).c_str());
    cl_uint nd = 0;
    if (clGetDeviceIDs(ps[i], CL_DEVICE_TYPE_ALL, 0, nullptr, &nd) != CL_SUCCESS || nd == 0) {
      std::printf("    no devices\n");
      continue;
    }
    std::vector<cl_device_id> ds(nd);
    clGetDeviceIDs(ps[i], CL_DEVICE_TYPE_ALL, nd, ds.data(), nullptr);
    for (cl_uint k = 0; k < nd; ++k) {
      cl_uint cu = 0;
      cl_ulong mem = 0;
      clGetDeviceInfo(ds[k], CL_DEVICE_MAX_COMPUTE_UNITS, sizeof(cu), &cu, nullptr);
      clGetDeviceInfo(ds[k], CL_DEVICE_GLOBAL_MEM_SIZE, sizeof(mem), &mem, nullptr);
      std::printf("    device %u: %s, %s, %u compute units, %.1f GiB\n", k, device_str(ds[k], CL_DEVICE_NAME).c_str(),
                  device_str(ds[k], CL_DEVICE_VERSION).c_str(), cu, double(mem) / (1 << 30));
    }
  }
  return 0;
}

}  // namespace pony::cli

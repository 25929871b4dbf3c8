// opencl_runtime.cpp: device discovery, the once-per-process program build, buffers and launches.
#include "render/opencl_runtime.h"

#include <cstdlib>
#include <memory>

#include "autodiff/error.h"
#include "render_kernels/common_cl.h"
#include "render_kernels/raster_cl.h"
#include "render_kernels/silhouette_cl.h"

PONY_NS_BEGIN

namespace {

std::once_flag g_once;
std::unique_ptr<ClRuntime> g_runtime;
std::string g_reason;

std::string device_info(cl_device_id d, cl_device_info what) {
  size_t n = 0;
  if (clGetDeviceInfo(d, what, 0, nullptr, &n) != CL_SUCCESS) return "?";
  std::string s(n, '\0');
  clGetDeviceInfo(d, what, n, s.data(), nullptr);
  while (!s.empty() && s.back() == '\0') s.pop_back();
  return s;
}

}  // namespace

void cl_check(cl_int err, const char* what) {
  if (err != CL_SUCCESS) throw_error(what, ": OpenCL error ", err);
}

bool ClRuntime::init(std::string& why) {
  const char* env = std::getenv("PONY_OPENCL");
  if (env && std::string(env) == "0") {
    why = "disabled by PONY_OPENCL=0";
    return false;
  }
  cl_uint np = 0;
  if (clGetPlatformIDs(0, nullptr, &np) != CL_SUCCESS || np == 0) {
    why = "no OpenCL platform (install pocl-opencl-icd)";
    return false;
  }
  std::vector<cl_platform_id> plats(np);
  clGetPlatformIDs(np, plats.data(), nullptr);
  for (cl_platform_id p : plats) {
    cl_uint nd = 0;
    if (clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, 1, &device_, &nd) == CL_SUCCESS && nd > 0) break;
    device_ = nullptr;
  }
  if (!device_) {
    why = "no OpenCL device on any platform";
    return false;
  }
#ifdef PONY_DOUBLE
  if (device_info(device_, CL_DEVICE_EXTENSIONS).find("cl_khr_fp64") == std::string::npos) {
    why = "the OpenCL device has no cl_khr_fp64 (needed by the double build)";
    return false;
  }
#endif
  device_name_ = device_info(device_, CL_DEVICE_NAME);
  cl_int err = 0;
  ctx_ = clCreateContext(nullptr, 1, &device_, nullptr, nullptr, &err);
  if (err != CL_SUCCESS) {
    why = "clCreateContext failed with " + std::to_string(err);
    return false;
  }
  queue_ = clCreateCommandQueue(ctx_, device_, 0, &err);
  if (err != CL_SUCCESS) {
    why = "clCreateCommandQueue failed with " + std::to_string(err);
    return false;
  }
  const char* srcs[] = {kcommon_cl, kraster_cl, ksilhouette_cl};
  program_ = clCreateProgramWithSource(ctx_, 3, srcs, nullptr, &err);
  if (err != CL_SUCCESS) {
    why = "clCreateProgramWithSource failed with " + std::to_string(err);
    return false;
  }
#ifdef PONY_DOUBLE
  const char* opts = "-cl-std=CL1.2 -DREAL_IS_DOUBLE=1";
#else
  const char* opts = "-cl-std=CL1.2 -DREAL_IS_DOUBLE=0 -cl-fp32-correctly-rounded-divide-sqrt";
#endif
  err = clBuildProgram(program_, 1, &device_, opts, nullptr, nullptr);
  if (err != CL_SUCCESS) {
    size_t n = 0;
    clGetProgramBuildInfo(program_, device_, CL_PROGRAM_BUILD_LOG, 0, nullptr, &n);
    std::string log(n, '\0');
    clGetProgramBuildInfo(program_, device_, CL_PROGRAM_BUILD_LOG, n, log.data(), nullptr);
    // A build failure is a bug in our kernels, not a missing device: report it loudly.
    throw_error("render: OpenCL program build failed (", err, "):\n", log);
  }
  return true;
}

ClRuntime::~ClRuntime() {
  for (auto& [name, k] : kernels_) clReleaseKernel(k);
  if (program_) clReleaseProgram(program_);
  if (queue_) clReleaseCommandQueue(queue_);
  if (ctx_) clReleaseContext(ctx_);
}

ClRuntime* ClRuntime::get() {
  std::call_once(g_once, [] {
    std::unique_ptr<ClRuntime> rt(new ClRuntime());
    std::string why;
    if (rt->init(why))
      g_runtime = std::move(rt);
    else
      g_reason = why;
  });
  return g_runtime.get();
}

std::string ClRuntime::unavailable_reason() {
  get();
  return g_reason;
}

ClRuntime& ClRuntime::require(const char* op) {
  ClRuntime* rt = get();
  if (!rt) throw_error(op, ": the OpenCL backend was requested but is unavailable: ", g_reason,
                       " (use the C++ backend, RasterBackend::kCpu)");
  return *rt;
}

cl_kernel ClRuntime::kernel(const char* name) {
  for (auto& [n, k] : kernels_)
    if (n == name) return k;
  cl_int err = 0;
  cl_kernel k = clCreateKernel(program_, name, &err);
  cl_check(err, name);
  kernels_.emplace_back(name, k);
  return k;
}

ClBuffer::ClBuffer(ClRuntime& rt, const void* host, size_t bytes, bool writable) : rt_(rt), bytes_(bytes) {
  cl_int err = 0;
  // An empty buffer is not allowed: give zero-sized inputs one dummy element.
  static thread_local double dummy[8];
  if (bytes == 0) {
    host = dummy;
    bytes = bytes_ = sizeof(dummy);
  }
  mem_ = clCreateBuffer(rt.context(), (writable ? CL_MEM_READ_WRITE : CL_MEM_READ_ONLY) | CL_MEM_USE_HOST_PTR, bytes,
                        const_cast<void*>(host), &err);
  cl_check(err, "clCreateBuffer");
}

ClBuffer::~ClBuffer() {
  if (mem_) clReleaseMemObject(mem_);
}

void ClBuffer::sync_to_host() {
  cl_int err = 0;
  void* p = clEnqueueMapBuffer(rt_.queue(), mem_, CL_TRUE, CL_MAP_READ, 0, bytes_, 0, nullptr, nullptr, &err);
  cl_check(err, "clEnqueueMapBuffer");
  cl_check(clEnqueueUnmapMemObject(rt_.queue(), mem_, p, 0, nullptr, nullptr), "clEnqueueUnmapMemObject");
  cl_check(clFinish(rt_.queue()), "clFinish");
}

void cl_run(ClRuntime& rt, cl_kernel k, size_t items) {
  if (items == 0) return;
  // One work-item per work-group: each item is a whole tile with explicit vectors, and PoCL's
  // work-group loops would only replicate its private tile buffers.
  const size_t local = 1;
  cl_check(clEnqueueNDRangeKernel(rt.queue(), k, 1, nullptr, &items, &local, 0, nullptr, nullptr),
           "clEnqueueNDRangeKernel");
  cl_check(clFinish(rt.queue()), "clFinish");
}

PONY_NS_END

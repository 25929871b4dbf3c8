// opencl_runtime.h: the process-wide OpenCL device, context, queue and render program.
//
// The first use picks the first GPU-or-CPU device of the first platform that has one (PoCL's CPU
// device here), builds the embedded kernels (render/kernels/*.cl) once per process for the
// library's precision (-DREAL_IS_DOUBLE), and keeps them; PoCL caches the compiled binary on disk
// (POCL_CACHE_DIR, default ~/.cache/pocl), so later processes start in ~25 ms. Launches are
// serialised by a mutex (kernel arguments are shared state). Buffers wrap host memory
// (CL_MEM_USE_HOST_PTR), which PoCL's CPU device uses in place.
#pragma once
#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include <cstddef>
#include <mutex>
#include <string>
#include <vector>

#include "autodiff/scalar.h"

PONY_NS_BEGIN

class ClRuntime {
 public:
  // The runtime, or nullptr when no OpenCL device exists (the reason is in unavailable_reason()).
  static ClRuntime* get();
  // The runtime, or throws pony::Error naming `op` and the reason.
  static ClRuntime& require(const char* op);
  static std::string unavailable_reason();

  cl_kernel kernel(const char* name);  // owned by the runtime
  cl_command_queue queue() const { return queue_; }
  cl_context context() const { return ctx_; }
  std::mutex& launch_mutex() { return mu_; }
  const std::string& device_name() const { return device_name_; }

  ~ClRuntime();

 private:
  ClRuntime() = default;
  bool init(std::string& why);
  cl_device_id device_ = nullptr;
  cl_context ctx_ = nullptr;
  cl_command_queue queue_ = nullptr;
  cl_program program_ = nullptr;
  std::vector<std::pair<std::string, cl_kernel>> kernels_;
  std::string device_name_;
  std::mutex mu_;
};

// A buffer over host memory, released on destruction.
class ClBuffer {
 public:
  ClBuffer(ClRuntime& rt, const void* host, size_t bytes, bool writable);
  ~ClBuffer();
  ClBuffer(const ClBuffer&) = delete;
  ClBuffer& operator=(const ClBuffer&) = delete;
  cl_mem mem() const { return mem_; }
  // Makes the device's writes visible in host memory (blocking map + unmap).
  void sync_to_host();

 private:
  ClRuntime& rt_;
  cl_mem mem_ = nullptr;
  size_t bytes_ = 0;
};

// Throws pony::Error "<what>: OpenCL error <code>" unless err == CL_SUCCESS.
void cl_check(cl_int err, const char* what);

// Sets kernel arguments in order: cl_mem, int or real scalars.
inline void cl_arg(cl_kernel k, cl_uint i, const ClBuffer& b) {
  cl_mem m = b.mem();
  cl_check(clSetKernelArg(k, i, sizeof(cl_mem), &m), "clSetKernelArg");
}
template <class T>
void cl_arg(cl_kernel k, cl_uint i, const T& v) {
  cl_check(clSetKernelArg(k, i, sizeof(T), &v), "clSetKernelArg");
}
template <class... A>
void cl_args(cl_kernel k, const A&... a) {
  cl_uint i = 0;
  (cl_arg(k, i++, a), ...);
}
// Runs a 1-D kernel over `items` work-items and waits for it.
void cl_run(ClRuntime& rt, cl_kernel k, size_t items);

PONY_NS_END

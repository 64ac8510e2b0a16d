// The OpenCL layer: platform and device discovery, device choice, one context and queue,
// programs built once per (source, options) and cached, and CL_CHECK for every cl call.
#pragma once
#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "util/error.hpp"

namespace wmscene::ocl {

// Thrown when OpenCL is unavailable or a call fails; the message holds the call's text and
// the error name.
class OclError : public util::Error {
 public:
  OclError(const std::string& what, cl_int code);
  cl_int code() const { return code_; }

 private:
  cl_int code_;
};

const char* error_name(cl_int code);

#define CL_CHECK(call)                                                        \
  do {                                                                        \
    const cl_int wmscene_cl_err_ = (call);                                    \
    if (wmscene_cl_err_ != CL_SUCCESS) throw ::wmscene::ocl::OclError(#call, wmscene_cl_err_); \
  } while (0)

struct DeviceInfo {
  int platform = 0, device = 0;  // indices as listed
  int flat_index = 0;            // N of --device opencl:N (all devices of all platforms)
  std::string platform_name, device_name, version, type;
  std::string driver;  // CL_DRIVER_VERSION (part of the key a tuning is stored under)
  cl_uint compute_units = 0;
  cl_ulong global_mem = 0, max_alloc = 0;
  cl_ulong local_mem = 0;       // CL_DEVICE_LOCAL_MEM_SIZE
  size_t max_work_group = 0;    // CL_DEVICE_MAX_WORK_GROUP_SIZE
  bool host_unified = true;     // CL_DEVICE_HOST_UNIFIED_MEMORY (false: the device has its own memory)
  cl_platform_id platform_id = nullptr;
  cl_device_id device_id = nullptr;
};

// Every device of every platform; empty when there is no platform (no ICD, no driver).
std::vector<DeviceInfo> list_devices();
// Human-readable listing for `runtime --list-devices`.
std::string describe_devices();

// Embedded kernels/*.cl by file name ("gabor.cl"); Error when absent.
const std::string& kernel_source(const std::string& file);

// A context + in-order queue on one device, with a program cache.
class Context {
 public:
  explicit Context(const DeviceInfo& dev);
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const DeviceInfo& device() const { return dev_; }
  cl_context context() const { return ctx_; }
  cl_command_queue queue() const { return queue_; }

  // Builds (once) the program of kernels/<file> with the given -D options; on a failed
  // build throws OclError whose message carries the compiler log.
  cl_program program(const std::string& file, const std::string& options);
  // A new kernel object from a cached program (caller releases through Kernel).
  cl_kernel kernel(const std::string& file, const std::string& options, const std::string& name);

 private:
  DeviceInfo dev_;
  cl_context ctx_ = nullptr;
  cl_command_queue queue_ = nullptr;
  std::mutex mu_;
  std::map<std::string, cl_program> programs_;
};

// Owned cl_mem / cl_kernel.
class Buffer {
 public:
  Buffer() = default;
  Buffer(Context& ctx, cl_mem_flags flags, size_t bytes);
  ~Buffer();
  Buffer(Buffer&& o) noexcept : mem_(o.mem_), bytes_(o.bytes_) { o.mem_ = nullptr; }
  Buffer& operator=(Buffer&& o) noexcept;
  cl_mem get() const { return mem_; }
  size_t bytes() const { return bytes_; }

 private:
  cl_mem mem_ = nullptr;
  size_t bytes_ = 0;
};

class Kernel {
 public:
  Kernel() = default;
  explicit Kernel(cl_kernel k) : k_(k) {}
  ~Kernel();
  Kernel(Kernel&& o) noexcept : k_(o.k_) { o.k_ = nullptr; }
  Kernel& operator=(Kernel&& o) noexcept;
  cl_kernel get() const { return k_; }
  template <class T>
  Kernel& arg(cl_uint i, const T& v) {
    CL_CHECK(clSetKernelArg(k_, i, sizeof(T), &v));
    return *this;
  }
  Kernel& arg(cl_uint i, const Buffer& b) { return arg(i, b.get()); }

 private:
  cl_kernel k_ = nullptr;
};

}  // namespace wmscene::ocl

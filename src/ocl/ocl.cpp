#include "ocl/ocl.hpp"

#include <sstream>

namespace wmscene::ocl {

const std::map<std::string, std::string>& embedded_kernels();  // generated

const char* error_name(cl_int code) {
  switch (code) {
#define E(x) case x: return #x;
    E(CL_DEVICE_NOT_FOUND) E(CL_DEVICE_NOT_AVAILABLE) E(CL_COMPILER_NOT_AVAILABLE)
    E(CL_MEM_OBJECT_ALLOCATION_FAILURE) E(CL_OUT_OF_RESOURCES) E(CL_OUT_OF_HOST_MEMORY)
    E(CL_BUILD_PROGRAM_FAILURE) E(CL_INVALID_VALUE) E(CL_INVALID_DEVICE) E(CL_INVALID_CONTEXT)
    E(CL_INVALID_COMMAND_QUEUE) E(CL_INVALID_MEM_OBJECT) E(CL_INVALID_BUILD_OPTIONS)
    E(CL_INVALID_PROGRAM) E(CL_INVALID_PROGRAM_EXECUTABLE) E(CL_INVALID_KERNEL_NAME)
    E(CL_INVALID_KERNEL) E(CL_INVALID_ARG_INDEX) E(CL_INVALID_ARG_VALUE) E(CL_INVALID_ARG_SIZE)
    E(CL_INVALID_KERNEL_ARGS) E(CL_INVALID_WORK_DIMENSION) E(CL_INVALID_WORK_GROUP_SIZE)
    E(CL_INVALID_WORK_ITEM_SIZE) E(CL_INVALID_GLOBAL_OFFSET) E(CL_INVALID_BUFFER_SIZE)
    E(CL_INVALID_GLOBAL_WORK_SIZE) E(CL_INVALID_PLATFORM)
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR";
#undef E
    default: return "CL error";
  }
}

OclError::OclError(const std::string& what, cl_int code)
    : util::Error("OpenCL: " + what + " failed: " + error_name(code) + " (" + std::to_string(code) + ")"),
      code_(code) {}

namespace {
std::string platform_str(cl_platform_id p, cl_platform_info what) {
  size_t n = 0;
  if (clGetPlatformInfo(p, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return "";
  std::string s(n, '\0');
  clGetPlatformInfo(p, what, n, s.data(), nullptr);
  s.resize(n - 1);
  return s;
}
std::string device_str(cl_device_id d, cl_device_info what) {
  size_t n = 0;
  if (clGetDeviceInfo(d, what, 0, nullptr, &n) != CL_SUCCESS || n == 0) return "";
  std::string s(n, '\0');
  clGetDeviceInfo(d, what, n, s.data(), nullptr);
  s.resize(n - 1);
  return s;
}
}  // namespace

std::vector<DeviceInfo> list_devices() {
  std::vector<DeviceInfo> out;
  cl_uint np = 0;
  if (clGetPlatformIDs(0, nullptr, &np) != CL_SUCCESS || np == 0) return out;
  std::vector<cl_platform_id> plats(np);
  if (clGetPlatformIDs(np, plats.data(), nullptr) != CL_SUCCESS) return out;
  for (cl_uint p = 0; p < np; ++p) {
    cl_uint nd = 0;
    if (clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, 0, nullptr, &nd) != CL_SUCCESS || nd == 0) continue;
    std::vector<cl_device_id> devs(nd);
    clGetDeviceIDs(plats[p], CL_DEVICE_TYPE_ALL, nd, devs.data(), nullptr);
    for (cl_uint d = 0; d < nd; ++d) {
      DeviceInfo info;
      info.platform = static_cast<int>(p);
      info.device = static_cast<int>(d);
      info.flat_index = static_cast<int>(out.size());
      info.platform_id = plats[p];
      info.device_id = devs[d];
      info.platform_name = platform_str(plats[p], CL_PLATFORM_NAME);
      info.device_name = device_str(devs[d], CL_DEVICE_NAME);
      info.version = device_str(devs[d], CL_DEVICE_VERSION);
      cl_device_type t = 0;
      clGetDeviceInfo(devs[d], CL_DEVICE_TYPE, sizeof t, &t, nullptr);
      info.type = (t & CL_DEVICE_TYPE_GPU) ? "GPU" : (t & CL_DEVICE_TYPE_CPU) ? "CPU" : "other";
      clGetDeviceInfo(devs[d], CL_DEVICE_MAX_COMPUTE_UNITS, sizeof info.compute_units, &info.compute_units, nullptr);
      clGetDeviceInfo(devs[d], CL_DEVICE_GLOBAL_MEM_SIZE, sizeof info.global_mem, &info.global_mem, nullptr);
      clGetDeviceInfo(devs[d], CL_DEVICE_MAX_MEM_ALLOC_SIZE, sizeof info.max_alloc, &info.max_alloc, nullptr);
      info.driver = device_str(devs[d], CL_DRIVER_VERSION);
      clGetDeviceInfo(devs[d], CL_DEVICE_LOCAL_MEM_SIZE, sizeof info.local_mem, &info.local_mem, nullptr);
      clGetDeviceInfo(devs[d], CL_DEVICE_MAX_WORK_GROUP_SIZE, sizeof info.max_work_group, &info.max_work_group, nullptr);
      cl_bool unified = CL_TRUE;
      clGetDeviceInfo(devs[d], CL_DEVICE_HOST_UNIFIED_MEMORY, sizeof unified, &unified, nullptr);
      info.host_unified = unified == CL_TRUE;
      out.push_back(info);
    }
  }
  return out;
}

std::string describe_devices() {
  const auto devs = list_devices();
  std::ostringstream s;
  if (devs.empty()) {
    s << "no OpenCL platform found (install an ICD, e.g. the Debian package pocl-opencl-icd); "
         "--device auto uses the scalar path\n";
    return s.str();
  }
  int last_platform = -1;
  for (const auto& d : devs) {
    if (d.platform != last_platform) {
      s << "platform " << d.platform << ": " << d.platform_name << "\n";
      last_platform = d.platform;
    }
    s << "  opencl:" << d.flat_index << "  " << d.type << "  " << d.device_name << "  (" << d.version
      << ", driver " << d.driver << ", " << d.compute_units << " compute units, " << (d.global_mem >> 20) << " MiB)\n";
  }
  return s.str();
}

const std::string& kernel_source(const std::string& file) {
  const auto& k = embedded_kernels();
  auto it = k.find(file);
  if (it == k.end()) throw util::Error("OpenCL: no embedded kernel source named " + file);
  return it->second;
}

Context::Context(const DeviceInfo& dev) : dev_(dev) {
  cl_int err = CL_SUCCESS;
  ctx_ = clCreateContext(nullptr, 1, &dev_.device_id, nullptr, nullptr, &err);
  if (err != CL_SUCCESS) throw OclError("clCreateContext", err);
  queue_ = clCreateCommandQueue(ctx_, dev_.device_id, 0, &err);
  if (err != CL_SUCCESS) {
    clReleaseContext(ctx_);
    throw OclError("clCreateCommandQueue", err);
  }
}

Context::~Context() {
  for (auto& [k, p] : programs_) clReleaseProgram(p);
  if (queue_) clReleaseCommandQueue(queue_);
  if (ctx_) clReleaseContext(ctx_);
}

cl_program Context::program(const std::string& file, const std::string& options) {
  std::lock_guard<std::mutex> lock(mu_);
  const std::string key = file + "|" + options;
  auto it = programs_.find(key);
  if (it != programs_.end()) return it->second;
  const std::string& src = kernel_source(file);
  const char* text = src.c_str();
  const size_t len = src.size();
  cl_int err = CL_SUCCESS;
  cl_program prog = clCreateProgramWithSource(ctx_, 1, &text, &len, &err);
  if (err != CL_SUCCESS) throw OclError("clCreateProgramWithSource(" + file + ")", err);
  err = clBuildProgram(prog, 1, &dev_.device_id, options.c_str(), nullptr, nullptr);
  if (err != CL_SUCCESS) {
    size_t n = 0;
    clGetProgramBuildInfo(prog, dev_.device_id, CL_PROGRAM_BUILD_LOG, 0, nullptr, &n);
    std::string log(n, '\0');
    if (n > 0) clGetProgramBuildInfo(prog, dev_.device_id, CL_PROGRAM_BUILD_LOG, n, log.data(), nullptr);
    clReleaseProgram(prog);
    throw OclError("clBuildProgram(" + file + ", \"" + options + "\")\n--- build log ---\n" + log, err);
  }
  programs_[key] = prog;
  return prog;
}

cl_kernel Context::kernel(const std::string& file, const std::string& options, const std::string& name) {
  cl_program prog = program(file, options);
  cl_int err = CL_SUCCESS;
  cl_kernel k = clCreateKernel(prog, name.c_str(), &err);
  if (err != CL_SUCCESS) throw OclError("clCreateKernel(" + file + ":" + name + ")", err);
  return k;
}

Buffer::Buffer(Context& ctx, cl_mem_flags flags, size_t bytes) : bytes_(bytes) {
  cl_int err = CL_SUCCESS;
  mem_ = clCreateBuffer(ctx.context(), flags, bytes == 0 ? 1 : bytes, nullptr, &err);
  if (err != CL_SUCCESS) throw OclError("clCreateBuffer(" + std::to_string(bytes) + " bytes)", err);
}
Buffer::~Buffer() {
  if (mem_) clReleaseMemObject(mem_);
}
Buffer& Buffer::operator=(Buffer&& o) noexcept {
  if (this != &o) {
    if (mem_) clReleaseMemObject(mem_);
    mem_ = o.mem_;
    bytes_ = o.bytes_;
    o.mem_ = nullptr;
  }
  return *this;
}
Kernel::~Kernel() {
  if (k_) clReleaseKernel(k_);
}
Kernel& Kernel::operator=(Kernel&& o) noexcept {
  if (this != &o) {
    if (k_) clReleaseKernel(k_);
    k_ = o.k_;
    o.k_ = nullptr;
  }
  return *this;
}

}  // namespace wmscene::ocl

#include "features/extract.hpp"
#include "features/keypoints.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/timer.hpp"
#ifdef WMSCENE_HAVE_OPENCL
#include "features/ocl_engine.hpp"
#endif

namespace wmscene::features {

#ifndef WMSCENE_HAVE_OPENCL
class OclEngine {};  // built without OpenCL: never constructed
#endif

Extractor::Extractor(const FeatureParams& params, const DeviceSpec& device, [[maybe_unused]] const EngineTuning& tuning)
    : params_(params) {
  params_.Check();
  // Keypoint units: OpenCV's ORB on the CPU, whatever the device (no OpenCL twin).
  if (device.kind == DeviceSpec::Kind::Scalar || params_.keypoint_units()) return;
#ifdef WMSCENE_HAVE_OPENCL
  const auto devs = ocl::list_devices();
  const bool must = device.kind == DeviceSpec::Kind::OpenCL;
  try {
    if (devs.empty()) throw util::InputError("--device " + device.str() + ": no OpenCL platform found (install pocl-opencl-icd or a GPU driver)");
    if (!OclEngine::supports(params_))
      throw util::InputError("--device " + device.str() + ": the OpenCL path does not cover " + params_.describe());
    const ocl::DeviceInfo* chosen = &devs.front();
    if (device.index >= 0) {
      if (device.index >= static_cast<int>(devs.size()))
        throw util::InputError("--device " + device.str() + ": there are only " + std::to_string(devs.size()) + " OpenCL devices (see runtime --list-devices)");
      chosen = &devs[static_cast<size_t>(device.index)];
    } else {
      for (const auto& d : devs)
        if (d.type == "GPU") { chosen = &d; break; }
    }
    engine_ = std::make_unique<OclEngine>(params_, *chosen, tuning);
  } catch (const std::exception& e) {
    if (must) throw;
    util::log().warn("OpenCL unavailable ({}); using the scalar path", e.what());
  }
#else
  if (device.kind == DeviceSpec::Kind::OpenCL)
    throw util::InputError("--device " + device.str() + ": this build has no OpenCL (configured with WMSCENE_OPENCL=OFF)");
  util::log().warn("built without OpenCL; using the scalar path");
#endif
}

Extractor::~Extractor() = default;
Extractor::Extractor(Extractor&&) noexcept = default;
Extractor& Extractor::operator=(Extractor&&) noexcept = default;

FrameFeatures Extractor::extract(const cv::Mat& frame, const std::string& what) {
  const cv::Mat bgr = to_bgr8(frame, what);
  WindowGrid::of(bgr.cols, bgr.rows, params_);  // size check with a clear message
  if (params_.keypoint_units()) {
    util::Stopwatch clock;
    FrameFeatures f = extract_keypoints(bgr, params_);
    times_ = StageTimes{};
    times_.total_ms = clock.ms();
    return f;
  }
#ifdef WMSCENE_HAVE_OPENCL
  if (engine_) return engine_->extract(bgr, &times_);
#endif
  util::Stopwatch clock;
  FrameFeatures f = extract_scalar(bgr, params_);
  times_ = StageTimes{};
  times_.total_ms = clock.ms();
  return f;
}

std::vector<FrameFeatures> Extractor::extract_batch(const std::vector<cv::Mat>& frames) {
  std::vector<cv::Mat> bgr;
  bgr.reserve(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    bgr.push_back(to_bgr8(frames[i], "frame " + std::to_string(i)));
    WindowGrid::of(bgr.back().cols, bgr.back().rows, params_);
  }
#ifdef WMSCENE_HAVE_OPENCL
  if (engine_) return engine_->extract_batch(bgr);
#endif
  std::vector<FrameFeatures> out;
  for (const auto& f : bgr) out.push_back(params_.keypoint_units() ? extract_keypoints(f, params_) : extract_scalar(f, params_));
  return out;
}

std::string Extractor::tuning_source() const {
#ifdef WMSCENE_HAVE_OPENCL
  if (engine_) return engine_->tuning().source;
#endif
  return params_.keypoint_units() ? "cpu (OpenCV ORB)" : "scalar";
}

std::string Extractor::device_name() const {
#ifdef WMSCENE_HAVE_OPENCL
  if (engine_) return engine_->device_name();
#endif
  return params_.keypoint_units() ? "cpu (OpenCV ORB)" : "scalar";
}

}  // namespace wmscene::features

// The OpenCL feature path (kernels/features.cl, kernels/gabor.cl). Internal to features/.
#pragma once
#include <memory>
#include <vector>

#include "features/extract.hpp"
#include "features/tuning.hpp"
#include "ocl/ocl.hpp"

namespace wmscene::features {

class OclEngine {
 public:
  // Builds every program it needs now, so a kernel that fails to build fails here (a tuning
  // from a file that does not build, or asks for more than the device allows, gives the
  // defaults and a warning instead).
  OclEngine(const FeatureParams& params, const ocl::DeviceInfo& device, const EngineTuning& tuning = {});
  // On a shared context (its program cache serves every engine on it): the tuner.
  OclEngine(const FeatureParams& params, std::shared_ptr<ocl::Context> ctx, const EngineTuning& tuning);
  ~OclEngine();
  // bgr8: continuous 8-bit BGR. times (optional): per-stage times, measured by waiting for
  // the queue after each stage.
  FrameFeatures extract(const cv::Mat& bgr8, StageTimes* times);
  std::vector<FrameFeatures> extract_batch(const std::vector<cv::Mat>& bgr8);
  std::string device_name() const;

  // The tuning in use and where it came from (with the warning, if any, of the last lookup).
  const TuningLookup& tuning() const;
  // The key of this device for a frame size.
  DeviceKey key(int width, int height) const;

  // The path declines (returns false) for parameters it does not cover; the Extractor then
  // uses the scalar path for them.
  static bool supports(const FeatureParams& params);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace wmscene::features

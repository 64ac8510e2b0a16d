// The OpenCL feature path (kernels/features.cl, kernels/gabor.cl). Internal to features/.
#pragma once
#include <memory>
#include <vector>

#include "features/extract.hpp"
#include "ocl/ocl.hpp"

namespace wmscene::features {

class OclEngine {
 public:
  // Builds every program it needs now, so a kernel that fails to build fails here.
  OclEngine(const FeatureParams& params, const ocl::DeviceInfo& device);
  ~OclEngine();
  // bgr8: continuous 8-bit BGR. times (optional): per-stage times, measured by waiting for
  // the queue after each stage.
  FrameFeatures extract(const cv::Mat& bgr8, StageTimes* times);
  std::vector<FrameFeatures> extract_batch(const std::vector<cv::Mat>& bgr8);
  std::string device_name() const;

  // The path declines (returns false) for parameters it does not cover; the Extractor then
  // uses the scalar path for them.
  static bool supports(const FeatureParams& params);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace wmscene::features

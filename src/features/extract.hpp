// Feature extraction: the scalar reference path, the OpenCL path, and the Extractor that
// picks one (--device auto|opencl|opencl:N|scalar) and runs single frames or batches.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "features/feature_set.hpp"
#include "features/params.hpp"
#include "features/tuning.hpp"

namespace wmscene::features {

// Any 8-bit grey/BGR/BGRA or 16-bit frame as 8-bit BGR (grey expanded, 16-bit scaled by
// 1/257, alpha dropped). what names the frame in errors (InputError for empty or odd types).
cv::Mat to_bgr8(const cv::Mat& frame, const std::string& what);

// The frame the features describe (both paths describe this frame): bgr8 itself for
// colour_norm none; otherwise each channel value v -> round(128 v / max(m, 1)) saturated to
// 255, where m is, for grey-world, the frame's mean of that channel (in double), and for local
// its mean over the square of radius local_norm_radius around the pixel, clipped at the edges
// (Retinex-style: light that falls off across the frame and vignetting cancel too;
// docs/features.md).
cv::Mat normalise_colour(const cv::Mat& bgr8, const FeatureParams& params);
// The local normalisation's radius: kLocalNormRadius of the frame's shorter side, at least 1.
constexpr double kLocalNormRadius = 0.25;
int local_norm_radius(int rows, int cols);

// Scalar reference path: plain single-threaded C++ of the definition, double precision.
FrameFeatures extract_scalar(const cv::Mat& frame, const FeatureParams& params);

// A window's counts in ascending bin order (the pixels of its centre's segment) scaled to sum to
// target (N^2) by the largest-remainder rule (ties: the earlier bin), so a segment-aware
// histogram has the same total as a full window's and the distance and its bounds stay as
// they are. Both paths call it.
void rescale_counts(uint16_t* counts, size_t n, int target);
// The largest-remainder rule itself: out[i] = floor(counts[i] * target / total), then one more to
// the largest remainders (ties: the earlier index) until out sums to target (total > 0). When
// total > target some out[i] may be 0.
void apportion(const uint64_t* counts, size_t n, uint64_t target, uint64_t* out);

// Per-pixel HSV bins (CV_16U) and the grey image (CV_64F) of an 8-bit BGR frame.
void hsv_bins_and_grey(const cv::Mat& bgr8, const FeatureParams& params, cv::Mat& bins, cv::Mat& grey);

struct DeviceSpec {
  enum class Kind { Auto, OpenCL, Scalar };
  Kind kind = Kind::Auto;
  int index = -1;  // opencl:N; -1 = first device (preferring a GPU)
  // Parses auto|opencl|opencl:N|scalar; InputError naming --device otherwise.
  static DeviceSpec parse(const std::string& text);
  std::string str() const;
};

struct StageTimes {
  double upload_ms = 0, prepare_ms = 0, hist_ms = 0, gabor_ms = 0, texture_ms = 0,
         download_ms = 0, total_ms = 0;
};

class OclEngine;  // the OpenCL path (extract_ocl.cpp)

class Extractor {
 public:
  // auto: OpenCL when a platform and device exist and the kernels build, else scalar with
  // one warning. opencl / opencl:N: an Error when it cannot start. tuning: the OpenCL
  // engine's (by default the device's entry in the user's tuning file, the shipped table or
  // the defaults; logged "tuned" / "default").
  Extractor(const FeatureParams& params, const DeviceSpec& device, const EngineTuning& tuning = {});
  ~Extractor();
  Extractor(Extractor&&) noexcept;
  Extractor& operator=(Extractor&&) noexcept;

  FrameFeatures extract(const cv::Mat& frame, const std::string& what = "frame");
  // Many frames; on the OpenCL path the next frame's upload and compute are queued while the
  // host packs the previous frame's results.
  std::vector<FrameFeatures> extract_batch(const std::vector<cv::Mat>& frames);

  bool uses_opencl() const { return engine_ != nullptr; }
  std::string device_name() const;
  // Where the OpenCL engine's tuning came from ("file PATH", "shipped table[, CPU]", "fixed",
  // "default"); "scalar" on the scalar path.
  std::string tuning_source() const;
  const FeatureParams& params() const { return params_; }
  // Stage times of the last extract() call (OpenCL path: device-side events).
  const StageTimes& last_times() const { return times_; }

 private:
  FeatureParams params_;
  std::unique_ptr<OclEngine> engine_;
  StageTimes times_;
};

}  // namespace wmscene::features

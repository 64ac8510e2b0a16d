// The tuner of the OpenCL feature engine (bench-features --tune).
//
// Search: coordinate-wise exhaustive over a pruned grid per kernel group (tuning_candidates):
// the Gabor passes (vector width x band rows, then the work-group shapes), the histograms
// (private lanes x group size, and the local-memory variant), the window texture, prepare.
// Each group's candidates are tried with the other groups at their best so far and judged by
// their own stage's time (median over timing_frames frames, each stage waited for); a candidate
// must beat the group's best by 3% to replace it (the cores are shared: noise). Before it is
// timed, every candidate's features on the check frame are compared with the scalar path's
// (histograms identical, texture within 1e-5): a candidate that differs, or fails to build or
// run, is discarded and logged. Finally the best and the defaults are timed interleaved on
// whole frames; the defaults are kept unless the best is faster. The budget is checked before
// each candidate.
#pragma once
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "features/params.hpp"
#include "features/tuning.hpp"

namespace wmscene::features {

struct TuneOptions {
  FeatureParams params;      // the features tuned for (the default definition)
  int device_index = -1;     // opencl:N; -1: the Extractor's choice (a GPU first)
  double budget_s = 150;     // wall-clock budget of the whole search
  int timing_frames = 3;     // frames timed per candidate (median)
  int final_frames = 7;      // frames each of best and defaults, interleaved, at the end
  std::string file = default_tuning_path();  // where the best is stored ("": nowhere)
};

struct TuneResult {
  DeviceKey key;
  Tuning best;
  double default_ms = 0, tuned_ms = 0;  // whole frames (median of final_frames)
  int tried = 0, rejected = 0;
  bool budget_exhausted = false;
  double seconds = 0;
  std::vector<std::string> log;  // one line per candidate (and the rejections with why)
};

// Tunes on timing_frame (its size fixes the size class) and checks every candidate on
// check_frame against the scalar path; stores the best in options.file.
TuneResult tune_engine(const TuneOptions& options, const cv::Mat& timing_frame, const cv::Mat& check_frame);

}  // namespace wmscene::features

// The tuner of the OpenCL feature engine (bench-features --tune).
//
// Search: coordinate descent over a pruned grid (tuning_groups, tuning_candidates): one
// coordinate at a time, in order, the Gabor vector width, band rows, row-pass work-group
// shape, column-pass rows a work-item, block sums and work-group shape, the histogram lanes,
// work-group and local-memory variant, the window texture's one kernel, vector width and work-groups,
// prepare's shape; every value of the coordinate's grid is tried with the others at their best
// so far. A candidate and the best so far run in turn, a frame each, for timing_frames rounds
// (the first of the two alternating), so that both see the same load, and the candidate is
// judged by its own stage (gabor_sums, which moves work between two stages: the whole frame): the
// median over the rounds of its time over the best's in the same round must be below 0.97 to
// replace it (the cores may be shared, the machine's speed may drift: a round's pair shares it). Kernels
// whose tunables did not change reuse their programs (the context's cache), so a candidate
// costs the builds of the kernels it changes. Before it is timed, every candidate's features
// on the frame are compared with the scalar path's (histograms identical, texture within 1e-5):
// a candidate that differs, or fails to build or run, is discarded and logged. Finally the best
// and the defaults are timed in turn on whole frames; the defaults are kept unless the best is
// faster. The budget is checked before each candidate.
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
  int timing_frames = 5;     // rounds a candidate and the best so far are timed in (medians)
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

// Tunes on frame (its size fixes the size class; every candidate is checked on it against the
// scalar path first); stores the best in options.file.
TuneResult tune_engine(const TuneOptions& options, const cv::Mat& frame);

}  // namespace wmscene::features

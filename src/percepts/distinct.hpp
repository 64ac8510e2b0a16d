// Distinctive rows (issue 12, "chunks of distinctive matches"): a training window whose best
// matches lie in a few other training frames shows something those frames alone see (a door,
// a notice board), one whose matches are spread over many frames shows what every frame sees
// (wall, floor), or nothing in particular (noise: every frame matches it about equally badly).
// The window-level form of the document frequency that bag-of-words place recognition weighs
// words by, and of the ratio test of local-feature matching (ratio 1.25 with one frame allowed
// is Lowe's test at 0.8 between the two nearest frames).
//
// For row r of frame f: m_g(r) = the distance from r to the nearest row of frame g != f, d1(r) =
// min over g of m_g(r). The frames matching r are those with m_g(r) <= ratio x d1(r) (at least
// the nearest one); r is distinctive when they are at most max_df x (frames - 1), and at least 1.
// Exact (every pair of rows of different frames, the DESIGN.md distance), deterministic, and
// the same for any number of threads.
#pragma once
#include <cstdint>
#include <vector>

#include "features/feature_set.hpp"

namespace wmscene::percepts {

struct DistinctOptions {
  double ratio = 1.25;   // a frame matches a row within this multiple of its nearest other-frame row
  double max_df = 0.2;   // distinctive: matched by at most this share of the other frames
  int threads = 2;
  // Throws InputError naming the field.
  void Check() const;
};

// Per row of set: the number of other frames matching it (0 for a row whose frame is the only
// one). frame_of: per row, the frame index (>= 0). InputError on a size mismatch or a negative
// frame; util::Interrupted on a stop request (SIGINT / SIGTERM).
std::vector<int32_t> matching_frames(const features::FeatureSet& set, const std::vector<int32_t>& frame_of,
                                     const DistinctOptions& options);

// The largest number of matching frames a distinctive row may have among `frames` frames:
// max(1, floor(max_df x (frames - 1))).
int32_t distinct_limit(size_t frames, double max_df);

// The rows (ascending) whose count is in 1 .. distinct_limit(frames, max_df).
std::vector<size_t> distinct_rows(const std::vector<int32_t>& counts, size_t frames, double max_df);

}  // namespace wmscene::percepts

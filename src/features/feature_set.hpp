// Feature vectors of windows: sparse colour histograms (CSR) + dense texture.
// A window's colour value for bin b is hist_counts / window_pixels (exact integers inside,
// so histogram dot products can be computed exactly).
#pragma once
#include <cstdint>
#include <vector>

#include "features/params.hpp"

namespace wmscene::features {

// Features of a set of windows (one frame, or many frames stacked). Row r:
//   colour bins   hist_indices[hist_indptr[r] .. hist_indptr[r+1])  (ascending bin ids)
//   colour counts hist_counts[same range]  (pixels of the window in that bin, > 0)
//   texture       texture[r * texture_dims .. (r+1) * texture_dims)  (float, sums to 1 or 0)
struct FeatureSet {
  int hist_bins = 0;       // 10 000 by default
  int texture_dims = 0;    // T (40 for set I, 0 colour only)
  int window_pixels = 1;   // N * N: the divisor of the counts
  std::vector<int64_t> hist_indptr{0};  // rows + 1
  std::vector<int32_t> hist_indices;
  std::vector<uint16_t> hist_counts;
  std::vector<float> texture;

  size_t rows() const { return hist_indptr.size() - 1; }
  float hist_value(size_t k) const { return static_cast<float>(hist_counts[k]) / window_pixels; }
  const float* texture_row(size_t r) const { return texture.data() + r * texture_dims; }
  // Appends all rows of other (same hist_bins, texture_dims and window_pixels).
  void append(const FeatureSet& other);
  // A copy of the rows listed (in that order).
  FeatureSet subset(const std::vector<size_t>& rows) const;
  // Throws InputError naming the field when the arrays are inconsistent (shapes, bin
  // bounds, ascending order, NaN/inf texture).
  void Check(const std::string& where) const;
};

// Rows equal in every value (bins, counts and texture bits) as groups: of[r] is row r's group,
// first[g] the first row of group g; groups are numbered in order of their first row. With
// segment pooling every window of a segment has the same row, so the groups are the segments.
struct RowGroups {
  std::vector<size_t> first;
  std::vector<uint32_t> of;
};
RowGroups group_equal_rows(const FeatureSet& s);

// Features of one frame: the grid and one row per window in grid order; for keypoint units
// (features/keypoints.hpp) the frame's pixel grid and one row per keypoint, its position in points.
struct FrameFeatures {
  FeatureParams params;
  WindowGrid grid;
  FeatureSet set;
  std::vector<float> points;  // keypoint units: row r at (points[2 r], points[2 r + 1]) pixels; else empty
};

}  // namespace wmscene::features

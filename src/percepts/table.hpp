// The percept table: one entry per percept label 1..P.
#pragma once
#include <array>
#include <cstddef>
#include <vector>

#include "features/feature_set.hpp"

namespace wmscene::percepts {

struct PerceptInfo {
  int id = 0;                              // label 1..P
  size_t size = 0;                         // rows with this label
  std::vector<int> frames;                 // distinct frame ids of its rows, ascending
  std::array<double, 3> mean_bgr{0, 0, 0}; // mean of the rows' BGR means (0 when not given)
  size_t exemplar = 0;                     // the member closest to the members' mean vector
};

// labels: per row, 0 = unassigned, 1..P; frame_of: per row frame id (or empty: frames empty);
// bgr_mean: per row mean window colour (or empty). The exemplar is the member with the least
// DESIGN.md-style distance to the members' mean (L2 on the mean histogram + L1 on the mean
// texture; a medoid approximation, ties to the smaller row). Throws InputError on shape errors.
std::vector<PerceptInfo> percept_table(const features::FeatureSet& set, const std::vector<int>& labels,
                                       const std::vector<int>& frame_of,
                                       const std::vector<std::array<float, 3>>& bgr_mean);

}  // namespace wmscene::percepts

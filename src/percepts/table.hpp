// The percept table: one entry per percept label 1..P.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "features/feature_set.hpp"

namespace wmscene::percepts {

// A percept: what the percept stage finds and what a model stores (model::Percept is this).
struct Percept {
  int id = 0;                                  // label 1..P (the label in the database)
  std::string name;                            // percept_01, ... (renameable in a model)
  std::array<uint8_t, 3> bgr{128, 128, 128};   // display colour: the rounded mean colour of its windows
  int64_t size = 0;                            // rows with this label
  std::vector<int32_t> frames;                 // distinct frames of its rows, ascending
  int64_t exemplar = -1;                       // the member closest to the members' mean vector (-1: none)
};

// "percept_NN" for id NN (two digits at least): the name percept_table gives.
std::string default_percept_name(int id);

// labels: per row, 0 = unassigned, 1..P; frame_of: per row frame id (or empty: frames empty);
// bgr_mean: per row mean window colour (or empty: the display colour stays grey 128). The
// display colour is the members' mean colour rounded and clamped to 0..255. The exemplar is the
// member with the least DESIGN.md-style distance to the members' mean (L2 on the mean
// histogram + L1 on the mean texture; a medoid approximation, ties to the smaller row). Throws
// InputError on shape errors.
std::vector<Percept> percept_table(const features::FeatureSet& set, const std::vector<int>& labels,
                                   const std::vector<int>& frame_of, const std::vector<std::array<float, 3>>& bgr_mean);

}  // namespace wmscene::percepts

// The features file (DESIGN.md "Files"): root attributes format = "wmscene-features",
// format_version, grid_cols, grid_rows and the feature parameters; datasets hist_indptr,
// hist_indices, hist_values (float32 = count / N^2), texture (windows x T, float32).
#pragma once
#include <string>

#include "features/feature_set.hpp"
#include "util/h5.hpp"

namespace wmscene::features {

constexpr int kFeaturesFormatVersion = 1;

// Feature parameters as attributes of an HDF5 object (shared with the model file).
void write_params(hid_t obj, const FeatureParams& p);
FeatureParams read_params(hid_t obj, const std::string& where);

// Written atomically (temporary file + rename).
void write_features_file(const std::string& path, const FrameFeatures& f, const std::string& source);
// Validates every field; InputError naming the file and field otherwise.
FrameFeatures read_features_file(const std::string& path);

}  // namespace wmscene::features

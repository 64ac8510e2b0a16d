// The features file (DESIGN.md "Files"): root attributes format = "wmscene-features",
// format_version, grid_cols, grid_rows and the feature parameters; datasets hist_indptr,
// hist_indices, hist_values (float32 = count / N^2), texture (windows x T, float32).
#pragma once
#include <string>

#include "features/feature_set.hpp"
#include "util/h5.hpp"
#include "util/isolate.hpp"
#include "util/wire.hpp"

namespace wmscene::features {

constexpr int kFeaturesFormatVersion = 1;

// Feature parameters as attributes of an HDF5 object (shared with the model file).
void write_params(hid_t obj, const FeatureParams& p);
FeatureParams read_params(hid_t obj, const std::string& where);

// The fields of FeatureParams / FeatureSet in one order for both directions of util/wire.hpp
// (io: a wire::Writer with P const, or a wire::Reader). A new field is one line here (and one
// in write_params / read_params for the files).
template <class IO, class P>
void wire_fields(IO& io, P& p) {
  io(p.units);
  io(p.keypoints);
  io(p.keypoint_side);
  io(p.fast_threshold);
  io(p.orb_levels);
  io(p.orb_scale);
  io(p.window);
  io(p.shift);
  io(p.h_bins);
  io(p.s_bins);
  io(p.v_bins);
  io(p.achromatic);
  io(p.colour_norm);
  io(p.segments);
  io(p.segment.k);
  io(p.segment.sigma);
  io(p.segment.min_size);
  io(p.segment.scale);
  io(p.segment.pool);
  io(p.gabor_set);
  io(p.radius_rule);
  io(p.border);
  io(p.texture_norm);
  io(p.gradient.kind);
  io(p.gradient.cells);
  io(p.gradient.bins);
  io(p.gradient.patch);
  io(p.gradient.weight);
  io(p.gradient.floor);
}
template <class IO, class S>
void wire_set_fields(IO& io, S& s) {
  io(s.hist_bins);
  io(s.texture_dims);
  io(s.window_pixels);
  io(s.hist_indptr);
  io(s.hist_indices);
  io(s.hist_counts);
  io(s.texture);
}
// FeatureParams::Check(), with messages naming where.
void validate_params(const FeatureParams& p, const std::string& where);

// Written atomically (temporary file + rename).
void write_features_file(const std::string& path, const FrameFeatures& f, const std::string& source);

// Reads path in a child process (util::run_isolated: a crash or hang inside libhdf5 on a
// corrupt or hostile file becomes an InputError), then decodes and validates the child's result
// here (features_from_wire). What the executables call.
FrameFeatures read_features_file(const std::string& path, const util::IsolateOptions& options = {});
// The same in this process: read + validate_frame_features. For the child itself and for tests;
// a hostile file can crash libhdf5 (and so this process) here.
FrameFeatures read_features_file_in_process(const std::string& path);
// Every check of a features file's content in memory (parameters, grid, the set's shapes and
// values against both); InputError naming where and the field. Both readers run it.
void validate_frame_features(const FrameFeatures& f, const std::string& where);

// The wire form (util/wire.hpp) of a features file's content; from_wire decodes and validates.
std::string features_to_wire(const FrameFeatures& f);
FrameFeatures features_from_wire(std::string_view bytes, const std::string& where);

}  // namespace wmscene::features

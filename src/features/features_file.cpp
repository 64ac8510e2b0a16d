#include "features/features_file.hpp"

#include <cmath>

#include "util/error.hpp"
#include "util/fs.hpp"

namespace wmscene::features {

namespace h5 = util::h5;

void write_params(hid_t obj, const FeatureParams& p) {
  if (p.keypoint_units()) {  // absent: windows
    h5::write_attr(obj, "units", p.units);
    h5::write_attr(obj, "keypoints", int64_t(p.keypoints));
    h5::write_attr(obj, "keypoint_side", int64_t(p.keypoint_side));
    h5::write_attr(obj, "fast_threshold", int64_t(p.fast_threshold));
    h5::write_attr(obj, "orb_levels", int64_t(p.orb_levels));
    h5::write_attr(obj, "orb_scale", p.orb_scale);
  }
  h5::write_attr(obj, "window", int64_t(p.window));
  h5::write_attr(obj, "shift", int64_t(p.shift));
  h5::write_attr(obj, "h_bins", int64_t(p.h_bins));
  h5::write_attr(obj, "s_bins", int64_t(p.s_bins));
  h5::write_attr(obj, "v_bins", int64_t(p.v_bins));
  h5::write_attr(obj, "achromatic", int64_t(p.achromatic ? 1 : 0));
  if (p.colour_norm != "none") h5::write_attr(obj, "colour_norm", p.colour_norm);  // absent: none
  if (p.segments != "none") {  // absent: none
    h5::write_attr(obj, "segments", p.segments);
    h5::write_attr(obj, "segment_k", p.segment.k);
    h5::write_attr(obj, "segment_sigma", p.segment.sigma);
    h5::write_attr(obj, "segment_min", int64_t(p.segment.min_size));
    h5::write_attr(obj, "segment_scale", int64_t(p.segment.scale));
    if (p.segment.pool != "window") h5::write_attr(obj, "segment_pool", p.segment.pool);  // absent: window
  }
  h5::write_attr(obj, "gabor_set", int64_t(p.gabor_set));
  h5::write_attr(obj, "radius_rule", p.radius_rule);
  h5::write_attr(obj, "border", p.border);
  h5::write_attr(obj, "texture_norm", p.texture_norm);
  if (p.gradient.kind != "none") {  // absent: none
    h5::write_attr(obj, "gradient", p.gradient.kind);
    h5::write_attr(obj, "gradient_cells", int64_t(p.gradient.cells));
    h5::write_attr(obj, "gradient_bins", int64_t(p.gradient.bins));
    h5::write_attr(obj, "gradient_patch", int64_t(p.gradient.patch));
    h5::write_attr(obj, "gradient_weight", p.gradient.weight);
    h5::write_attr(obj, "gradient_floor", p.gradient.floor);
  }
  h5::write_attr(obj, "texture_dims", int64_t(p.texture_dims()));
}

FeatureParams read_params(hid_t obj, const std::string& where) {
  FeatureParams p;
  auto small_int = [&](const char* name) {
    const int64_t v = h5::read_attr_int(obj, name, where);
    if (v < -1000000 || v > 1000000) throw util::InputError(where + ": attribute '" + name + "' is out of range");
    return static_cast<int>(v);
  };
  if (h5::has_attr(obj, "units")) {  // absent in files written before it existed: windows
    p.units = h5::read_attr_string(obj, "units", where);
    p.keypoints = small_int("keypoints");
    // Absent in files written before it existed: their frames were described as they were.
    p.keypoint_side = h5::has_attr(obj, "keypoint_side") ? small_int("keypoint_side") : 0;
    // Absent in files written before it existed: cv::ORB's threshold, which they were detected with.
    p.fast_threshold = h5::has_attr(obj, "fast_threshold") ? small_int("fast_threshold") : kDefaultFastThreshold;
    // Absent in files written before they existed: cv::ORB's pyramid, which they were detected with.
    p.orb_levels = h5::has_attr(obj, "orb_levels") ? small_int("orb_levels") : kDefaultOrbLevels;
    p.orb_scale = h5::has_attr(obj, "orb_scale") ? h5::read_attr_double(obj, "orb_scale", where) : kDefaultOrbScale;
  }
  p.window = small_int("window");
  p.shift = small_int("shift");
  p.h_bins = small_int("h_bins");
  p.s_bins = small_int("s_bins");
  p.v_bins = small_int("v_bins");
  if (h5::has_attr(obj, "achromatic")) {  // absent in files written before it existed: off
    const int a = small_int("achromatic");
    if (a != 0 && a != 1) throw util::InputError(where + ": attribute 'achromatic' must be 0 or 1");
    p.achromatic = a == 1;
  }
  if (h5::has_attr(obj, "colour_norm")) p.colour_norm = h5::read_attr_string(obj, "colour_norm", where);
  if (h5::has_attr(obj, "segments")) {
    p.segments = h5::read_attr_string(obj, "segments", where);
    p.segment.k = h5::read_attr_double(obj, "segment_k", where);
    p.segment.sigma = h5::read_attr_double(obj, "segment_sigma", where);
    p.segment.min_size = small_int("segment_min");
    p.segment.scale = small_int("segment_scale");
    if (h5::has_attr(obj, "segment_pool")) p.segment.pool = h5::read_attr_string(obj, "segment_pool", where);
  }
  p.gabor_set = small_int("gabor_set");
  p.radius_rule = h5::read_attr_string(obj, "radius_rule", where);
  p.border = h5::read_attr_string(obj, "border", where);
  p.texture_norm = h5::read_attr_string(obj, "texture_norm", where);
  if (h5::has_attr(obj, "gradient")) {  // absent in files written before it existed: none
    p.gradient.kind = h5::read_attr_string(obj, "gradient", where);
    p.gradient.cells = small_int("gradient_cells");
    p.gradient.bins = small_int("gradient_bins");
    p.gradient.patch = small_int("gradient_patch");
    p.gradient.weight = h5::read_attr_double(obj, "gradient_weight", where);
    p.gradient.floor = h5::read_attr_double(obj, "gradient_floor", where);
  }
  validate_params(p, where);
  if (small_int("texture_dims") != p.texture_dims())
    throw util::InputError(where + ": attribute 'texture_dims' does not match gabor_set and gradient");
  return p;
}

void validate_params(const FeatureParams& p, const std::string& where) {
  try {
    p.Check();
  } catch (const util::InputError& e) {
    throw util::InputError(where + ": feature parameters: " + e.what());
  }
}

void write_features_file(const std::string& path, const FrameFeatures& f, const std::string& source) {
  if (f.params.keypoint_units())
    throw util::InputError(path + ": keypoint features (units orb) are not written to features files; they are "
                                  "extracted in a few milliseconds a frame");
  util::AtomicFile out(path);  // see save_model: built in memory, written and synced checked
  std::vector<char> image;
  {
    h5::Handle file = h5::create_memory_file(path);
    const hid_t root = file.id();
    h5::write_attr(root, "format", std::string("wmscene-features"));
    h5::write_attr(root, "format_version", int64_t(kFeaturesFormatVersion));
    h5::write_attr(root, "tool_version", std::string(WMSCENE_VERSION));
    h5::write_attr(root, "source", source);
    h5::write_attr(root, "grid_cols", int64_t(f.grid.cols));
    h5::write_attr(root, "grid_rows", int64_t(f.grid.rows));
    write_params(root, f.params);
    const FeatureSet& s = f.set;
    std::vector<float> values(s.hist_counts.size());
    for (size_t k = 0; k < values.size(); ++k) values[k] = s.hist_value(k);
    h5::write(root, "hist_indptr", s.hist_indptr);
    h5::write(root, "hist_indices", s.hist_indices);
    h5::write(root, "hist_values", values);
    h5::write(root, "texture", s.texture, {s.rows(), static_cast<hsize_t>(s.texture_dims)});
    image = h5::file_image(root, path);
  }
  out.write(image.data(), image.size());
  out.commit();
}

namespace {

// A layout change of these structs must reach wire_fields / wire_set_fields (features_file.hpp)
// and frame_fields below; these sizes are here to say so when it happens.
static_assert(sizeof(FeatureParams) == 14 * sizeof(int) + 6 * sizeof(std::string) + sizeof(SegmentParams) + sizeof(GradientParams),  // 9 ints, a double, a bool, padding
              "FeatureParams changed: carry the new field in wire_fields (features_file.hpp), "
              "write_params and read_params, then update this check");
static_assert(sizeof(SegmentParams) == 2 * sizeof(double) + 2 * sizeof(int) + sizeof(std::string),
              "SegmentParams changed: carry the new field in wire_fields (features_file.hpp), "
              "write_params and read_params, then update this check");
static_assert(sizeof(GradientParams) == 4 * sizeof(int) + 2 * sizeof(double) + sizeof(std::string),  // 3 ints, padding
              "GradientParams changed: carry the new field in wire_fields (features_file.hpp), "
              "write_params and read_params, then update this check");
static_assert(sizeof(FeatureSet) == 4 * sizeof(int) + 4 * sizeof(std::vector<int>),
              "FeatureSet changed: carry the new field in wire_set_fields (features_file.hpp), "
              "then update this check");
static_assert(sizeof(WindowGrid) == 4 * sizeof(int) && sizeof(FrameFeatures) ==
                  sizeof(FeatureParams) + sizeof(WindowGrid) + sizeof(FeatureSet) + sizeof(std::vector<float>),
              "WindowGrid / FrameFeatures changed: carry the new field in frame_fields "
              "(features_file.cpp), then update this check");

template <class IO, class F>
void frame_fields(IO& io, F& f) {
  wire_fields(io, f.params);
  io(f.grid.cols);
  io(f.grid.rows);
  io(f.grid.window);
  io(f.grid.shift);
  wire_set_fields(io, f.set);
  io(f.points);
}

void check_grid(int64_t cols, int64_t rows, const std::string& where) {
  if (cols < 1 || rows < 1 || cols > 100000 || rows > 100000 || cols * rows > 50000000)
    throw util::InputError(where + ": grid_cols / grid_rows out of range");
}

// The HDF5 part: every dataset's type and shape checked before it is allocated; the rest of
// the checks are validate_frame_features'.
FrameFeatures read_features_hdf5(const std::string& path) {
  h5::Handle file = h5::open_file(path);
  const hid_t root = file.id();
  const std::string where = path;
  const std::string format = h5::read_attr_string(root, "format", where);
  if (format != "wmscene-features")
    throw util::InputError(where + ": attribute 'format' is '" + format + "', expected 'wmscene-features'");
  const int64_t version = h5::read_attr_int(root, "format_version", where);
  if (version != kFeaturesFormatVersion)
    throw util::InputError(where + ": format_version " + std::to_string(version) + " is not supported (expected " +
                           std::to_string(kFeaturesFormatVersion) + ")");
  FrameFeatures f;
  f.params = read_params(root, where);
  const int64_t cols = h5::read_attr_int(root, "grid_cols", where);
  const int64_t rows = h5::read_attr_int(root, "grid_rows", where);
  check_grid(cols, rows, where);
  f.grid.cols = static_cast<int>(cols);
  f.grid.rows = static_cast<int>(rows);
  f.grid.window = f.params.window;
  f.grid.shift = f.params.shift;
  const hsize_t n = static_cast<hsize_t>(cols * rows);
  FeatureSet& s = f.set;
  s.hist_bins = f.params.hist_bins();
  s.texture_dims = f.params.texture_dims();
  s.window_pixels = f.params.window * f.params.window;
  s.hist_indptr = h5::read<int64_t>(root, "hist_indptr", where, {n + 1});
  const size_t max_nnz = static_cast<size_t>(n) * s.window_pixels;
  s.hist_indices = h5::read<int32_t>(root, "hist_indices", where, {h5::kAny}, nullptr, max_nnz);
  const auto values = h5::read<float>(root, "hist_values", where, {s.hist_indices.size()});
  s.texture = h5::read<float>(root, "texture", where, {n, static_cast<hsize_t>(s.texture_dims)});
  s.hist_counts.resize(values.size());
  for (size_t k = 0; k < values.size(); ++k) {
    const float c = values[k] * static_cast<float>(s.window_pixels);
    if (!std::isfinite(c) || c < 0.5f || c > s.window_pixels + 0.5f || std::fabs(c - std::round(c)) > 1e-2f)
      throw util::InputError(where + ":hist_values: entry " + std::to_string(k) + " is not a count / N^2");
    s.hist_counts[k] = static_cast<uint16_t>(std::lround(c));
  }
  return f;
}

}  // namespace

void validate_frame_features(const FrameFeatures& f, const std::string& where) {
  validate_params(f.params, where);
  if (f.params.keypoint_units()) throw util::InputError(where + ": keypoint features (units orb) are not stored in features files");
  check_grid(f.grid.cols, f.grid.rows, where);
  if (!f.points.empty()) throw util::InputError(where + ": window features with keypoint positions");
  if (f.grid.window != f.params.window || f.grid.shift != f.params.shift)
    throw util::InputError(where + ": the grid's window / shift differ from the feature parameters");
  const FeatureSet& s = f.set;
  if (s.hist_bins != f.params.hist_bins() || s.texture_dims != f.params.texture_dims() ||
      s.window_pixels != f.params.window * f.params.window)
    throw util::InputError(where + ": the feature set's bins, T or N^2 differ from the feature parameters");
  if (s.hist_indptr.size() != static_cast<size_t>(f.grid.count()) + 1)
    throw util::InputError(where + ":hist_indptr: " + std::to_string(s.hist_indptr.size()) + " entries, expected windows + 1 = " +
                           std::to_string(f.grid.count() + 1));
  s.Check(where);
}

FrameFeatures read_features_file_in_process(const std::string& path) {
  FrameFeatures f = read_features_hdf5(path);
  validate_frame_features(f, path);
  return f;
}

FrameFeatures read_features_file(const std::string& path, const util::IsolateOptions& options) {
  util::IsolateOptions o = options;
  o.reader = "the HDF5 reader";
  const util::IsolatedResult r = util::run_isolated_stream(path, [&](const util::ResultSink& out) {
    const FrameFeatures f = read_features_hdf5(path);
    util::wire::Writer w("features", out);
    frame_fields(w, f);
    w.finish();
  }, o);
  return features_from_wire(r.bytes(), path);
}

std::string features_to_wire(const FrameFeatures& f) {
  util::wire::Writer w("features");
  frame_fields(w, f);
  return w.take();
}

FrameFeatures features_from_wire(std::string_view bytes, const std::string& where) {
  util::wire::Reader r(bytes, "features", where + ": wire result");
  FrameFeatures f;
  frame_fields(r, f);
  r.finish();
  validate_frame_features(f, where);
  return f;
}

}  // namespace wmscene::features

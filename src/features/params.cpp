#include "features/params.hpp"

#include <cmath>
#include <sstream>

#include "util/error.hpp"

namespace wmscene::features {

using util::require;

GaborSet GaborSet::paper(int id) {
  GaborSet g;
  g.id = id;
  const double pi = M_PI;
  switch (id) {
    case 1:
    case 3:
      for (int i = 0; i < 8; ++i) g.thetas.push_back(i * pi / 8);
      for (int i = 1; i <= 5; ++i) g.lambdas.push_back(i * std::sqrt(2.0));
      g.phi0 = id == 1 ? 0.0 : -pi / 4;
      g.sigma_factor = id == 1 ? 1.0 : 0.75;
      break;
    case 2:
      for (int i = 0; i < 4; ++i) g.thetas.push_back(i * 2 * pi / 8);
      g.lambdas = {4, 8, 16, 32};
      g.phi0 = 0.0;
      g.sigma_factor = 2.0;
      break;
    default:
      throw util::InputError("gabor_set: " + std::to_string(id) + " is not 1, 2 or 3");
  }
  return g;
}

int GaborSet::radius(int lambda_index) const {
  return static_cast<int>(std::ceil(3.0 * sigma(lambda_index) - 1e-9));
}

void SegmentParams::Check() const {
  require(k > 0 && k <= 1e6, "segment_k", "must be in (0, 1e6], got " + std::to_string(k));
  require(sigma >= 0 && sigma <= 10, "segment_sigma", "must be in [0, 10], got " + std::to_string(sigma));
  require(min_size >= 1 && min_size <= 1000000, "segment_min", "must be in 1..1000000, got " + std::to_string(min_size));
  require(scale >= 1 && scale <= 16, "segment_scale", "must be in 1..16, got " + std::to_string(scale));
  require(pool == "window" || pool == "segment", "segment_pool", "must be window or segment, got '" + pool + "'");
}

void GradientParams::Check() const {
  require(kind == "none" || kind == "hog", "gradient", "must be none or hog, got '" + kind + "'");
  if (kind == "none") return;
  require(cells >= 1 && cells <= 8, "gradient_cells", "must be in 1..8, got " + std::to_string(cells));
  require(bins >= 2 && bins <= 32, "gradient_bins", "must be in 2..32, got " + std::to_string(bins));
  require(patch == 0 || (patch >= cells && patch <= 255), "gradient_patch",
          "must be 0 (the window) or in cells..255, got " + std::to_string(patch));
  require(std::isfinite(weight) && weight > 0 && weight <= 100, "gradient_weight", "must be in (0, 100], got " + std::to_string(weight));
  require(std::isfinite(floor) && floor > 0 && floor <= 1, "gradient_floor", "must be in (0, 1], got " + std::to_string(floor));
}

void FeatureParams::Check() const {
  require(units == "windows" || units == "orb", "units", "must be windows or orb, got '" + units + "'");
  require(keypoints >= 1 && keypoints <= 100000, "keypoints", "must be in 1..100000, got " + std::to_string(keypoints));
  require(keypoint_side == 0 || (keypoint_side >= 64 && keypoint_side <= 100000), "keypoint_side",
          "must be 0 (frames as they are) or in 64..100000, got " + std::to_string(keypoint_side));
  require(fast_threshold >= 1 && fast_threshold <= 255, "fast_threshold",
          "must be in 1..255 grey levels, got " + std::to_string(fast_threshold));
  require(orb_levels >= 1 && orb_levels <= 32, "orb_levels", "must be in 1..32, got " + std::to_string(orb_levels));
  require(std::isfinite(orb_scale) && orb_scale > 1.0 && orb_scale <= 2.0, "orb_scale",
          "must be above 1 and at most 2, got " + std::to_string(orb_scale));
  require(!keypoint_units() || (segments == "none" && gradient.kind == "none" && colour_norm == "none"), "units",
          "orb describes keypoints, not windows: --segments, --gradient and --colour-norm do not apply");
  require(window >= 1 && window <= 255, "window", "must be in 1..255, got " + std::to_string(window));
  require(shift >= 1 && shift <= 4096, "shift", "must be in 1..4096, got " + std::to_string(shift));
  require(h_bins >= 1 && h_bins <= 1000, "h_bins", "must be in 1..1000");
  require(s_bins >= 1 && s_bins <= 100, "s_bins", "must be in 1..100");
  require(v_bins >= 1 && v_bins <= 100, "v_bins", "must be in 1..100");
  // Bin indices travel as 16-bit values (the per-pixel bin image and the device buffers, where
  // 0xFFFF marks an empty slot).
  require(hist_bins() <= 65535, "h_bins * s_bins * v_bins",
          "must be at most 65535, got " + std::to_string(hist_bins()));
  require(gabor_set >= 0 && gabor_set <= 3, "gabor_set",
          "must be 0 (colour only), 1, 2 or 3, got " + std::to_string(gabor_set));
  require(radius_rule == "ceil3sigma", "radius_rule", "only 'ceil3sigma' is supported, got '" + radius_rule + "'");
  require(border == "reflect101", "border", "only 'reflect101' is supported, got '" + border + "'");
  require(colour_norm == "none" || colour_norm == "grey-world" || colour_norm == "local", "colour_norm",
          "must be none, grey-world or local, got '" + colour_norm + "'");
  require(segments == "none" || segments == "graph", "segments", "must be none or graph, got '" + segments + "'");
  if (segments != "none") segment.Check();
  require(texture_norm == "sum", "texture_norm", "only 'sum' is supported, got '" + texture_norm + "'");
  gradient.Check();
  require(gradient.kind == "none" || gradient.patch != 0 || window >= gradient.cells, "gradient_cells",
          "must be at most the window side when gradient_patch is 0");
}

void parse_bins(const std::string& text, FeatureParams& p) {
  int v[3] = {0, 0, 0};
  size_t at = 0;
  for (int i = 0; i < 3; ++i) {
    size_t used = 0;
    const size_t end = i < 2 ? text.find('x', at) : text.size();
    const std::string part = end == std::string::npos ? std::string() : text.substr(at, end - at);
    bool ok = !part.empty() && part.size() <= 4 && part.find_first_not_of("0123456789") == std::string::npos;
    if (ok) v[i] = std::stoi(part, &used);
    require(ok && used == part.size(), "--bins", "must be HxSxV with positive integers (e.g. 100x10x10), got '" + text + "'");
    at = end + 1;
  }
  FeatureParams q = p;
  q.h_bins = v[0];
  q.s_bins = v[1];
  q.v_bins = v[2];
  try {
    q.Check();
  } catch (const util::InputError& e) {
    throw util::InputError("--bins: " + std::string(e.what()) + " (got '" + text + "')");
  }
  p = q;
}

bool FeatureParams::operator==(const FeatureParams& o) const {
  return units == o.units && (!keypoint_units() || (keypoints == o.keypoints && keypoint_side == o.keypoint_side &&
                                                             fast_threshold == o.fast_threshold && orb_levels == o.orb_levels &&
                                                             orb_scale == o.orb_scale)) && window == o.window && shift == o.shift && h_bins == o.h_bins && s_bins == o.s_bins &&
         v_bins == o.v_bins && achromatic == o.achromatic && colour_norm == o.colour_norm &&
         segments == o.segments && (segments == "none" || segment == o.segment) && gabor_set == o.gabor_set && radius_rule == o.radius_rule &&
         border == o.border && texture_norm == o.texture_norm && gradient == o.gradient;
}

std::string FeatureParams::describe() const {
  static const char* names[] = {"none", "I", "II", "III"};
  std::ostringstream s;
  if (keypoint_units()) {
    s << "units=orb keypoints=" << keypoints;
    if (keypoint_side != kDefaultKeypointSide) s << " side=" << (keypoint_side > 0 ? std::to_string(keypoint_side) : "any");
    if (fast_threshold != kDefaultFastThreshold) s << " fast=" << fast_threshold;
    if (orb_levels != kDefaultOrbLevels || orb_scale != kDefaultOrbScale) s << " pyramid=" << orb_levels << "x" << orb_scale;
    return s.str();
  }
  s << "N=" << window << " M=" << shift << " bins=" << h_bins << "x" << s_bins << "x" << v_bins
    << (achromatic ? " achromatic" : "") << (colour_norm != "none" ? " " + colour_norm : "");
  if (segments != "none")
    s << " segments=" << segments << "(k=" << segment.k << " sigma=" << segment.sigma << " min=" << segment.min_size
      << " scale=" << segment.scale << (segment.pool != "window" ? " pool=" + segment.pool : "") << ")";
  s << " gabor=" << (gabor_set >= 0 && gabor_set <= 3 ? names[gabor_set] : "?");
  if (gradient.kind != "none")
    s << " gradient=" << gradient.kind << "(" << gradient.cells << "x" << gradient.cells << "x" << gradient.bins
      << " patch=" << (gradient.patch == 0 ? window : gradient.patch) << " weight=" << gradient.weight
      << " floor=" << gradient.floor << ")";
  return s.str();
}

WindowGrid WindowGrid::of(int width, int height, const FeatureParams& p) {
  if (width < p.window || height < p.window)
    throw util::InputError("frame of " + std::to_string(width) + "x" + std::to_string(height) +
                           " is smaller than one window (" + std::to_string(p.window) + "x" +
                           std::to_string(p.window) + ")");
  WindowGrid g;
  g.window = p.window;
  g.shift = p.shift;
  g.cols = (width - p.window) / p.shift + 1;
  g.rows = (height - p.window) / p.shift + 1;
  return g;
}

}  // namespace wmscene::features

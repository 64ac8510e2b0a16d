// Command-line options of the window features (--bins, --achromatic, --colour-norm, --segments, --gradient), shared by build-model
// and the benchmarks that build models. Header-only: the executables link CLI11, the library
// does not.
#pragma once
#include <CLI/CLI.hpp>

#include <string>

#include "features/params.hpp"

namespace wmscene::features {

// Segment-aware windows (docs/features.md): --segments and the graph segmentation's settings.
inline void add_segment_options(CLI::App& app, FeatureParams& p) {
  app.add_option("--segments", p.segments,
                 "window features over: none (every pixel, the paper) or graph (the pixels of the centre's graph segment)");
  app.add_option("--segment-k", p.segment.k, "graph segments: threshold k (larger: larger segments)");
  app.add_option("--segment-sigma", p.segment.sigma, "graph segments: Gaussian smoothing sigma before the edge weights");
  app.add_option("--segment-min", p.segment.min_size, "graph segments: smallest segment, pixels of the reduced frame");
  app.add_option("--segment-scale", p.segment.scale, "graph segments: the frame reduced by this factor before segmenting");
  app.add_option("--segment-pool", p.segment.pool,
                 "graph segments: a window describes its own pixels of its centre's segment (window) or the whole "
                 "segment, pooled over the segment's windows (segment: percepts of segments)");
}

// The gradient-geometry block (docs/features.md "Gradient geometry"): --gradient and its settings.
inline void add_gradient_options(CLI::App& app, FeatureParams& p) {
  app.add_option("--gradient", p.gradient.kind,
                 "gradient geometry per window: none (the paper) or hog (orientation histograms of C x C cells)");
  app.add_option("--gradient-cells", p.gradient.cells, "gradient: C, the patch split into C x C cells");
  app.add_option("--gradient-bins", p.gradient.bins, "gradient: unsigned orientation bins over [0, pi)");
  app.add_option("--gradient-patch", p.gradient.patch, "gradient: patch side in pixels, centred on the window (0: the window)");
  app.add_option("--gradient-weight", p.gradient.weight, "gradient: the block's sum (the Gabor block sums to 1)");
  app.add_option("--gradient-floor", p.gradient.floor, "gradient: mean magnitude below which a patch counts as flat");
}

inline void add_colour_norm_option(CLI::App& app, FeatureParams& p) {
  app.add_option("--colour-norm", p.colour_norm,
                 "frame colour normalisation before the features: none (the paper), grey-world (channel means to 128) or local (each pixel over its neighbourhood mean)");
}

inline void add_histogram_options(CLI::App& app, FeatureParams& p) {
  app.add_option_function<std::string>(
      "--bins", [&p](const std::string& v) { parse_bins(v, p); },
      "colour histogram bins HxSxV (paper: 100x10x10; docs/results/percepts.md measures 10x5x5)");
  app.add_flag("--achromatic", p.achromatic,
               "pixels of the lowest saturation bin go to hue bin 0 (their hue is noise); off in the paper");
  add_colour_norm_option(app, p);
  add_segment_options(app, p);
  add_gradient_options(app, p);
}

}  // namespace wmscene::features

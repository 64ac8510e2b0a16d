// Feature parameters (DESIGN.md "default feature definition"). They are data: stored in every
// model and features file, checked by Check(), and a runtime refuses what it cannot honour.
#pragma once
#include <string>
#include <vector>

namespace wmscene::features {

// One Gabor filter set (paper Tables 3-5). Complex filter k = (theta_k, lambda_k) with the
// two phases phi0 and phi0 + pi/2; sigma = sigma_factor * lambda; gamma = 1.
struct GaborSet {
  int id = 1;                   // 1, 2 or 3 (paper set I, II, III)
  std::vector<double> thetas;   // ascending (outer loop of the texture order)
  std::vector<double> lambdas;  // ascending (inner loop)
  double phi0 = 0.0;            // phase of the first real mask
  double sigma_factor = 1.0;    // sigma = sigma_factor * lambda
  double gamma = 1.0;           // aspect ratio; only 1 is supported (separable)

  static GaborSet paper(int id);  // throws InputError for id outside 1..3
  int filters() const { return static_cast<int>(thetas.size() * lambdas.size()); }
  double sigma(int lambda_index) const { return sigma_factor * lambdas[lambda_index]; }
  // Mask radius r = ceil(3 sigma) (the "kernel radius rule").
  int radius(int lambda_index) const;
};

// The over-segmentation of segment-aware windows (features/segment.hpp defines it).
struct SegmentParams {
  // What a window describes: window (the pixels of the window in its centre's segment) or
  // segment (every window whose centre lies in a segment gets that segment's pooled
  // descriptor: the sum of those windows' histograms rescaled to N^2, the mean of their texture;
  // features/segment.hpp pool_segments). With segment, a frame's windows take one vector per
  // segment and the model builder clusters segments, not windows (docs/features.md).
  std::string pool = "window";
  double k = 300.0;    // threshold constant: larger k, larger segments
  double sigma = 0.8;  // Gaussian smoothing before the edge weights (0: none)
  int min_size = 50;   // smallest segment in pixels of the reduced frame
  int scale = 2;       // reduction factor before segmenting (1: full resolution)
  void Check() const;  // InputError naming the field (segment_k, segment_sigma, segment_min, segment_scale, segment_pool)
  bool operator==(const SegmentParams& o) const {
    return k == o.k && sigma == o.sigma && min_size == o.min_size && scale == o.scale && pool == o.pool;
  }
};

// The gradient-geometry block of a window (features/gradient.hpp defines it): a histogram of
// gradient orientations per cell of a patch centred on the window, magnitude-weighted and
// L1-normalised, appended to the texture values so the distance's city-block term covers it.
struct GradientParams {
  std::string kind = "none";  // none (the paper) or hog
  int cells = 2;              // C: the patch is split into C x C cells
  int bins = 8;               // B: unsigned orientation bins over [0, pi), linearly interpolated
  int patch = 0;              // P: side of the patch in pixels (0: the window side N); clipped at the frame border
  double weight = 1.0;        // the block sums to weight (the Gabor block sums to 1)
  double floor = 0.02;        // a patch whose mean gradient magnitude is below floor is scaled as if it were floor
  int dims() const { return kind == "none" ? 0 : cells * cells * bins; }
  void Check() const;  // InputError naming the field (gradient, gradient_cells, gradient_bins, ...)
  bool operator==(const GradientParams& o) const {
    return kind == o.kind && (kind == "none" || (cells == o.cells && bins == o.bins && patch == o.patch &&
                                                  weight == o.weight && floor == o.floor));
  }
};

constexpr int kDefaultKeypointSide = 720;
constexpr int kDefaultFastThreshold = 20;  // cv::ORB's
constexpr int kDefaultOrbLevels = 8;       // cv::ORB's
constexpr double kDefaultOrbScale = 1.2;   // cv::ORB's

struct FeatureParams {
  // What the percepts are learned from (docs/features.md "Keypoint units"): windows (the grid of
  // N x N windows, the paper) or orb (an ORB descriptor at each of up to `keypoints` detected
  // keypoints: its 256 bits are the row's histogram, one count in bin b for each set bit b over
  // 256, so the distance of DESIGN.md is sqrt(Hamming) / 256; the window, bin and texture
  // fields then describe nothing).
  std::string units = "windows";
  int keypoints = 500;  // orb: the most keypoints a frame (cv::ORB's nfeatures)
  // orb: the longest frame side ORB sees. A larger frame is shrunk to it (INTER_AREA) before the
  // detection, so a keypoint's patch covers the same share of the scene at any camera resolution
  // (docs/results/percepts.md, nineteenth round); the points stay in the frame's pixels. 0: every
  // frame as it is (the keypoint models written before it). Frames of the simulator (720 x 480)
  // and of the shared real set (512 x 384) are within the default.
  int keypoint_side = kDefaultKeypointSide;
  // orb: FAST's threshold, in grey levels: a pixel is a corner when an arc of its circle is this
  // much brighter or darker than it. It is absolute, so a darker or blurred frame gives fewer
  // keypoints (docs/results/percepts.md, twentieth and twenty-first rounds); cv::ORB's 20 is
  // the default, 1..255.
  int fast_threshold = kDefaultFastThreshold;
  // orb: the scale pyramid ORB detects over, orb_levels levels orb_scale apart (a range of
  // orb_scale^(levels - 1) in scale). cv::ORB's 8 x 1.2 is the default; 16 x 1.1 gave the shared
  // real frames more and frames of another building more false alarms (docs/results/percepts.md,
  // twenty-fourth round). 1..32 levels, a factor in (1, 2].
  int orb_levels = kDefaultOrbLevels;
  double orb_scale = kDefaultOrbScale;
  int window = 15;  // N: window side in pixels
  int shift = 10;   // M: step between windows in pixels
  int h_bins = 100, s_bins = 10, v_bins = 10;
  // Off (the paper): every pixel's hue counts. On: pixels of the lowest saturation bin (S <
  // 1 / s_bins) go to hue bin 0, since their hue is mostly noise (white, grey and black
  // surfaces otherwise spread over every hue bin; docs/results/percepts.md).
  bool achromatic = false;
  // Colour normalisation of the frame before any feature (normalise_colour): none (the paper),
  // grey-world (each channel scaled so its frame mean is 128: a global gain and a colour cast of
  // the light cancel) or local (each channel over its mean around the pixel: light that falls
  // off across the frame and vignetting cancel too; docs/features.md).
  std::string colour_norm = "none";
  // Window features over which pixels: none (every pixel of the window, the paper) or graph
  // (only the pixels of the window in the same graph segment as its centre pixel, the
  // histogram rescaled to N^2 pixels; docs/features.md "Segment-aware windows").
  std::string segments = "none";
  SegmentParams segment;
  int gabor_set = 1;     // 1..3, or 0 for colour only (no texture values)
  std::string radius_rule = "ceil3sigma";
  std::string border = "reflect101";
  std::string texture_norm = "sum";  // divide the Gabor values of a window by their sum
  // Gradient geometry (docs/features.md "Gradient geometry"): off in the paper.
  GradientParams gradient;

  // Throws InputError naming the field when a value cannot be honoured.
  void Check() const;
  bool keypoint_units() const { return units == "orb"; }
  // A row's histogram bins: h x s x v, or the descriptor's bits (kOrbBits) for keypoint units.
  int hist_bins() const { return keypoint_units() ? kOrbBits : h_bins * s_bins * v_bins; }
  // The divisor of a row's counts: N^2 pixels, or for keypoint units the descriptor's bits (a
  // count is a set bit, so a row's values sum to at most 1 like a window's histogram).
  int window_pixels() const { return keypoint_units() ? kOrbBits : window * window; }
  // The texture values of a window: the Gabor block, then the gradient block (none for keypoints).
  int gabor_dims() const { return gabor_set == 0 || keypoint_units() ? 0 : GaborSet::paper(gabor_set).filters(); }
  int texture_dims() const { return gabor_dims() + (keypoint_units() ? 0 : gradient.dims()); }
  static constexpr int kOrbBits = 256;
  int dims() const { return hist_bins() + texture_dims(); }
  GaborSet gabor() const { return GaborSet::paper(gabor_set); }
  bool operator==(const FeatureParams& o) const;
  bool operator!=(const FeatureParams& o) const { return !(*this == o); }
  std::string describe() const;  // "N=15 M=10 bins=100x10x10 gabor=I"
};

// "HxSxV" (e.g. "100x10x10") into params.h_bins, s_bins, v_bins; InputError naming --bins when
// the text is not three positive integers joined by 'x' or the bins are out of range.
void parse_bins(const std::string& text, FeatureParams& params);

// The grid of N x N windows shifted by M (no window crosses the border), row-major.
struct WindowGrid {
  int cols = 0, rows = 0, window = 0, shift = 0;
  // Throws InputError when the frame is smaller than one window.
  static WindowGrid of(int width, int height, const FeatureParams& p);
  int count() const { return cols * rows; }
  int x(int i) const { return (i % cols) * shift; }
  int y(int i) const { return (i / cols) * shift; }
};

}  // namespace wmscene::features

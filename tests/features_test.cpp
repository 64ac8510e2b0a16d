// Feature engine: HSV binning, window grid, Gabor responses against 2-D correlation, and the
// OpenCL path against the scalar path on the same frames.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "features/coarsen.hpp"
#include "features/distance.hpp"
#include "features/extract.hpp"
#include "features/gabor.hpp"
#include "features/hsv.hpp"
#ifdef WMSCENE_HAVE_OPENCL
#include "ocl/ocl.hpp"
#endif
#include "util/error.hpp"
#include "util/rng.hpp"

using namespace wmscene;
using namespace wmscene::features;

namespace {

// The library's default parameters, named once: GCC 12 warns of a FeatureParams temporary's
// strings as maybe uninitialised.
const FeatureParams kDefaults;

int bin(int b, int g, int r) { return hsv_bin(b, g, r, 100, 10, 10, false); }

cv::Mat random_frame(int w, int h, uint64_t seed) {
  util::Rng rng(seed);
  cv::Mat m(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) m.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(rng.below(256));
  return m;
}

// Smooth synthetic pattern: gradients, stripes at several orientations, flat patches.
cv::Mat pattern_frame(int w, int h) {
  cv::Mat m(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double s = std::sin(x * 0.7 + y * 0.3) * 0.5 + 0.5;
      const int flat = (x / 40 + y / 40) % 3;
      m.at<cv::Vec3b>(y, x) = flat == 0 ? cv::Vec3b(30, 200, 230)
                                        : cv::Vec3b(static_cast<uint8_t>(255 * s), static_cast<uint8_t>(x % 256),
                                                    static_cast<uint8_t>(y % 256));
    }
  return m;
}

// Mean histogram intersection of the windows of two frames of one size (1: the same histograms).
double window_overlap(const cv::Mat& x, const cv::Mat& y, const FeatureParams& q) {
  const auto a = extract_scalar(x, q), b = extract_scalar(y, q);
  double overlap = 0;
  for (size_t r = 0; r < a.set.rows(); ++r) {
    std::map<int32_t, int> ha;
    for (auto k = a.set.hist_indptr[r]; k < a.set.hist_indptr[r + 1]; ++k) ha[a.set.hist_indices[k]] = a.set.hist_counts[k];
    int inter = 0;
    for (auto k = b.set.hist_indptr[r]; k < b.set.hist_indptr[r + 1]; ++k)
      inter += std::min<int>(ha[b.set.hist_indices[k]], b.set.hist_counts[k]);
    overlap += double(inter) / a.set.window_pixels;
  }
  return overlap / double(a.set.rows());
}

std::filesystem::path hallway_dir() {
  return std::filesystem::path(WMSCENE_SOURCE_DIR) / ".." / "shared" / "data" / "rtabmap-hallway";
}

}  // namespace

TEST(Hsv, HandComputedPixels) {
  EXPECT_EQ(bin(0, 0, 0), 0);  // MAX = 0: h = s = v = 0
  // Pure red: H 0, S 1 -> 9, V 1 -> 9.
  EXPECT_EQ(bin(0, 0, 255), 0 * 100 + 9 * 10 + 9);
  // Pure green: H 120 -> h = 1/3 -> floor(33.3) = 33.
  EXPECT_EQ(bin(0, 255, 0), 33 * 100 + 99);
  // Pure blue: H 240 -> 66.
  EXPECT_EQ(bin(255, 0, 0), 66 * 100 + 99);
  // Yellow (R = G = 255): R is MAX first -> H = 60 (G - B)/d = 60 -> h = 1/6 -> 16.
  EXPECT_EQ(bin(0, 255, 255), 16 * 100 + 99);
  // Magenta: R = MAX, G - B < 0 -> H = -60 + 360 = 300 -> floor(83.33) = 83.
  EXPECT_EQ(bin(255, 0, 255), 83 * 100 + 99);
  // Greys: H = 0, S = 0, V = floor(10 v).
  EXPECT_EQ(bin(128, 128, 128), 5);
  EXPECT_EQ(bin(255, 255, 255), 9);  // V = 1 -> clamped to 9
  // Bin edges: V = 51/255 = 0.2 exactly -> vb 2; 50/255 -> 1.
  EXPECT_EQ(bin(51, 51, 51), 2);
  EXPECT_EQ(bin(50, 50, 50), 1);
  // S = 0.5 exactly: MAX 200, MIN 100 -> sb 5; MIN 101 -> S < 0.5 -> 4.
  EXPECT_EQ(bin(100, 100, 200) % 100 / 10, 5);
  EXPECT_EQ(bin(101, 101, 200) % 100 / 10, 4);
  // h = 0.01 exactly at H = 3.6 deg: R = 250, B = 0, G = 15 -> H = 60 * 15 / 250 = 3.6 -> bin 1.
  EXPECT_EQ(bin(0, 15, 250) / 100, 1);
  EXPECT_EQ(bin(0, 14, 250) / 100, 0);
  // Achromatic: a near-white pixel (S = 10/210 < 0.1) keeps its hue bin 8 (H = 60 * 5/10 = 30
  // deg -> h = 0.083) in the paper's binning and goes to hue bin 0 with the option; a pixel
  // of S bin 1 keeps its hue either way.
  EXPECT_EQ(bin(200, 205, 210), 8 * 100 + 0 * 10 + 8);
  EXPECT_EQ(hsv_bin(200, 205, 210, 100, 10, 10, true), 8);
  EXPECT_EQ(hsv_bin(180, 195, 210, 100, 10, 10, true), bin(180, 195, 210));  // S = 30/210 -> sb 1
  EXPECT_EQ(hsv_bin(180, 195, 210, 100, 10, 10, true) / 100, 8);
}

// The distance's terms by hand (features/distance.hpp). Two windows of N = 3 (9 pixels), counts
// a = {bin 3: 5, bin 7: 2, bin 8: 2}, b = {bin 3: 1, bin 8: 2, bin 9: 4}: squared count
// difference (5-1)^2 + 2^2 + 0^2 + 4^2 = 36, so the histogram term is sqrt(36) / 9 = 2/3, the
// Euclidean distance of the values count / 9. Texture (0.5, 0.25, 0.25) against
// (0.25, 0.25, 0.5): L1 0.5. The scatter of either row gives the merge's squared difference.
TEST(Distance, HistogramAndTextureTermsByHand) {
  features::FeatureSet s;
  s.hist_bins = 10;
  s.texture_dims = 3;
  s.window_pixels = 9;
  s.hist_indptr = {0, 3, 6};
  s.hist_indices = {3, 7, 8, 3, 8, 9};
  s.hist_counts = {5, 2, 2, 1, 2, 4};
  s.texture = {0.5f, 0.25f, 0.25f, 0.25f, 0.25f, 0.5f};
  EXPECT_EQ(features::hist_sq_norm(s, 0), 33);
  EXPECT_EQ(features::hist_sq_norm(s, 1), 21);
  EXPECT_EQ(features::hist_sq_diff(s, 0, s, 1), 36);
  EXPECT_EQ(features::hist_sq_diff(s, 1, s, 0), 36);
  EXPECT_EQ(features::hist_sq_diff(s, 0, s, 0), 0);
  EXPECT_DOUBLE_EQ(features::hist_term(36, 9), 2.0 / 3.0);
  EXPECT_NEAR(features::hist_term(36, 9), std::sqrt(16.0 / 81 + 4.0 / 81 + 0.0 + 16.0 / 81), 1e-15);
  EXPECT_EQ(features::texture_l1(s.texture_row(0), s.texture_row(1), 3), 0.5);
  EXPECT_DOUBLE_EQ(features::distance(s, 0, s, 1), 2.0 / 3.0 + 0.5);
  EXPECT_EQ(features::distance(s, 1, s, 0), features::distance(s, 0, s, 1));
  EXPECT_EQ(features::distance(s, 0, s, 0), 0.0);
  features::HistScatter h;
  h.load(s, 0);
  EXPECT_EQ(h.sq_norm(), 33);
  EXPECT_EQ(h.sq_diff(s, 1, 21), 36);
  h.load(s, 1);  // clears row 0's bins
  EXPECT_EQ(h.sq_diff(s, 0, 33), 36);
  EXPECT_EQ(h.sq_diff(s, 1, 21), 0);
}

TEST(WindowGrid, CountsForDesignAndTable2) {
  FeatureParams p;
  auto g = WindowGrid::of(720, 480, p);
  EXPECT_EQ(g.cols, 71);
  EXPECT_EQ(g.rows, 47);
  EXPECT_EQ(g.count(), 3337);
  const int n[] = {15, 18, 21, 24}, m[] = {10, 12, 14, 16};
  for (int i = 0; i < 4; ++i) {
    p.window = n[i];
    p.shift = m[i];
    g = WindowGrid::of(720, 480, p);
    EXPECT_EQ(g.cols, (720 - n[i]) / m[i] + 1);
    EXPECT_EQ(g.rows, (480 - n[i]) / m[i] + 1);
    EXPECT_LE(g.x(g.count() - 1) + n[i], 720);  // no window crosses the border
    EXPECT_GT(g.x(g.count() - 1) + m[i] + n[i], 720);  // and no further window fits
  }
  p = kDefaults;
  EXPECT_THROW(WindowGrid::of(14, 100, p), util::InputError);
  EXPECT_EQ(WindowGrid::of(15, 15, p).count(), 1);
}

TEST(Params, BadValuesNameTheField) {
  FeatureParams p;
  p.window = 0;
  try {
    p.Check();
    FAIL();
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("window"), std::string::npos);
  }
  p = kDefaults;
  p.gabor_set = 4;
  EXPECT_THROW(p.Check(), util::InputError);
  EXPECT_THROW(DeviceSpec::parse("gpu"), util::InputError);
  EXPECT_EQ(DeviceSpec::parse("opencl:1").index, 1);
}

TEST(Params, BinsOption) {
  FeatureParams p;
  parse_bins("10x5x5", p);
  EXPECT_EQ(p.h_bins, 10);
  EXPECT_EQ(p.s_bins, 5);
  EXPECT_EQ(p.v_bins, 5);
  EXPECT_EQ(p.hist_bins(), 250);
  for (const char* bad : {"", "10x5", "10x5x5x1", "10x-5x5", "10x0x5", "axbxc", "10x5x5 ", "1000x100x100", "99999x1x1"}) {
    FeatureParams q;
    try {
      parse_bins(bad, q);
      ADD_FAILURE() << bad;
    } catch (const util::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--bins"), std::string::npos) << e.what();
      EXPECT_EQ(q, kDefaults) << "a bad --bins must leave the parameters as they were";
    }
  }
  FeatureParams big;  // 16-bit bin indices, 0xFFFF reserved
  big.h_bins = 1000;
  big.s_bins = 66;
  big.v_bins = 1;
  EXPECT_THROW(big.Check(), util::InputError);
  big.s_bins = 65;
  EXPECT_NO_THROW(big.Check());
}

// Coarse hard bins computed directly equal the paper's 100x10x10 histogram with its bins
// merged (10, 2, 2 into one): the integer binning floors once, so the two agree exactly.
TEST(Scalar, CoarseBinsEqualMergedPaperBins) {
  const cv::Mat frame = random_frame(90, 60, 5);
  FeatureParams paper, coarse;
  parse_bins("10x5x5", coarse);
  const auto a = extract_scalar(frame, paper), b = extract_scalar(frame, coarse);
  CoarsenOptions merge;
  merge.h_merge = 10;
  merge.s_merge = 2;
  merge.v_merge = 2;
  const FeatureSet m = coarsen(a.set, paper, merge);
  ASSERT_EQ(b.set.hist_bins, 250);
  EXPECT_EQ(m.hist_indptr, b.set.hist_indptr);
  EXPECT_EQ(m.hist_indices, b.set.hist_indices);
  EXPECT_EQ(m.hist_counts, b.set.hist_counts);
  EXPECT_EQ(m.texture, b.set.texture);
  // Likewise with the achromatic rule: the merged S bin 0 is the coarse S bin 0.
  coarse.achromatic = true;
  merge.achromatic = true;
  const auto c = extract_scalar(frame, coarse);
  const FeatureSet mc = coarsen(a.set, paper, merge);
  EXPECT_EQ(mc.hist_indices, c.set.hist_indices);
  EXPECT_EQ(mc.hist_counts, c.set.hist_counts);
  EXPECT_NE(mc.hist_indices, m.hist_indices) << "the frame has low-saturation pixels of several hues";
}

// Scalar Gabor responses vs an independent 2-D correlation (OpenCV filter2D with masks built
// from the formula, BORDER_REFLECT_101): per pixel within 1e-4 of that filter's RMS response.
// Grey-world: hand-computed on a 2x1 frame, and a frame under a dimmer, warmer light (each
// channel scaled) gives nearly the histograms of the original.
TEST(Scalar, GreyWorldCancelsAGainAndACast) {
  cv::Mat two(1, 2, CV_8UC3);
  two.at<cv::Vec3b>(0, 0) = {10, 100, 200};
  two.at<cv::Vec3b>(0, 1) = {30, 100, 255};  // means 20, 100, 227.5
  FeatureParams p;
  EXPECT_EQ(normalise_colour(two, p).data, two.data);  // none: the frame itself
  p.colour_norm = "grey-world";
  const cv::Mat n = normalise_colour(two, p);
  EXPECT_EQ(n.at<cv::Vec3b>(0, 0), cv::Vec3b(64, 128, 113));  // 10*6.4, 100*1.28, round(200*0.5626)
  EXPECT_EQ(n.at<cv::Vec3b>(0, 1), cv::Vec3b(192, 128, 143));  // round(255*0.5626)
  cv::Mat black(4, 4, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_EQ(cv::countNonZero(normalise_colour(black, p).reshape(1)), 0);  // mean 0: no division by 0

  const cv::Mat frame = pattern_frame(160, 120);
  cv::Mat dim;
  std::vector<cv::Mat> ch;
  cv::split(frame, ch);
  ch[0].convertTo(ch[0], CV_8U, 0.62);
  ch[1].convertTo(ch[1], CV_8U, 0.70);
  ch[2].convertTo(ch[2], CV_8U, 0.78);
  cv::merge(ch, dim);
  FeatureParams plain;
  const double raw = window_overlap(frame, dim, plain), norm = window_overlap(frame, dim, p);
  EXPECT_GE(norm, 0.9) << "grey-world should undo a per-channel gain";
  EXPECT_GT(norm, raw + 0.2) << "raw " << raw;
}

// Local normalisation: hand-computed on a 1x3 frame (radius 1: each pixel over itself and its
// neighbours); a light that falls off across the frame, with a colour cast, gives nearly the
// histograms of the original, which grey-world (one gain a channel) cannot.
TEST(Scalar, LocalNormCancelsLightThatFallsOff) {
  cv::Mat three(1, 3, CV_8UC3);
  three.at<cv::Vec3b>(0, 0) = {10, 100, 200};
  three.at<cv::Vec3b>(0, 1) = {30, 100, 255};
  three.at<cv::Vec3b>(0, 2) = {50, 100, 0};
  FeatureParams p;
  p.colour_norm = "local";
  EXPECT_NO_THROW(p.Check());
  FeatureParams bad;
  bad.colour_norm = "retinex";
  try {
    bad.Check();
    ADD_FAILURE() << "an unknown colour_norm passed Check()";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("none, grey-world or local"), std::string::npos) << e.what();
  }
  ASSERT_EQ(local_norm_radius(1, 3), 1);
  const cv::Mat n = normalise_colour(three, p);
  EXPECT_EQ(n.at<cv::Vec3b>(0, 0), cv::Vec3b(64, 128, 113));   // means 20, 100, 227.5
  EXPECT_EQ(n.at<cv::Vec3b>(0, 1), cv::Vec3b(128, 128, 215));  // means 30, 100, 151.67
  EXPECT_EQ(n.at<cv::Vec3b>(0, 2), cv::Vec3b(160, 128, 0));    // means 40, 100, 127.5
  EXPECT_EQ(local_norm_radius(480, 720), 120);
  cv::Mat black(4, 4, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_EQ(cv::countNonZero(normalise_colour(black, p).reshape(1)), 0);  // mean 0: no division by 0

  const cv::Mat frame = pattern_frame(160, 120);
  cv::Mat lit(frame.size(), CV_8UC3);
  const double cast[3] = {0.80, 0.90, 1.0};
  for (int y = 0; y < frame.rows; ++y)
    for (int x = 0; x < frame.cols; ++x) {
      const double gain = 0.35 + 0.6 * x / (frame.cols - 1.0);  // dark on the left, full on the right
      for (int c = 0; c < 3; ++c)
        lit.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uint8_t>(frame.at<cv::Vec3b>(y, x)[c] * gain * cast[c]);
    }
  FeatureParams plain, grey = p;
  grey.colour_norm = "grey-world";
  const double raw = window_overlap(frame, lit, plain), gw = window_overlap(frame, lit, grey),
               local = window_overlap(frame, lit, p);
  // Measured 0.68 against grey-world's 0.20 and 0.01 raw (the paper's 100x10x10 bins; the
  // ramp still changes by a fifth across one box).
  EXPECT_GE(local, 0.6) << "raw " << raw << " grey-world " << gw;
  EXPECT_GT(local, gw + 0.3) << "raw " << raw;
}

// The running-sum path against the definition pixel by pixel: every box summed afresh (clipped
// at the edges), v -> round(128 v / max(mean, 1)) saturated; frames wider and narrower than the
// square, and one a single pixel high.
TEST(Scalar, LocalNormEqualsTheDefinitionOnRandomFrames) {
  FeatureParams p;
  p.colour_norm = "local";
  const int sizes[][2] = {{53, 37}, {17, 60}, {40, 1}, {2, 2}};
  for (const auto& wh : sizes) {
    const int w = wh[0], h = wh[1];
    cv::Mat frame = random_frame(w, h, 11 + w);
    frame(cv::Rect(0, 0, std::max(1, w / 3), h)).setTo(cv::Scalar(0, 0, 0));  // means below 1
    const cv::Mat got = normalise_colour(frame, p);
    const int r = local_norm_radius(h, w);
    int wrong = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c) {
          double sum = 0, count = 0;
          for (int yy = std::max(0, y - r); yy <= std::min(h - 1, y + r); ++yy)
            for (int xx = std::max(0, x - r); xx <= std::min(w - 1, x + r); ++xx, ++count)
              sum += frame.at<cv::Vec3b>(yy, xx)[c];
          const double v = frame.at<cv::Vec3b>(y, x)[c] * 128.0 / std::max(sum / count, 1.0);
          wrong += got.at<cv::Vec3b>(y, x)[c] != static_cast<uint8_t>(std::min(255.0, std::round(v)));
        }
    EXPECT_EQ(wrong, 0) << w << "x" << h << " radius " << r;
  }
}

TEST(Gabor, ScalarMatchesFilter2DForEverySetIFilter) {
  const cv::Mat bgr = pattern_frame(64, 48);
  FeatureParams p;
  cv::Mat bins, grey;
  hsv_bins_and_grey(bgr, p, bins, grey);
  GaborBank bank(GaborSet::paper(1));
  ASSERT_EQ(bank.size(), 40);
  for (const auto& f : bank.filters()) {
    const cv::Mat c = gabor_complex_response(grey, f);
    cv::Mat r[2];
    gabor_real_responses(c, f.phi0, r[0], r[1]);
    for (int which = 0; which < 2; ++which) {
      cv::Mat ref;
      cv::filter2D(grey, ref, CV_64F, bank.mask(f.index, which), cv::Point(-1, -1), 0, cv::BORDER_REFLECT_101);
      const double rms = std::sqrt(cv::mean(ref.mul(ref))[0]);
      double worst = 0;
      cv::minMaxLoc(cv::abs(ref - r[which]), nullptr, &worst);
      // (1e-12 floor: some masks vanish on the integer grid, e.g. lambda = sqrt 2 at 45 deg)
      EXPECT_LE(worst, std::max(1e-4 * rms, 1e-12)) << "filter " << f.index << " phase " << which;
    }
  }
}

TEST(Gabor, MagnitudeDoesNotDependOnPhase) {
  // Sets I and III differ in phi0 and sigma; with the same sigma the magnitudes agree.
  GaborSet a = GaborSet::paper(1), b = GaborSet::paper(1);
  b.phi0 = -M_PI / 4;
  GaborBank ba(a), bb(b);
  cv::Mat bins, grey;
  hsv_bins_and_grey(pattern_frame(40, 30), kDefaults, bins, grey);
  cv::Mat r0, r1, s0, s1;
  const auto& f = ba.filters()[7];
  gabor_real_responses(gabor_complex_response(grey, f), a.phi0, r0, r1);
  gabor_real_responses(gabor_complex_response(grey, bb.filters()[7]), b.phi0, s0, s1);
  cv::Mat m1, m2;
  cv::magnitude(r0, r1, m1);
  cv::magnitude(s0, s1, m2);
  EXPECT_LE(cv::norm(m1 - m2, cv::NORM_INF), 1e-12);
  EXPECT_GT(cv::norm(r0 - s0, cv::NORM_INF), 1e-4);  // the real responses do differ
}

TEST(Scalar, HistogramsAndTextureAreWellFormed) {
  FeatureParams p;
  const auto f = extract_scalar(random_frame(60, 45, 3), p);
  EXPECT_EQ(f.grid.count(), 5 * 4);
  f.set.Check("scalar");
  for (size_t r = 0; r < f.set.rows(); ++r) {
    int sum = 0;
    for (int64_t k = f.set.hist_indptr[r]; k < f.set.hist_indptr[r + 1]; ++k) sum += f.set.hist_counts[k];
    EXPECT_EQ(sum, 225);
    double t = 0;
    for (int k = 0; k < 40; ++k) t += f.set.texture_row(r)[k];
    EXPECT_NEAR(t, 1.0, 1e-5);
  }
  // A flat frame: one bin per window, and (masks keep their DC part) the same texture in
  // every window; a black frame has zero texture (sum 0: left as is).
  const auto flat = extract_scalar(cv::Mat(45, 45, CV_8UC3, cv::Scalar(10, 20, 30)), p);
  for (size_t r = 0; r < flat.set.rows(); ++r) {
    EXPECT_EQ(flat.set.hist_indptr[r + 1] - flat.set.hist_indptr[r], 1);
    for (int k = 0; k < 40; ++k) EXPECT_NEAR(flat.set.texture_row(r)[k], flat.set.texture_row(0)[k], 1e-6);
  }
  const auto black = extract_scalar(cv::Mat(30, 30, CV_8UC3, cv::Scalar(0, 0, 0)), p);
  for (float t : black.set.texture) EXPECT_EQ(t, 0.0f);
}

TEST(Scalar, GreyAnd16BitFramesAreAccepted) {
  FeatureParams p;
  p.gabor_set = 0;
  cv::Mat grey(20, 20, CV_8UC1, cv::Scalar(100));
  cv::Mat deep(20, 20, CV_16UC3, cv::Scalar(100 * 257, 100 * 257, 100 * 257));
  const auto a = extract_scalar(grey, p), b = extract_scalar(deep, p);
  EXPECT_EQ(a.set.hist_indices, b.set.hist_indices);
  EXPECT_THROW(extract_scalar(cv::Mat(), p), util::InputError);
  EXPECT_THROW(extract_scalar(cv::Mat(10, 10, CV_8UC3), p), util::InputError);
}

#ifdef WMSCENE_HAVE_OPENCL
namespace {

// Rule: texture within 1e-5 absolute everywhere; histograms identical in >= 99.5% of windows
// (both paths use the same exact integer binning, so we expect 100%).
void expect_paths_agree(const cv::Mat& frame, const FeatureParams& p, const std::string& what) {
  Extractor ocl(p, DeviceSpec::parse("opencl"));
  const auto a = ocl.extract(frame, what);
  const auto b = extract_scalar(frame, p);
  ASSERT_EQ(a.set.rows(), b.set.rows()) << what;
  size_t same = 0;
  for (size_t r = 0; r < a.set.rows(); ++r) {
    const auto ab = a.set.hist_indptr[r], ae = a.set.hist_indptr[r + 1];
    const auto bb = b.set.hist_indptr[r], be = b.set.hist_indptr[r + 1];
    bool eq = (ae - ab) == (be - bb);
    for (int64_t k = 0; eq && k < ae - ab; ++k)
      eq = a.set.hist_indices[ab + k] == b.set.hist_indices[bb + k] && a.set.hist_counts[ab + k] == b.set.hist_counts[bb + k];
    same += eq;
  }
  EXPECT_GE(static_cast<double>(same), 0.995 * a.set.rows()) << what;
  ASSERT_EQ(a.set.texture.size(), b.set.texture.size());
  double worst = 0;
  for (size_t i = 0; i < a.set.texture.size(); ++i) worst = std::max(worst, double(std::fabs(a.set.texture[i] - b.set.texture[i])));
  EXPECT_LE(worst, 1e-5) << what;
}

bool have_opencl() { return !ocl::list_devices().empty(); }

}  // namespace

TEST(OpenCL, MatchesScalarOnRandomAndPatternFrames) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  FeatureParams p;
  expect_paths_agree(random_frame(97, 61, 11), p, "random 97x61");
  expect_paths_agree(pattern_frame(160, 120), p, "pattern 160x120");
  expect_paths_agree(pattern_frame(15, 15), p, "one window");
  expect_paths_agree(pattern_frame(20, 16), p, "smaller than the radius");
}

TEST(OpenCL, MatchesScalarWithSegmentAwareWindows) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  FeatureParams p;
  p.segments = "graph";
  expect_paths_agree(random_frame(97, 61, 11), p, "segments, random 97x61");
  expect_paths_agree(pattern_frame(160, 120), p, "segments, pattern 160x120");
  p.segment.scale = 1, p.segment.k = 80, p.segment.min_size = 10;
  expect_paths_agree(pattern_frame(160, 120), p, "segments at full resolution, small k");
  p.gabor_set = 0;
  expect_paths_agree(pattern_frame(64, 48), p, "segments, colour only");
  FeatureParams pooled;
  pooled.segments = "graph", pooled.segment.pool = "segment";
  expect_paths_agree(random_frame(97, 61, 12), pooled, "segments pooled, random 97x61");
  expect_paths_agree(pattern_frame(160, 120), pooled, "segments pooled, pattern 160x120");
}

TEST(OpenCL, MatchesScalarWithTheGradientBlock) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  FeatureParams p;
  p.gradient.kind = "hog";
  expect_paths_agree(random_frame(97, 61, 13), p, "gradient, random 97x61");
  p.gradient.patch = 31, p.gradient.cells = 3, p.gradient.bins = 6;
  expect_paths_agree(pattern_frame(160, 120), p, "gradient 3x3x6 patch 31, pattern 160x120");
  p.gabor_set = 0;
  expect_paths_agree(pattern_frame(64, 48), p, "gradient without Gabor");
  p.segments = "graph", p.segment.pool = "segment";
  expect_paths_agree(pattern_frame(160, 120), p, "gradient, segments pooled");
}

TEST(OpenCL, MatchesScalarForEachGaborSetAndTable2Setting) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  const cv::Mat frame = pattern_frame(120, 90);
  for (int set : {0, 2, 3}) {
    FeatureParams p;
    p.gabor_set = set;
    expect_paths_agree(frame, p, "gabor set " + std::to_string(set));
  }
  FeatureParams coarse;
  parse_bins("10x5x5", coarse);
  expect_paths_agree(frame, coarse, "bins 10x5x5");
  coarse.achromatic = true;
  expect_paths_agree(frame, coarse, "bins 10x5x5 achromatic");
  FeatureParams paper_achromatic;
  paper_achromatic.achromatic = true;
  expect_paths_agree(frame, paper_achromatic, "bins 100x10x10 achromatic");
  FeatureParams grey_world;
  grey_world.colour_norm = "grey-world";
  expect_paths_agree(frame, grey_world, "grey-world");
  FeatureParams local = grey_world;
  local.colour_norm = "local";
  expect_paths_agree(frame, local, "local");
  const int n[] = {18, 21, 24}, m[] = {12, 14, 16};
  for (int i = 0; i < 3; ++i) {
    FeatureParams p;
    p.window = n[i];
    p.shift = m[i];
    expect_paths_agree(frame, p, "N=" + std::to_string(n[i]));
  }
}

// Every 8-bit colour once (a 4096 x 4096 frame, colour only): the device's HSV bin equals the
// scalar path's for each colour, so every window's histogram is identical, for the paper's bins
// and the recommended coarse achromatic ones. The frame's 65 536 windows are also the case of a
// large frame whose histogram work-group the runtime would choose: before the group was capped
// (OclEngine hist_group) PoCL took 2048 work-items, 16 MiB of private slots on one thread's
// stack, and crashed.
TEST(OpenCL, EveryColourGetsTheScalarBin) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  cv::Mat frame(4096, 4096, CV_8UC3);
  for (int y = 0; y < frame.rows; ++y)
    for (int x = 0; x < frame.cols; ++x)
      frame.at<cv::Vec3b>(y, x) = cv::Vec3b(uchar(x & 255), uchar(y & 255), uchar((y >> 8) * 16 + (x >> 8)));
  FeatureParams paper;
  paper.gabor_set = 0, paper.window = 16, paper.shift = 16;
  FeatureParams coarse = paper;
  parse_bins("10x5x5", coarse);
  coarse.achromatic = true;
  FeatureParams widest = paper;  // the largest numerators of the device's division (kernels/features.cl idiv16)
  parse_bins("1000x8x8", widest);
  for (const auto& [p, what] : {std::pair{paper, "100x10x10"}, std::pair{coarse, "10x5x5 achromatic"}, std::pair{widest, "1000x8x8"}}) {
    Extractor ocl(p, DeviceSpec::parse("opencl"));
    const auto a = ocl.extract(frame, what).set, b = extract_scalar(frame, p).set;
    ASSERT_EQ(a.rows(), 65536u) << what;
    EXPECT_EQ(a.hist_indptr, b.hist_indptr) << what;
    EXPECT_EQ(a.hist_indices, b.hist_indices) << what;
    EXPECT_EQ(a.hist_counts, b.hist_counts) << what;
  }
}

TEST(OpenCL, MatchesScalarOnRealHallwayFrames) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  const auto dir = hallway_dir();
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "../shared/data/rtabmap-hallway absent";
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.path().extension() == ".jpg") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  ASSERT_FALSE(files.empty());
  for (size_t i = 0; i < files.size(); i += files.size() / 3 + 1) {
    const cv::Mat img = cv::imread(files[i].string(), cv::IMREAD_COLOR);
    expect_paths_agree(img, kDefaults, files[i].filename().string());
    FeatureParams seg;
    seg.segments = "graph";
    expect_paths_agree(img, seg, files[i].filename().string() + " with segments");
  }
}

TEST(OpenCL, BatchEqualsSingleFrames) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  Extractor ex(kDefaults, DeviceSpec::parse("opencl"));
  std::vector<cv::Mat> frames = {random_frame(80, 60, 1), pattern_frame(100, 70), random_frame(80, 60, 2)};
  const auto batch = ex.extract_batch(frames);
  ASSERT_EQ(batch.size(), 3u);
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto one = ex.extract(frames[i]);
    EXPECT_EQ(batch[i].set.hist_indices, one.set.hist_indices);
    EXPECT_EQ(batch[i].set.texture, one.set.texture);
  }
}
#endif

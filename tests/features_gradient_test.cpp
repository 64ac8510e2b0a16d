// The gradient-geometry block (features/gradient.hpp): the integral-image path against direct
// sums, the orientation bins of hand-made edges, gain invariance, the flat-patch floor, the
// layout in the feature rows, pooling, and the parameters through a features file.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numeric>
#include <unistd.h>

#include <opencv2/imgproc.hpp>

#include "features/extract.hpp"
#include "features/features_file.hpp"
#include "features/gradient.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"

using namespace wmscene;
using namespace wmscene::features;

namespace {

cv::Mat random_grey(int w, int h, uint64_t seed) {
  util::Rng rng(seed);
  cv::Mat g(h, w, CV_64F);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) g.at<double>(y, x) = static_cast<double>(rng.below(256)) / 255.0;
  return g;
}

// A step edge: 0.2 left of (or above) the middle, 0.8 beyond; vertical == true steps along x.
cv::Mat step(int w, int h, bool vertical) {
  cv::Mat g(h, w, CV_64F);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) g.at<double>(y, x) = (vertical ? x >= w / 2 : y >= h / 2) ? 0.8 : 0.2;
  return g;
}

std::vector<float> block(const cv::Mat& grey, const GradientParams& p, int window, int shift, int w) {
  FeatureParams fp;
  fp.window = window, fp.shift = shift, fp.gradient = p;
  const WindowGrid grid = WindowGrid::of(grey.cols, grey.rows, fp);
  std::vector<float> out(static_cast<size_t>(grid.count() * p.dims()));
  gradient_block(grey, grid, p, window, out.data(), p.dims(), 0);
  return {out.begin() + w * p.dims(), out.begin() + (w + 1) * p.dims()};
}

GradientParams hog(int cells = 2, int bins = 8, int patch = 0) {
  GradientParams p;
  p.kind = "hog", p.cells = cells, p.bins = bins, p.patch = patch;
  return p;
}

}  // namespace

TEST(Gradient, IntegralImagesMatchDirectSums) {
  const cv::Mat grey = random_grey(61, 47, 3);
  for (const GradientParams& p : {hog(), hog(3, 6, 0), hog(2, 8, 31), hog(4, 5, 9)}) {
    FeatureParams fp;
    fp.gradient = p;
    const WindowGrid grid = WindowGrid::of(grey.cols, grey.rows, fp);
    std::vector<float> out(static_cast<size_t>(grid.count() * (p.dims() + 3)), -1.0f);
    gradient_block(grey, grid, p, fp.window, out.data(), p.dims() + 3, 3);  // stride and offset honoured
    for (int w = 0; w < grid.count(); ++w) {
      const std::vector<double> want = gradient_reference(grey, grid, p, fp.window, w);
      for (int k = 0; k < 3; ++k) ASSERT_EQ(out[static_cast<size_t>(w * (p.dims() + 3) + k)], -1.0f) << "offset overwritten";
      for (int k = 0; k < p.dims(); ++k)
        ASSERT_NEAR(out[static_cast<size_t>(w * (p.dims() + 3) + 3 + k)], want[static_cast<size_t>(k)], 1e-6)
            << "cells " << p.cells << " bins " << p.bins << " patch " << p.patch << " window " << w << " value " << k;
    }
  }
}

TEST(Gradient, EdgesLandInTheirOrientationBins) {
  // Intensity changing along x: angle 0, halfway between the last bin and bin 0.
  const auto v = block(step(15, 15, true), hog(1, 8), 15, 10, 0);
  EXPECT_NEAR(v[0], 0.5, 1e-6);
  EXPECT_NEAR(v[7], 0.5, 1e-6);
  for (int b = 1; b < 7; ++b) EXPECT_EQ(v[static_cast<size_t>(b)], 0.0f) << b;
  // Along y: angle pi/2, halfway between bins 3 and 4.
  const auto h = block(step(15, 15, false), hog(1, 8), 15, 10, 0);
  EXPECT_NEAR(h[3], 0.5, 1e-6);
  EXPECT_NEAR(h[4], 0.5, 1e-6);
  // A vertical edge in the right half of the window: only the right cells hold it.
  const auto c = block(step(20, 15, true), hog(2, 8), 15, 10, 0);  // edge at x = 10, cells [0, 7) [7, 15)
  double left = 0, right = 0;
  for (int cy = 0; cy < 2; ++cy)
    for (int b = 0; b < 8; ++b) left += c[static_cast<size_t>((cy * 2) * 8 + b)], right += c[static_cast<size_t>((cy * 2 + 1) * 8 + b)];
  EXPECT_EQ(left, 0.0);
  EXPECT_NEAR(right, 1.0, 1e-6);
}

TEST(Gradient, AGainOfTheLightCancelsAndFlatPatchesStayNearZero) {
  const cv::Mat grey = random_grey(40, 30, 9);
  const cv::Mat dim = grey * 0.4;
  for (int w = 0; w < 6; ++w) {
    const auto a = block(grey, hog(), 15, 10, w), b = block(dim, hog(), 15, 10, w);
    EXPECT_NEAR(std::accumulate(a.begin(), a.end(), 0.0), 1.0, 1e-5);
    for (size_t k = 0; k < a.size(); ++k) ASSERT_NEAR(a[k], b[k], 1e-6) << w << " " << k;
  }
  const cv::Mat flat(30, 40, CV_64F, cv::Scalar(0.5));
  for (float x : block(flat, hog(), 15, 10, 0)) EXPECT_EQ(x, 0.0f);
  // Faint noise (mean magnitude well below the floor of 0.02) sums to less than the weight.
  const cv::Mat faint = flat + (grey - 0.5) * 0.01;
  const auto f = block(faint, hog(), 15, 10, 0);
  const double sum = std::accumulate(f.begin(), f.end(), 0.0);
  EXPECT_GT(sum, 0.0);
  EXPECT_LT(sum, 0.5);
}

TEST(Gradient, TheBlockFollowsTheGaborValuesInEveryRowAndPoolsAsAMean) {
  util::Rng rng(5);
  cv::Mat frame(48, 64, CV_8UC3);
  for (int y = 0; y < frame.rows; ++y)
    for (int x = 0; x < frame.cols; ++x)
      frame.at<cv::Vec3b>(y, x) = x < 30 ? cv::Vec3b(40, 60, 200) : cv::Vec3b(uint8_t(rng.below(256)), 90, 90);
  FeatureParams plain, p;
  p.gradient = hog(2, 8, 21);
  const auto a = extract_scalar(frame, plain), b = extract_scalar(frame, p);
  const int g = plain.gabor_dims(), t = p.texture_dims();
  ASSERT_EQ(t, g + 32);
  ASSERT_EQ(b.set.texture_dims, t);
  EXPECT_EQ(a.set.hist_counts, b.set.hist_counts);
  const WindowGrid& grid = b.grid;
  for (int w = 0; w < grid.count(); ++w) {
    for (int k = 0; k < g; ++k) ASSERT_EQ(a.set.texture_row(w)[k], b.set.texture_row(w)[k]);
    const auto want = gradient_reference(grey_of(frame), grid, p.gradient, p.window, w);
    for (int k = 0; k < 32; ++k) ASSERT_NEAR(b.set.texture_row(w)[g + k], want[static_cast<size_t>(k)], 1e-6);
  }
  // Pooled segments: the gradient block is the mean of the segment's window blocks.
  FeatureParams pooled = p, masked = p;
  pooled.segments = masked.segments = "graph";
  pooled.segment.scale = masked.segment.scale = 1;
  pooled.segment.pool = "segment";
  const auto m = extract_scalar(frame, masked), q = extract_scalar(frame, pooled);
  const RowGroups groups = group_equal_rows(q.set);
  ASSERT_GE(groups.first.size(), 2u);
  for (size_t gi = 0; gi < groups.first.size(); ++gi) {
    std::vector<double> mean(32, 0.0);
    size_t n = 0;
    for (size_t r = 0; r < q.set.rows(); ++r)
      if (groups.of[r] == gi) {
        ++n;
        for (int k = 0; k < 32; ++k) mean[static_cast<size_t>(k)] += m.set.texture_row(r)[g + k];
      }
    for (int k = 0; k < 32; ++k)
      ASSERT_NEAR(q.set.texture_row(groups.first[gi])[g + k], mean[static_cast<size_t>(k)] / n, 1e-6) << gi << " " << k;
  }
}

TEST(Gradient, ParametersTravelThroughTheFeaturesFileAndAreChecked) {
  FeatureParams p;
  p.gabor_set = 0;
  p.gradient = hog(3, 6, 25);
  p.gradient.weight = 0.5, p.gradient.floor = 0.05;
  cv::Mat frame(40, 50, CV_8UC3, cv::Scalar(20, 120, 220));
  cv::rectangle(frame, {10, 8}, {30, 30}, cv::Scalar(200, 30, 30), -1);
  const auto f = extract_scalar(frame, p);
  EXPECT_EQ(f.set.texture_dims, 54);
  const auto path = std::filesystem::temp_directory_path() / ("wmscene_gradient_" + std::to_string(::getpid()) + ".h5");
  write_features_file(path.string(), f, "test");
  const auto back = read_features_file_in_process(path.string());
  std::filesystem::remove(path);
  EXPECT_TRUE(back.params == p);
  EXPECT_EQ(back.set.texture, f.set.texture);
  EXPECT_NE(p.describe().find("gradient=hog(3x3x6 patch=25"), std::string::npos) << p.describe();
  FeatureParams other = p;
  other.gradient.weight = 1.0;
  EXPECT_FALSE(other == p);
  struct Bad {
    void (*set)(GradientParams&);
    const char* field;
  };
  const Bad bad[] = {{[](GradientParams& g) { g.kind = "sift"; }, "gradient"},
                     {[](GradientParams& g) { g.cells = 0; }, "gradient_cells"},
                     {[](GradientParams& g) { g.bins = 1; }, "gradient_bins"},
                     {[](GradientParams& g) { g.patch = 2; }, "gradient_patch"},
                     {[](GradientParams& g) { g.weight = std::nan(""); }, "gradient_weight"},
                     {[](GradientParams& g) { g.floor = 0; }, "gradient_floor"}};
  for (const Bad& b : bad) {
    FeatureParams q = p;
    b.set(q.gradient);
    try {
      q.Check();
      ADD_FAILURE() << b.field << " not refused";
    } catch (const util::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(b.field), std::string::npos) << e.what();
    }
  }
}

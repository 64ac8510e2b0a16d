// Segment-aware windows: the graph segmentation against its reference implementation and
// hand-made frames, the largest-remainder rescale, and the masked window features against the
// plain definition where one segment covers the window.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <opencv2/imgproc.hpp>

#include "features/extract.hpp"
#include "features/features_file.hpp"
#include "features/hsv.hpp"
#include "features/segment.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"

using namespace wmscene;
using namespace wmscene::features;

namespace {

// Flat rectangles of a few colours with pixel noise: segments with clear and with weak edges.
cv::Mat blocks_frame(int w, int h, uint64_t seed, int noise) {
  util::Rng rng(seed);
  cv::Mat m(h, w, CV_8UC3);
  const cv::Vec3b colours[4] = {{40, 60, 200}, {200, 180, 40}, {90, 90, 90}, {60, 200, 70}};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const cv::Vec3b c = colours[((x * 3) / w + 2 * ((y * 2) / h)) % 4];
      for (int k = 0; k < 3; ++k)
        m.at<cv::Vec3b>(y, x)[k] = static_cast<uint8_t>(std::clamp<int>(c[k] + int(rng.below(2 * noise + 1)) - noise, 0, 255));
    }
  return m;
}

std::vector<int32_t> flat(const cv::Mat& labels) {
  return std::vector<int32_t>(labels.ptr<int32_t>(0), labels.ptr<int32_t>(0) + labels.total());
}

int segments(const cv::Mat& labels) {
  double mx = 0;
  cv::minMaxLoc(labels, nullptr, &mx);
  return static_cast<int>(mx) + 1;
}

}  // namespace

TEST(Segment, FastPathEqualsReference) {
  int cases = 0, multi = 0;
  for (uint64_t seed = 1; seed <= 4; ++seed)
    for (int noise : {0, 12, 40})
      for (double k : {20.0, 150.0, 600.0})
        for (int min_size : {1, 8})
          for (double sigma : {0.0, 0.8}) {
            SegmentParams p;
            p.k = k, p.min_size = min_size, p.sigma = sigma, p.scale = 1;
            const cv::Mat frame = blocks_frame(23 + int(seed), 17, seed, noise);
            const cv::Mat fast = segment_graph(frame, p);
            const std::vector<int32_t> ref = segment_reference(segment_prepare(frame, p), p);
            ASSERT_EQ(flat(fast), ref) << "seed " << seed << " noise " << noise << " k " << k << " min " << min_size
                                       << " sigma " << sigma;
            ++cases;
            multi += segments(fast) > 1;
          }
  EXPECT_EQ(cases, 144);
  EXPECT_GT(multi, 100) << "the cases should mostly give several segments";
}

TEST(Segment, EdgesAscendByWeightThenIndex) {
  SegmentParams p;
  p.scale = 1;
  const auto edges = segment_edges(segment_prepare(blocks_frame(20, 15, 3, 20), p));
  ASSERT_EQ(edges.size(), size_t(19 * 15 + 20 * 14 + 2 * 19 * 14));  // right, down, two diagonals
  for (size_t i = 1; i < edges.size(); ++i) {
    ASSERT_LE(edges[i - 1].w, edges[i].w);
    if (edges[i - 1].w == edges[i].w) {
      ASSERT_LE(edges[i - 1].a, edges[i].a);
    }
  }
}

TEST(Segment, FlatRegionsAreOneSegmentEach) {
  cv::Mat two(30, 40, CV_8UC3, cv::Scalar(200, 40, 40));
  two(cv::Rect(17, 0, 23, 30)).setTo(cv::Scalar(30, 30, 220));
  for (int scale : {1, 2}) {
    SegmentParams p;
    p.scale = scale, p.min_size = 100;  // the blurred columns at the edge join a side
    const cv::Mat l = segment_graph(two, p);
    ASSERT_EQ(segments(l), 2) << "scale " << scale;
    EXPECT_EQ(l.at<int32_t>(0, 0), 0);
    EXPECT_EQ(l.at<int32_t>(29, 39), 1);
    // The boundary within a pixel of the reduced frame (the smoothing blurs one column).
    for (int y = 0; y < 30; ++y) {
      EXPECT_EQ(l.at<int32_t>(y, 15 - scale), 0) << y;
      EXPECT_EQ(l.at<int32_t>(y, 18 + scale), 1) << y;
    }
  }
  // A frame of one colour is one segment; a huge k merges everything.
  EXPECT_EQ(segments(segment_graph(cv::Mat(20, 20, CV_8UC3, cv::Scalar(5, 6, 7)), SegmentParams{})), 1);
  SegmentParams huge;
  huge.k = 1e6;
  EXPECT_EQ(segments(segment_graph(blocks_frame(40, 30, 2, 30), huge)), 1);
}

TEST(Segment, BadInputNamesTheField) {
  const cv::Mat f(10, 10, CV_8UC3, cv::Scalar(1, 2, 3));
  auto fails_with = [&](SegmentParams p, const std::string& field) {
    try {
      segment_graph(f, p);
    } catch (const util::InputError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << field << " not refused";
  };
  SegmentParams p;
  p.k = 0;
  fails_with(p, "segment_k");
  p = {}, p.sigma = -1;
  fails_with(p, "segment_sigma");
  p = {}, p.min_size = 0;
  fails_with(p, "segment_min");
  p = {}, p.scale = 17;
  fails_with(p, "segment_scale");
  EXPECT_THROW(segment_graph(cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), SegmentParams{}), util::InputError);
  FeatureParams fp;
  fp.segments = "slic";
  EXPECT_THROW(fp.Check(), util::InputError);
}

TEST(Segment, RescaleByLargestRemainder) {
  std::vector<uint16_t> c = {3, 1};  // 4 pixels to 9: 6.75 and 2.25 -> floors 6, 2; one more to the first
  rescale_counts(c.data(), c.size(), 9);
  EXPECT_EQ(c, (std::vector<uint16_t>{7, 2}));
  c = {1, 1, 1};  // 3 to 8: 2.67 each: floors 2, two more, ties to the earlier bins
  rescale_counts(c.data(), c.size(), 8);
  EXPECT_EQ(c, (std::vector<uint16_t>{3, 3, 2}));
  c = {2, 3};  // already full: unchanged
  rescale_counts(c.data(), c.size(), 5);
  EXPECT_EQ(c, (std::vector<uint16_t>{2, 3}));
  c = {1, 5, 2, 1};  // 9 to 225: 25, 125, 50, 25 exactly
  rescale_counts(c.data(), c.size(), 225);
  EXPECT_EQ(c, (std::vector<uint16_t>{25, 125, 50, 25}));
}

TEST(Scalar, SegmentWindowsEqualPlainWindowsWhereOneSegmentCoversAll) {
  cv::Mat smooth(60, 80, CV_8UC3);
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x) smooth.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(60 + x), uint8_t(90 + y), 120);
  FeatureParams plain, seg;
  seg.segments = "graph";
  seg.segment.k = 1e6;  // one segment
  const auto a = extract_scalar(smooth, plain), b = extract_scalar(smooth, seg);
  ASSERT_EQ(a.set.rows(), b.set.rows());
  EXPECT_EQ(a.set.hist_indptr, b.set.hist_indptr);
  EXPECT_EQ(a.set.hist_indices, b.set.hist_indices);
  EXPECT_EQ(a.set.hist_counts, b.set.hist_counts);
  ASSERT_EQ(a.set.texture.size(), b.set.texture.size());
  for (size_t i = 0; i < a.set.texture.size(); ++i) ASSERT_NEAR(a.set.texture[i], b.set.texture[i], 1e-6) << i;
}

TEST(Scalar, SegmentWindowDescribesItsCentreSurface) {
  // Blue left of column 40, red from it on: the window at x = 30 (centre column 37) straddles
  // the edge; with segments it describes the blue surface alone.
  cv::Mat two(30, 90, CV_8UC3, cv::Scalar(200, 40, 40));
  two(cv::Rect(40, 0, 50, 30)).setTo(cv::Scalar(30, 30, 220));
  FeatureParams plain, seg;
  plain.gabor_set = seg.gabor_set = 0;
  seg.segments = "graph";
  seg.segment.scale = 1;
  seg.segment.sigma = 0;  // no blur: the segments end where the colours do
  const auto a = extract_scalar(two, plain), b = extract_scalar(two, seg);
  const size_t w = 3;  // x = 30, y = 0
  ASSERT_EQ(a.grid.x(static_cast<int>(w)), 30);
  EXPECT_EQ(a.set.hist_indptr[w + 1] - a.set.hist_indptr[w], 2) << "the plain window holds both colours";
  ASSERT_EQ(b.set.hist_indptr[w + 1] - b.set.hist_indptr[w], 1);
  const auto k = b.set.hist_indptr[w];
  EXPECT_EQ(b.set.hist_counts[k], 225) << "rescaled to N^2";
  const cv::Vec3b blue = two.at<cv::Vec3b>(0, 0);
  EXPECT_EQ(b.set.hist_indices[k], hsv_bin(blue[0], blue[1], blue[2], 100, 10, 10, false));
}

TEST(Scalar, SegmentParamsTravelThroughTheFeaturesFile) {
  FeatureParams p;
  p.segments = "graph";
  p.segment.k = 150, p.segment.sigma = 0.5, p.segment.min_size = 20, p.segment.scale = 3;
  p.gabor_set = 0;
  const auto f = extract_scalar(blocks_frame(64, 48, 5, 10), p);
  const auto path = std::filesystem::temp_directory_path() / ("wmscene_seg_" + std::to_string(::getpid()) + ".h5");
  write_features_file(path.string(), f, "test");
  const auto back = read_features_file_in_process(path.string());
  std::filesystem::remove(path);
  EXPECT_TRUE(back.params == p) << back.params.describe();
  EXPECT_EQ(back.params.segment.scale, 3);
  EXPECT_EQ(back.set.hist_counts, f.set.hist_counts);
  EXPECT_NE(p.describe().find("segments=graph"), std::string::npos);
}

TEST(Pool, ApportionKnownValues) {
  auto run = [](std::vector<uint64_t> in, uint64_t target) {
    std::vector<uint64_t> out(in.size());
    apportion(in.data(), in.size(), target, out.data());
    return out;
  };
  EXPECT_EQ(run({5, 3}, 4), (std::vector<uint64_t>{3, 1}));          // remainders 0.5 / 0.5: the earlier bin
  EXPECT_EQ(run({1, 1, 1}, 2), (std::vector<uint64_t>{1, 1, 0}));    // a bin may round to 0 when scaling down
  EXPECT_EQ(run({900, 450, 1}, 225), (std::vector<uint64_t>{150, 75, 0}));
  EXPECT_EQ(run({2, 7}, 9), (std::vector<uint64_t>{2, 7}));          // already the target
  EXPECT_EQ(run({1, 2}, 225), (std::vector<uint64_t>{75, 150}));
  EXPECT_THROW(run({0, 0}, 5), util::Error);
}

TEST(Pool, EveryWindowOfASegmentDescribesTheWholeSegment) {
  const cv::Mat frame = blocks_frame(96, 64, 3, 10);
  FeatureParams win, pool;
  win.segments = pool.segments = "graph";
  win.segment.scale = pool.segment.scale = 1;
  pool.segment.pool = "segment";
  const auto a = extract_scalar(frame, win), b = extract_scalar(frame, pool);
  const cv::Mat labels = segment_graph(frame, win.segment);
  ASSERT_EQ(a.set.rows(), b.set.rows());
  const int n = win.window, t = a.set.texture_dims;
  // Brute force: group the windows by their centre's label and pool the window rows by hand.
  std::map<int32_t, std::vector<size_t>> by_segment;
  for (int w = 0; w < a.grid.count(); ++w)
    by_segment[labels.at<int32_t>(a.grid.y(w) + n / 2, a.grid.x(w) + n / 2)].push_back(static_cast<size_t>(w));
  ASSERT_GE(by_segment.size(), 4u) << "the blocks give several segments";
  for (const auto& [label, rows] : by_segment) {
    std::map<int32_t, uint64_t> sum;
    std::vector<double> tex(static_cast<size_t>(t), 0.0);
    for (size_t r : rows) {
      for (int64_t k = a.set.hist_indptr[r]; k < a.set.hist_indptr[r + 1]; ++k) sum[a.set.hist_indices[k]] += a.set.hist_counts[k];
      for (int j = 0; j < t; ++j) tex[static_cast<size_t>(j)] += a.set.texture_row(r)[j];
    }
    std::vector<int32_t> bins;
    std::vector<uint64_t> counts, shares(sum.size());
    for (const auto& [bin, c] : sum) bins.push_back(bin), counts.push_back(c);
    apportion(counts.data(), counts.size(), static_cast<uint64_t>(n * n), shares.data());
    std::vector<int32_t> want_bins;
    std::vector<uint16_t> want_counts;
    for (size_t i = 0; i < bins.size(); ++i)
      if (shares[i] > 0) want_bins.push_back(bins[i]), want_counts.push_back(static_cast<uint16_t>(shares[i]));
    double total = 0;
    for (double v : tex) total += v;
    for (size_t r : rows) {
      const auto from = b.set.hist_indptr[r], to = b.set.hist_indptr[r + 1];
      ASSERT_EQ(std::vector<int32_t>(b.set.hist_indices.begin() + from, b.set.hist_indices.begin() + to), want_bins) << "segment " << label;
      ASSERT_EQ(std::vector<uint16_t>(b.set.hist_counts.begin() + from, b.set.hist_counts.begin() + to), want_counts);
      for (int j = 0; j < t; ++j) ASSERT_NEAR(b.set.texture_row(r)[j], tex[static_cast<size_t>(j)] / total, 1e-6);
    }
  }
  b.set.Check("pooled");
  EXPECT_EQ(group_equal_rows(b.set).first.size(), by_segment.size()) << "one distinct row per segment";
}

TEST(Pool, GroupEqualRowsAgainstPairwiseComparison) {
  FeatureParams p;
  p.segments = "graph", p.segment.pool = "segment", p.segment.scale = 1;
  auto f = extract_scalar(blocks_frame(80, 50, 7, 20), p);
  FeatureSet s = f.set;
  s.append(f.set);  // every row twice
  s.texture[s.texture.size() - 1] = std::nextafter(s.texture.back(), 2.0f);  // the last row now differs by one bit
  const RowGroups g = group_equal_rows(s);
  ASSERT_EQ(g.of.size(), s.rows());
  for (size_t a = 0; a < s.rows(); ++a) {
    EXPECT_EQ(g.first[g.of[a]] <= a, true);
    for (size_t b = a + 1; b < s.rows(); b += 7) {
      const bool equal = s.subset({a}).hist_indices == s.subset({b}).hist_indices &&
                         s.subset({a}).hist_counts == s.subset({b}).hist_counts && s.subset({a}).texture == s.subset({b}).texture;
      ASSERT_EQ(g.of[a] == g.of[b], equal) << a << " " << b;
    }
  }
  for (size_t i = 1; i < g.first.size(); ++i) EXPECT_LT(g.first[i - 1], g.first[i]);
  EXPECT_NE(g.of[s.rows() - 1], g.of[f.set.rows() - 1]) << "one bit of texture makes another group";
}

TEST(Pool, PoolTravelsThroughTheFeaturesFileAndIsChecked) {
  FeatureParams p;
  p.segments = "graph", p.segment.pool = "segment";
  p.gabor_set = 0;
  const auto f = extract_scalar(blocks_frame(64, 48, 5, 10), p);
  const auto path = std::filesystem::temp_directory_path() / ("wmscene_pool_" + std::to_string(::getpid()) + ".h5");
  write_features_file(path.string(), f, "test");
  const auto back = read_features_file_in_process(path.string());
  std::filesystem::remove(path);
  EXPECT_EQ(back.params.segment.pool, "segment");
  EXPECT_TRUE(back.params == p);
  EXPECT_NE(p.describe().find("pool=segment"), std::string::npos);
  FeatureParams window = p;
  window.segment.pool = "window";
  EXPECT_FALSE(window == p);
  FeatureParams bad = p;
  bad.segment.pool = "frame";
  try {
    bad.Check();
    ADD_FAILURE() << "segment_pool frame not refused";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("segment_pool"), std::string::npos) << e.what();
  }
}

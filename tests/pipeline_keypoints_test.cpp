// Keypoint units (--units orb, docs/percepts.md "Keypoint percepts"): the ORB rows against
// OpenCV's descriptors and the DESIGN.md distance, the popcount MST against the FeatureSet MST
// and a brute-force Kruskal, the cut's smallest percept in rows, a keypoint model built, saved,
// loaded and refused when hostile, and the perceiver's exact search against brute force.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numeric>
#include <random>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "expect_input_error.hpp"
#include "features/distance.hpp"
#include "features/keypoints.hpp"
#include "model/model.hpp"
#include "percepts/cluster.hpp"
#include "percepts/hamming_mst.hpp"
#include "pipeline/builder.hpp"
#include "pipeline/perceiver.hpp"
#include "util/h5.hpp"
#include "util/union_find.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

// A frame of coloured rectangles, discs and lines on a gradient: corners ORB finds. Frames of
// the same scene shifted by dx share most of their keypoints.
cv::Mat scene_image(int seed, int dx = 0) {
  cv::Mat img(240, 320, CV_8UC3);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(60 + y / 4), uint8_t(80 + x / 8), 90);
  std::mt19937 rng(static_cast<uint32_t>(seed));
  auto u = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  for (int i = 0; i < 40; ++i) {
    const cv::Scalar c(u(0, 255), u(0, 255), u(0, 255));
    const cv::Point a(u(-20, 340) + dx, u(-20, 260));
    switch (i % 3) {
      case 0: cv::rectangle(img, a, a + cv::Point(u(8, 60), u(8, 60)), c, cv::FILLED); break;
      case 1: cv::circle(img, a, u(4, 25), c, cv::FILLED); break;
      default: cv::line(img, a, a + cv::Point(u(-60, 60), u(-60, 60)), c, u(1, 4)); break;
    }
  }
  return img;
}

features::FeatureParams orb_params(int keypoints = 300) {
  features::FeatureParams p;
  p.units = "orb";
  p.keypoints = keypoints;
  return p;
}

// Kruskal over every pair: the MST's total weight under sqrt(Hamming).
double brute_force_mst_weight(const std::vector<features::OrbBits>& rows) {
  struct E {
    int h;
    uint32_t a, b;
  };
  std::vector<E> edges;
  for (uint32_t a = 0; a < rows.size(); ++a)
    for (uint32_t b = a + 1; b < rows.size(); ++b) edges.push_back({features::hamming(rows[a], rows[b]), a, b});
  std::sort(edges.begin(), edges.end(), [](const E& x, const E& y) { return x.h < y.h; });
  util::UnionFind uf(rows.size());
  double w = 0;
  for (const auto& e : edges) {
    const uint32_t ra = uf.find(e.a), rb = uf.find(e.b);
    if (ra == rb) continue;
    uf.parent[ra] = rb;
    w += features::bits_distance(e.h);
  }
  return w;
}

pipeline::FeatureCorpus corpus_of(const std::vector<cv::Mat>& images, const features::FeatureParams& p) {
  pipeline::FeatureCorpus c;
  for (size_t i = 0; i < images.size(); ++i) {
    c.frames.push_back(features::extract_keypoints(images[i], p));
    c.means.push_back(features::point_means(images[i], c.frames.back().points, p.window));
    c.files.push_back("frame" + std::to_string(i) + ".png");
    c.hashes.push_back(std::to_string(i));
    c.extract_ms.push_back(0);
  }
  return c;
}

pipeline::BuildOptions orb_build() {
  pipeline::BuildOptions o;
  o.params = orb_params();
  o.cluster.min_cluster_rows = 4;
  o.perceive.device = "scalar";
  o.perceive.max_chunks = 0;
  return o;
}

}  // namespace

// Each row is its keypoint's ORB descriptor, bit for bit, and the distance of DESIGN.md between
// two rows is sqrt(Hamming) / 256 (cv::norm NORM_HAMMING).
TEST(KeypointUnits, RowsAreOrbDescriptorsAndTheDistanceIsRootHamming) {
  const cv::Mat img = scene_image(1);
  const features::FrameFeatures f = features::extract_keypoints(img, orb_params());
  ASSERT_GT(f.set.rows(), 50u);
  ASSERT_EQ(f.points.size(), 2 * f.set.rows());
  EXPECT_EQ(f.grid.window, 1);
  EXPECT_EQ(f.grid.cols, img.cols);
  f.set.Check("keypoints");
  cv::Mat grey, desc;
  cv::cvtColor(img, grey, cv::COLOR_BGR2GRAY);
  std::vector<cv::KeyPoint> kp;
  cv::ORB::create(300)->detectAndCompute(grey, cv::noArray(), kp, desc);
  ASSERT_EQ(static_cast<size_t>(desc.rows), f.set.rows());
  const std::vector<features::OrbBits> bits = features::pack_bits(f.set, "keypoints");
  for (int i = 0; i < desc.rows; ++i) {
    EXPECT_EQ(bits[size_t(i)], features::bits_of_descriptor(desc.ptr<uint8_t>(i))) << "row " << i;
    EXPECT_FLOAT_EQ(f.points[2 * size_t(i)], kp[size_t(i)].pt.x);
  }
  for (int i = 0; i + 1 < desc.rows; i += 7) {
    const int h = static_cast<int>(cv::norm(desc.row(i), desc.row(i + 1), cv::NORM_HAMMING));
    EXPECT_EQ(features::hamming(bits[size_t(i)], bits[size_t(i) + 1]), h);
    EXPECT_NEAR(features::distance(f.set, size_t(i), f.set, size_t(i) + 1), std::sqrt(double(h)) / 256, 1e-12);
  }
  // Rows that are not descriptors are refused by name.
  features::FeatureSet bad = f.set;
  bad.hist_counts[0] = 2;
  test_support::expect_input_error([&] { features::pack_bits(bad, "the set"); }, "the set", "a count of 2");
}

// --keypoint-side: a frame above the side is detected on its INTER_AREA reduction. A frame that
// is another one enlarged 3 x (each pixel a 3 x 3 block) reduces to it exactly, so with the side
// at the small frame's width it has the small frame's descriptors, at the enlarged pixel
// centres; a frame within the side is detected as it is; the side is kept through the files.
TEST(KeypointUnits, FramesAboveTheKeypointSideAreDetectedAtIt) {
  const cv::Mat small = scene_image(3);  // 320 x 240
  cv::Mat big;
  cv::resize(small, big, cv::Size(), 3, 3, cv::INTER_NEAREST);
  features::FeatureParams p = orb_params();
  p.keypoint_side = 320;
  p.Check();
  const features::FrameFeatures fs = features::extract_keypoints(small, p), fb = features::extract_keypoints(big, p);
  ASSERT_GT(fs.set.rows(), 50u);
  EXPECT_EQ(fb.grid.cols, big.cols) << "the grid stays the frame's";
  ASSERT_EQ(fb.set.rows(), fs.set.rows());
  EXPECT_EQ(features::pack_bits(fb.set, "big"), features::pack_bits(fs.set, "small"));
  for (size_t i = 0; i < fs.points.size(); ++i) EXPECT_NEAR(fb.points[i], 3 * fs.points[i] + 1, 1e-3) << i;
  features::FeatureParams as_is = p;
  as_is.keypoint_side = 0;
  const features::FrameFeatures fa = features::extract_keypoints(big, as_is);
  EXPECT_NE(features::pack_bits(fa.set, "as is"), features::pack_bits(fb.set, "big")) << "the side must matter here";
  const features::FrameFeatures within = features::extract_keypoints(small, as_is);
  EXPECT_EQ(within.points, fs.points);
  EXPECT_EQ(features::pack_bits(within.set, "within"), features::pack_bits(fs.set, "small"));
  const features::FeatureParams defaults;  // named: GCC 12 warns of a temporary's strings as maybe uninitialised
  EXPECT_EQ(defaults.keypoint_side, 720);
  EXPECT_FALSE(p == as_is);
  features::FeatureParams bad = p;
  bad.keypoint_side = 10;
  test_support::expect_input_error([&] { bad.Check(); }, "keypoint_side", "64..100000");
}

// --fast-threshold: FAST's threshold is absolute, so a frame at 40% of the light gives fewer
// keypoints at cv::ORB's 20 than as it is, and at a threshold scaled with the light (8) about as
// many as the frame as it is at 20; the default is OpenCV's, and its range is checked.
TEST(KeypointUnits, TheFastThresholdDecidesTheCornersOfADarkFrame) {
  const cv::Mat frame = scene_image(5);
  cv::Mat dark;
  frame.convertTo(dark, -1, 0.4, 0.0);
  features::FeatureParams p = orb_params(2000);
  EXPECT_EQ(p.fast_threshold, 20);
  const size_t as_is = features::extract_keypoints(frame, p).set.rows();
  const size_t dark20 = features::extract_keypoints(dark, p).set.rows();
  features::FeatureParams low = p;
  low.fast_threshold = 8;
  low.Check();
  const size_t dark8 = features::extract_keypoints(dark, low).set.rows();
  ASSERT_GT(as_is, 50u);
  EXPECT_LT(dark20, as_is * 3 / 4) << "the light must cost corners at 20";
  EXPECT_GT(dark8, as_is * 4 / 5);
  EXPECT_LT(dark8, as_is * 6 / 5);
  EXPECT_GT(features::extract_keypoints(frame, low).set.rows(), as_is) << "a lower threshold finds more corners";
  EXPECT_FALSE(p == low);
  EXPECT_NE(low.describe().find("fast=8"), std::string::npos) << low.describe();
  EXPECT_EQ(p.describe().find("fast="), std::string::npos) << "the default is not named";
  for (int bad : {0, 256}) {
    features::FeatureParams b = p;
    b.fast_threshold = bad;
    test_support::expect_input_error([&] { b.Check(); }, "fast_threshold", "1..255");
  }
}

// --orb-levels / --orb-scale: with one level ORB sees the frame at one scale and finds fewer
// corners than over cv::ORB's 8 x 1.2 pyramid; 16 levels 1.1 apart find more; the pyramid is part
// of the parameters (a features file or model of another pyramid does not match) and its ranges
// are checked.
TEST(KeypointUnits, TheScalePyramidDecidesTheScalesTheCornersAreFoundAt) {
  const cv::Mat frame = scene_image(5);
  features::FeatureParams p = orb_params(5000);
  EXPECT_EQ(p.orb_levels, 8);
  EXPECT_EQ(p.orb_scale, 1.2);
  features::FeatureParams one = p, fine = p;
  one.orb_levels = 1;
  fine.orb_levels = 16;
  fine.orb_scale = 1.1;
  one.Check();
  fine.Check();
  const size_t at8 = features::extract_keypoints(frame, p).set.rows();
  const size_t at1 = features::extract_keypoints(frame, one).set.rows();
  const size_t at16 = features::extract_keypoints(frame, fine).set.rows();
  ASSERT_GT(at1, 20u);
  EXPECT_LT(at1, at8) << "the levels above the frame's scale add corners";
  EXPECT_GT(at16, at8) << "16 levels of 1.1 (a 4.2x range) against 8 of 1.2 (3.6x)";
  EXPECT_FALSE(p == fine);
  EXPECT_FALSE(p == one);
  EXPECT_NE(fine.describe().find("pyramid=16x1.1"), std::string::npos) << fine.describe();
  EXPECT_EQ(p.describe().find("pyramid"), std::string::npos) << "the default is not named";
  for (int bad : {0, 33}) {
    features::FeatureParams b = p;
    b.orb_levels = bad;
    test_support::expect_input_error([&] { b.Check(); }, "orb_levels", "1..32");
  }
  for (double bad : {1.0, 0.5, 2.5, std::nan("")}) {
    features::FeatureParams b = p;
    b.orb_scale = bad;
    test_support::expect_input_error([&] { b.Check(); }, "orb_scale", "at most 2");
  }
}

// The popcount Prim gives the tree of the FeatureSet's exact MST (same total weight) and of a
// brute-force Kruskal; two threads give the edges of one.
TEST(KeypointUnits, HammingMstIsTheExactTree) {
  features::FrameFeatures a = features::extract_keypoints(scene_image(2), orb_params(200));
  const features::FrameFeatures b = features::extract_keypoints(scene_image(2, 9), orb_params(200));
  a.set.append(b.set);
  const std::vector<features::OrbBits> rows = features::pack_bits(a.set, "rows");
  ASSERT_GT(rows.size(), 200u);
  const percepts::Mst fast = percepts::hamming_spanning_tree(rows, 1);
  ASSERT_EQ(fast.edges.size(), rows.size() - 1);
  percepts::MstOptions mo;
  mo.threads = 1;
  const percepts::Mst plain = percepts::minimum_spanning_tree(a.set, mo);
  EXPECT_NEAR(fast.total_weight, plain.total_weight, 1e-6 * plain.total_weight);
  EXPECT_NEAR(fast.total_weight, brute_force_mst_weight(rows), 1e-9 * fast.total_weight);
  // Enough rows for two threads (n / 4096 >= 2): random descriptors, the same edges.
  std::mt19937_64 rng(5);
  std::vector<features::OrbBits> many(9000);
  for (auto& r : many)
    for (auto& w : r) w = rng() & rng();  // sparse-ish bits: ties and near neighbours
  const percepts::Mst one = percepts::hamming_spanning_tree(many, 1), two = percepts::hamming_spanning_tree(many, 2);
  ASSERT_EQ(one.edges.size(), two.edges.size());
  for (size_t i = 0; i < one.edges.size(); ++i) {
    ASSERT_EQ(one.edges[i].u, two.edges[i].u) << i;
    ASSERT_EQ(one.edges[i].v, two.edges[i].v) << i;
  }
}

// The documented tree, edge for edge: Prim's rule written plainly (the next row is the one of
// least distance to the tree, ties to the smaller row; a row keeps its first best parent), against
// the vector scan with 1 thread on 1003 rows and 2 threads on 9001 (both with a scalar tail and
// many ties: two bits a byte).
TEST(KeypointUnits, HammingMstFollowsPrimsRuleEdgeForEdge) {
  std::mt19937_64 rng(21);
  for (const size_t n : {size_t(1003), size_t(9001)}) {
    std::vector<features::OrbBits> rows(n);
    for (auto& r : rows)
      for (auto& w : r) w = rng() & 0x0303030303030303ull;
    std::vector<int> best(n, INT32_MAX);
    std::vector<uint32_t> parent(n, 0);
    std::vector<char> in(n, 0);
    std::vector<percepts::MstEdge> want;
    size_t u = 0;
    in[0] = 1;
    for (size_t step = 1; step < n; ++step) {
      size_t next = n;
      for (size_t j = 0; j < n; ++j) {
        if (in[j]) continue;
        const int d = features::hamming(rows[u], rows[j]);
        if (d < best[j]) best[j] = d, parent[j] = uint32_t(u);
        if (next == n || best[j] < best[next]) next = j;
      }
      u = next;
      in[u] = 1;
      want.push_back({parent[u], uint32_t(u), features::bits_distance(best[u])});
    }
    const percepts::Mst got = percepts::hamming_spanning_tree(rows, n > 5000 ? 2 : 1);
    ASSERT_EQ(got.edges.size(), want.size());
    for (size_t i = 0; i < want.size(); ++i) {
      ASSERT_EQ(got.edges[i].u, want[i].u) << "n " << n << " edge " << i;
      ASSERT_EQ(got.edges[i].v, want[i].v) << "n " << n << " edge " << i;
      ASSERT_EQ(got.edges[i].weight, want[i].weight) << "n " << n << " edge " << i;
    }
  }
}

// The word-by-word table's scan (8 rows a step with AVX-512 VPOPCNTDQ, else scalar) gives
// nearest_bits' row and distance, ties to the smaller row: tables of 0..40 rows (the vector
// loop and its scalar tail), of 5000 rows with few distinct values (many ties, exact
// duplicates of the query at several rows) and queries that are rows of the table.
TEST(KeypointUnits, BitsTableScanIsTheBruteForceNearestRow) {
  std::printf("[   INFO   ] bits table scan: %s\n", features::BitsTable::scan_kind());
  std::mt19937_64 rng(11);
  auto random_row = [&](bool coarse) {
    features::OrbBits b{};
    for (auto& w : b) w = coarse ? (rng() & 0x0303030303030303ull) : rng();
    return b;
  };
  auto check = [&](const std::vector<features::OrbBits>& rows, const features::OrbBits& q, const std::string& what) {
    const features::BitsTable table(rows), hashed(rows, true);
    ASSERT_EQ(table.size(), rows.size());
    const features::BitsNeighbour a = table.nearest(q), b = features::nearest_bits(rows, q), c = hashed.nearest(q);
    ASSERT_EQ(c.index, a.index) << what << " (exact matches hashed)";
    ASSERT_EQ(c.hamming, a.hamming) << what << " (exact matches hashed)";
    int64_t brute = -1;
    int brute_h = -1;
    for (size_t r = 0; r < rows.size(); ++r) {
      const int h = features::hamming(rows[r], q);
      if (brute < 0 || h < brute_h) brute = int64_t(r), brute_h = h;
    }
    ASSERT_EQ(a.index, brute) << what;
    ASSERT_EQ(a.hamming, brute_h) << what;
    ASSERT_EQ(b.index, brute) << what;
  };
  for (size_t n = 0; n <= 40; ++n)
    for (int t = 0; t < 4; ++t) {
      std::vector<features::OrbBits> rows;
      for (size_t r = 0; r < n; ++r) rows.push_back(random_row(t >= 2));
      check(rows, random_row(t >= 2), "n " + std::to_string(n) + " trial " + std::to_string(t));
      if (n > 0) check(rows, rows[n / 2], "a row of n " + std::to_string(n));
    }
  std::vector<features::OrbBits> many;
  for (int r = 0; r < 5000; ++r) many.push_back(random_row(true));
  for (int k = 0; k < 5; ++k) many[size_t(100 + 997 * k)] = many[4321];  // duplicates before and after
  for (int t = 0; t < 200; ++t) check(many, random_row(true), "many, trial " + std::to_string(t));
  check(many, many[4321], "a duplicated row");
  EXPECT_EQ(features::BitsTable(many).nearest(many[4321]).index, 100);
  EXPECT_EQ(features::BitsTable(many, true).nearest(many[4321]).index, 100);
  EXPECT_EQ(features::BitsTable().nearest(many[0]).index, -1);
  // The nearest row and, in the same scan, the nearest row of another label than its (the
  // match-ratio test) against brute force: tables of 0..40 rows with 1..4 labels (coarse rows:
  // many ties between labels at the nearest distance), the 5000 rows with labels in runs, and
  // queries that are rows (distance 0: no other).
  auto check_match = [&](const std::vector<features::OrbBits>& rows, const std::vector<int32_t>& labels,
                         const features::OrbBits& q, const std::string& what) {
    int64_t index = -1;
    int hamming = -1, other = -1;
    for (size_t r = 0; r < rows.size(); ++r) {
      const int h = features::hamming(rows[r], q);
      if (index < 0 || h < hamming) index = int64_t(r), hamming = h;
    }
    for (size_t r = 0; r < rows.size(); ++r)
      if (labels[r] != labels[size_t(index)]) {
        const int h = features::hamming(rows[r], q);
        if (other < 0 || h < other) other = h;
      }
    if (hamming == 0) other = -1;
    for (bool hashed : {false, true}) {
      const features::BitsMatch m = features::BitsTable(rows, hashed).match(q, labels);
      ASSERT_EQ(m.index, index) << what << (hashed ? " (hashed)" : "");
      ASSERT_EQ(m.hamming, hamming) << what << (hashed ? " (hashed)" : "");
      ASSERT_EQ(m.other, other) << what << (hashed ? " (hashed)" : "");
    }
  };
  for (size_t n = 0; n <= 40; ++n)
    for (int t = 0; t < 8; ++t) {
      std::vector<features::OrbBits> rows;
      std::vector<int32_t> labels;
      for (size_t r = 0; r < n; ++r) rows.push_back(random_row(t % 2 == 1)), labels.push_back(int32_t(rng() % (t / 2 + 1)));
      check_match(rows, labels, random_row(t % 2 == 1), "n " + std::to_string(n) + " trial " + std::to_string(t));
      if (n > 0) check_match(rows, labels, rows[n / 2], "a row of n " + std::to_string(n));
    }
  std::vector<int32_t> runs;
  for (int r = 0; r < 5000; ++r) runs.push_back(int32_t((r / 37) % 5));
  for (int t = 0; t < 100; ++t) check_match(many, runs, random_row(true), "many, trial " + std::to_string(t));
  check_match(many, runs, many[4321], "a duplicated row");
  const std::vector<int32_t> one_label(many.size(), 2);
  EXPECT_EQ(features::BitsTable(many).match(random_row(true), one_label).other, -1) << "every row of one label: no other";
  EXPECT_GT(features::BitsTable(many).match(random_row(true), runs).other, 0) << "labels in runs: another label's row";
  EXPECT_EQ(features::BitsTable().match(many[0], {}).index, -1);
  test_support::expect_input_error([&] { features::BitsTable(many).match(many[0], std::vector<int32_t>(3, 0)); },
                                   "label", "labels of another length");
}

// --min-cluster-rows sets the smallest percept in rows, whatever the fraction says.
TEST(KeypointUnits, MinClusterRowsOverridesTheFraction) {
  // Two tight groups of 5 on a line, far apart: each is a percept with 5 rows, not with 0.01 x n.
  std::vector<percepts::MstEdge> edges;
  for (uint32_t i = 1; i < 10; ++i) edges.push_back({i - 1, i, i == 5 ? 10.0 : 1.0});
  percepts::ClusterOptions co;
  co.join = "none";
  co.min_cluster_size = 0.5;  // 5 rows: one split of 5 + 5 qualifies
  co.min_cluster_rows = 6;    // 6 rows: it does not
  EXPECT_EQ(percepts::cut_tree(10, edges, co).clusters, 1);
  co.min_cluster_rows = 5;
  EXPECT_EQ(percepts::cut_tree(10, edges, co).clusters, 2);
  co.min_cluster_rows = -1;
  test_support::expect_input_error([&] { co.Check(); }, "--min-cluster-rows", "a negative size");
}

// A keypoint model: cores of at least the smallest size, a reach per percept, no search tree;
// saved and loaded unchanged; hostile variants refused by field.
TEST(KeypointUnits, ModelBuildsSavesLoadsAndRefusesHostileFields) {
  const std::vector<cv::Mat> images = {scene_image(3), scene_image(3, 6), scene_image(3, 12), scene_image(4)};
  const pipeline::FeatureCorpus corpus = corpus_of(images, orb_params());
  const pipeline::BuildOptions o = orb_build();
  model::Model m = pipeline::learn_percepts(corpus, {0, 1, 2, 3}, o);
  ASSERT_GE(m.percepts.size(), 3u);
  ASSERT_EQ(m.assignment.reach.size(), m.percepts.size());
  EXPECT_TRUE(m.tree.centre.empty());
  std::map<int, int> size;
  for (int l : m.labels) ++size[l];
  for (const auto& p : m.percepts) {
    EXPECT_GE(size[p.id], 4) << p.name;
    EXPECT_GT(m.assignment.reach[size_t(p.id - 1)], 0.0) << p.name;
  }
  const fs::path dir = fs::temp_directory_path() / ("wmscene-keypoints-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "kp.h5").string();
  model::save_model(m, path);
  const model::Model back = model::load_model_in_process(path);
  EXPECT_TRUE(back.params.keypoint_units());
  EXPECT_EQ(back.params.keypoints, 300);
  EXPECT_EQ(back.params.keypoint_side, features::kDefaultKeypointSide);
  // A copy of the model without one of its feature attributes (a file written before it).
  auto without = [&](const char* attribute, const std::string& name) {
    const std::string old = (dir / name).string();
    fs::copy_file(path, old);
    util::h5::Handle f(H5Fopen(old.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
    util::h5::Handle g(f.valid() ? H5Gopen2(f.id(), "features", H5P_DEFAULT) : -1);
    const bool deleted = g.valid() && H5Adelete(g.id(), attribute) >= 0;
    EXPECT_TRUE(deleted) << attribute;
    return old;
  };
  // Written before --keypoint-side: its frames were detected as they were.
  EXPECT_EQ(model::load_model(without("keypoint_side", "kp-noside.h5")).params.keypoint_side, 0);
  EXPECT_EQ(back.params.fast_threshold, 20);
  {  // Written before --fast-threshold: detected at cv::ORB's 20; another threshold is kept.
    EXPECT_EQ(model::load_model(without("fast_threshold", "kp-nofast.h5")).params.fast_threshold, 20);
    {  // A hostile threshold is refused by name.
      const std::string bad = without("fast_threshold", "kp-fast0.h5");
      {
        util::h5::Handle f(H5Fopen(bad.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
        util::h5::Handle g(f.valid() ? H5Gopen2(f.id(), "features", H5P_DEFAULT) : -1);
        ASSERT_TRUE(g.valid());
        util::h5::write_attr(g.id(), "fast_threshold", int64_t(0));
      }
      test_support::expect_input_error([&] { model::load_model(bad); }, "fast_threshold", "1..255");
    }
    model::Model low = m;
    low.params.fast_threshold = 9;
    const std::string lp = (dir / "kp-fast9.h5").string();
    model::save_model(low, lp);
    EXPECT_EQ(model::load_model_in_process(lp).params.fast_threshold, 9);
    EXPECT_EQ(model::load_model(lp).params.fast_threshold, 9) << "through the isolated reader's wire too";
  }
  EXPECT_EQ(back.params.orb_levels, 8);
  EXPECT_EQ(back.params.orb_scale, 1.2);
  {  // Written before --orb-levels / --orb-scale: cv::ORB's 8 x 1.2; another pyramid is kept.
    EXPECT_EQ(model::load_model(without("orb_levels", "kp-nolevels.h5")).params.orb_levels, 8);
    EXPECT_EQ(model::load_model(without("orb_scale", "kp-noscale.h5")).params.orb_scale, 1.2);
    {  // A hostile factor is refused by name.
      const std::string bad = without("orb_scale", "kp-scale0.h5");
      {
        util::h5::Handle f(H5Fopen(bad.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
        util::h5::Handle g(f.valid() ? H5Gopen2(f.id(), "features", H5P_DEFAULT) : -1);
        ASSERT_TRUE(g.valid());
        util::h5::write_attr(g.id(), "orb_scale", 0.0);
      }
      test_support::expect_input_error([&] { model::load_model(bad); }, "orb_scale", "at most 2");
    }
    model::Model fine = m;
    fine.params.orb_levels = 16;
    fine.params.orb_scale = 1.1;
    const std::string fp = (dir / "kp-16x11.h5").string();
    model::save_model(fine, fp);
    const model::Model in_process = model::load_model_in_process(fp), isolated = model::load_model(fp);
    EXPECT_EQ(in_process.params.orb_levels, 16);
    EXPECT_EQ(in_process.params.orb_scale, 1.1);
    EXPECT_EQ(isolated.params.orb_levels, 16) << "through the isolated reader's wire too";
    EXPECT_EQ(isolated.params.orb_scale, 1.1);
  }
  EXPECT_EQ(back.assignment.reach, m.assignment.reach);
  EXPECT_EQ(back.assignment.match_ratio, pipeline::kDefaultMatchRatio);
  EXPECT_EQ(model::load_model(path).assignment.match_ratio, pipeline::kDefaultMatchRatio) << "through the wire too";
  {  // The ratio test is what a version-5 reader would skip: the file is version 6.
    util::h5::Handle f = util::h5::open_file(path);
    EXPECT_EQ(util::h5::read_attr_int(f.id(), "format_version", path), 6);
  }
  EXPECT_EQ(back.labels, m.labels);
  ASSERT_TRUE(m.keypoint_rows);
  EXPECT_FALSE(m.database) << "a keypoint model holds bits, not a FeatureSet";
  EXPECT_EQ(*back.keypoint_rows, *m.keypoint_rows);
  EXPECT_FALSE(back.database);
  // Through the child process and the wire, the same rows.
  const model::Model isolated = model::load_model(path);
  EXPECT_EQ(*isolated.keypoint_rows, *m.keypoint_rows);
  EXPECT_EQ(isolated.labels, m.labels);
  const size_t rows = m.database_rows();
  EXPECT_EQ(rows, m.keypoint_rows->size());
  {  // Version 5 stores the bits, 4 words a row, and no CSR arrays.
    util::h5::Handle f = util::h5::open_file(path);
    util::h5::Handle g = util::h5::open_group(f.id(), "database", path);
    EXPECT_EQ(util::h5::read<uint64_t>(g.id(), "bits", path, {rows, 4}), features::bits_to_words(*m.keypoint_rows));
    EXPECT_LE(H5Lexists(g.id(), "hist_indices", H5P_DEFAULT), 0);
  }
  const features::FeatureSet csr = features::keypoint_set(*m.keypoint_rows);
  EXPECT_EQ(features::pack_bits(csr, "csr"), *m.keypoint_rows);  // keypoint_set is pack_bits' inverse
  auto write_csr = [&](hid_t g, const features::FeatureSet& set) {
    util::h5::write(g, "hist_indptr", set.hist_indptr);
    util::h5::write(g, "hist_indices", set.hist_indices);
    util::h5::write(g, "hist_counts", set.hist_counts);
    util::h5::write(g, "texture", set.texture, {rows, 0});
  };
  auto as_version4 = [&](const std::string& name, const features::FeatureSet& set) {
    const std::string old = (dir / name).string();
    fs::copy_file(path, old);
    util::h5::Handle f(H5Fopen(old.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
    EXPECT_TRUE(f.valid());
    util::h5::write_attr(f.id(), "format_version", int64_t(4));
    util::h5::Handle g(H5Gopen2(f.id(), "database", H5P_DEFAULT));
    H5Ldelete(g.id(), "bits", H5P_DEFAULT);
    write_csr(g.id(), set);
    return old;
  };
  // A version 4 keypoint file (the CSR arrays) still loads, the same rows; one whose CSR rows
  // are not descriptors (a count of 7) is refused by name.
  EXPECT_EQ(*model::load_model(as_version4("kp4.h5", csr)).keypoint_rows, *m.keypoint_rows);
  features::FeatureSet seven = csr;
  seven.hist_counts[3] = 7;
  test_support::expect_input_error([&] { model::load_model(as_version4("kp4-bad.h5", seven)); }, "database",
                                   "a count of 7 in a version 4 file");
  {  // Bits of the wrong shape are refused by name.
    const std::string odd = (dir / "kp-odd.h5").string();
    fs::copy_file(path, odd);
    {
      util::h5::Handle f(H5Fopen(odd.c_str(), H5F_ACC_RDWR, H5P_DEFAULT));
      ASSERT_TRUE(f.valid());
      util::h5::Handle g(H5Gopen2(f.id(), "database", H5P_DEFAULT));
      H5Ldelete(g.id(), "bits", H5P_DEFAULT);
      util::h5::write(g.id(), "bits", std::vector<uint64_t>(rows * 3, 1), {rows, 3});
    }
    test_support::expect_input_error([&] { model::load_model(odd); }, "database:bits", "bits of 3 words a row");
  }
  model::Model bad = m;
  for (double r : {-0.5, 1.5, std::nan("")}) {
    bad.assignment.match_ratio = r;
    test_support::expect_input_error([&] { model::validate_model(bad, "m"); }, "match_ratio", "a match ratio out of range");
  }
  bad = m;
  bad.assignment.reach[0] = -1;
  test_support::expect_input_error([&] { model::validate_model(bad, "m"); }, "reach", "a negative reach");
  bad = m;
  bad.assignment.reach.pop_back();
  test_support::expect_input_error([&] { model::validate_model(bad, "m"); }, "reach", "a reach too short");
  bad = m;
  bad.database = std::make_shared<features::FeatureSet>(csr);
  test_support::expect_input_error([&] { model::validate_model(bad, "m"); }, "database", "a set beside the bits");
  bad = m;
  bad.keypoint_rows = nullptr;
  test_support::expect_input_error([&] { model::validate_model(bad, "m"); }, "database", "no rows");
  bad = m;
  auto fewer = std::make_shared<std::vector<features::OrbBits>>(*m.keypoint_rows);
  fewer->pop_back();
  bad.keypoint_rows = fewer;
  test_support::expect_input_error([&] { model::validate_model(bad, "m"); }, "labels or frame", "a row fewer");
  fs::remove_all(dir);
}

// The perceiver's popcount search against brute force over the DESIGN.md distance: each unit
// takes its nearest database row's percept when within the gate and that percept's reach and,
// at the default match ratio, when that row is nearer than 0.95 x the nearest row of another
// label in Hamming bits (without the ratio test, every unit that the reach lets in);
// chunks are one per percept present with its units counted. A training frame labels its own
// keypoints as the build did.
TEST(KeypointUnits, PerceiverMatchesBruteForceAndChunksArePerceptsPresent) {
  const std::vector<cv::Mat> images = {scene_image(5), scene_image(5, 7), scene_image(6)};
  const features::FeatureParams p = orb_params();
  const pipeline::FeatureCorpus corpus = corpus_of(images, p);
  const pipeline::BuildOptions o = orb_build();
  model::Model m = pipeline::learn_percepts(corpus, {0, 1, 2}, o);
  ASSERT_EQ(m.assignment.match_ratio, pipeline::kDefaultMatchRatio);
  const pipeline::Perceiver perceiver(m, o.perceive);
  // A training frame: every keypoint is its own nearest row (distance 0).
  const pipeline::Perception own = perceiver.perceive_features(corpus.frames[0], "frame 0");
  ASSERT_EQ(own.labels.labels.size(), corpus.frames[0].set.rows());
  for (size_t k = 0; k < own.labels.labels.size(); ++k) EXPECT_EQ(own.labels.labels[k], m.labels[k]) << k;
  // A frame of the scene shifted further: brute force decides each unit.
  const features::FrameFeatures q = features::extract_keypoints(scene_image(5, 14), p);
  const pipeline::Perception seen = perceiver.perceive_features(q, "query");
  size_t assigned = 0;
  std::map<int, int> count;
  const features::FeatureSet db = features::keypoint_set(*m.keypoint_rows);  // DESIGN.md's distance on the set
  const std::vector<features::OrbBits> qbits = features::pack_bits(q.set, "query");
  size_t reached = 0, distinct = 0;
  std::vector<int> reach_only(q.set.rows(), 0);
  for (size_t k = 0; k < q.set.rows(); ++k) {
    double best = INFINITY;
    size_t at = 0;
    for (size_t r = 0; r < db.rows(); ++r)
      if (const double d = features::distance(q.set, k, db, r); d < best) best = d, at = r;
    const int l = m.labels[at];
    const bool reach = m.assignment.takes(l, best * (1 - 1e-12));
    int other = -1;  // Hamming bits to the nearest row of another label
    for (size_t r = 0; r < db.rows(); ++r)
      if (m.labels[r] != l) {
        const int h = features::hamming((*m.keypoint_rows)[r], qbits[k]);
        if (other < 0 || h < other) other = h;
      }
    const int h1 = features::hamming((*m.keypoint_rows)[at], qbits[k]);
    const bool ratio = h1 == 0 || other < 0 || double(h1) < pipeline::kDefaultMatchRatio * double(other);
    const int want = reach && ratio ? l : 0;
    EXPECT_EQ(seen.labels.labels[k], want) << "unit " << k;
    reach_only[k] = reach ? l : 0;
    reached += reach;
    distinct += reach && ratio;
    assigned += want > 0;
    if (want > 0) ++count[want];
  }
  EXPECT_GT(assigned, 0u);
  EXPECT_LT(assigned, q.set.rows());  // the reach leaves some out
  EXPECT_LT(distinct, reached) << "the ratio test leaves some out that the reach lets in";
  m.assignment.match_ratio = 0.0;  // off: every unit the reach lets in
  EXPECT_EQ(pipeline::Perceiver(m, o.perceive).perceive_features(q, "query").labels.labels, reach_only);
  ASSERT_EQ(seen.chunks.size(), count.size());
  for (const auto& c : seen.chunks) {
    EXPECT_EQ(c.area, count[c.percept]) << c.percept;
    EXPECT_LE(c.col0, c.col1);
  }
}

// --landmark-share: the grouped model's percepts are unions of the ungrouped model's (the same
// rows unassigned, every percept inside one group), fewer of them on frames that share their
// corners, each group's reach the narrowest of its cores'; off (0) leaves the model as it was.
TEST(KeypointUnits, LandmarkGroupsCoarsenThePercepts) {
  const std::vector<cv::Mat> images = {scene_image(3), scene_image(3, 6), scene_image(3, 12), scene_image(4),
                                       scene_image(4, 6)};
  const pipeline::FeatureCorpus corpus = corpus_of(images, orb_params());
  pipeline::BuildOptions o = orb_build();
  const model::Model plain = pipeline::learn_percepts(corpus, {0, 1, 2, 3, 4}, o);
  o.landmarks.min_share = 0.0;
  EXPECT_EQ(pipeline::learn_percepts(corpus, {0, 1, 2, 3, 4}, o).labels, plain.labels) << "0: off";
  o.landmarks.min_share = 0.6;
  const model::Model grouped = pipeline::learn_percepts(corpus, {0, 1, 2, 3, 4}, o);
  ASSERT_EQ(grouped.labels.size(), plain.labels.size());
  ASSERT_GE(plain.percepts.size(), 10u);
  EXPECT_LT(grouped.percepts.size(), plain.percepts.size() * 3 / 4) << "corners of shifted copies are seen together";
  EXPECT_GE(grouped.percepts.size(), 2u) << "the two scenes do not become one landmark";
  std::map<int32_t, int32_t> group_of;
  std::map<int32_t, double> narrowest;
  for (size_t r = 0; r < plain.labels.size(); ++r) {
    ASSERT_EQ(plain.labels[r] == 0, grouped.labels[r] == 0) << "row " << r;
    if (plain.labels[r] == 0) continue;
    const auto [it, fresh] = group_of.emplace(plain.labels[r], grouped.labels[r]);
    EXPECT_EQ(it->second, grouped.labels[r]) << "percept " << plain.labels[r] << " split over two groups";
    const double reach = plain.assignment.reach[static_cast<size_t>(plain.labels[r]) - 1];
    auto [nt, first] = narrowest.emplace(grouped.labels[r], reach);
    if (!first) nt->second = std::min(nt->second, reach);
  }
  ASSERT_EQ(grouped.assignment.reach.size(), grouped.percepts.size());
  for (const auto& [g, reach] : narrowest) EXPECT_EQ(grouped.assignment.reach[static_cast<size_t>(g) - 1], reach);
  EXPECT_EQ(model::written_format_version(grouped), model::written_format_version(plain)) << "no new field";
}

// What keypoint units do not combine with is refused by the option's name before any work.
TEST(KeypointUnits, OptionsThatDescribeWindowsAreRefused) {
  auto refused = [](auto change, const std::string& part) {
    pipeline::BuildOptions o = orb_build();
    o.images = "frames";
    o.out = "model.h5";
    change(o);
    test_support::expect_input_error([&] { o.Check(); }, part, part);
  };
  refused([](pipeline::BuildOptions& o) { o.features_cache = "cache"; }, "--features-cache");
  refused([](pipeline::BuildOptions& o) { o.mst = "approx"; }, "--mst");
  refused([](pipeline::BuildOptions& o) { o.percept_rows = "distinct"; }, "--percept-rows");
  refused([](pipeline::BuildOptions& o) { o.cluster.join = "gate"; }, "--join");
  refused([](pipeline::BuildOptions& o) { o.params.segments = "graph"; }, "units");
  refused([](pipeline::BuildOptions& o) { o.params.units = "sift"; }, "units");
  refused([](pipeline::BuildOptions& o) { o.params.keypoints = 0; }, "keypoints");
  refused([](pipeline::BuildOptions& o) { o.match_ratio = 1.5; }, "--match-ratio");
  refused([](pipeline::BuildOptions& o) { o.params.units = "windows"; o.match_ratio = 0.9; }, "--match-ratio");
  refused([](pipeline::BuildOptions& o) { o.landmarks.min_share = 1.5; }, "--landmark-share");
  refused([](pipeline::BuildOptions& o) { o.landmarks.radius = -1; }, "--landmark-radius");
  refused([](pipeline::BuildOptions& o) { o.params.units = "windows"; o.cluster.rule = "condensed"; o.landmarks.min_share = 0.5; },
          "--landmark-share");
  pipeline::BuildOptions w = orb_build();  // windows with the default (below 0) or 0: accepted, off
  w.images = "frames";
  w.out = "model.h5";
  w.params.units = "windows";
  w.cluster.rule = "condensed";
  EXPECT_EQ(w.match_ratio_used(), 0.0);
  w.match_ratio = 0.0;
  EXPECT_EQ(w.match_ratio_used(), 0.0);
}

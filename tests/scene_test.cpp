#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "scene/blobs.hpp"
#include "util/plot.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"

using namespace wmscene;
using namespace wmscene::scene;

namespace {
LabelGrid grid(int cols, int rows, std::vector<int32_t> l) { return LabelGrid{cols, rows, std::move(l)}; }

// Brute-force component count: repeated relaxation of minimum ids until stable.
int brute_components(const LabelGrid& g, int connectivity) {
  std::vector<int> id(g.labels.size());
  for (size_t i = 0; i < id.size(); ++i) id[i] = static_cast<int>(i);
  bool changed = true;
  while (changed) {
    changed = false;
    for (int r = 0; r < g.rows; ++r)
      for (int c = 0; c < g.cols; ++c)
        for (int dr = -1; dr <= 1; ++dr)
          for (int dc = -1; dc <= 1; ++dc) {
            if ((dr == 0) == (dc == 0) && !(connectivity == 8 && dr != 0)) continue;
            const int nr = r + dr, nc = c + dc;
            if (nr < 0 || nc < 0 || nr >= g.rows || nc >= g.cols) continue;
            const size_t a = static_cast<size_t>(r) * g.cols + c, b = static_cast<size_t>(nr) * g.cols + nc;
            if (g.labels[a] != 0 && g.labels[a] == g.labels[b] && id[b] < id[a]) id[a] = id[b], changed = true;
          }
  }
  int n = 0;
  for (size_t i = 0; i < id.size(); ++i) n += g.labels[i] != 0 && id[i] == static_cast<int>(i);
  return n;
}
}  // namespace

TEST(Blobs, HandMadeGrid) {
  // 1 1 0 2
  // 1 0 2 2
  // 0 1 0 0
  const auto g = grid(4, 3, {1, 1, 0, 2, 1, 0, 2, 2, 0, 1, 0, 0});
  std::vector<int32_t> ids;
  auto chunks = find_chunks(g, BlobOptions{}, &ids);
  ASSERT_EQ(chunks.size(), 3u);  // {1,1,1} top-left, {1} alone, {2,2,2}
  EXPECT_EQ(chunks[0].percept, 1);
  EXPECT_EQ(chunks[0].area, 3);
  EXPECT_EQ(chunks[0].col1, 1);
  EXPECT_EQ(chunks[0].row1, 1);
  EXPECT_EQ(chunks[1].percept, 1);
  EXPECT_EQ(chunks[1].area, 1);
  EXPECT_EQ(chunks[2].percept, 2);
  EXPECT_EQ(chunks[2].area, 3);
  EXPECT_NEAR(chunks[2].centroid_col, (3 + 2 + 3) / 3.0, 1e-12);
  EXPECT_EQ(ids[2], -1);
  EXPECT_EQ(ids[9], 1);
  BlobOptions eight;
  eight.connectivity = 8;
  EXPECT_EQ(find_chunks(g, eight).size(), 2u);  // the lone 1 touches the first blob diagonally
  BlobOptions big;
  big.min_blob_size = 2;
  EXPECT_EQ(find_chunks(g, big).size(), 2u);
}

TEST(Blobs, MatchesBruteForceOnRandomGrids) {
  util::Rng rng(5);
  for (int t = 0; t < 50; ++t) {
    LabelGrid g{13, 9, std::vector<int32_t>(13 * 9)};
    for (auto& l : g.labels) l = static_cast<int32_t>(rng.below(4));
    for (int conn : {4, 8}) {
      BlobOptions o;
      o.connectivity = conn;
      std::vector<int32_t> ids;
      const auto chunks = find_chunks(g, o, &ids);
      EXPECT_EQ(static_cast<int>(chunks.size()), brute_components(g, conn));
      int area = 0;
      for (const auto& c : chunks) area += c.area;
      int assigned = 0;
      for (auto l : g.labels) assigned += l != 0;
      EXPECT_EQ(area, assigned);
    }
  }
}

TEST(Blobs, BadOptions) {
  BlobOptions o;
  o.connectivity = 6;
  EXPECT_THROW(o.Check(), util::InputError);
  EXPECT_TRUE(find_chunks(grid(0, 0, {}), BlobOptions{}).empty());
}

TEST(Blobs, MergePerceptsGivesOneChunkPerPerceptPresent) {
  // Percept 1 in two blobs (areas 2 and 3), percept 2 in one blob of 1, percept 3 in a blob of 1
  // that min_blob_size 2 drops before merging.
  const LabelGrid g = grid(5, 3, {1, 1, 0, 2, 0,
                                  0, 0, 0, 0, 3,
                                  0, 0, 1, 1, 1});
  BlobOptions o;
  o.merge_percepts = true;
  std::vector<int32_t> ids;
  const auto chunks = find_chunks(g, o, &ids);
  ASSERT_EQ(chunks.size(), 3u);
  EXPECT_EQ(chunks[0].percept, 1);
  EXPECT_EQ(chunks[0].area, 5);
  EXPECT_EQ(chunks[0].col0, 0);
  EXPECT_EQ(chunks[0].col1, 4);
  EXPECT_EQ(chunks[0].row0, 0);
  EXPECT_EQ(chunks[0].row1, 2);
  // Centroid weighted by area: columns (0 + 1 + 2 + 3 + 4) / 5, rows (0 + 0 + 2 + 2 + 2) / 5.
  EXPECT_DOUBLE_EQ(chunks[0].centroid_col, 2.0);
  EXPECT_DOUBLE_EQ(chunks[0].centroid_row, 1.2);
  EXPECT_EQ(chunks[1].percept, 2);
  EXPECT_EQ(chunks[2].percept, 3);
  for (int i : {0, 1, 12, 13, 14}) EXPECT_EQ(ids[static_cast<size_t>(i)], 0) << i;
  EXPECT_EQ(ids[3], 1);
  EXPECT_EQ(ids[9], 2);
  o.min_blob_size = 2;
  const auto kept = find_chunks(g, o, &ids);
  ASSERT_EQ(kept.size(), 1u);  // percepts 2 and 3 have only one-window blobs
  EXPECT_EQ(kept[0].area, 5);
  EXPECT_EQ(ids[3], -1);
  // Without merging the same grid has four blobs.
  EXPECT_EQ(find_chunks(g, BlobOptions{}).size(), 4u);
}

// Percept display colours: every percept saturated (so never the unassigned grey), and the
// first 21 labels pairwise apart (max channel difference > 20).
TEST(LabelColour, PerceptsDistinctAndNeverTheUnassignedGrey) {
  const cv::Scalar grey = plot::label_colour(0);
  EXPECT_EQ(grey, cv::Scalar(128, 128, 128));
  auto apart = [](const cv::Scalar& a, const cv::Scalar& b) {
    double d = 0;
    for (int c = 0; c < 3; ++c) d = std::max(d, std::fabs(a[c] - b[c]));
    return d;
  };
  for (int l = 1; l <= 200; ++l) {
    const cv::Scalar c = plot::label_colour(l);
    const double mx = std::max({c[0], c[1], c[2]}), mn = std::min({c[0], c[1], c[2]});
    EXPECT_GT(mx - mn, 40.0) << "label " << l << " is nearly grey";
  }
  for (int a = 1; a <= 21; ++a)
    for (int b = a + 1; b <= 21; ++b) EXPECT_GT(apart(plot::label_colour(a), plot::label_colour(b)), 20.0) << a << " vs " << b;
}

// keep_top_chunks keeps the k best-scored chunks in their order (ties to the earlier one) and
// renumbers the blob ids of the windows; the dropped chunks' windows get -1.
TEST(KeepTopChunks, KeepsTheBestInOrderAndRenumbersBlobIds) {
  scene::LabelGrid g;
  g.cols = 4;
  g.rows = 1;
  g.labels = {1, 2, 3, 4};
  std::vector<int32_t> ids;
  std::vector<scene::Chunk> chunks = scene::find_chunks(g, {}, &ids);
  ASSERT_EQ(chunks.size(), 4u);
  scene::keep_top_chunks(chunks, {0.5, 2.0, 0.5, 1.0}, 3, &ids);
  ASSERT_EQ(chunks.size(), 3u);
  EXPECT_EQ(chunks[0].percept, 1);  // 0.5, tied with percept 3: the earlier one stays
  EXPECT_EQ(chunks[1].percept, 2);
  EXPECT_EQ(chunks[2].percept, 4);
  EXPECT_EQ(ids, (std::vector<int32_t>{0, 1, -1, 2}));
  for (size_t i = 0; i < chunks.size(); ++i) EXPECT_EQ(chunks[i].blob, static_cast<int>(i));
  std::vector<scene::Chunk> same = chunks;
  scene::keep_top_chunks(same, {1, 1, 1}, 0, nullptr);  // k 0: every chunk
  EXPECT_EQ(same.size(), 3u);
  EXPECT_THROW(scene::keep_top_chunks(same, {1.0}, 1, nullptr), util::Error);
}

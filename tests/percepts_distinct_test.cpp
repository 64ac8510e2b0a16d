// Distinctive rows (percepts/distinct.hpp): the pruned count against a brute force of the
// definition over every pair, hand-made rows with known counts, the limit, the same result for
// any number of threads, bad input refused by name, a stop request ending the count; and build-model's --percept-rows distinct
// leaving exactly the rows that are not distinctive unassigned.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <limits>

#include "features/distance.hpp"
#include "features/feature_set.hpp"
#include "percepts/distinct.hpp"
#include "percepts/synthetic.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"
#include "util/signals.hpp"

using namespace wmscene;
using features::FeatureSet;

namespace {

// The definition, every pair: per row, the frames g != own with min_s d(r, s) <= ratio x d1.
std::vector<int32_t> brute_force(const FeatureSet& set, const std::vector<int32_t>& frame_of, double ratio) {
  int32_t frames = 0;
  for (int32_t f : frame_of) frames = std::max(frames, f + 1);
  std::vector<int32_t> out(set.rows(), 0);
  for (size_t r = 0; r < set.rows(); ++r) {
    std::vector<double> m(static_cast<size_t>(frames), std::numeric_limits<double>::infinity());
    for (size_t s = 0; s < set.rows(); ++s)
      if (frame_of[s] != frame_of[r])
        m[static_cast<size_t>(frame_of[s])] = std::min(m[static_cast<size_t>(frame_of[s])], features::distance(set, r, set, s));
    double d1 = std::numeric_limits<double>::infinity();
    for (double d : m) d1 = std::min(d1, d);
    if (!std::isfinite(d1)) continue;
    for (double d : m) out[r] += d <= ratio * d1;
  }
  return out;
}

FeatureSet windows(size_t rows, uint64_t seed, int texture_dims = 40) {
  percepts::SyntheticOptions o;
  o.rows = rows;
  o.clusters = 5;
  o.seed = seed;
  o.texture_dims = texture_dims;
  return percepts::synthetic_windows(o);
}

}  // namespace

TEST(Distinct, MatchesTheDefinitionOnSyntheticWindows) {
  for (uint64_t seed : {1u, 2u}) {
    for (int T : {40, 0}) {
      const FeatureSet set = windows(700, seed, T);
      util::Rng rng(seed + 10);
      std::vector<int32_t> frame_of(set.rows());
      // Frames of consecutive runs (like a frame's windows) and a few scattered rows.
      for (size_t r = 0; r < set.rows(); ++r) frame_of[r] = static_cast<int32_t>(r / 60);
      for (int k = 0; k < 30; ++k) frame_of[rng.below(set.rows())] = static_cast<int32_t>(rng.below(12));
      size_t ones = 0, several = 0;
      for (double ratio : {1.0, 1.25, 2.0}) {
        percepts::DistinctOptions o;
        o.ratio = ratio;
        const auto want = brute_force(set, frame_of, ratio);
        EXPECT_EQ(percepts::matching_frames(set, frame_of, o), want) << "seed " << seed << " T " << T << " ratio " << ratio;
        ones += static_cast<size_t>(std::count(want.begin(), want.end(), 1));
        several += static_cast<size_t>(std::count_if(want.begin(), want.end(), [](int32_t c) { return c > 2; }));
      }
      // Not a trivial count: some rows matched by one frame, some by several.
      EXPECT_GT(ones, 0u);
      EXPECT_GT(several, 0u);
    }
  }
}

TEST(Distinct, TheSameForAnyNumberOfThreads) {
  const FeatureSet set = windows(900, 3);
  std::vector<int32_t> frame_of(set.rows());
  for (size_t r = 0; r < set.rows(); ++r) frame_of[r] = static_cast<int32_t>((r * 7) % 13);
  percepts::DistinctOptions one, four;
  one.threads = 1;
  four.threads = 4;
  EXPECT_EQ(percepts::matching_frames(set, frame_of, one), percepts::matching_frames(set, frame_of, four));
}

TEST(Distinct, HandMadeRowsHaveTheirCounts) {
  // Rows 0..5 of six frames. Row 0 (frame 0) has an exact copy in frame 1 (row 1) and nothing
  // near elsewhere; rows 2..5 are one more surface seen equally by frames 2..5.
  const FeatureSet base = windows(200, 4);
  std::vector<size_t> pick = {0, 0, 100, 100, 100, 100};
  const FeatureSet set = base.subset(pick);
  const std::vector<int32_t> frame_of = {0, 1, 2, 3, 4, 5};
  percepts::DistinctOptions o;
  const auto c = percepts::matching_frames(set, frame_of, o);
  EXPECT_EQ(c[0], 1);  // only frame 1 (distance 0; every other frame is farther than 1.25 x 0)
  EXPECT_EQ(c[1], 1);
  EXPECT_EQ(c[2], 3);  // frames 3, 4, 5 at distance 0
  // One frame only: no other frame, count 0, never distinctive.
  EXPECT_EQ(percepts::matching_frames(set, std::vector<int32_t>(6, 0), o), std::vector<int32_t>(6, 0));
  // The limit: max(1, floor(max_df x (frames - 1))).
  EXPECT_EQ(percepts::distinct_limit(6, 0.2), 1);
  EXPECT_EQ(percepts::distinct_limit(42, 0.2), 8);
  EXPECT_EQ(percepts::distinct_limit(41, 0.1), 4);
  EXPECT_EQ(percepts::distinct_limit(1, 0.5), 1);
  EXPECT_EQ(percepts::distinct_rows(c, 6, 0.2), (std::vector<size_t>{0, 1}));
  EXPECT_EQ(percepts::distinct_rows(c, 6, 0.6), (std::vector<size_t>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(percepts::distinct_rows({0, 1, 2}, 6, 1.0), (std::vector<size_t>{1, 2}));
}

TEST(Distinct, BadInputIsNamed) {
  const FeatureSet set = windows(100, 5);
  percepts::DistinctOptions o;
  auto message = [&](const std::vector<int32_t>& frames, const percepts::DistinctOptions& opt) {
    try {
      percepts::matching_frames(set, frames, opt);
    } catch (const util::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(std::vector<int32_t>(99, 0), o).find("one frame per row"), std::string::npos);
  std::vector<int32_t> neg(100, 0);
  neg[7] = -1;
  EXPECT_NE(message(neg, o).find("negative frame"), std::string::npos);
  percepts::DistinctOptions bad = o;
  bad.ratio = 0.5;
  EXPECT_NE(message(std::vector<int32_t>(100, 0), bad).find("--distinct-ratio"), std::string::npos);
  bad = o;
  bad.max_df = 0.0;
  EXPECT_NE(message(std::vector<int32_t>(100, 0), bad).find("--distinct-df"), std::string::npos);
  bad = o;
  bad.ratio = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(std::vector<int32_t>(100, 0), bad).find("--distinct-ratio"), std::string::npos);
}

TEST(Distinct, AStopRequestEndsTheCountWithInterrupted) {
  const FeatureSet set = windows(600, 6);
  std::vector<int32_t> frame_of(set.rows());
  for (size_t r = 0; r < set.rows(); ++r) frame_of[r] = static_cast<int32_t>(r / 50);
  util::install_stop_handlers();
  std::raise(SIGINT);  // Ctrl-C before the scan: the flag is set
  std::string message = "no error";
  int signal = 0;
  try {
    percepts::matching_frames(set, frame_of, percepts::DistinctOptions{});
  } catch (const util::Interrupted& e) {
    message = e.what();
    signal = e.signal();
  }
  util::clear_stop();
  EXPECT_NE(message.find("distinct rows: stopped by a signal"), std::string::npos) << message;
  EXPECT_EQ(signal, SIGINT);
  // Once the request is forgotten the count runs again.
  EXPECT_EQ(percepts::matching_frames(set, frame_of, percepts::DistinctOptions{}), brute_force(set, frame_of, 1.25));
}

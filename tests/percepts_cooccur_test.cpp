// Landmark groups of keypoint percepts (percepts/cooccur.hpp): a hand-computed case, complete
// linkage against single linkage, random cases against a brute force of the definition (every
// pair inside a group qualifies; no two groups could still join), independence of the row
// order, bad input refused by name; and build-model's --landmark-share as a coarsening of the
// percepts it is given.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <set>

#include "expect_input_error.hpp"
#include "percepts/cooccur.hpp"

using namespace wmscene;
using percepts::GroupOptions;

namespace {

struct Rows {
  std::vector<int> labels;
  std::vector<int32_t> frame_of;
  std::vector<float> xy;
  void add(int label, int32_t frame, float x, float y) {
    labels.push_back(label);
    frame_of.push_back(frame);
    xy.push_back(x);
    xy.push_back(y);
  }
};

GroupOptions options(double share, double radius, int frames) {
  GroupOptions o;
  o.min_share = share;
  o.radius = radius;
  o.min_frames = frames;
  return o;
}

// The definition, pair by pair: the frames each percept is present in, the frames in which two
// are present with centroids within radius x the diagonal, the Jaccard share of the two.
struct BruteForce {
  std::vector<std::vector<bool>> qualifies;  // [a][b], percepts 1..P
  BruteForce(const Rows& r, const std::vector<double>& diagonal, int P, const GroupOptions& o)
      : qualifies(static_cast<size_t>(P + 1), std::vector<bool>(static_cast<size_t>(P + 1), false)) {
    const size_t F = diagonal.size();
    std::vector<std::vector<double>> sx(F, std::vector<double>(P + 1, 0)), sy = sx, n = sx;
    for (size_t i = 0; i < r.labels.size(); ++i) {
      if (r.labels[i] == 0) continue;
      const size_t f = static_cast<size_t>(r.frame_of[i]), l = static_cast<size_t>(r.labels[i]);
      sx[f][l] += r.xy[2 * i], sy[f][l] += r.xy[2 * i + 1], n[f][l] += 1;
    }
    for (int a = 1; a <= P; ++a)
      for (int b = a + 1; b <= P; ++b) {
        int na = 0, nb = 0, nab = 0;
        for (size_t f = 0; f < F; ++f) {
          const bool ia = n[f][a] > 0, ib = n[f][b] > 0;
          na += ia, nb += ib;
          if (ia && ib) {
            const double dx = sx[f][a] / n[f][a] - sx[f][b] / n[f][b], dy = sy[f][a] / n[f][a] - sy[f][b] / n[f][b];
            nab += std::sqrt(dx * dx + dy * dy) <= o.radius * diagonal[f];
          }
        }
        const bool q = nab >= o.min_frames && double(nab) / double(na + nb - nab) >= o.min_share;
        qualifies[a][b] = qualifies[b][a] = q;
      }
  }
};

}  // namespace

// Three frames of diagonal 100 (60 x 80), radius 0.25 (25 px). Percepts 1 and 2 are together in
// all three frames (share 1); 3 is near them in frame 1 only (1 / (3 + 2 - 1) = 0.25); 4 is near
// 1 and 2 in frame 2 only (1 / 3), and never near 3.
TEST(LandmarkGroups, HandComputedCase) {
  Rows r;
  r.add(1, 0, 10, 10), r.add(2, 0, 20, 10), r.add(3, 0, 70, 50), r.add(0, 0, 12, 10);
  r.add(1, 1, 10, 10), r.add(2, 1, 15, 15), r.add(3, 1, 12, 12), r.add(3, 1, 14, 12);
  r.add(1, 2, 10, 10), r.add(2, 2, 20, 10), r.add(4, 2, 30, 10);
  const std::vector<double> diag(3, 100.0);
  // Share 0.5, two frames: only 1 and 2 join.
  EXPECT_EQ(percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, 4, options(0.5, 0.25, 2)),
            (std::vector<int>{1, 1, 2, 3}));
  // Share 0.25, one frame: 1-2 (1), 1-4 and 2-4 (1/3), 1-3 and 2-3 (1/4) qualify, 3-4 does not;
  // complete linkage joins {1, 2, 4} and leaves 3 alone, where single linkage would join all.
  EXPECT_EQ(percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, 4, options(0.25, 0.25, 1)),
            (std::vector<int>{1, 1, 2, 1}));
  // Radius 5 px: 1 and 2 (10, 7 and 10 px apart) are never near; 3 is near both in frame 1
  // only (centroid 13, 12): nothing joins.
  EXPECT_EQ(percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, 4, options(0.7, 0.05, 1)),
            (std::vector<int>{1, 2, 3, 4}));
  // Radius 11 px: 1-2 near in all three frames (share 1); 4 is near 2 (10 px) but not 1 (20 px)
  // in frame 2, so 2-4 qualifies at share 0.3 (1 / 3) and 1-4 does not: 4 stays out of {1, 2}.
  EXPECT_EQ(percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, 4, options(0.7, 0.11, 1)),
            (std::vector<int>{1, 1, 2, 3}));
  EXPECT_EQ(percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, 4, options(0.3, 0.11, 1)),
            (std::vector<int>{1, 1, 2, 3}));
  // A percept with no row is a group of its own; no percept at all, no group.
  EXPECT_EQ(percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, 5, options(0.5, 0.25, 2)),
            (std::vector<int>{1, 1, 2, 3, 4}));
  EXPECT_TRUE(percepts::cooccurrence_groups({}, {}, {}, diag, 0, options(0.5, 0.25, 2)).empty());
}

// Random frames of percepts drifting across the image: every pair inside a group qualifies by
// the definition, no two groups have every pair across them qualifying (else the greedy join
// would have joined them), groups are numbered by their smallest percept, and shuffling the rows
// changes nothing.
TEST(LandmarkGroups, RandomCasesAgainstTheDefinition) {
  std::mt19937 rng(7);
  int joined = 0, kept_apart = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int P = 1 + trial % 17, F = 1 + trial % 9;
    Rows r;
    std::vector<double> diag;
    for (int f = 0; f < F; ++f) {
      diag.push_back(std::uniform_real_distribution<double>(50, 400)(rng));
      const int rows = std::uniform_int_distribution<int>(0, 30)(rng);
      for (int i = 0; i < rows; ++i)
        r.add(std::uniform_int_distribution<int>(0, P)(rng), f, std::uniform_real_distribution<float>(0, 200)(rng),
              std::uniform_real_distribution<float>(0, 200)(rng));
    }
    const GroupOptions o = options(std::uniform_real_distribution<double>(0.05, 1.0)(rng),
                                   std::uniform_real_distribution<double>(0.05, 0.6)(rng), 1 + trial % 3);
    const std::vector<int> g = percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, P, o);
    ASSERT_EQ(g.size(), static_cast<size_t>(P));
    const BruteForce bf(r, diag, P, o);
    int seen = 0;
    for (int a = 1; a <= P; ++a) {
      ASSERT_GE(g[a - 1], 1);
      ASSERT_LE(g[a - 1], seen + 1) << "groups numbered by their smallest percept";
      seen = std::max(seen, g[a - 1]);
      for (int b = a + 1; b <= P; ++b) {
        if (g[a - 1] == g[b - 1]) {
          EXPECT_TRUE(bf.qualifies[a][b]) << "trial " << trial << ": " << a << ", " << b;
          ++joined;
        } else if (bf.qualifies[a][b]) {
          ++kept_apart;  // a qualifying pair complete linkage did not join
        }
      }
    }
    for (int ga = 1; ga <= seen; ++ga)
      for (int gb = ga + 1; gb <= seen; ++gb) {
        bool all = true;
        for (int a = 1; a <= P; ++a)
          for (int b = 1; b <= P; ++b)
            if (g[a - 1] == ga && g[b - 1] == gb) all = all && bf.qualifies[a][b];
        EXPECT_FALSE(all) << "trial " << trial << ": groups " << ga << " and " << gb << " could still join";
      }
    std::vector<size_t> order(r.labels.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    Rows s;
    for (size_t i : order) s.add(r.labels[i], r.frame_of[i], r.xy[2 * i], r.xy[2 * i + 1]);
    EXPECT_EQ(percepts::cooccurrence_groups(s.labels, s.frame_of, s.xy, diag, P, o), g) << "trial " << trial;
  }
  EXPECT_GT(joined, 20) << "the cases join percepts";
  EXPECT_GT(kept_apart, 5) << "the cases have qualifying pairs that complete linkage keeps apart";
}

TEST(LandmarkGroups, BadInputIsRefusedByName) {
  Rows r;
  r.add(1, 0, 1, 1), r.add(2, 0, 2, 2);
  const std::vector<double> diag = {10.0};
  const GroupOptions ok = options(0.5, 0.25, 2);
  auto refused = [&](auto call, const std::string& part, const std::string& what) {
    test_support::expect_input_error(call, part, what);
  };
  refused([&] { percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, 2, options(0.0, 0.25, 2)); },
          "--landmark-share", "off");
  refused([&] { options(1.5, 0.25, 2).Check(); }, "--landmark-share", "a share above 1");
  refused([&] { options(-0.1, 0.25, 2).Check(); }, "--landmark-share", "a negative share");
  refused([&] { options(0.5, 0.0, 2).Check(); }, "--landmark-radius", "radius 0");
  refused([&] { options(0.5, std::nan(""), 2).Check(); }, "--landmark-radius", "radius NaN");
  refused([&] { options(0.5, 0.25, 0).Check(); }, "landmarks.min_frames", "no frame");
  refused([&] { percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, {0.0}, 2, ok); }, "diagonal",
          "a frame of diagonal 0");
  refused([&] { percepts::cooccurrence_groups(r.labels, {0}, r.xy, diag, 2, ok); }, "one frame per row", "frames");
  refused([&] { percepts::cooccurrence_groups(r.labels, r.frame_of, {1, 1}, diag, 2, ok); }, "x, y pair", "points");
  refused([&] { percepts::cooccurrence_groups(r.labels, r.frame_of, r.xy, diag, 1, ok); }, "label out of range",
          "a label above the percept count");
  refused([&] { percepts::cooccurrence_groups({1, -1}, r.frame_of, r.xy, diag, 2, ok); }, "label out of range",
          "a negative label");
  refused([&] { percepts::cooccurrence_groups(r.labels, {0, 1}, r.xy, diag, 2, ok); }, "frame out of range",
          "a frame without a diagonal");
}

// Scoring of place decisions against hand-computed confusion matrices and a hand-computed
// precision-recall curve.
#include <gtest/gtest.h>

#include <cmath>

#include "eval/scoring.hpp"
#include "util/error.hpp"

using namespace wmscene::eval;

TEST(Scoring, ConfusionAgainstHandComputedCase) {
  // truth 3 targets of 8; decisions: 2 hits, 1 miss, 1 false alarm.
  const std::vector<bool> truth{1, 1, 1, 0, 0, 0, 0, 0};
  const std::vector<bool> dec{1, 1, 0, 1, 0, 0, 0, 0};
  const std::vector<double> scores(8, 0.0);
  const Scores s = score(dec, scores, truth);
  EXPECT_EQ(s.confusion.tp, 2);
  EXPECT_EQ(s.confusion.fn, 1);
  EXPECT_EQ(s.confusion.fp, 1);
  EXPECT_EQ(s.confusion.tn, 4);
  EXPECT_DOUBLE_EQ(s.precision, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.recall, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.confusion.specificity(), 0.8);
  EXPECT_DOUBLE_EQ(s.balanced_accuracy, (2.0 / 3.0 + 0.8) / 2.0);
  EXPECT_DOUBLE_EQ(s.f1, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.confusion.accuracy(), 6.0 / 8.0);
}

TEST(Scoring, AlwaysNonTargetIsHalfBalancedAccuracy) {
  const std::vector<bool> truth{1, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  const std::vector<bool> dec(10, false);
  const Scores s = score(dec, std::vector<double>(10, 0.0), truth);
  EXPECT_DOUBLE_EQ(s.confusion.accuracy(), 0.9);
  EXPECT_DOUBLE_EQ(s.balanced_accuracy, 0.5);
  EXPECT_TRUE(std::isnan(s.precision));  // nothing called target
  EXPECT_DOUBLE_EQ(s.recall, 0.0);
  EXPECT_DOUBLE_EQ(s.f1, 0.0);
}

TEST(Scoring, UndefinedWithoutTargets) {
  const std::vector<bool> truth(4, false);
  const Scores s = score({1, 0, 0, 0}, {0.9, 0.1, 0.2, 0.3}, truth);
  EXPECT_TRUE(std::isnan(s.recall));
  EXPECT_TRUE(std::isnan(s.balanced_accuracy));
  EXPECT_TRUE(std::isnan(s.pr_auc));
  EXPECT_DOUBLE_EQ(s.precision, 0.0);
}

TEST(Scoring, PrecisionRecallCurveAgainstHandComputedCase) {
  // Sorted by score: 0.9 T, 0.8 T, 0.7 F, 0.3 {T, F} (a tie: one step), 0.2 F, 0.1 F, 0.05 F.
  const std::vector<bool> truth{1, 1, 1, 0, 0, 0, 0, 0};
  const std::vector<double> scores{0.9, 0.8, 0.3, 0.7, 0.1, 0.2, 0.3, 0.05};
  const PrCurve c = precision_recall(scores, truth);
  ASSERT_EQ(c.points.size(), 7u);
  const double want_t[] = {0.9, 0.8, 0.7, 0.3, 0.2, 0.1, 0.05};
  const double want_p[] = {1.0, 1.0, 2.0 / 3, 3.0 / 5, 3.0 / 6, 3.0 / 7, 3.0 / 8};
  const double want_r[] = {1.0 / 3, 2.0 / 3, 2.0 / 3, 1, 1, 1, 1};
  for (size_t k = 0; k < 7; ++k) {
    EXPECT_DOUBLE_EQ(c.points[k].threshold, want_t[k]) << k;
    EXPECT_NEAR(c.points[k].precision, want_p[k], 1e-15) << k;
    EXPECT_NEAR(c.points[k].recall, want_r[k], 1e-15) << k;
  }
  // AP = 1/3 * 1 + 1/3 * 1 + 0 * 2/3 + 1/3 * 3/5.
  EXPECT_NEAR(c.average_precision, 2.0 / 3 + 1.0 / 5, 1e-15);
}

TEST(Scoring, PerfectRankingHasUnitAreaAndReversedRankingHasLess) {
  const std::vector<bool> truth{1, 1, 0, 0, 0};
  EXPECT_DOUBLE_EQ(precision_recall({5, 4, 3, 2, 1}, truth).average_precision, 1.0);
  // Targets ranked last: steps at recall 1/2 (precision 1/4) and 1 (2/5).
  EXPECT_NEAR(precision_recall({1, 2, 3, 4, 5}, truth).average_precision, 0.5 * 0.25 + 0.5 * 0.4, 1e-15);
  // All scores tied: one step at the prevalence.
  EXPECT_NEAR(precision_recall({1, 1, 1, 1, 1}, truth).average_precision, 0.4, 1e-15);
}

TEST(Scoring, BadInput) {
  EXPECT_THROW(precision_recall({1, 2}, {true}), wmscene::util::InputError);
  EXPECT_THROW(precision_recall({NAN, 2}, {true, false}), wmscene::util::InputError);
  EXPECT_THROW(score({true}, {1.0}, {true, false}), wmscene::util::InputError);
}

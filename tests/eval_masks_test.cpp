// The percepts against the simulator's masks (eval/masks.hpp): the class quality of hand-made
// (model, percept, class) triples against hand-computed purity, pure coverage, best percept and
// unassigned shares; a unit's class from a hand-made mask (windows, keypoints near the border,
// the majority and tie rule); the mask file's path, checks and class names.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <random>

#include <opencv2/imgcodecs.hpp>

#include "eval/masks.hpp"
#include "expect_input_error.hpp"
#include "sim/classes.hpp"

using namespace wmscene;
using namespace wmscene::eval;
namespace fs = std::filesystem;

namespace {

// n units of (model, percept, class).
void add(std::vector<MaskUnit>& u, uint32_t model, int percept, int cls, int n) {
  for (int i = 0; i < n; ++i) u.push_back({model, percept, cls});
}

// Two models (percept ids mean different things in each); classes 1 (BlackStripe), 2
// (LightWindow), 3 (WoodPanel).
std::vector<MaskUnit> two_models() {
  std::vector<MaskUnit> u;
  // Model 0: percept 1 = 8 x class 1 + 2 x class 3 (exactly 80% class 1: pure); percept 2 =
  // 3 x class 1 + 1 x class 2 (75%: not pure); percept 3 = 5 x class 3; unassigned 2 x class 1,
  // 1 x class 2.
  add(u, 0, 1, 1, 8), add(u, 0, 1, 3, 2);
  add(u, 0, 2, 1, 3), add(u, 0, 2, 2, 1);
  add(u, 0, 3, 3, 5);
  add(u, 0, 0, 1, 2), add(u, 0, 0, 2, 1);
  // Model 1: percept 1 = 4 x class 2 + 1 x class 1 (80% class 2); percept 2 = 6 x class 1;
  // percept 3 = 2 x class 3 + 2 x class 1 (neither pure); unassigned 1 x class 3.
  add(u, 1, 1, 2, 4), add(u, 1, 1, 1, 1);
  add(u, 1, 2, 1, 6);
  add(u, 1, 3, 3, 2), add(u, 1, 3, 1, 2);
  add(u, 1, 0, 3, 1);
  return u;
}

}  // namespace

TEST(MaskQuality, TwoModelsAgainstHandComputedCase) {
  std::vector<MaskUnit> units = two_models();
  std::shuffle(units.begin(), units.end(), std::mt19937(7));  // the order of the units does not matter
  const MaskQuality q = mask_quality(units);
  EXPECT_EQ(q.units, 38u);
  EXPECT_EQ(q.unassigned, 4u);
  EXPECT_EQ(q.models, 2u);
  EXPECT_DOUBLE_EQ(q.unassigned_share(), 4.0 / 38.0);
  ASSERT_EQ(q.classes.size(), 3u);
  EXPECT_EQ(q.find(6), nullptr);

  // Class 1: 13 units in model 0, 9 in model 1; pure: model 0's percept 1 (8), model 1's
  // percept 2 (6). Best: model 0 percept 1 (0.8, 8/13), model 1 percept 2 (1.0, 6/9).
  const ClassQuality* c1 = q.find(1);
  ASSERT_NE(c1, nullptr);
  EXPECT_EQ(c1->name, "BlackStripe");
  EXPECT_EQ(c1->units, 22u);
  EXPECT_EQ(c1->unassigned, 2u);
  EXPECT_EQ(c1->pure, 14u);
  EXPECT_DOUBLE_EQ(c1->pure_coverage(), 14.0 / 22.0);
  EXPECT_FALSE(c1->pure_coverage_met());  // 64% < 70%
  EXPECT_EQ(c1->models, 2u);
  EXPECT_EQ(c1->best_percepts, (std::vector<int>{1, 2}));
  EXPECT_TRUE(c1->best_pure);
  EXPECT_DOUBLE_EQ(c1->best_purity, (0.8 + 1.0) / 2);
  EXPECT_DOUBLE_EQ(c1->best_coverage, (8.0 / 13.0 + 6.0 / 9.0) / 2);

  // Class 2: 2 units in model 0 (1 unassigned, 1 in the impure percept 2), 4 in model 1 (its
  // percept 1, 80% pure). Best: model 0 percept 2 not pure (0.25, 1/2), model 1 percept 1 (0.8, 1).
  const ClassQuality* c2 = q.find(2);
  ASSERT_NE(c2, nullptr);
  EXPECT_EQ(c2->units, 6u);
  EXPECT_EQ(c2->unassigned, 1u);
  EXPECT_DOUBLE_EQ(c2->unassigned_share(), 1.0 / 6.0);
  EXPECT_EQ(c2->pure, 4u);
  EXPECT_EQ(c2->best_percepts, (std::vector<int>{2, 1}));
  EXPECT_FALSE(c2->best_pure) << "not pure in model 0";
  EXPECT_DOUBLE_EQ(c2->best_purity, (0.25 + 0.8) / 2);
  EXPECT_DOUBLE_EQ(c2->best_coverage, (0.5 + 1.0) / 2);

  // Class 3: model 0's pure percept 3 holds 5 of 7 (its percept 1 holds 2, impure); model 1 has
  // only the 50% percept 3 (2 of 3) and one unassigned unit.
  const ClassQuality* c3 = q.find(3);
  ASSERT_NE(c3, nullptr);
  EXPECT_EQ(c3->units, 10u);
  EXPECT_EQ(c3->unassigned, 1u);
  EXPECT_EQ(c3->pure, 5u);
  EXPECT_EQ(c3->best_percepts, (std::vector<int>{3, 3}));
  EXPECT_FALSE(c3->best_pure);
  EXPECT_DOUBLE_EQ(c3->best_purity, (1.0 + 0.5) / 2);
  EXPECT_DOUBLE_EQ(c3->best_coverage, (5.0 / 7.0 + 2.0 / 3.0) / 2);

  // Goals: 4 / 38 unassigned; class 1's pure coverage is short of 70%; BlackStripe has a pure
  // best percept holding 64% on average, LightWindow's is not pure in model 0, GreenBall is absent.
  EXPECT_TRUE(q.unassigned_goal());
  EXPECT_FALSE(q.pure_coverage_goal());
  EXPECT_TRUE(q.landmark_goal(1));
  EXPECT_FALSE(q.landmark_goal(2));
  EXPECT_FALSE(q.landmark_goal(6));
}

TEST(MaskQuality, OneSharedModelPoolsItsUnits) {
  // The same units as one model: model 1's percepts now merge with model 0's of the same id.
  std::vector<MaskUnit> units = two_models();
  for (auto& u : units) u.model = 0;
  const MaskQuality q = mask_quality(units);
  EXPECT_EQ(q.models, 1u);
  // Percept 1: 9 x class 1, 2 x class 3, 4 x class 2 (15, none >= 80%); percept 2: 9 x class 1,
  // 1 x class 2 (90% class 1); percept 3: 7 x class 3, 2 x class 1 (78%).
  const ClassQuality* c1 = q.find(1);
  ASSERT_NE(c1, nullptr);
  EXPECT_EQ(c1->pure, 9u);
  EXPECT_EQ(c1->best_percepts, (std::vector<int>{2}));
  EXPECT_DOUBLE_EQ(c1->best_purity, 0.9);
  EXPECT_DOUBLE_EQ(c1->best_coverage, 9.0 / 22.0);
  const ClassQuality* c3 = q.find(3);
  ASSERT_NE(c3, nullptr);
  EXPECT_EQ(c3->pure, 0u);
  EXPECT_EQ(c3->best_percepts, (std::vector<int>{3}));  // the most units of the class, not pure
  EXPECT_FALSE(c3->best_pure);
  EXPECT_DOUBLE_EQ(c3->best_purity, 7.0 / 9.0);
}

TEST(MaskQuality, TiesAndGoals) {
  std::vector<MaskUnit> u;
  // Class 4: percepts 2 and 5 hold 3 units each, both pure: the smaller id.
  add(u, 0, 5, 4, 3), add(u, 0, 2, 4, 3);
  // Class 5: percepts 1 and 3 hold 2 each, neither pure: the purer (3: 2 of 3 against 2 of 4).
  add(u, 0, 1, 5, 2), add(u, 0, 1, 7, 2);
  add(u, 0, 3, 5, 2), add(u, 0, 3, 8, 1);
  // Class 9: every unit unassigned: no best percept.
  add(u, 0, 0, 9, 2);
  const MaskQuality q = mask_quality(u);
  ASSERT_NE(q.find(4), nullptr);
  EXPECT_EQ(q.find(4)->best_percepts, (std::vector<int>{2}));
  EXPECT_DOUBLE_EQ(q.find(4)->best_coverage, 0.5);
  EXPECT_TRUE(q.find(4)->best_pure);
  ASSERT_NE(q.find(5), nullptr);
  EXPECT_EQ(q.find(5)->best_percepts, (std::vector<int>{3}));
  EXPECT_DOUBLE_EQ(q.find(5)->best_purity, 2.0 / 3.0);
  ASSERT_NE(q.find(9), nullptr);
  EXPECT_EQ(q.find(9)->best_percepts, (std::vector<int>{0}));
  EXPECT_DOUBLE_EQ(q.find(9)->best_coverage, 0.0);
  EXPECT_FALSE(q.find(9)->best_pure);
  EXPECT_DOUBLE_EQ(q.find(9)->unassigned_share(), 1.0);
  // 2 of 15 unassigned; classes 4 and 5 (of 1-6) present: 4 is 100% pure-covered, 5 is 0%.
  EXPECT_EQ(q.units, 15u);
  EXPECT_TRUE(q.unassigned_goal());
  EXPECT_FALSE(q.pure_coverage_goal());
  // Pure coverage exactly 70% meets it; 3 of 15 unassigned (20%) meets it, 4 of 15 not.
  std::vector<MaskUnit> v;
  add(v, 0, 1, 6, 7), add(v, 0, 2, 6, 3), add(v, 0, 2, 3, 2), add(v, 0, 0, 3, 3);
  const MaskQuality r = mask_quality(v);
  ASSERT_NE(r.find(6), nullptr);
  EXPECT_TRUE(r.find(6)->pure_coverage_met());  // 7 of 10 in the pure percept 1
  EXPECT_FALSE(r.find(3)->pure_coverage_met());
  EXPECT_TRUE(r.unassigned_goal());
  EXPECT_TRUE(r.landmark_goal(6));  // percept 1, 100% pure, holds 70% of GreenBall
  add(v, 0, 0, 3, 1);
  EXPECT_FALSE(mask_quality(v).unassigned_goal());
  EXPECT_TRUE(mask_quality({}).classes.empty());
  EXPECT_FALSE(mask_quality({}).unassigned_goal());
  EXPECT_FALSE(mask_quality({}).pure_coverage_goal());
}

TEST(UnitTruth, WindowsMajorityAndTies) {
  // 20 x 12, class 4 everywhere; windows of 5 shifted by 5: 4 x 2.
  cv::Mat mask(12, 20, CV_8UC1, cv::Scalar(4));
  // Window 0 (0, 0): 13 pixels of class 1, 12 of class 4.
  for (int i = 0; i < 13; ++i) mask.at<uint8_t>(i / 5, i % 5) = 1;
  // Window 1 (5, 0): 12 of class 3, 12 of class 2, 1 of class 4: the tie goes to class 2.
  for (int i = 0; i < 24; ++i) mask.at<uint8_t>(i / 5, 5 + i % 5) = i < 12 ? 3 : 2;
  features::WindowGrid g;
  g.window = 5, g.shift = 5, g.cols = 4, g.rows = 2;
  const std::vector<UnitTruth> t = window_truth(mask, g);
  ASSERT_EQ(t.size(), 8u);
  EXPECT_EQ(t[0].cls, 1);
  EXPECT_FLOAT_EQ(t[0].share, 13.0f / 25.0f);
  EXPECT_EQ(t[1].cls, 2);
  EXPECT_FLOAT_EQ(t[1].share, 12.0f / 25.0f);
  EXPECT_EQ(t[7].cls, 4);  // (15, 5)
  EXPECT_FLOAT_EQ(t[7].share, 1.0f);
  // Overlapping windows (shift 2): window 1 at (2, 0) holds columns 2-6 of rows 0-4: 7 pixels of
  // class 1, 6 of class 3, 4 of class 2, 8 of class 4.
  features::WindowGrid o;
  o.window = 5, o.shift = 2, o.cols = 8, o.rows = 4;
  const std::vector<UnitTruth> ot = window_truth(mask, o);
  ASSERT_EQ(ot.size(), 32u);
  EXPECT_EQ(ot[1].cls, 4);
  EXPECT_FLOAT_EQ(ot[1].share, 8.0f / 25.0f);
  // A grid larger than the mask is refused.
  features::WindowGrid big = g;
  big.cols = 5;
  test_support::expect_input_error([&] { window_truth(mask, big); }, "window grid", "a grid wider than the mask");
  // window_classes: window_truth's classes; a class no mask names is refused, not folded into one.
  const std::vector<int> cls = window_classes(mask, g, "m.png");
  ASSERT_EQ(cls.size(), t.size());
  for (size_t i = 0; i < t.size(); ++i) EXPECT_EQ(cls[i], t[i].cls) << i;
  cv::Mat hostile = mask.clone();
  hostile(cv::Rect(15, 5, 5, 5)).setTo(200);
  test_support::expect_input_error([&] { window_classes(hostile, g, "m.png"); }, "m.png", "class 200 in a mask");
}

TEST(UnitTruth, PointsOnTheRoundedPositionClippedAtTheBorder) {
  cv::Mat mask(12, 20, CV_8UC1, cv::Scalar(5));
  // (0.6, 10.4) rounds to (1, 10): its 15 x 15 square clipped to x 0-8, y 3-11 (81 pixels).
  // Class 6 on 41 of them, class 5 on the other 40.
  for (int y = 3; y <= 11; ++y)
    for (int x = 0; x <= 3; ++x) mask.at<uint8_t>(y, x) = 6;
  for (int y = 3; y <= 7; ++y) mask.at<uint8_t>(y, 4) = 6;
  // (19.2, 0.4) with a 3 x 3 square rounds to (19, 0): clipped to x 18-19, y 0-1: 2 of class 9,
  // 2 of class 8, a tie: class 8.
  mask.at<uint8_t>(0, 18) = 9, mask.at<uint8_t>(0, 19) = 9, mask.at<uint8_t>(1, 18) = 8, mask.at<uint8_t>(1, 19) = 8;
  const std::vector<UnitTruth> t = point_truth(mask, {0.6f, 10.4f, 12.0f, 2.0f});
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].cls, 6);
  EXPECT_FLOAT_EQ(t[0].share, 41.0f / 81.0f);
  // (12, 2): x 5-19, y 0-9 (150 pixels): the 4 of classes 9 and 8, the rest class 5 (the class-6
  // pixels lie left of column 5).
  EXPECT_EQ(t[1].cls, 5);
  EXPECT_FLOAT_EQ(t[1].share, 146.0f / 150.0f);
  const std::vector<UnitTruth> s = point_truth(mask, {19.2f, 0.4f}, 1);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].cls, 8);
  EXPECT_FLOAT_EQ(s[0].share, 0.5f);
  EXPECT_TRUE(point_truth(mask, {}).empty());
}

TEST(MaskFiles, PathChecksAndClassNames) {
  EXPECT_EQ(fs::path(mask_path("set/pass2/pass2_0003.jpg")), fs::path("set/pass2/masks/pass2_0003.png"));
  // The names are the simulator's, by number (the mask file format).
  ASSERT_EQ(mask_class_count(), sim::kNumClasses);
  for (int c = 0; c < sim::kNumClasses; ++c) EXPECT_EQ(mask_class_name(c), sim::class_names()[size_t(c)]) << c;
  EXPECT_EQ(mask_class_name(200), "class 200");

  const fs::path dir = fs::path(WMSCENE_BINARY_DIR) / "test-data" / "eval-masks";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string good = (dir / "good.png").string(), colour = (dir / "colour.png").string();
  ASSERT_TRUE(cv::imwrite(good, cv::Mat(6, 8, CV_8UC1, cv::Scalar(3))));
  ASSERT_TRUE(cv::imwrite(colour, cv::Mat(6, 8, CV_8UC3, cv::Scalar(3, 3, 3))));
  EXPECT_EQ(read_mask(good, {8, 6}).size(), cv::Size(8, 6));
  EXPECT_EQ(read_mask(good).at<uint8_t>(2, 2), 3);
  test_support::expect_input_error([&] { read_mask(good, {9, 6}); }, good, "a mask of another size");
  test_support::expect_input_error([&] { read_mask(colour); }, colour, "a colour mask");
  test_support::expect_input_error([&] { read_mask((dir / "none.png").string()); }, "none.png", "a missing mask");
}

// Baselines: the perceptron's eqs. 7-9 by hand, the protocol on Experiment-2/4-like sets and
// the linear SVM (saving and loading: model_persist_test.cpp).
#include <gtest/gtest.h>

#include <cmath>

#include "baselines/baselines.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"
#include "voting_sets.hpp"

using namespace wmscene;

TEST(Perceptron, OneUpdateFollowsEquationsSevenToNine) {
  baselines::Perceptron p({"a", "b"}, {0.5, 0.0, 1});
  EXPECT_DOUBLE_EQ(p.output({1, 0}), 0.5);
  EXPECT_FALSE(p.predict({1, 0}));  // 0.5 is not > 0.5
  p.train({1, 0}, true);            // err = 0.5: w_a += 0.25, bias += 0.25, w_b unchanged
  EXPECT_DOUBLE_EQ(p.weights()[0], 0.25);
  EXPECT_DOUBLE_EQ(p.weights()[1], 0.0);
  EXPECT_DOUBLE_EQ(p.bias(), 0.25);
  EXPECT_NEAR(p.output({1, 0}), 1.0 / (1.0 + std::exp(-0.5)), 1e-15);
}

TEST(Baselines, SvmSolvesTheConjunctionTheLinearWayAndPerceptronLearns) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    wm::VotingOptions o;
    o.seed = seed;
    o.learn_during_test = false;
    const auto s = baselines::run_svm_experiment(test::experiment4(seed), o);
    EXPECT_EQ(s.test_total, 5000) << seed;  // Object1 + Object3 - threshold is linear
    const auto p = baselines::run_perceptron_experiment(test::experiment4(seed), o);
    EXPECT_GE(p.test_total, 3750) << seed;  // better than always non-target
    EXPECT_EQ(p.train_curve.size(), 80u);
  }
}

TEST(Baselines, SvmNeedsBothClasses) {
  baselines::LinearSvm s({"a"});
  EXPECT_THROW(s.train({{1.0}, {0.0}}, {true, true}), util::InputError);
}

// The area code sums each percept's chunk areas; presence sets 1 however many chunks; both
// refuse a percept outside the vocabulary, and area refuses a chunk without its area.
TEST(Baselines, AreaAndPresenceCodesByHand) {
  const std::vector<std::string> vocab{"a", "b", "c"};
  const wm::VotingImage img{{"c", "a", "c"}, true, {0.25, 0.125, 0.5}};
  EXPECT_EQ(baselines::input_vector(img, vocab, "presence"), (std::vector<double>{1, 0, 1}));
  EXPECT_EQ(baselines::input_vector(img, vocab, "area"), (std::vector<double>{0.125, 0, 0.75}));
  EXPECT_THROW(baselines::input_vector(img, vocab, "counts"), util::InputError);
  // tfidf: area x idf = (0.125 * 2, 0, 0.75 * 1), L2-normalised.
  const std::vector<double> t = baselines::input_vector(img, vocab, "tfidf", {2.0, 5.0, 1.0});
  const double norm = std::sqrt(0.25 * 0.25 + 0.75 * 0.75);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_NEAR(t[0], 0.25 / norm, 1e-15);
  EXPECT_EQ(t[1], 0.0);
  EXPECT_NEAR(t[2], 0.75 / norm, 1e-15);
  EXPECT_THROW(baselines::input_vector(img, vocab, "tfidf"), util::InputError);  // no idf
  const wm::VotingImage no_areas{{"a"}, false, {}};
  EXPECT_EQ(baselines::input_vector(no_areas, vocab, "presence"), (std::vector<double>{1, 0, 0}));
  EXPECT_THROW(baselines::input_vector(no_areas, vocab, "area"), util::InputError);
  const wm::VotingImage unknown{{"z"}, false, {0.5}};
  EXPECT_THROW(baselines::input_vector(unknown, vocab, "area"), util::InputError);
  EXPECT_THROW(baselines::input_vector(unknown, vocab, "presence"), util::InputError);
}

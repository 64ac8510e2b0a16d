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

// The step scale of evaluate's balanced online steps (EvaluateOptions::online_perceptron): the
// same rule with alpha x scale; a scale that is not > 0 is refused and changes nothing.
TEST(Perceptron, AScaledStepMovesByAlphaTimesTheScale) {
  baselines::Perceptron p({"a", "b"}, {0.5, 0.0, 1});
  p.train({1, 0}, false, 3.0);  // err = -0.5, step 0.5 x 3 x -0.5 = -0.75
  EXPECT_DOUBLE_EQ(p.weights()[0], -0.75);
  EXPECT_DOUBLE_EQ(p.weights()[1], 0.0);
  EXPECT_DOUBLE_EQ(p.bias(), -0.75);
  const double out = p.output({0, 1});  // sigmoid(-0.75): the bias alone
  p.train({0, 1}, true, 0.5);           // err = 1 - out, step 0.25 x err on w_b and the bias
  EXPECT_DOUBLE_EQ(p.weights()[1], 0.25 * (1.0 - out));
  EXPECT_DOUBLE_EQ(p.bias(), -0.75 + 0.25 * (1.0 - out));
  for (double bad : {0.0, -1.0, std::nan("")}) EXPECT_THROW(p.train({1, 1}, true, bad), util::InputError) << bad;
  EXPECT_DOUBLE_EQ(p.weights()[0], -0.75);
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

// balanced_threshold against a brute force over every candidate threshold: no threshold does
// better, and the one returned scores what it claims.
TEST(Baselines, BalancedThresholdIsTheBruteForceBest) {
  auto bacc = [](const std::vector<double>& s, const std::vector<bool>& l, double t) {
    double tp = 0, tn = 0, p = 0, n = 0;
    for (size_t i = 0; i < s.size(); ++i) {
      (l[i] ? p : n) += 1;
      if (l[i] && s[i] > t) ++tp;
      if (!l[i] && !(s[i] > t)) ++tn;
    }
    return 0.5 * (tp / p + tn / n);
  };
  util::Rng rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    const size_t n = 2 + rng.below(30);
    std::vector<double> s(n);
    std::vector<bool> l(n);
    for (size_t i = 0; i < n; ++i) {
      s[i] = std::round(rng.uniform(-3, 3) * 2) / 2;  // many ties
      l[i] = rng.uniform(0, 1) < 0.3 + 0.4 * (s[i] > 0);
    }
    l[0] = true;
    l[1] = false;
    const double t = baselines::balanced_threshold(s, l, 0.0);
    double best = 0;
    for (double c = -4; c <= 4; c += 0.25) best = std::max(best, bacc(s, l, c));
    EXPECT_NEAR(bacc(s, l, t), best, 1e-12) << "trial " << trial;
  }
  // Already optimal at the preferred threshold: it is kept exactly.
  EXPECT_EQ(baselines::balanced_threshold({-2, -1, 1, 2}, {false, false, true, true}, 0.0), 0.0);
  // A target scored below the preferred threshold moves it down to just under that target.
  EXPECT_DOUBLE_EQ(baselines::balanced_threshold({-3, -2, -1, 2}, {false, false, true, true}, 0.0), -1.5);
  EXPECT_THROW(baselines::balanced_threshold({1, 2}, {true, true}, 0.0), util::InputError);
  EXPECT_THROW(baselines::balanced_threshold({1, NAN}, {true, false}, 0.0), util::InputError);
}

// The SVM solved in the span of its training vectors is the SVM solved in the percepts'
// coordinates: random sparse tfidf-like sets with repeated trials, more percepts than images
// (and once fewer, where auto keeps the percepts). Rule: the decisions of every training and
// fresh vector agree wherever the direct margin is beyond 1e-3, and w and b agree within 2e-3 of
// the largest weight (both solved in float by OpenCV, to its 1e-7 tolerance).
TEST(Baselines, SvmInTheSpanOfItsVectorsIsTheDirectSvm) {
  util::Rng rng(11);
  for (int trial = 0; trial < 6; ++trial) {
    const size_t images = 12 + rng.below(30), k = trial == 5 ? 8 : 60 + rng.below(300);
    std::vector<std::string> names;
    for (size_t j = 0; j < k; ++j) names.push_back("p" + std::to_string(j));
    auto random_x = [&](bool target) {
      std::vector<double> x(k, 0.0);
      for (int e = 0; e < 6; ++e) x[rng.below(k)] = rng.uniform(0.1, 1.0);
      if (target) x[0] = rng.uniform(0.05, 0.3);  // a weak shared cue, as a landmark percept
      double n = 0;
      for (double v : x) n += v * v;
      for (double& v : x) v /= std::sqrt(n);
      return x;
    };
    std::vector<std::vector<double>> xs;
    std::vector<bool> is_target;
    for (size_t i = 0; i < images; ++i) {
      is_target.push_back(i % 4 == 1);
      xs.push_back(random_x(is_target.back()));
    }
    std::vector<size_t> order;  // alternating trials, the minority repeated
    std::vector<bool> labels;
    for (size_t t = 0; t < 2 * images; ++t) {
      size_t i = rng.below(images);
      while (is_target[i] != (t % 2 == 0)) i = rng.below(images);
      order.push_back(i);
      labels.push_back(is_target[i]);
    }
    baselines::SvmOptions direct_o, span_o;
    direct_o.coordinates = "percepts";
    span_o.coordinates = "span";
    for (double c : {1.0, 100.0}) {
      direct_o.c = span_o.c = c;
      baselines::LinearSvm direct(names, direct_o), span(names, span_o), automatic(names, {c});
      direct.train(xs, order, labels);
      span.train(xs, order, labels);
      automatic.train(xs, order, labels);
      double top = std::abs(direct.bias());
      for (double w : direct.weights()) top = std::max(top, std::abs(w));
      for (size_t j = 0; j < k; ++j) EXPECT_NEAR(span.weights()[j], direct.weights()[j], 2e-3 * top) << trial << " " << j;
      EXPECT_NEAR(span.bias(), direct.bias(), 2e-3 * top) << trial;
      std::vector<std::vector<double>> probe = xs;
      for (int f = 0; f < 20; ++f) probe.push_back(random_x(f % 2 == 0));
      int compared = 0;
      for (const auto& x : probe)
        if (std::abs(direct.decision(x)) > 1e-3) {
          ++compared;
          EXPECT_EQ(span.predict(x), direct.predict(x)) << trial;
        }
      EXPECT_GT(compared, int(probe.size()) / 2);
      // auto: the span when the images are fewer than the percepts, else the percepts.
      const baselines::LinearSvm& expected = images < k ? span : direct;
      EXPECT_EQ(automatic.weights(), expected.weights()) << trial;
      EXPECT_EQ(automatic.bias(), expected.bias()) << trial;
    }
  }
  baselines::SvmOptions bad;
  bad.coordinates = "pca";
  EXPECT_THROW(bad.Check(), util::InputError);
  baselines::LinearSvm s({"a", "b"});
  EXPECT_THROW(s.train({{1, 0}, {0, 1}}, {0, 2}, {true, false}), util::InputError);  // no vector 2
}

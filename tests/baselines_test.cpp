// Baselines: the perceptron's eqs. 7-9 by hand, the protocol on Experiment-2/4-like sets, the
// linear SVM, and save/load.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "baselines/baselines.hpp"
#include "util/error.hpp"
#include "util/h5.hpp"
#include "util/rng.hpp"

using namespace wmscene;

namespace {
std::vector<wm::VotingImage> experiment4(uint64_t seed) {  // target = Object1 and Object3
  util::Rng rng(seed);
  std::vector<wm::VotingImage> im;
  for (int i = 0; i < 80; ++i) {
    wm::VotingImage v;
    v.target = i < 40;
    const int kind = v.target ? 0 : 1 + int(rng.below(3));  // non-target: one, other, neither
    if (kind == 0 || kind == 1) v.percepts.push_back("Object1");
    if (kind == 0 || kind == 2) v.percepts.push_back("Object3");
    if (rng.bernoulli(0.9)) v.percepts.push_back("Object9");
    if (rng.bernoulli(0.7)) v.percepts.push_back("Object10");
    im.push_back(v);
  }
  return im;
}
}  // namespace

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
    const auto s = baselines::run_svm_experiment(experiment4(seed), o);
    EXPECT_EQ(s.test_total, 5000) << seed;  // Object1 + Object3 - threshold is linear
    const auto p = baselines::run_perceptron_experiment(experiment4(seed), o);
    EXPECT_GE(p.test_total, 3750) << seed;  // better than always non-target
    EXPECT_EQ(p.train_curve.size(), 80u);
  }
}

TEST(Baselines, SvmNeedsBothClasses) {
  baselines::LinearSvm s({"a"});
  EXPECT_THROW(s.train({{1.0}, {0.0}}, {true, true}), util::InputError);
}

TEST(Baselines, SaveLoadRoundTripAndCorruption) {
  wm::VotingOptions o;
  const auto im = experiment4(2);
  const auto vocab = wm::percept_vocabulary(im);
  baselines::Perceptron p(vocab);
  baselines::LinearSvm s(vocab);
  std::vector<std::vector<double>> xs;
  std::vector<bool> ls;
  for (auto& i : im) {
    xs.push_back(baselines::presence_vector(i.percepts, vocab));
    ls.push_back(i.target);
    p.train(xs.back(), i.target);
  }
  s.train(xs, ls);
  const std::string path = std::string(WMSCENE_BINARY_DIR) + "/baselines_test.h5";
  {
    auto f = util::h5::create_file(path);
    auto gp = util::h5::create_group(f.id(), "perceptron");
    p.save(gp.id());
    auto gs = util::h5::create_group(f.id(), "svm");
    s.save(gs.id());
    auto gb = util::h5::create_group(f.id(), "bad");
    s.save(gb.id());
    H5Ldelete(gb.id(), "weights", H5P_DEFAULT);
    util::h5::write(gb.id(), "weights", std::vector<double>{NAN, 0, 0, 0});
  }
  auto f = util::h5::open_file(path);
  auto gp = util::h5::open_group(f.id(), "perceptron", "perceptron");
  auto gs = util::h5::open_group(f.id(), "svm", "svm");
  auto gb = util::h5::open_group(f.id(), "bad", "bad");
  const auto lp = baselines::Perceptron::load(gp.id(), "perceptron");
  const auto lsv = baselines::LinearSvm::load(gs.id(), "svm");
  EXPECT_EQ(lp.weights(), p.weights());
  EXPECT_EQ(lsv.weights(), s.weights());
  for (auto& x : xs) EXPECT_EQ(lsv.predict(x), s.predict(x));
  try {
    baselines::LinearSvm::load(gb.id(), "bad");
    ADD_FAILURE();
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("weights"), std::string::npos);
  }
  std::remove(path.c_str());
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

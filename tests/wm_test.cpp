// Working memory: hand-computed TD updates, enumeration order, ties, fast path against the
// dense reference, save/load, and the configural tasks the paper poses.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "util/error.hpp"
#include "util/h5.hpp"
#include "util/rng.hpp"
#include "wm/voting.hpp"
#include "wm/working_memory.hpp"

using namespace wmscene;
using wm::Chunk;
using wm::Options;
using wm::WorkingMemory;

namespace {
std::string tmp_path(const std::string& name) {
  return std::string(WMSCENE_BINARY_DIR) + "/wm_test_" + name + ".h5";
}
// Reference enumeration: an odometer over slots (digit 0 = empty, slot 0 fastest), keeping
// only valid contents (distinct chunks, no full slot after an empty one).
std::vector<std::vector<int>> odometer(int n, int W) {
  std::vector<std::vector<int>> out;
  std::vector<int> d(size_t(W), 0);
  while (true) {
    bool ok = true, seen_empty = false;
    std::vector<int> c;
    for (int j = 0; j < W; ++j) {
      if (d[size_t(j)] == 0) { seen_empty = true; continue; }
      if (seen_empty) ok = false;
      for (int x : c) if (x == d[size_t(j)] - 1) ok = false;
      c.push_back(d[size_t(j)] - 1);
    }
    if (ok) out.push_back(c);
    int j = 0;
    while (j < W && ++d[size_t(j)] > n) d[size_t(j++)] = 0;
    if (j == W) break;
  }
  return out;
}
Chunk general(const std::string& t, std::vector<double> f) { return Chunk{t, std::move(f), -1}; }
}  // namespace

TEST(WmEnumeration, CountAndOrderForThreeChunksCapacityTwo) {
  EXPECT_EQ(wm::content_count(3, 2), 10u);
  const std::vector<std::vector<int>> want = {{},     {0},    {1},    {2},    {1, 0},
                                              {2, 0}, {0, 1}, {2, 1}, {0, 2}, {1, 2}};
  for (uint64_t r = 0; r < 10; ++r) EXPECT_EQ(wm::content_at(3, 2, r), want[r]) << r;
  for (int n = 0; n <= 5; ++n)
    for (int W = 1; W <= 4; ++W) {
      const auto ref = odometer(n, W);
      ASSERT_EQ(wm::content_count(n, W), ref.size());
      for (uint64_t r = 0; r < ref.size(); ++r) ASSERT_EQ(wm::content_at(n, W, r), ref[r]);
    }
}

TEST(WmTd, TwoTickEpisodeGivesTheHandComputedWeightChange) {
  Options o;
  o.capacity = 1; o.chunk_size = 2; o.state_size = 1;
  o.alpha = 0.5; o.gamma = 0.9; o.lambda = 0.0; o.init_mean = 0.25; o.init_spread = 0.0;
  WorkingMemory m(o);
  const uint64_t s = 0, u_f0 = m.conj_offset() + 0, u_empty = m.conj_offset() + 2;
  m.set_weight(u_f0, 0.8);
  m.start_episode({1.0}, 0.0);
  const auto t = m.tick({Chunk::one_hot("f0", 2, 0)});
  ASSERT_EQ(t.chosen, std::vector<int>{0});
  // V(x1) = s + w_f0 + b = 1.3, V(x0) = s + w_empty + b = 0.75; delta = 0 + 0.9 * 1.3 - 0.75.
  EXPECT_NEAR(t.value, 1.3, 1e-12);
  EXPECT_NEAR(t.delta, 0.42, 1e-12);
  EXPECT_NEAR(m.weight(s), 0.25 + 0.5 * 0.42, 1e-12);
  EXPECT_NEAR(m.weight(u_empty), 0.25 + 0.5 * 0.42, 1e-12);
  EXPECT_NEAR(m.weight(m.bias_index()), 0.25 + 0.5 * 0.42, 1e-12);
  EXPECT_NEAR(m.weight(u_f0), 0.8, 1e-12);
  m.set_reward(1.0);
  m.end_episode();  // delta = 1 - (0.46 + 0.8 + 0.46) = -0.72, step -0.36 on s, f0, bias
  EXPECT_NEAR(m.weight(s), 0.46 - 0.36, 1e-12);
  EXPECT_NEAR(m.weight(u_f0), 0.8 - 0.36, 1e-12);
  EXPECT_NEAR(m.weight(m.bias_index()), 0.46 - 0.36, 1e-12);
  EXPECT_NEAR(m.weight(u_empty), 0.46, 1e-12);
}

TEST(WmSelection, TiesGoToTheFirstContentInEnumerationOrder) {
  Options o;
  o.capacity = 2; o.chunk_size = 3; o.init_spread = 0.0;
  WorkingMemory m(o);
  m.start_episode();
  const std::vector<Chunk> c = {Chunk::one_hot("a", 3, 1), Chunk::one_hot("b", 3, 0)};
  EXPECT_TRUE(m.tick(c, {}, false).chosen.empty());  // all equal: the all-empty content
  m.set_weight(m.conj_offset() + m.conj_unit({1, 3}), 1.0);
  m.set_weight(m.conj_offset() + m.conj_unit({0, 3}), 1.0);
  m.start_episode();
  EXPECT_EQ(m.tick(c, {}, false).chosen, std::vector<int>{0});
  // Equal chunks: the first of them.
  m.start_episode();
  const std::vector<Chunk> d = {Chunk::one_hot("x", 3, 2), Chunk::one_hot("b", 3, 0),
                                Chunk::one_hot("b2", 3, 0)};
  EXPECT_EQ(m.tick(d, {}, false).chosen, std::vector<int>{1});
  // Pairs: (b, b2) and (b2, b) tie; (b2, b) comes first (slot 1 most significant).
  m.set_weight(m.conj_offset() + m.conj_unit({0, 0}), 2.0);
  m.start_episode();
  EXPECT_EQ(m.tick(d, {}, false).chosen, (std::vector<int>{2, 1}));
}

// The fast path (grouped types, one lookup) against the dense reference: argmax of w . x over
// every content, then the TD update on the full vectors.
static void check_against_reference(Options o, bool one_hot_only, uint64_t seed) {
  util::Rng rng(seed);
  WorkingMemory m(o);
  for (uint64_t g = 0; g < m.num_weights(); ++g) m.set_weight(g, rng.uniform(-1, 1));
  std::vector<double> state(size_t(o.state_size));
  for (auto& v : state) v = rng.uniform();
  m.start_episode(state, 0.3);
  for (int t = 0; t < 4; ++t) {
    std::vector<Chunk> cands;
    const int k = 1 + int(rng.below(4));
    for (int i = 0; i < k; ++i) {
      if (one_hot_only || rng.bernoulli(0.5)) {
        cands.push_back(Chunk::one_hot("c", o.chunk_size, int(rng.below(uint64_t(o.chunk_size)))));
      } else {
        std::vector<double> f(size_t(o.chunk_size));
        for (auto& v : f) v = rng.bernoulli(0.5) ? rng.uniform() : 0.0;
        cands.push_back(general("g", f));
      }
    }
    std::vector<Chunk> pool = cands;
    for (auto& c : m.contents()) pool.push_back(c);
    const std::vector<double> x_prev = m.input_vector(m.contents(), state);
    std::vector<double> w_before(m.num_weights());
    for (uint64_t g = 0; g < m.num_weights(); ++g) w_before[g] = m.weight(g);
    double v_prev = w_before.back();
    for (size_t i = 0; i < x_prev.size(); ++i) v_prev += w_before[i] * x_prev[i];
    // Reference selection.
    const int n = int(pool.size());
    double best = -1e300;
    std::vector<int> best_c;
    std::vector<double> best_x;
    for (uint64_t r = 0; r < wm::content_count(n, o.capacity); ++r) {
      const auto c = wm::content_at(n, o.capacity, r);
      std::vector<Chunk> slots;
      for (int i : c) slots.push_back(pool[size_t(i)]);
      const auto x = m.input_vector(slots, state);
      const double v = m.value_of_input(x);
      if (v > best + 1e-12) { best = v; best_c = c; best_x = x; }
    }
    const double reward = double(t % 2);
    const auto res = m.tick(cands);
    ASSERT_EQ(res.chosen, best_c) << "tick " << t;
    ASSERT_NEAR(res.value, best, 1e-9);
    const double delta = (t == 0 ? 0.3 : 1.0 - reward) + o.gamma * best - v_prev;
    ASSERT_NEAR(res.delta, delta, 1e-9);
    for (uint64_t g = 0; g + 1 < m.num_weights(); ++g)
      ASSERT_NEAR(m.weight(g), w_before[g] + o.alpha * delta * x_prev[g], 1e-9) << g;
    ASSERT_NEAR(m.weight(m.bias_index()), w_before.back() + o.alpha * delta, 1e-9);
    m.set_reward(1.0 - double((t + 1) % 2));
  }
}

TEST(WmFastPath, MatchesTheDenseReferenceOnOneHotChunks) {
  for (auto orc : {wm::OrCode::kNone, wm::OrCode::kMax, wm::OrCode::kNoisyOr})
    for (int W = 1; W <= 3; ++W) {
      Options o;
      o.capacity = W; o.chunk_size = 4; o.state_size = 2; o.or_code = orc; o.alpha = 0.1;
      check_against_reference(o, true, uint64_t(10 * W + int(orc)));
      o.dense_limit = 0;  // the sparse store gives the same
      check_against_reference(o, true, uint64_t(10 * W + int(orc)));
    }
}

TEST(WmFastPath, GeneralFeaturesMatchTheDenseReference) {
  for (auto orc : {wm::OrCode::kNone, wm::OrCode::kMax, wm::OrCode::kNoisyOr}) {
    Options o;
    o.capacity = 2; o.chunk_size = 3; o.state_size = 1; o.or_code = orc; o.alpha = 0.2;
    check_against_reference(o, false, 7 + uint64_t(orc));
  }
}

TEST(WmFastPath, SparseAndDenseStoresAgreeOverManyTicks) {
  Options o;
  o.capacity = 3; o.chunk_size = 5; o.alpha = 0.3; o.epsilon = 0.1; o.seed = 4;
  Options s = o;
  s.dense_limit = 0;
  WorkingMemory a(o), b(s);
  util::Rng rng(9);
  for (int e = 0; e < 50; ++e) {
    a.start_episode(); b.start_episode();
    std::vector<Chunk> c;
    for (int i = 0; i < 4; ++i) c.push_back(Chunk::one_hot("c", 5, int(rng.below(5))));
    ASSERT_EQ(a.tick(c).chosen, b.tick(c).chosen);
    const double r = rng.uniform();
    a.set_reward(r); b.set_reward(r);
  }
  EXPECT_EQ(a.changed_units(), b.changed_units());
  for (uint64_t u : a.changed_units())
    EXPECT_EQ(a.weight(a.conj_offset() + u), b.weight(b.conj_offset() + u));
}

TEST(WmOptions, CheckNamesTheField) {
  Options o;
  o.epsilon = 1.5;
  try { o.Check(); FAIL(); } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("wm.epsilon"), std::string::npos);
  }
  o = Options{};
  o.capacity = 0;
  EXPECT_THROW(WorkingMemory{o}, util::InputError);
}

// ---- persistence ----
TEST(WmSave, RoundTripKeepsWeightsAndBehaviour) {
  Options o;
  o.capacity = 2; o.chunk_size = 4; o.state_size = 1; o.alpha = 0.2; o.or_code = wm::OrCode::kMax;
  o.seed = 12345678901234ULL;
  WorkingMemory m(o);
  m.set_feature_names({"a", "b", "c", "d"});
  util::Rng rng(3);
  for (int e = 0; e < 30; ++e) {
    m.start_episode({1.0});
    m.tick({Chunk::one_hot("x", 4, int(rng.below(4))), Chunk::one_hot("y", 4, int(rng.below(4)))});
    m.set_reward(rng.uniform());
  }
  m.end_episode();
  const std::string path = tmp_path("roundtrip");
  {
    auto f = util::h5::create_file(path);
    auto g = util::h5::create_group(f.id(), "wm");
    m.save(g.id());
  }
  auto f = util::h5::open_file(path);
  auto g = util::h5::open_group(f.id(), "wm", path + ":/wm");
  WorkingMemory l = WorkingMemory::load(g.id(), path + ":/wm");
  EXPECT_EQ(l.options().seed, o.seed);
  EXPECT_EQ(l.feature_names(), m.feature_names());
  ASSERT_EQ(l.num_weights(), m.num_weights());
  for (uint64_t i = 0; i < m.num_weights(); ++i) EXPECT_EQ(l.weight(i), m.weight(i)) << i;
  m.start_episode({1.0}); l.start_episode({1.0});
  const std::vector<Chunk> c = {Chunk::one_hot("x", 4, 1), Chunk::one_hot("y", 4, 2)};
  EXPECT_EQ(m.tick(c).chosen, l.tick(c).chosen);
  std::remove(path.c_str());
}

namespace {
// Saves a memory, applies corrupt(group), and expects load to fail naming `field`.
template <class F>
void expect_corrupt(const std::string& name, F corrupt, const std::string& field) {
  Options o;
  o.capacity = 2; o.chunk_size = 3;
  WorkingMemory m(o);
  m.start_episode();
  m.tick({Chunk::one_hot("x", 3, 0)});
  m.set_reward(1.0);
  m.end_episode();
  const std::string path = tmp_path(name);
  {
    auto f = util::h5::create_file(path);
    auto g = util::h5::create_group(f.id(), "wm");
    m.save(g.id());
    corrupt(g.id());
  }
  auto f = util::h5::open_file(path);
  auto g = util::h5::open_group(f.id(), "wm", path + ":/wm");
  try {
    WorkingMemory::load(g.id(), path + ":/wm");
    ADD_FAILURE() << name << ": load accepted a corrupted group";
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << name << ": " << e.what();
  }
  std::remove(path.c_str());
}
void replace_ds(hid_t g, const char* name, const std::vector<double>& v) {
  H5Ldelete(g, name, H5P_DEFAULT);
  util::h5::write(g, name, v);
}
void replace_attr(hid_t g, const char* name, double v) {
  H5Adelete(g, name);
  util::h5::write_attr(g, name, v);
}
}  // namespace

TEST(WmSave, CorruptedFieldsAreRefusedByName) {
  expect_corrupt("nan", [](hid_t g) { replace_ds(g, "conj_weights", {NAN}); }, "conj_weights");
  expect_corrupt("orlen", [](hid_t g) { replace_ds(g, "or_weights", {1, 2}); }, "or_weights");
  expect_corrupt("unit", [](hid_t g) {
    H5Ldelete(g, "conj_units", H5P_DEFAULT);
    util::h5::write(g, "conj_units", std::vector<uint64_t>{999});
  }, "conj_units");
  expect_corrupt("alpha", [](hid_t g) { replace_attr(g, "alpha", -1.0); }, "alpha");
  expect_corrupt("eps", [](hid_t g) { replace_attr(g, "epsilon", 2.0); }, "epsilon");
  expect_corrupt("cap", [](hid_t g) {
    H5Adelete(g, "capacity");
    util::h5::write_attr(g, "capacity", int64_t(0));
  }, "capacity");
  expect_corrupt("bias", [](hid_t g) { H5Ldelete(g, "bias", H5P_DEFAULT); }, "bias");
  expect_corrupt("orcode", [](hid_t g) {
    H5Adelete(g, "or_code");
    util::h5::write_attr(g, "or_code", std::string("xor"));
  }, "or_code");
}

// ---- the voting task and configural problems ----
namespace {
std::vector<wm::VotingImage> biconditional() {
  return {{{"A", "B"}, true}, {{"C", "D"}, true}, {{"A", "C"}, false}, {{"B", "D"}, false}};
}
// Target only when A and B are both present (X: context in every image).
std::vector<wm::VotingImage> conjunction() {
  return {{{"A", "B", "X"}, true}, {{"A", "X"}, false}, {{"B", "X"}, false}, {{"X"}, false}};
}
wm::VotingOptions task(int W, uint64_t seed, int train, bool fix, double train_eps) {
  wm::VotingOptions o;
  o.wm.capacity = W; o.wm.alpha = 0.1; o.wm.init_mean = 0.25; o.wm.seed = seed;
  o.wm.epsilon = train_eps; o.wm.separate_start_unit = fix;
  o.test_epsilon = 0.0; o.learn_during_test = false;
  o.train_trials = train; o.test_trials = 1000; o.seed = seed;
  return o;
}
}  // namespace

TEST(WmConfigural, CapacityOneCannotSolveBiconditionalOrConjunction) {
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    EXPECT_LE(wm::run_voting_experiment(biconditional(), task(1, seed, 400, false, 0)).test_total, 800);
    EXPECT_LE(wm::run_voting_experiment(biconditional(), task(1, seed, 400, true, 0.1)).test_total, 800);
    EXPECT_LE(wm::run_voting_experiment(conjunction(), task(1, seed, 1000, false, 0.3)).test_total, 800);
  }
}

// Faithful semantics: the all-empty unit trails gamma * V(chosen) and greedy selection gets
// stuck on it for some seeds; the separate_start_unit fix solves every seed.
TEST(WmConfigural, BiconditionalCapacityTwoNeedsTheStartUnitFix) {
  int faithful_solved = 0, fixed_solved = 0;
  const int seeds = 10;
  for (uint64_t seed = 1; seed <= seeds; ++seed) {
    faithful_solved += wm::run_voting_experiment(biconditional(), task(2, seed, 400, false, 0)).test_total >= 980;
    fixed_solved += wm::run_voting_experiment(biconditional(), task(2, seed, 400, true, 0)).test_total >= 980;
  }
  EXPECT_LT(faithful_solved, seeds);
  EXPECT_EQ(fixed_solved, seeds);
}

// The conjunction: contents shared with non-target images outvalue the one target pair, so
// greedy training alone stays at "always non-target"; exploration during training (epsilon
// 0.3, 1000 trials) finds the pair; tested greedy and frozen.
TEST(WmConfigural, ConjunctionCapacityTwoSolvesWithTrainingExploration) {
  int greedy_solved = 0, explored_solved = 0;
  const int seeds = 10;
  for (uint64_t seed = 1; seed <= seeds; ++seed) {
    greedy_solved += wm::run_voting_experiment(conjunction(), task(2, seed, 1000, false, 0)).test_total >= 980;
    explored_solved += wm::run_voting_experiment(conjunction(), task(2, seed, 1000, false, 0.3)).test_total >= 980;
  }
  EXPECT_LE(greedy_solved, seeds / 2);
  EXPECT_GE(explored_solved, seeds - 1);
}

// Synthetic Experiment-2-like sets (WM-SPEC.md): Object1 in every target only, floor and wood
// in most images, window sometimes. The faithful memory lands near the toolkit's figures:
// size 1 at alpha 0.1 solves it (toolkit 4986-4999 of 5000), the defaults (m = 2, alpha 1e-4)
// stay near chance (toolkit 2648-2884).
static std::vector<wm::VotingImage> experiment2(uint64_t seed) {
  util::Rng rng(seed);
  std::vector<wm::VotingImage> im;
  for (int i = 0; i < 80; ++i) {
    wm::VotingImage v;
    v.target = i < 40;
    if (v.target) v.percepts.push_back("Object1");
    if (rng.bernoulli(0.9)) v.percepts.push_back("Object9");   // floor
    if (rng.bernoulli(0.8)) v.percepts.push_back("Object10");  // wood
    if (rng.bernoulli(0.3)) v.percepts.push_back("Object6");   // window
    if (rng.bernoulli(0.4)) v.percepts.push_back("Object9");   // a second floor blob
    im.push_back(v);
  }
  return im;
}

TEST(WmVoting, ExperimentTwoLikeSetsLandNearTheToolkitFigures) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    wm::VotingOptions o;
    o.wm.capacity = 1; o.wm.alpha = 0.1; o.wm.init_mean = 0.25; o.wm.seed = seed; o.seed = seed;
    const auto r = wm::run_voting_experiment(experiment2(seed), o);
    EXPECT_GE(r.test_total, 4700) << seed;
    EXPECT_EQ(r.train_curve.size(), 80u);
    EXPECT_EQ(r.test_correct.size(), 5000u);
    o.wm.init_mean = 2.0; o.wm.alpha = 1e-4;
    const auto d = wm::run_voting_experiment(experiment2(seed), o);
    EXPECT_LE(d.test_total, 3300) << seed;
    EXPECT_GE(d.test_total, 2000) << seed;
  }
}

TEST(WmVoting, TopCodesNameTheStripeForCapacityOne) {
  wm::VotingOptions o;
  o.wm.capacity = 1; o.wm.alpha = 0.1; o.test_trials = 500;
  const auto r = wm::run_voting_experiment(experiment2(5), o);
  ASSERT_FALSE(r.top_codes.empty());
  EXPECT_EQ(r.top_codes[0].names[0], "Object1_L");
}

TEST(WmVoting, VoterRefusesUnknownPerceptsAndSavesRoundTrip) {
  Options o;
  o.capacity = 2; o.alpha = 0.1;
  wm::Voter v({"A", "B"}, o);
  EXPECT_THROW(v.vote({"Z"}), util::InputError);
  for (int i = 0; i < 20; ++i) {
    v.vote({"A", "B"});
    v.feedback(true);
  }
  v.flush();
  const std::string path = tmp_path("voter");
  {
    auto f = util::h5::create_file(path);
    auto g = util::h5::create_group(f.id(), "voter");
    v.save(g.id());
  }
  auto f = util::h5::open_file(path);
  auto g = util::h5::open_group(f.id(), "voter", "voter");
  wm::Voter l = wm::Voter::load(g.id(), "voter");
  EXPECT_EQ(l.percepts(), v.percepts());
  EXPECT_EQ(l.vote({"A", "B"}).selected, v.vote({"A", "B"}).selected);
  std::remove(path.c_str());
}

// The pruned search of tick() against the plain enumeration of every distinct type tuple, on
// many random states: both stores, every OR code, ties (spread 0, weights set to equal
// values, repeated types), learned weights above and below the initial range, and the
// weights ticks leave behind.
TEST(WmFastPath, PrunedSearchMatchesThePlainEnumeration) {
  util::Rng rng(77);
  int cases = 0, tie_cases = 0;
  for (int trial = 0; trial < 240; ++trial) {
    Options o;
    o.capacity = 1 + int(rng.below(4));
    o.chunk_size = 2 + int(rng.below(5));
    o.state_size = 1;
    o.or_code = static_cast<wm::OrCode>(rng.below(3));
    o.alpha = 0.05;
    o.init_spread = rng.bernoulli(0.3) ? 0.0 : 0.001;
    o.seed = 1 + rng.below(1000);
    if (rng.bernoulli(0.5)) o.dense_limit = 0;
    WorkingMemory m(o);
    const uint64_t U = o.conj_units();
    // Learned weights: a few random units, some to one shared value (ties), some far off.
    const double shared = o.init_mean + o.init_spread + 0.01 * rng.uniform();
    const int nset = int(rng.below(6));
    for (int i = 0; i < nset; ++i) {
      const uint64_t u = rng.below(U);
      const double v = rng.bernoulli(0.5) ? shared : o.init_mean + rng.uniform(-0.05, 0.05);
      m.set_weight(m.conj_offset() + u, v);
    }
    if (o.or_code != wm::OrCode::kNone && rng.bernoulli(0.5))
      for (int i = 0; i <= o.chunk_size; ++i)
        m.set_weight(m.or_offset() + uint64_t(i), rng.uniform(-0.01, 0.01));
    m.start_episode({1.0}, 0.0, true);
    for (int t = 0; t < 6; ++t) {
      std::vector<Chunk> c;
      const int k = int(rng.below(6));
      for (int i = 0; i < k; ++i)
        c.push_back(Chunk::one_hot("c", o.chunk_size, int(rng.below(uint64_t(o.chunk_size)))));
      uint64_t n_plain = 0, n_fast = 0;
      const auto plain = m.greedy_choice(c, true, &n_plain);
      const auto fast = m.greedy_choice(c, false, &n_fast);
      ASSERT_EQ(fast, plain) << "trial " << trial << " tick " << t;
      EXPECT_LE(n_fast, n_plain);
      // Independent check without OR code: the first content in enumeration order whose
      // conjunctive weight is the largest.
      if (o.or_code == wm::OrCode::kNone) {
        std::vector<Chunk> pool = c;
        for (auto& h : m.contents()) pool.push_back(h);
        const int n = int(pool.size());
        double best = -1e300;
        std::vector<int> first;
        int ties = 0;
        for (uint64_t r = 0; r < wm::content_count(n, o.capacity); ++r) {
          const auto idx = wm::content_at(n, o.capacity, r);
          std::vector<int> codes(size_t(o.capacity), o.chunk_size);
          for (size_t j = 0; j < idx.size(); ++j) {
            const auto& f = pool[size_t(idx[j])].features;
            codes[j] = int(std::find(f.begin(), f.end(), 1.0) - f.begin());
          }
          const double v = m.weight(m.conj_offset() + m.conj_unit(codes));
          if (v > best) { best = v; first = idx; ties = 0; }
          else if (v == best) ++ties;
        }
        ASSERT_EQ(fast, first) << "trial " << trial << " tick " << t;
        if (ties > 0) ++tie_cases;
      }
      const auto res = m.tick(c);
      ASSERT_EQ(res.chosen, plain);
      m.set_reward(rng.bernoulli(0.5) ? 1.0 : 0.0);
      ++cases;
      if (rng.bernoulli(0.3)) m.start_episode({1.0}, 0.0, rng.bernoulli(0.5));
    }
  }
  EXPECT_EQ(cases, 240 * 6);
  EXPECT_GT(tie_cases, 20);  // the ties were exercised
}

// Larger pools at W = 4..5 in the sparse store, where the initial-weight bounds prune most
// of the contents: the same choice as the plain enumeration, far fewer contents evaluated.
TEST(WmFastPath, PrunedSearchMatchesOnLargePools) {
  util::Rng rng(5);
  for (int W : {4, 5}) {
    Options o;
    o.capacity = W; o.chunk_size = 8; o.state_size = 1; o.alpha = 0.01; o.dense_limit = 0;
    o.seed = uint64_t(W);
    WorkingMemory m(o);
    uint64_t fast_total = 0, plain_total = 0;
    for (int t = 0; t < 8; ++t) {
      m.start_episode({1.0}, 0.0, t % 2 == 0);
      std::vector<Chunk> c;
      for (int i = 0; i < 7; ++i)
        c.push_back(Chunk::one_hot("c", 8, int(rng.below(8))));
      uint64_t nf = 0, np = 0;
      const auto plain = m.greedy_choice(c, true, &np);
      ASSERT_EQ(m.greedy_choice(c, false, &nf), plain) << W << " " << t;
      ASSERT_EQ(m.tick(c).chosen, plain);
      m.set_reward(double(t % 2));
      fast_total += nf;
      plain_total += np;
    }
    EXPECT_LT(fast_total * 5, plain_total) << W;
  }
}

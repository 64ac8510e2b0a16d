// Working memory: hand-computed TD updates, enumeration order, ties, fast path against the
// dense reference, and the configural tasks the paper poses (saving and loading:
// model_persist_test.cpp).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "expect_input_error.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"
#include "wm/voting.hpp"
#include "wm/working_memory.hpp"

using namespace wmscene;
using wm::Chunk;
using wm::Options;
using wm::WorkingMemory;

namespace {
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

// ---- the voting task and configural problems ----
namespace {
std::vector<wm::VotingImage> biconditional() {
  return {{{"A", "B"}, true, {}}, {{"C", "D"}, true, {}}, {{"A", "C"}, false, {}}, {{"B", "D"}, false, {}}};
}
// Target only when A and B are both present (X: context in every image).
std::vector<wm::VotingImage> conjunction() {
  return {{{"A", "B", "X"}, true, {}}, {{"A", "X"}, false, {}}, {{"B", "X"}, false, {}}, {{"X"}, false, {}}};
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
            codes[j] = pool[size_t(idx[j])].first_one();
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

// The dense store's maxima follow every weight change, up and down (set_conj_weight rescans
// a level only where the changed weight held its maximum and fell): after each of 400 changes
// (raising a unit, lowering the largest, ties at one value) the pruned search, which the
// maxima bound, picks what the plain enumeration picks.
TEST(WmFastPath, DenseMaximaFollowWeightsDown) {
  util::Rng rng(17);
  for (int W : {1, 2, 3}) {
    Options o;
    o.capacity = W; o.chunk_size = 6; o.state_size = 1; o.alpha = 0.0;
    WorkingMemory m(o);
    const uint64_t U = o.conj_units();
    std::vector<uint64_t> raised;
    for (int t = 0; t < 400; ++t) {
      const int what = int(rng.below(3));
      if (what == 0 || raised.empty()) {  // raise a unit
        raised.push_back(rng.below(U));
        m.set_weight(m.conj_offset() + raised.back(), 1.0 + rng.uniform());
      } else if (what == 1) {  // lower one raised before (often the largest)
        m.set_weight(m.conj_offset() + raised[size_t(rng.below(raised.size()))], rng.uniform(-1.0, 0.2));
      } else {  // a tie
        m.set_weight(m.conj_offset() + rng.below(U), 0.75);
      }
      m.start_episode({1.0}, 0.0, true);
      std::vector<Chunk> c;
      for (int i = 0; i < 5; ++i) c.push_back(Chunk::one_hot("c", 6, int(rng.below(6))));
      ASSERT_EQ(m.greedy_choice(c, false), m.greedy_choice(c, true)) << "W " << W << " change " << t;
      // The maxima are exact, not merely upper bounds: a memory whose maxima are built afresh
      // from the same weights (from_stored) searches the same contents.
      const WorkingMemory fresh = WorkingMemory::from_stored(m.stored(), "fresh");
      uint64_t n_kept = 0, n_fresh = 0;
      ASSERT_EQ(m.greedy_choice(c, false, &n_kept), fresh.greedy_choice(c, false, &n_fresh));
      ASSERT_EQ(n_kept, n_fresh) << "W " << W << " change " << t;
    }
  }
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

// ---- the learning changes of the reliable mode (docs/wm.md "Learning changes") ----
namespace {
// The two-tick episode of WmTd.TwoTickEpisodeGivesTheHandComputedWeightChange with one change.
Options two_tick_options() {
  Options o;
  o.capacity = 1; o.chunk_size = 2; o.state_size = 1;
  o.alpha = 0.5; o.gamma = 0.9; o.lambda = 0.0; o.init_mean = 0.25; o.init_spread = 0.0;
  return o;
}
struct TwoTick {
  uint64_t s, f0, empty, b;
};
TwoTick run_two_ticks(WorkingMemory& m, bool end = true) {
  TwoTick u{0, m.conj_offset() + 0, m.conj_offset() + 2, m.bias_index()};
  m.set_weight(u.f0, 0.8);
  m.start_episode({1.0}, 0.0);
  EXPECT_EQ(m.tick({Chunk::one_hot("f0", 2, 0)}).chosen, std::vector<int>{0});
  m.set_reward(1.0);
  if (end) m.end_episode();
  return u;
}
}  // namespace

TEST(WmLearning, ModesNameTheirSetsAndFaithfulIsTheDefault) {
  Options o;
  EXPECT_EQ(o.mode(), "faithful");
  o.set_mode(wm::Mode::kReliable);
  EXPECT_EQ(o.mode(), "reliable");
  EXPECT_TRUE(o.separate_start_unit && o.freeze_shared && o.visit_decay);
  EXPECT_FALSE(o.signed_reward);
  EXPECT_EQ(o.init_mean, 1.0 - o.init_spread);
  EXPECT_EQ(o.lambda, 0.0);
  o.lambda = 0.5;
  EXPECT_EQ(o.mode(), "custom");
  o.set_mode(wm::Mode::kFaithful);
  EXPECT_EQ(o.mode(), "faithful");
  o.epsilon = 0.05;  // the paper's exploring rows are faithful too
  EXPECT_EQ(o.mode(), "faithful");
  wm::VotingOptions v;
  EXPECT_EQ(v.train_passes, 1);
  v.set_mode(wm::Mode::kReliable);
  EXPECT_EQ(v.train_passes, wm::kReliableTrainPasses);
  EXPECT_EQ(v.wm.mode(), "reliable");
  EXPECT_EQ(wm::mode_from_string("reliable", "m"), wm::Mode::kReliable);
  EXPECT_THROW(wm::mode_from_string("best", "m"), util::InputError);
  o.epsilon_halflife = -1;
  EXPECT_THROW(o.Check(), util::InputError);
  v.train_passes = 0;
  EXPECT_THROW(v.Check(), util::InputError);
}

// Traces: at the final update e = gamma lambda x0 + x1, so the start's weights share the
// final TD error. Tick: delta 0.42 on s, empty, b (as with lambda 0): 0.46 each. Final:
// delta = 1 - (0.46 + 0.8 + 0.46) = -0.72, step -0.36; e(s) = e(b) = 0.45 + 1, e(f0) = 1,
// e(empty) = 0.45.
TEST(WmLearning, TracesSpreadTheFinalErrorOverTheEpisode) {
  Options o = two_tick_options();
  o.lambda = 0.5;
  WorkingMemory m(o);
  const TwoTick u = run_two_ticks(m);
  EXPECT_NEAR(m.weight(u.s), 0.46 - 0.36 * 1.45, 1e-12);
  EXPECT_NEAR(m.weight(u.b), 0.46 - 0.36 * 1.45, 1e-12);
  EXPECT_NEAR(m.weight(u.f0), 0.8 - 0.36, 1e-12);
  EXPECT_NEAR(m.weight(u.empty), 0.46 - 0.36 * 0.45, 1e-12);
}

// Visit decay: step alpha / (1 + (n - 1) alpha). Tick: every weight's first visit (step 0.5,
// as without it): s = empty = b = 0.46. Final: delta -0.72; s and b on their second visit
// (step 0.5 / 1.5 = 1/3: -0.24), f0 on its first (0.5: -0.36).
TEST(WmLearning, VisitDecayShrinksTheStepPerWeight) {
  Options o = two_tick_options();
  o.visit_decay = true;
  WorkingMemory m(o);
  const TwoTick u = run_two_ticks(m, false);
  EXPECT_NEAR(m.weight(u.s), 0.46, 1e-12);
  EXPECT_EQ(m.visits(u.s), 1u);
  EXPECT_EQ(m.visits(u.f0), 0u);
  m.end_episode();
  EXPECT_NEAR(m.weight(u.s), 0.46 - 0.24, 1e-12);
  EXPECT_NEAR(m.weight(u.b), 0.46 - 0.24, 1e-12);
  EXPECT_NEAR(m.weight(u.f0), 0.8 - 0.36, 1e-12);
  EXPECT_NEAR(m.weight(u.empty), 0.46, 1e-12);
  EXPECT_EQ(m.visits(u.s), 2u);
  EXPECT_EQ(m.visits(u.b), 2u);
  EXPECT_EQ(m.visits(u.f0), 1u);
  EXPECT_EQ(m.visits(u.empty), 1u);
  EXPECT_NEAR(m.step_size(u.s), 0.5 / (1 + 2 * 0.5), 1e-15);
  // Frozen (alpha 0): the final update changes nothing and counts no visit.
  m.set_alpha(0.0);
  m.start_episode({1.0});
  m.tick({Chunk::one_hot("f0", 2, 0)});
  m.end_episode();
  EXPECT_EQ(m.visits(u.s), 2u);
  EXPECT_EQ(m.visits(u.f0), 1u);
}

// Frozen shared weights: s and b are 0 and stay 0. V(x0) = w_empty = 0.25, V(x1) = w_f0 = 0.8;
// tick delta = 0.9 * 0.8 - 0.25 = 0.47 (empty += 0.235); final delta = 1 - 0.8 (f0 += 0.1).
TEST(WmLearning, FrozenSharedWeightsLeaveATableOfContentValues) {
  Options o = two_tick_options();
  o.freeze_shared = true;
  WorkingMemory m(o);
  const TwoTick u = run_two_ticks(m);
  EXPECT_EQ(m.weight(u.s), 0.0);
  EXPECT_EQ(m.weight(u.b), 0.0);
  EXPECT_NEAR(m.weight(u.empty), 0.25 + 0.235, 1e-12);
  EXPECT_NEAR(m.weight(u.f0), 0.9, 1e-12);
}

// Signed reward: a wrong vote is -1. One chunk type, spread 0: every content ties, so the
// all-empty content is chosen (vote non-target) for a target image. Tick: delta
// 0.9 * 0.75 - 0.75 = -0.075 on s, empty, b (each 0.2125); final delta = r - 0.6375.
TEST(WmLearning, SignedRewardPunishesAWrongVote) {
  for (bool sign : {false, true}) {
    Options o = two_tick_options();
    o.signed_reward = sign;
    wm::Voter v({"A"}, o);
    const auto vote = v.vote({"A"});
    EXPECT_FALSE(vote.target);
    v.feedback(true);
    v.flush();
    const double r = sign ? -1.0 : 0.0;
    const auto& m = v.wm();
    EXPECT_NEAR(m.weight(m.conj_offset() + 2), 0.2125 + 0.5 * (r - 0.6375), 1e-12) << sign;
    EXPECT_NEAR(m.weight(m.bias_index()), 0.2125 + 0.5 * (r - 0.6375), 1e-12) << sign;
  }
}

// Decaying exploration: epsilon * h / (h + t) in episode t (0-based).
TEST(WmLearning, EpsilonDecaysWithTheEpisodes) {
  Options o;
  o.chunk_size = 3; o.epsilon = 0.4; o.epsilon_halflife = 2;
  WorkingMemory m(o);
  EXPECT_DOUBLE_EQ(m.current_epsilon(), 0.4);
  m.start_episode();
  EXPECT_DOUBLE_EQ(m.current_epsilon(), 0.4);
  m.start_episode();
  EXPECT_DOUBLE_EQ(m.current_epsilon(), 0.4 * 2 / 3);
  m.start_episode();
  EXPECT_DOUBLE_EQ(m.current_epsilon(), 0.2);
  EXPECT_EQ(m.episodes(), 3u);
  // epsilon 1, halflife 10 over 1000 episodes: about sum_t 10 / (10 + t) = 46.6 explored ticks.
  o.epsilon = 1.0; o.epsilon_halflife = 10;
  WorkingMemory e(o);
  int explored = 0;
  for (int t = 0; t < 1000; ++t) {
    e.start_episode();
    explored += e.tick({Chunk::one_hot("a", 3, 0), Chunk::one_hot("b", 3, 1)}).explored;
  }
  EXPECT_GE(explored, 25);
  EXPECT_LE(explored, 70);
}

// Optimistic initial values at most the largest reward: a content rewarded 1 every time stays
// above every untried content, so the greedy search ends once it has found one.
TEST(WmLearning, OptimisticInitKeepsAContentThatIsAlwaysRight) {
  Options o;
  o.set_mode(wm::Mode::kReliable);
  o.capacity = 2; o.chunk_size = 6; o.alpha = 0.1;
  WorkingMemory m(o);
  for (uint64_t u = 0; u < o.conj_units(); ++u) {
    const double w = m.initial_weight(m.conj_offset() + u);
    ASSERT_LE(w, 1.0);
    ASSERT_GE(w, 1.0 - 2 * o.init_spread);
  }
  std::vector<Chunk> c;
  for (int i = 0; i < 6; ++i) c.push_back(Chunk::one_hot("c" + std::to_string(i), 6, i));
  m.start_episode();
  const auto first = m.tick(c).chosen;
  m.set_reward(1.0);
  for (int t = 0; t < 20; ++t) {
    m.start_episode();
    EXPECT_EQ(m.tick(c).chosen, first) << t;
    m.set_reward(1.0);
  }
  // Wrong once: it drops below the untried contents and the search moves on.
  m.start_episode();
  m.tick(c);
  m.set_reward(-1.0);
  m.start_episode();
  EXPECT_NE(m.tick(c).chosen, first);
}

// Replay: the training trials presented train_passes times, as a Voter run over them twice.
TEST(WmLearning, ReplayPresentsTheTrainingTrialsAgain) {
  const std::vector<wm::VotingImage> im = biconditional();
  wm::VotingOptions o;
  o.set_mode(wm::Mode::kReliable);
  o.wm.capacity = 2; o.wm.alpha = 0.1; o.train_passes = 2; o.train_trials = 12; o.test_trials = 50;
  const auto r = wm::run_voting_experiment(im, o);
  ASSERT_EQ(r.train_correct.size(), 24u);
  const auto sched = wm::voting_schedule(im, o);
  wm::Voter v(wm::percept_vocabulary(im), o.wm);
  std::vector<uint8_t> got;
  for (int pass = 0; pass < 2; ++pass)
    for (size_t i : sched.train) {
      got.push_back(v.vote(im[i].percepts).target == im[i].target);
      v.feedback(im[i].target);
    }
  int test = 0;
  for (size_t i : sched.test) {
    test += v.vote(im[i].percepts).target == im[i].target;
    v.feedback(im[i].target);
  }
  EXPECT_EQ(got, r.train_correct);
  EXPECT_EQ(test, r.test_total);
}

// The pruned search stays exact on the states the reliable mode leaves (optimistic initial
// weights near the top, learned ones below and at 1), also after a test prior's rebase.
TEST(WmLearning, PrunedSearchMatchesThePlainEnumerationInTheReliableMode) {
  for (uint64_t dense_limit : {uint64_t(1) << 21, uint64_t(10)}) {
    Options o;
    o.set_mode(wm::Mode::kReliable);
    o.capacity = 3; o.chunk_size = 8; o.state_size = 1; o.alpha = 0.3; o.dense_limit = dense_limit;
    WorkingMemory m(o);
    util::Rng rng(5);
    for (int e = 0; e < 300; ++e) {
      std::vector<Chunk> c;
      const int k = 1 + int(rng.below(7));
      for (int i = 0; i < k; ++i) c.push_back(Chunk::one_hot("c", 8, int(rng.below(8))));
      m.start_episode({1.0});
      if (e == 150) m.rebase_prior(0.5);  // and after the test prior's rebase (bounds rebuilt)
      ASSERT_EQ(m.greedy_choice(c, false), m.greedy_choice(c, true)) << e;
      m.tick(c);
      m.set_reward(rng.bernoulli(0.6) ? 1.0 : -1.0);
    }
  }
}

// ---- the tasks of issue 13 with the reliable mode (bench-wm-tasks measures them in full) ----
namespace {
wm::VotingOptions reliable_task(int W, uint64_t seed, int train) {
  wm::VotingOptions o = task(W, seed, train, false, 0.0);
  o.set_mode(wm::Mode::kReliable);
  return o;
}
// Synthetic chunk sets shaped like the ground-truth classes of Experiments 3 and 4 (one chunk
// per class present): the surfaces in most frames; Exp 3: the stripe in every target only, the
// ball in 80% of the targets and 20% of the non-targets; Exp 4: target = stripe and window
// together, the non-targets in turn stripe only, window only, neither.
std::vector<wm::VotingImage> ground_truth_like(int exp, uint64_t seed) {
  util::Rng rng(seed);
  std::vector<wm::VotingImage> im;
  for (int i = 0; i < 80; ++i) {
    wm::VotingImage v;
    v.target = i % 2 == 0;
    bool stripe = v.target, window = rng.bernoulli(0.4);
    if (exp == 4) {
      const int kind = (i / 2) % 3;
      stripe = v.target || kind == 0;
      window = v.target || kind == 1;
    }
    if (stripe) v.percepts.push_back("BlackStripe");
    if (window) v.percepts.push_back("LightWindow");
    v.percepts.push_back("WoodPanel");
    if (rng.bernoulli(0.95)) v.percepts.push_back("WhiteFloor");
    if (rng.bernoulli(0.9)) v.percepts.push_back("YellowFloor");
    // Exp 3: the ceiling mostly in the targets (the camera faces a stripe); Exp 4: anywhere.
    const bool up = exp == 3 && v.target;
    if (rng.bernoulli(up ? 0.9 : 0.5)) v.percepts.push_back("Ceiling");
    if (rng.bernoulli(up ? 0.8 : 0.4)) v.percepts.push_back("CeilingLight");
    if (rng.bernoulli(0.8)) v.percepts.push_back("EndWall");
    if (exp == 3 && rng.bernoulli(v.target ? 0.8 : 0.2)) v.percepts.push_back("GreenBall");
    im.push_back(v);
  }
  return im;
}
}  // namespace

// Biconditional and conjunction within the paper's 80 training trials (replayed 5 times):
// W = 2 and 3 solve every seed; W = 1 cannot.
TEST(WmLearning, ReliableSolvesTheConfiguralTasksOnEverySeed) {
  for (uint64_t seed = 1; seed <= 10; ++seed)
    for (int W : {2, 3}) {
      EXPECT_GE(wm::run_voting_experiment(biconditional(), reliable_task(W, seed, 80)).test_total, 980)
          << "W " << W << " seed " << seed;
      EXPECT_GE(wm::run_voting_experiment(conjunction(), reliable_task(W, seed, 80)).test_total, 980)
          << "W " << W << " seed " << seed;
    }
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    EXPECT_LE(wm::run_voting_experiment(biconditional(), reliable_task(1, seed, 80)).test_total, 800);
    EXPECT_LE(wm::run_voting_experiment(conjunction(), reliable_task(1, seed, 80)).test_total, 800);
  }
}

// The paper's protocol (80 training trials, 5000 test trials with learning on) on
// ground-truth-like chunk sets: W = 2 and 3 reach the goal (>= 4950 of 5000 on
// average, >= 4850 on every seed); W = 1 fails the Exp 4 conjunction.
TEST(WmLearning, ReliableReachesTheGoalOnGroundTruthLikeSets) {
  for (int exp : {3, 4})
    for (int W : {2, 3}) {
      int sum = 0;
      for (uint64_t seed = 1; seed <= 3; ++seed) {
        wm::VotingOptions o;
        o.set_mode(wm::Mode::kReliable);
        o.wm.capacity = W; o.wm.alpha = 0.1; o.wm.seed = seed; o.seed = seed;
        const int t = wm::run_voting_experiment(ground_truth_like(exp, seed), o).test_total;
        EXPECT_GE(t, 4850) << "exp " << exp << " W " << W << " seed " << seed;
        sum += t;
      }
      EXPECT_GE(sum, 3 * 4950) << "exp " << exp << " W " << W;
    }
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    wm::VotingOptions o;
    o.set_mode(wm::Mode::kReliable);
    o.wm.capacity = 1; o.wm.alpha = 0.1; o.wm.seed = seed; o.seed = seed;
    EXPECT_LE(wm::run_voting_experiment(ground_truth_like(4, seed), o).test_total, 4200) << seed;
  }
}

// Area levels: the cuts are the lower quantiles of each percept's chunk areas (hand-computed),
// a chunk's type is its percept and level, and a task that only the areas tell apart (both
// images hold A and B; the target's A is large) is learnt with levels and not without them.
TEST(WmAreaLevels, CutsAreTheQuantilesOfEachPerceptsAreas) {
  const std::vector<wm::VotingImage> im = {{{"A", "B"}, true, {0.1, 0.9}}, {{"A"}, false, {0.2}},
                                           {{"A", "A"}, true, {0.3, 0.4}}, {{"A", "B"}, false, {0.5, 0.8}},
                                           {{"A"}, true, {0.6}}};
  const auto a = wm::area_levels(im, {"A", "B", "C"}, 3);
  ASSERT_EQ(a.cuts.size(), 3u);
  // A: 0.1 0.2 0.3 0.4 0.5 0.6, cuts at ranks 6/3 = 2 and 12/3 = 4; B: 0.8 0.9, ranks 0 and 1.
  EXPECT_EQ(a.cuts[0], (std::vector<double>{0.3, 0.5}));
  EXPECT_EQ(a.cuts[1], (std::vector<double>{0.8, 0.9}));
  EXPECT_EQ(a.cuts[2], (std::vector<double>{0.0, 0.0}));  // no chunk: every cut 0
  EXPECT_EQ(a.level(0, 0.25), 0);
  EXPECT_EQ(a.level(0, 0.3), 1);  // a cut belongs to the level above it
  EXPECT_EQ(a.level(0, 0.49), 1);
  EXPECT_EQ(a.level(0, 0.55), 2);
  EXPECT_EQ(a.level(2, 0.01), 2);
  EXPECT_EQ(wm::area_levels(im, {"A", "B"}, 1).cuts.size(), 0u);
  EXPECT_THROW(wm::area_levels({{{"A"}, true, {}}}, {"A"}, 2), util::InputError);  // no areas
  EXPECT_THROW(wm::area_levels(im, {"A"}, 0), util::InputError);
  wm::AreaLevels bad{2, {{0.5}, {0.2, 0.3}}};
  EXPECT_THROW(bad.Check(2, "x"), util::InputError);  // a row of the wrong length
  bad.cuts = {{0.5}};
  EXPECT_THROW(bad.Check(2, "x"), util::InputError);  // a row missing
}

TEST(WmAreaLevels, OnlyLevelsTellALargeLandmarkFromASmallOne) {
  // Target images hold a large A, non-target images a small A; both hold B.
  std::vector<wm::VotingImage> im;
  util::Rng rng(3);
  for (int i = 0; i < 20; ++i) {
    const bool t = i % 2 == 0;
    im.push_back({{"A", "B"}, t, {t ? 0.3 + 0.1 * rng.uniform() : 0.05 + 0.1 * rng.uniform(), 0.5}});
  }
  for (int levels : {1, 2}) {
    int worst = 5000, best = 0;
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      wm::VotingOptions o;
      o.set_mode(wm::Mode::kReliable);
      o.wm.capacity = 2; o.wm.alpha = 0.1; o.wm.seed = seed; o.seed = seed;
      o.area_levels = levels; o.test_trials = 500;
      const int got = wm::run_voting_experiment(im, o).test_total;
      worst = std::min(worst, got);
      best = std::max(best, got);
    }
    if (levels == 1) {
      EXPECT_LE(best, 300) << "without levels the two classes look the same";
    }
    else EXPECT_EQ(worst, 500) << "with two levels the large A tells the target";
  }
  // The voter names the level in the chunk type and needs the areas.
  Options o;
  o.capacity = 1; o.alpha = 0.1;
  wm::Voter v({"A", "B"}, o, 1.0, wm::area_levels(im, {"A", "B"}, 2));
  EXPECT_EQ(v.wm().options().chunk_size, 8);
  EXPECT_EQ(v.wm().feature_names(),
            (std::vector<std::string>{"A@0_L", "A@0_NL", "A@1_L", "A@1_NL", "B@0_L", "B@0_NL", "B@1_L", "B@1_NL"}));
  EXPECT_THROW(v.vote({"A", "B"}), util::InputError);
  // With the content {A@1_L} valued above every other, it is the one chosen.
  for (uint64_t g = 0; g < v.wm().num_weights(); ++g) v.wm().set_weight(g, -1.0);
  v.wm().set_weight(v.wm().conj_offset() + v.wm().conj_unit({2}), 5.0);
  const auto vote = v.vote({"A"}, {0.9});
  ASSERT_EQ(vote.selected.size(), 1u);
  EXPECT_EQ(vote.selected[0].substr(0, 3), "A@1");
}

// The test prior: a content chosen twice with rewards 1, 1 from w0 = 1 (reliable, spread 0:
// ties go to the empty content) holds a running mean with k = 1/alpha - 1 = 9 pseudo-visits
// at w0; re-expressed with the prior 0.5 it is (9 * 0.5 + 2) / 11; a content never chosen
// becomes 0.5. Dense and sparse stores agree, and the rebased memory keeps learning as one
// that started at 0.5.
TEST(WmLearning, TestPriorReexpressesTheRunningMeans) {
  for (uint64_t dense_limit : {uint64_t(1) << 21, uint64_t(1)}) {
    Options o;
    o.set_mode(wm::Mode::kReliable);
    o.capacity = 1; o.chunk_size = 2; o.state_size = 1; o.alpha = 0.1; o.init_spread = 0.0;
    o.init_mean = 1.0; o.dense_limit = dense_limit;
    WorkingMemory m(o);
    const std::vector<Chunk> c = {Chunk::one_hot("a", 2, 0)};
    const uint64_t empty = m.conj_offset() + m.conj_unit({2}), a = m.conj_offset() + m.conj_unit({0});
    for (int e = 0; e < 2; ++e) {
      m.start_episode({1.0});
      ASSERT_TRUE(m.tick(c).chosen.empty()) << "ties go to the empty content";
      m.set_reward(1.0);
    }
    m.end_episode();
    ASSERT_EQ(m.visits(empty), 2u);
    EXPECT_NEAR(m.weight(empty), 1.0, 1e-12);
    m.rebase_prior(0.5);
    EXPECT_NEAR(m.weight(empty), 6.5 / 11.0, 1e-12) << dense_limit;
    EXPECT_NEAR(m.weight(a), 0.5, 1e-12);
    EXPECT_EQ(m.options().init_mean, 0.5);
    // The next choice: the empty content (0.59) over the untried one (0.5); a reward 0 then
    // gives (4.5 + 2) / 12.
    m.start_episode({1.0});
    EXPECT_TRUE(m.tick(c).chosen.empty());
    m.set_reward(0.0);
    m.end_episode();
    EXPECT_NEAR(m.weight(empty), 6.5 / 12.0, 1e-12);
  }
  Options f;  // faithful: no visit counts, refused by name
  f.capacity = 1; f.chunk_size = 2; f.state_size = 1;
  WorkingMemory m(f);
  EXPECT_THROW(m.rebase_prior(0.5), util::InputError);
}

// ---- the voter's rules (wm::VoterRules) ----
namespace {
// Reliable, W = 1, one state, alpha 0.5, spread 0: every weight starts at init_mean.
Options rules_options(double init_mean) {
  Options o;
  o.set_mode(wm::Mode::kReliable);
  o.capacity = 1; o.alpha = 0.5; o.init_spread = 0.0;
  o.init_mean = init_mean;
  return o;
}
}  // namespace

// learn_content: delta = target - V on the content's own input, the visit-decayed step
// (alpha, then alpha / (1 + alpha)), visits counted; the held content, the pending input and
// the episode's traces are untouched (the held content's final update is as without it).
TEST(WmLearning, LearnContentIsAOneStepUpdateOfItsOwnInput) {
  Options o = rules_options(0.9);
  o.chunk_size = 4; o.state_size = 1;
  WorkingMemory m(o);
  const uint64_t a = m.conj_offset() + m.conj_unit({0}), b = m.conj_offset() + m.conj_unit({1});
  m.set_weight(a, 1.0);
  m.start_episode({1.0});
  const std::vector<Chunk> cands = {Chunk::one_hot("a", 4, 0), Chunk::one_hot("b", 4, 1)};
  ASSERT_EQ(m.tick(cands).chosen, std::vector<int>{0});
  EXPECT_NEAR(m.learn_content({cands[1]}, 0.0), -0.9, 1e-12);
  EXPECT_NEAR(m.weight(b), 0.45, 1e-12);
  EXPECT_EQ(m.visits(b), 1u);
  EXPECT_NEAR(m.learn_content({cands[1]}, 0.0), -0.45, 1e-12);
  EXPECT_NEAR(m.weight(b), 0.45 - 0.45 / 3, 1e-12);  // (0.9 + 0 + 0) / 3: one pseudo-visit
  EXPECT_NEAR(m.content_value({cands[1]}), m.weight(b), 1e-15);
  EXPECT_NEAR(m.content_value({cands[1]}), m.value_of_input(m.input_vector({cands[1]}, {1.0})), 1e-15);
  ASSERT_EQ(m.contents().size(), 1u);
  EXPECT_EQ(m.contents()[0].type, "a");
  m.set_reward(0.0);
  m.end_episode();
  EXPECT_NEAR(m.weight(a), 0.5, 1e-12);        // 1 + 0.5 (0 - 1)
  EXPECT_NEAR(m.weight(b), 0.3, 1e-12);        // not part of the episode's update
  // Frozen: no change, no visit.
  m.set_alpha(0.0);
  EXPECT_NEAR(m.learn_content({cands[1]}, 1.0), 0.7, 1e-12);
  EXPECT_NEAR(m.weight(b), 0.3, 1e-12);
  EXPECT_EQ(m.visits(b), 2u);
  EXPECT_THROW(m.learn_content({cands[0], cands[1]}, 1.0), util::InputError);  // W = 1
  EXPECT_THROW(m.learn_content({cands[1]}, NAN), util::InputError);
}

// The one-hot path (no chunk built) against the chunk path on two copies of one memory: the
// same values and, after the same updates, the same weights and visits, bit for bit.
TEST(WmLearning, OneHotContentsAreTheChunkContents) {
  Options o = rules_options(0.3);
  o.chunk_size = 6; o.state_size = 1;
  WorkingMemory by_chunk(o), by_code(o);
  for (WorkingMemory* m : {&by_chunk, &by_code}) {
    m->set_weight(m->conj_offset() + m->conj_unit({2}), 0.75);
    m->start_episode({1.0});
  }
  for (int step = 0; step < 12; ++step) {
    const int code = (step * 5) % 6;
    const double target = step % 3 == 0 ? 1.0 : 0.0;
    const Chunk c = Chunk::one_hot("c", 6, code);
    ASSERT_EQ(by_chunk.content_value({c}), by_code.one_hot_value(code)) << "step " << step;
    ASSERT_EQ(by_chunk.learn_content({c}, target), by_code.learn_one_hot(code, target)) << "step " << step;
  }
  for (int code = 0; code < 6; ++code) {
    const uint64_t u = by_chunk.conj_offset() + by_chunk.conj_unit({code});
    EXPECT_EQ(by_chunk.weight(u), by_code.weight(u)) << "code " << code;
    EXPECT_EQ(by_chunk.visits(u), by_code.visits(u)) << "code " << code;
  }
  EXPECT_THROW(by_code.one_hot_value(6), util::InputError);
  EXPECT_THROW(by_code.learn_one_hot(-1, 1.0), util::InputError);
  EXPECT_THROW(by_code.learn_one_hot(0, NAN), util::InputError);
}

// Chunk::one_hot stores its hot index only (no dense features), and the memory reads that one
// feature: the same ticks as the same chunks given densely by hand (hot -1, every feature read).
// A dense chunk whose hint is wrong (its features changed, the hint left) is read in full, as
// its features say; a one-hot chunk whose index is outside the chunk size is refused.
TEST(WmLearning, OneHotChunksGiveTheDenseResult) {
  Options o = rules_options(0.3);
  o.chunk_size = 8; o.state_size = 1; o.capacity = 2;
  WorkingMemory marked(o), plain(o);
  for (WorkingMemory* m : {&marked, &plain}) m->set_weight(m->conj_offset() + m->conj_unit({3, 5}), 0.9);
  for (int episode = 0; episode < 6; ++episode) {
    std::vector<Chunk> a, b;
    for (int k = 0; k < 4; ++k) {
      const int code = (episode + 3 * k) % 8;
      a.push_back(Chunk::one_hot("c" + std::to_string(code), 8, code, k));
      EXPECT_EQ(a.back().hot, code);
      EXPECT_TRUE(a.back().features.empty());
      Chunk by_hand{a.back().type, std::vector<double>(8, 0.0), k};
      by_hand.features[size_t(code)] = 1.0;
      EXPECT_EQ(by_hand.hot, -1);
      for (size_t i = 0; i < 8; ++i) EXPECT_EQ(a.back().feature(i), by_hand.feature(i)) << i;
      EXPECT_EQ(a.back().first_one(), code);
      EXPECT_EQ(by_hand.first_one(), code);
      b.push_back(by_hand);
    }
    marked.start_episode({1.0}, episode % 2 ? 1.0 : 0.0, true);
    plain.start_episode({1.0}, episode % 2 ? 1.0 : 0.0, true);
    const wm::TickResult ta = marked.tick(a, {}, true), tb = plain.tick(b, {}, true);
    ASSERT_EQ(ta.chosen, tb.chosen) << "episode " << episode;
    ASSERT_EQ(ta.value, tb.value) << "episode " << episode;
    // The dense reference input of the held contents is the same either way.
    ASSERT_EQ(marked.input_vector(marked.contents(), {1.0}), plain.input_vector(plain.contents(), {1.0}));
  }
  for (uint64_t u = 0; u < marked.num_weights(); ++u) ASSERT_EQ(marked.weight(u), plain.weight(u)) << "weight " << u;
  // A wrong hint: the features say code 6, the hint says 2; the memory goes by the features.
  Chunk stale{"s", std::vector<double>(8, 0.0)};
  stale.features[6] = 1.0;
  stale.hot = 2;
  EXPECT_EQ(marked.content_value({stale}), marked.content_value({Chunk::one_hot("s", 8, 6)}));
  stale.features[6] = 2.0;  // and a bad feature is still refused
  EXPECT_THROW(marked.content_value({stale}), util::InputError);
  Chunk outside = Chunk::one_hot("o", 9, 8);  // made for a larger chunk size
  EXPECT_THROW(marked.content_value({outside}), util::InputError);
  outside.hot = -1;  // neither features nor an index
  EXPECT_THROW(marked.content_value({outside}), util::InputError);
  EXPECT_EQ(Chunk{}.first_one(), -1);
}

// Full information, hand-computed (codes A_L 0, A_NL 1, B_L 2, B_NL 3, C_L 4, C_NL 5; all
// weights 1): image {A, B}, every content ties, the empty one is held (votes non-target),
// label target. A_L, B_L learn 1 (stay 1), A_NL, B_NL learn 0 (0.5); C is not in the image.
// Then image {A}: A_L (1) is held (target), label non-target: A_NL learns 1 with step 1/3
// (2/3); A_L is left to the memory's own update, 1 + (1/3)(0 - 1).
TEST(WmLearning, FullInformationTeachesEveryOneChunkContentOfTheImage) {
  wm::VoterRules rules;
  rules.full_information = true;
  wm::Voter v({"A", "B", "C"}, rules_options(1.0), 1.0, {}, rules);
  const auto& m = v.wm();
  auto w = [&](int code) { return m.weight(m.conj_offset() + m.conj_unit({code})); };
  EXPECT_FALSE(v.vote({"A", "B", "B"}).target);
  v.feedback(true);
  EXPECT_NEAR(w(0), 1.0, 1e-12);
  EXPECT_NEAR(w(1), 0.5, 1e-12);
  EXPECT_NEAR(w(2), 1.0, 1e-12);
  EXPECT_NEAR(w(3), 0.5, 1e-12);  // B twice in the image: one update
  EXPECT_EQ(m.visits(m.conj_offset() + m.conj_unit({0})), 1u);
  EXPECT_EQ(m.visits(m.conj_offset() + m.conj_unit({4})), 0u);
  EXPECT_NEAR(w(4), 1.0, 1e-12);
  const wm::Vote second = v.vote({"A"});
  ASSERT_EQ(second.selected, std::vector<std::string>{"A_L"});
  v.feedback(false);
  v.feedback(false);  // a second feedback on one vote teaches nothing more
  EXPECT_NEAR(w(1), 0.5 + (1.0 - 0.5) / 3, 1e-12);
  EXPECT_NEAR(w(0), 1.0, 1e-12);
  v.flush();
  EXPECT_NEAR(w(0), 1.0 - 1.0 / 3, 1e-12);
  // Off (the paper): only the held content learns.
  wm::Voter p({"A", "B", "C"}, rules_options(1.0));
  p.vote({"A", "B"});
  p.feedback(true);
  p.flush();
  const auto& pm = p.wm();
  for (int code = 0; code < 6; ++code)
    EXPECT_EQ(pm.weight(pm.conj_offset() + pm.conj_unit({code})), 1.0) << code;
}

// learn_one_hot_mean: Q = sum_i p_i V({c_i}) with p the weights normalised to sum 1,
// delta = target - Q, and each content's conjunctive weight moves by its visit-decayed step
// times delta p_i / |p|^2, so Q moves by alpha delta; the state and bias weights stay. By hand:
// codes {0, 2}, weights {1, 3}: p = (0.25, 0.75), |p|^2 = 0.625; from 0 with target 1, delta 1,
// w0 += 0.5 * 0.25 / 0.625 = 0.2, w2 += 0.5 * 0.75 / 0.625 = 0.6 (Q = 0.5); again, delta 0.5 at
// the second visit's step 0.5 / 1.5: w0 += 0.5 / 1.5 * 0.5 * 0.4, w2 += 0.5 / 1.5 * 0.5 * 1.2.
TEST(WmLearning, LearnOneHotMeanIsANormalisedStepOnTheWeightedMean) {
  Options o = rules_options(0.0);
  o.chunk_size = 4; o.state_size = 1;
  WorkingMemory m(o);
  m.start_episode({1.0});
  auto unit = [&](int code) { return m.conj_offset() + m.conj_unit({code}); };
  EXPECT_NEAR(m.learn_one_hot_mean({0, 2}, 1.0, {1.0, 3.0}), 1.0, 1e-15);
  EXPECT_NEAR(m.weight(unit(0)), 0.2, 1e-12);
  EXPECT_NEAR(m.weight(unit(2)), 0.6, 1e-12);
  EXPECT_NEAR(0.25 * m.one_hot_value(0) + 0.75 * m.one_hot_value(2), 0.5, 1e-12);
  EXPECT_EQ(m.weight(unit(1)), 0.0);
  EXPECT_EQ(m.weight(0), 0.0) << "the state weight stays";
  EXPECT_EQ(m.visits(unit(0)), 1u);
  EXPECT_NEAR(m.learn_one_hot_mean({0, 2}, 1.0, {1.0, 3.0}), 0.5, 1e-12);
  EXPECT_NEAR(m.weight(unit(0)), 0.2 + 0.5 / 1.5 * 0.5 * 0.4, 1e-12);
  EXPECT_NEAR(m.weight(unit(2)), 0.6 + 0.5 / 1.5 * 0.5 * 1.2, 1e-12);
  // No weights: the plain mean. One code: that content's weight moves as learn_one_hot moves it
  // (the reliable mode freezes the shared weights).
  WorkingMemory a(o), b(o);
  a.learn_one_hot_mean({3}, 1.0);
  b.learn_one_hot(3, 1.0);
  EXPECT_EQ(a.weight(unit(3)), b.weight(unit(3)));
  EXPECT_NEAR(a.weight(unit(3)), 0.5, 1e-15);
  a.learn_one_hot_mean({1, 3}, 0.0);  // Q = 0.25, delta -0.25, p = 0.5 each, |p|^2 = 0.5
  EXPECT_NEAR(a.weight(unit(1)), -0.125, 1e-12);
  EXPECT_NEAR(a.weight(unit(3)), 0.5 - 0.5 / 1.5 * 0.25, 1e-12);
  // Refused by name, the memory unchanged.
  const double before = a.weight(unit(1));
  EXPECT_THROW(a.learn_one_hot_mean({}, 1.0), util::InputError);
  EXPECT_THROW(a.learn_one_hot_mean({1, 1}, 1.0), util::InputError);
  EXPECT_THROW(a.learn_one_hot_mean({1, 2}, 1.0, {1.0}), util::InputError);
  EXPECT_THROW(a.learn_one_hot_mean({1, 2}, 1.0, {-1.0, 2.0}), util::InputError);
  EXPECT_THROW(a.learn_one_hot_mean({1, 2}, 1.0, {0.0, 0.0}), util::InputError);
  EXPECT_THROW(a.learn_one_hot_mean({1, 9}, 1.0), util::InputError);
  EXPECT_THROW(a.learn_one_hot_mean({1}, std::nan("")), util::InputError);
  EXPECT_EQ(a.weight(unit(1)), before);
  EXPECT_NEAR(a.learn_one_hot_mean({1}, before), 0.0, 1e-15) << "the traces were put back";
}

// The joint rule: the decision is the sign of the weighted mean of V({t_L}) - V({t_NL}), a
// type's weight its percept's idf times its chunks' summed area, and after each reward the
// terms of each vote learn together the error of their weighted mean. By hand: idf A 2, B 1;
// {A 0.1, B 0.2, B 0.1}: weights 0.2, 0.3, p = (0.4, 0.6), |p|^2 = 0.52; A_L 0.9, A_NL 0.2,
// B_L 0.3, B_NL 0.6: margin 0.4 * 0.7 - 0.6 * 0.3 = 0.10 (target; unweighted 0.4). Label
// non-target (reward 0 for _L, 1 for _NL): Q_L = 0.54, Q_NL = 0.44; A_L -= 0.5 * 0.54 * 0.4 /
// 0.52, B_L -= 0.5 * 0.54 * 0.6 / 0.52, A_NL += 0.5 * 0.56 * 0.4 / 0.52, B_NL += 0.5 * 0.56 * 0.6
// / 0.52. A replayed trial teaches the terms nothing.
TEST(WmLearning, JointVoteWeighsItsTermsAndTheyLearnTogether) {
  wm::VoterRules rules;
  rules.rule = wm::VoteRule::kJoint;
  wm::Voter v({"A", "B"}, rules_options(0.0), 1.0, {}, rules);
  v.set_term_idf({2.0, 1.0});
  auto& m = v.wm();
  auto unit = [&](int code) { return m.conj_offset() + m.conj_unit({code}); };
  const double values[] = {0.9, 0.2, 0.3, 0.6};
  for (int code = 0; code < 4; ++code) m.set_weight(unit(code), values[code]);
  const wm::Vote vote = v.vote({"A", "B", "B"}, {0.1, 0.2, 0.1});
  EXPECT_TRUE(vote.summed);
  EXPECT_NEAR(vote.margin, 0.10, 1e-12);
  EXPECT_TRUE(vote.target);
  EXPECT_EQ(vote.lead_blob, 0) << "A's term 0.28 pushed hardest toward target (B's -0.18 against)";
  EXPECT_NEAR(vote.lead_term, 0.28, 1e-12);
  // A margin threshold (--wm-threshold cv) above the margin turns the vote non-target; its
  // score is the margin less the threshold. The learning below is that of the vote at 0.
  {
    wm::Voter shifted = v;
    shifted.set_learning(false);  // its votes leave the values as they are
    shifted.set_margin_threshold(0.15);
    const wm::Vote high = shifted.vote({"A", "B", "B"}, {0.1, 0.2, 0.1});
    EXPECT_NEAR(high.margin, 0.10, 1e-12);
    EXPECT_FALSE(high.target);
    EXPECT_NEAR(high.score(), -0.05, 1e-12);
    shifted.set_margin_threshold(0.05);
    EXPECT_TRUE(shifted.vote({"A", "B", "B"}, {0.1, 0.2, 0.1}).target);
    EXPECT_THROW(shifted.set_margin_threshold(std::nan("")), util::InputError);
  }
  v.feedback(false);
  EXPECT_NEAR(m.weight(unit(0)), 0.9 - 0.5 * 0.54 * 0.4 / 0.52, 1e-12);
  EXPECT_NEAR(m.weight(unit(2)), 0.3 - 0.5 * 0.54 * 0.6 / 0.52, 1e-12);
  EXPECT_NEAR(m.weight(unit(1)), 0.2 + 0.5 * 0.56 * 0.4 / 0.52, 1e-12);
  EXPECT_NEAR(m.weight(unit(3)), 0.6 + 0.5 * 0.56 * 0.6 / 0.52, 1e-12);
  // Without areas every chunk weighs 1 (times its idf): {A, B} at p = (2/3, 1/3).
  const wm::Vote plain = v.vote({"A", "B"});  // after the held content's own final update
  const double a_l = v.single_value(0), a_nl = v.single_value(1), b_l = v.single_value(2), b_nl = v.single_value(3);
  EXPECT_NEAR(plain.margin, (2.0 * (a_l - a_nl) + (b_l - b_nl)) / 3.0, 1e-12);
  std::vector<double> w;
  for (int code = 0; code < 4; ++code) w.push_back(m.weight(unit(code)));
  v.feedback(true, /*replayed=*/true);
  for (int code = 0; code < 4; ++code) EXPECT_EQ(m.weight(unit(code)), w[size_t(code)]) << code;
  // idf 0 everywhere (every percept in every frame): margin 0, non-target, nothing to learn.
  v.set_term_idf({0.0, 0.0});
  const wm::Vote none = v.vote({"A"});
  EXPECT_EQ(none.margin, 0.0);
  EXPECT_FALSE(none.target);
  EXPECT_NO_THROW(v.feedback(true));
  EXPECT_THROW(v.set_term_idf({1.0}), util::InputError);
  EXPECT_THROW(v.set_term_idf({1.0, -1.0}), util::InputError);
  EXPECT_THROW(v.set_term_idf({1.0, std::nan("")}), util::InputError);
  EXPECT_EQ(wm::vote_rule_from_string("joint", "x"), wm::VoteRule::kJoint);
  EXPECT_EQ(wm::to_string(wm::VoteRule::kJoint), "joint");
}

// Least-squares TD for the joint rule (Voter::fit_joint_lstd) against a brute force: random
// trials over six percepts (random subsets, areas, idf and labels), the normal equations
// (P^T P + lambda I) d = P^T h solved by Gaussian elimination here, lambda = ridge x mean |p|^2,
// h = +-1/2 (rewards 1 / 0). Every type's V({t_L}) - V({t_NL}) must be 2 d_t within 1e-9 and
// the two values must sum to 1 (c = 1/2 each); a type no trial holds keeps its values.
TEST(WmLearning, LeastSquaresTdIsTheRidgeSolutionOfTheTrials) {
  const std::vector<std::string> vocab = {"A", "B", "C", "D", "E", "F", "G"};  // G: in no trial
  wm::VoterRules rules;
  rules.rule = wm::VoteRule::kJoint;
  wm::Voter v(vocab, rules_options(0.7), 1.0, {}, rules);
  v.set_term_idf({1.0, 2.0, 0.5, 1.5, 0.0, 3.0, 1.0});  // E weighs 0: its terms carry nothing
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.05, 1.0);
  std::vector<wm::VotingImage> images(40);
  for (auto& img : images) {
    for (int k = 0; k < 6; ++k)
      if (rng() % 2) {
        img.percepts.push_back(vocab[size_t(k)]);
        img.areas.push_back(u(rng));
      }
    if (img.percepts.empty()) img.percepts = {"E"}, img.areas = {0.5};  // a frame of weight 0 only
    img.target = rng() % 3 == 0;
  }
  std::vector<const wm::VotingImage*> trials;
  for (const auto& img : images) trials.push_back(&img);
  const double ridge = 0.5;
  const double g_before = v.single_value(12);
  const wm::Voter::LstdFit fit = v.fit_joint_lstd(trials, ridge);
  // The brute force over the columns A..F (E's column stays 0: weight 0).
  const int m = 6;
  std::vector<std::vector<double>> a(m, std::vector<double>(m + 1, 0.0));
  double norm2 = 0.0;
  int rows = 0;
  for (const auto& img : images) {
    const wm::Voter::Terms t = v.joint_terms(img.percepts, img.areas);
    if (t.types.empty()) continue;
    ++rows;
    std::vector<double> p(m, 0.0);
    for (size_t k = 0; k < t.types.size(); ++k) p[size_t(t.types[k])] = t.weights[k], norm2 += t.weights[k] * t.weights[k];
    const double h = img.target ? 0.5 : -0.5;
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < m; ++j) a[size_t(i)][size_t(j)] += p[size_t(i)] * p[size_t(j)];
      a[size_t(i)][size_t(m)] += p[size_t(i)] * h;
    }
  }
  ASSERT_GT(rows, 30);
  const double lambda = ridge * norm2 / rows;
  for (int i = 0; i < m; ++i) a[size_t(i)][size_t(i)] += lambda;
  for (int c = 0; c < m; ++c)  // elimination; the matrix is positive definite
    for (int r = 0; r < m; ++r)
      if (r != c) {
        const double f = a[size_t(r)][size_t(c)] / a[size_t(c)][size_t(c)];
        for (int k = 0; k <= m; ++k) a[size_t(r)][size_t(k)] -= f * a[size_t(c)][size_t(k)];
      }
  EXPECT_LT(fit.residual, 1e-10);
  EXPECT_GT(fit.iterations, 0);
  for (int t = 0; t < m; ++t) {
    const double d = a[size_t(t)][size_t(m)] / a[size_t(t)][size_t(t)];
    EXPECT_NEAR(v.single_value(2 * t) - v.single_value(2 * t + 1), 2.0 * d, 1e-9) << vocab[size_t(t)];
    EXPECT_NEAR(v.single_value(2 * t) + v.single_value(2 * t + 1), 1.0, 1e-12) << vocab[size_t(t)];
  }
  EXPECT_EQ(v.single_value(12), g_before) << "G is in no trial";
  // A vote's margin is then 2 p . d: the weighted mean of its terms.
  const wm::Voter::Terms t0 = v.joint_terms(images[0].percepts, images[0].areas);
  double expect = 0.0;
  for (size_t k = 0; k < t0.types.size(); ++k)
    expect += t0.weights[k] * (v.single_value(2 * t0.types[k]) - v.single_value(2 * t0.types[k] + 1));
  v.set_learning(false);
  EXPECT_NEAR(v.vote(images[0].percepts, images[0].areas).margin, expect, 1e-12);
  for (double bad : {0.0, -1.0, std::nan("")})
    test_support::expect_input_error([&] { v.fit_joint_lstd(trials, bad); }, "ridge", "bad ridge");
  const wm::VotingImage empty{{"E"}, true, {1.0}};
  test_support::expect_input_error([&] { v.fit_joint_lstd({&empty}, 1.0); }, "no training trial", "no terms");
}

// The joint rule's mean over the frame (VoterRules::frame_mean): the term weights of the mean
// over the chunks times the share of the frame the chunks cover (their summed areas, at most
// 1; 1 without areas), so the windows no chunk holds are terms of value 0. Hand-computed:
// {A 0.3, B 0.1, A 0.2} with idf (1, 2): weights (0.5, 0.2) / 0.7 over the chunks, times 0.6.
TEST(WmVoting, FrameMeanCountsTheUnassignedWindowsAsTermsOfValueZero) {
  wm::VoterRules rules;
  rules.rule = wm::VoteRule::kJoint;
  wm::Voter chunks({"A", "B"}, rules_options(0.7), 1.0, {}, rules);
  rules.frame_mean = true;
  wm::Voter frame({"A", "B"}, rules_options(0.7), 1.0, {}, rules);
  for (wm::Voter* v : {&chunks, &frame}) v->set_term_idf({1.0, 2.0});
  const std::vector<std::string> img = {"A", "B", "A"};
  const std::vector<double> areas = {0.3, 0.1, 0.2};
  const wm::Voter::Terms c = chunks.joint_terms(img, areas), f = frame.joint_terms(img, areas);
  ASSERT_EQ(c.types, (std::vector<int>{0, 1}));
  ASSERT_EQ(f.types, c.types);
  EXPECT_NEAR(c.weights[0], 0.5 / 0.7, 1e-12);
  EXPECT_NEAR(c.weights[1], 0.2 / 0.7, 1e-12);
  EXPECT_NEAR(f.weights[0], 0.6 * 0.5 / 0.7, 1e-12);
  EXPECT_NEAR(f.weights[1], 0.6 * 0.2 / 0.7, 1e-12);
  EXPECT_NEAR(frame.covered_share(areas), 0.6, 1e-12);
  EXPECT_EQ(chunks.covered_share(areas), 1.0);
  EXPECT_EQ(frame.covered_share({0.7, 0.6}), 1.0) << "at most the whole frame";
  EXPECT_EQ(frame.covered_share({}), 1.0) << "no areas: every chunk weighs 1, as over the chunks";
  EXPECT_EQ(frame.joint_terms(img).weights, chunks.joint_terms(img).weights);
  // The vote's margin is the same weighted sum of the terms: the chunks' margin times 0.6.
  const double values[4] = {0.9, 0.2, 0.1, 0.6};  // A_L, A_NL, B_L, B_NL
  for (int code = 0; code < 4; ++code)
    for (wm::Voter* v : {&chunks, &frame}) v->wm().set_one_hot_value(code, values[code]);
  frame.set_learning(false);
  chunks.set_learning(false);
  const double vf = frame.vote(img, areas).margin, vc = chunks.vote(img, areas).margin;
  double expect = 0.0;
  for (size_t k = 0; k < f.types.size(); ++k)
    expect += f.weights[k] * (frame.single_value(2 * f.types[k]) - frame.single_value(2 * f.types[k] + 1));
  EXPECT_NEAR(vf, expect, 1e-12);
  EXPECT_NEAR(vc, (0.5 * 0.7 - 0.2 * 0.5) / 0.7, 1e-12);
  EXPECT_NEAR(vf, 0.6 * vc, 1e-12);
}

// What the fit is for: a place told by a small object (B) in a stretch (A) that is also seen
// without it. One online pass of the joint rule credits A with what the frames holding it
// earned, and calls {A} alone target; the least-squares solution explains the A-only frames
// away and calls {A} non-target, {A, B} target. A larger ridge shrinks every margin.
TEST(WmLearning, LeastSquaresTdExplainsAwayAPerceptSeenWithAndWithoutThePlace) {
  wm::VoterRules rules;
  rules.rule = wm::VoteRule::kJoint;
  wm::Options o = rules_options(0.5);
  o.alpha = 0.1;
  std::vector<wm::VotingImage> images;
  for (int i = 0; i < 12; ++i) {
    images.push_back({{"A", "B"}, true, {0.9, 0.1}});    // the stretch with the small object
    images.push_back({{"A"}, false, {1.0}});             // the stretch without it
    images.push_back({{"A", "B"}, true, {0.9, 0.1}});
    images.push_back({{"C"}, false, {1.0}});             // elsewhere
  }
  std::vector<const wm::VotingImage*> trials;
  for (const auto& img : images) trials.push_back(&img);
  auto margin = [](wm::Voter& v, const wm::VotingImage& img) {
    v.set_learning(false);
    const double m = v.vote(img.percepts, img.areas).margin;
    v.set_learning(true);
    return m;
  };
  wm::Voter online({"A", "B", "C"}, o, 1.0, {}, rules);
  for (const auto& img : images) {
    online.vote(img.percepts, img.areas);
    online.feedback(img.target);
  }
  online.flush();
  EXPECT_GT(margin(online, images[1]), 0.0) << "one online pass: A alone looks like the place";
  wm::Voter fitted = online;
  fitted.fit_joint_lstd(trials, 0.1);
  EXPECT_GT(margin(fitted, images[0]), 0.0);
  EXPECT_LT(margin(fitted, images[1]), 0.0);
  EXPECT_LT(margin(fitted, images[3]), 0.0);
  wm::Voter shrunk = online;
  shrunk.fit_joint_lstd(trials, 10.0);
  EXPECT_LT(std::abs(margin(shrunk, images[0])), std::abs(margin(fitted, images[0])));
  EXPECT_LT(std::abs(margin(shrunk, images[1])), std::abs(margin(fitted, images[1])));
}

// The summed vote: the sign of sum_t V({t_L}) - V({t_NL}) over the image's distinct types,
// while the memory is rewarded for what its contents vote. Weights set by hand: the empty
// content 1 (held: its contents vote non-target), A_L 0.9, A_NL 0.2, B_L 0.3, B_NL 0.6; the
// margin of {A, B, B} is 0.7 - 0.3 = 0.4 (target). Label target: the contents voted wrong, so
// the empty content learns reward 0 (1 -> 0.5), not the summed vote's 1.
TEST(WmLearning, SummedVoteDecidesByTheOneChunkValues) {
  wm::VoterRules rules;
  rules.rule = wm::VoteRule::kSum;
  wm::Voter v({"A", "B"}, rules_options(0.0), 1.0, {}, rules);
  auto& m = v.wm();
  auto unit = [&](int code) { return m.conj_offset() + m.conj_unit({code}); };
  const double values[] = {0.9, 0.2, 0.3, 0.6};
  for (int code = 0; code < 4; ++code) m.set_weight(unit(code), values[code]);
  m.set_weight(unit(4), 1.0);  // the empty content
  const wm::Vote vote = v.vote({"A", "B", "B"});
  EXPECT_TRUE(vote.selected.empty());
  EXPECT_TRUE(vote.summed);
  EXPECT_NEAR(vote.margin, 0.4, 1e-12);
  EXPECT_NEAR(vote.margin, v.single_value(0) - v.single_value(1) + v.single_value(2) - v.single_value(3), 1e-15);
  EXPECT_TRUE(vote.target);
  EXPECT_NEAR(vote.score(), 0.4, 1e-12);
  EXPECT_EQ(vote.lead_blob, 0);  // A's 0.7 against B's -0.3
  EXPECT_NEAR(vote.lead_term, 0.7, 1e-12);
  v.feedback(true);
  v.flush();
  EXPECT_NEAR(m.weight(unit(4)), 0.5, 1e-12);
  EXPECT_EQ(v.vote({"B"}).target, false);  // 0.3 - 0.6
  // The count rule on the same weights: non-target, score 0 (nothing held).
  wm::Voter c({"A", "B"}, rules_options(0.0));
  for (int code = 0; code < 4; ++code) c.wm().set_weight(unit(code), values[code]);
  c.wm().set_weight(unit(4), 1.0);
  const wm::Vote counted = c.vote({"A", "B", "B"});
  EXPECT_EQ(counted.lead_blob, -1) << "the count rule has no terms";
  EXPECT_FALSE(counted.target);
  EXPECT_FALSE(counted.summed);
  EXPECT_EQ(counted.score(), 0.0);
  EXPECT_THROW(v.single_value(4), util::InputError);
  EXPECT_EQ(wm::vote_rule_from_string("sum", "x"), wm::VoteRule::kSum);
  EXPECT_EQ(wm::to_string(wm::VoteRule::kCount), "count");
  EXPECT_THROW(wm::vote_rule_from_string("median", "x"), util::InputError);
}

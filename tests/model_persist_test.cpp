// The persistence of the classifiers (model/persist.hpp): the working memory, the voter and
// the baselines through HDF5 and the wire, round trips that go on behaving as the original,
// and corrupted fields refused by name.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "baselines/baselines.hpp"
#include "model/persist.hpp"
#include "util/error.hpp"
#include "util/h5.hpp"
#include "util/rng.hpp"
#include "util/wire.hpp"
#include "voting_sets.hpp"
#include "wm/voting.hpp"
#include "wm/working_memory.hpp"

using namespace wmscene;
using wm::Chunk;
using wm::Options;
using wm::WorkingMemory;

namespace {
std::string tmp_path(const std::string& name) {
  return std::string(WMSCENE_BINARY_DIR) + "/model_persist_test_" + name + ".h5";
}
}  // namespace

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
    model::save_memory(g.id(), m);
  }
  auto f = util::h5::open_file(path);
  auto g = util::h5::open_group(f.id(), "wm", path + ":/wm");
  WorkingMemory l = model::load_memory(g.id(), path + ":/wm");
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
    model::save_memory(g.id(), m);
    corrupt(g.id());
  }
  auto f = util::h5::open_file(path);
  auto g = util::h5::open_group(f.id(), "wm", path + ":/wm");
  try {
    model::load_memory(g.id(), path + ":/wm");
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
// v saved as the group "voter" of a new file; its path.
std::string saved_voter(const wm::Voter& v, const std::string& name) {
  const std::string path = tmp_path(name);
  auto f = util::h5::create_file(path);
  auto g = util::h5::create_group(f.id(), "voter");
  model::save_voter(g.id(), v);
  return path;
}
// Calls same on the voter loaded from path and on v through the wire form.
template <class F>
void through_h5_and_wire(const std::string& path, const wm::Voter& v, F same) {
  {
    auto f = util::h5::open_file(path);
    auto g = util::h5::open_group(f.id(), "voter", "voter");
    same(model::load_voter(g.id(), "voter", true));
  }
  util::wire::Writer w("voter");
  model::write_voter(w, v);
  const std::string bytes = w.take();
  util::wire::Reader r(bytes, "voter", "voter.bin");
  same(model::read_voter(r, "voter.bin"));
  r.finish();
}

// Applies corrupt to the group "voter" of the file at path, then expects load_voter to fail
// naming field.
template <class F>
void expect_voter_refused(const std::string& path, F corrupt, const std::string& field) {
  {
    hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    hid_t g = H5Gopen2(f, "voter", H5P_DEFAULT);
    corrupt(g);
    H5Gclose(g);
    H5Fclose(f);
  }
  auto ff = util::h5::open_file(path);
  auto gg = util::h5::open_group(ff.id(), "voter", "voter");
  try {
    model::load_voter(gg.id(), "voter", true);
    ADD_FAILURE() << "loaded a voter with corrupted " << field;
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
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
    model::save_voter(g.id(), v);
  }
  auto f = util::h5::open_file(path);
  auto g = util::h5::open_group(f.id(), "voter", "voter");
  wm::Voter l = model::load_voter(g.id(), "voter", true);
  EXPECT_EQ(l.percepts(), v.percepts());
  EXPECT_EQ(l.vote({"A", "B"}).selected, v.vote({"A", "B"}).selected);
  std::remove(path.c_str());
}

// Persistence: a reliable memory stores its changes and learning state (format version 2)
// and goes on exactly as the original; a faithful one is still stored as version 1.
TEST(WmLearning, SaveKeepsTheChangesAndTheirState) {
  wm::VotingOptions vo;
  vo.set_mode(wm::Mode::kReliable);
  vo.wm.capacity = 2; vo.wm.alpha = 0.1; vo.wm.signed_reward = true; vo.wm.epsilon = 0.1;
  vo.wm.epsilon_halflife = 30;
  wm::Voter v({"A", "B", "C"}, vo.wm);
  util::Rng rng(4);
  const std::vector<std::vector<std::string>> ims = {{"A", "B"}, {"A", "C"}, {"B", "C"}, {"C"}};
  for (int i = 0; i < 60; ++i) {
    const auto& p = ims[rng.below(4)];
    v.vote(p);
    v.feedback(p.size() == 2 && p[0] == "A");
  }
  v.flush();
  const std::string path = tmp_path("reliable");
  {
    auto f = util::h5::create_file(path);
    auto g = util::h5::create_group(f.id(), "voter");
    model::save_voter(g.id(), v);
    EXPECT_EQ(util::h5::read_attr_int(g.id(), "format_version", "voter"), 2);
  }
  auto check = [&](wm::Voter l) {
    const auto& a = v.wm();
    const auto& b = l.wm();
    EXPECT_EQ(b.options().mode(), a.options().mode());
    EXPECT_TRUE(b.options().signed_reward && b.options().visit_decay && b.options().freeze_shared);
    EXPECT_EQ(b.options().epsilon_halflife, 30);
    EXPECT_EQ(b.episodes(), a.episodes());
    EXPECT_DOUBLE_EQ(b.current_epsilon(), a.current_epsilon());
    for (uint64_t g = 0; g <= a.num_weights(); ++g) {
      ASSERT_EQ(b.weight(g), a.weight(g)) << g;
      ASSERT_EQ(b.visits(g), a.visits(g)) << g;
    }
    wm::Voter x = v;  // go on learning from both (exploration off: the generator is not saved)
    x.wm().set_epsilon(0.0);
    l.wm().set_epsilon(0.0);
    for (int i = 0; i < 20; ++i) {
      const auto& p = ims[size_t(i) % 4];
      ASSERT_EQ(x.vote(p).selected, l.vote(p).selected) << i;
      x.feedback(i % 3 == 0);
      l.feedback(i % 3 == 0);
    }
    x.flush();
    l.flush();
    for (uint64_t g = 0; g <= a.num_weights(); ++g) ASSERT_EQ(l.wm().weight(g), x.wm().weight(g)) << g;
  };
  through_h5_and_wire(path, v, check);
  // Corrupted counts are refused by name.
  expect_voter_refused(path, [](hid_t g) { replace_ds(g, "visit_counts", {-1.0}); }, "visit_counts");
  std::remove(path.c_str());
  // Faithful: version 1, as before the changes.
  wm::Voter fv({"A"}, Options{});
  fv.vote({"A"});
  fv.feedback(true);
  fv.flush();
  {
    auto f = util::h5::create_file(path);
    auto g = util::h5::create_group(f.id(), "voter");
    model::save_voter(g.id(), fv);
    EXPECT_EQ(util::h5::read_attr_int(g.id(), "format_version", "voter"), 1);
    EXPECT_FALSE(util::h5::has_attr(g.id(), "visit_decay"));
  }
  std::remove(path.c_str());
}

// A voter with levels keeps them through HDF5 and the wire, and votes the same afterwards;
// hostile cuts are refused by name.
TEST(WmAreaLevels, LevelsSurviveSaveAndLoad) {
  Options o;
  o.capacity = 2; o.alpha = 0.1;
  wm::Voter v({"A", "B"}, o, 1.0, wm::AreaLevels{3, {{0.1, 0.2}, {0.3, 0.6}}});
  for (int i = 0; i < 30; ++i) {
    v.vote({"A", "B"}, {0.05 * (i % 6), 0.1 * (i % 7)});
    v.feedback(i % 3 == 0);
  }
  v.flush();
  const std::string path = saved_voter(v, "levels");
  auto same = [&](wm::Voter l) {
    EXPECT_EQ(l.area_levels().levels, 3);
    EXPECT_EQ(l.area_levels().cuts, v.area_levels().cuts);
    for (int i = 0; i < 7; ++i) {
      const std::vector<double> a = {0.04 * i, 0.11 * i};
      EXPECT_EQ(wm::Voter(l).vote({"A", "B"}, a).selected, wm::Voter(v).vote({"A", "B"}, a).selected) << i;
    }
  };
  through_h5_and_wire(path, v, same);
  // Descending cuts are refused, naming them.
  expect_voter_refused(path, [](hid_t g) {
    H5Ldelete(g, "area_cuts", H5P_DEFAULT);
    util::h5::write(g, "area_cuts", std::vector<double>{0.5, 0.1, 0.3, 0.6}, {2, 2});
  }, "area cuts");
  std::remove(path.c_str());
}

TEST(Baselines, SaveLoadRoundTripAndCorruption) {
  wm::VotingOptions o;
  const auto im = test::experiment4(2);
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
    model::save_perceptron(gp.id(), p);
    auto gs = util::h5::create_group(f.id(), "svm");
    model::save_svm(gs.id(), s);
    auto gb = util::h5::create_group(f.id(), "bad");
    model::save_svm(gb.id(), s);
    H5Ldelete(gb.id(), "weights", H5P_DEFAULT);
    util::h5::write(gb.id(), "weights", std::vector<double>{NAN, 0, 0, 0});
  }
  auto f = util::h5::open_file(path);
  auto gp = util::h5::open_group(f.id(), "perceptron", "perceptron");
  auto gs = util::h5::open_group(f.id(), "svm", "svm");
  auto gb = util::h5::open_group(f.id(), "bad", "bad");
  const auto lp = model::load_perceptron(gp.id(), "perceptron");
  const auto lsv = model::load_svm(gs.id(), "svm");
  EXPECT_EQ(lp.weights(), p.weights());
  EXPECT_EQ(lsv.weights(), s.weights());
  for (auto& x : xs) EXPECT_EQ(lsv.predict(x), s.predict(x));
  try {
    model::load_svm(gb.id(), "bad");
    ADD_FAILURE();
  } catch (const util::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("weights"), std::string::npos);
  }
  std::remove(path.c_str());
}

// The joint rule is kept like the others; its term weights are the model's idf, not the
// voter's: a loaded voter has none until its user sets them (pipeline::Runtime does), and then
// votes as the saved one.
TEST(WmVoting, JointRuleSurvivesSaveAndLoad) {
  const wm::VoterRules rules{wm::VoteRule::kJoint, false};
  Options o;
  o.set_mode(wm::Mode::kReliable);
  o.alpha = 0.1;
  wm::Voter v({"A", "B", "C"}, o, 1.0, {}, rules);
  v.set_term_idf({0.5, 1.5, 0.1});
  for (int i = 0; i < 30; ++i) {
    v.vote(i % 2 ? std::vector<std::string>{"A", "C"} : std::vector<std::string>{"B", "C"}, {0.2, 0.4});
    v.feedback(i % 2 == 1);
  }
  v.flush();
  const std::string path = saved_voter(v, "joint");
  through_h5_and_wire(path, v, [&](wm::Voter l) {
    EXPECT_TRUE(l.rules() == rules);
    EXPECT_TRUE(l.term_idf().empty());
    l.set_term_idf(v.term_idf());
    for (const auto& img : {std::vector<std::string>{"A", "C"}, {"B", "C"}, {"A", "B"}}) {
      const wm::Vote a = wm::Voter(l).vote(img, {0.3, 0.1}), b = wm::Voter(v).vote(img, {0.3, 0.1});
      EXPECT_EQ(a.target, b.target);
      EXPECT_EQ(a.margin, b.margin);
    }
  });
  std::remove(path.c_str());
}

// The voter's rules: kept through HDF5 and the wire; a file of model format 3 or older has
// none (the paper's rules); a format 4 voter without them, or with an unknown rule, is refused
// by name; one without the joint mean (before 2026-12-24) takes the mean over the chunks.
TEST(WmVoting, RulesSurviveSaveAndLoad) {
  wm::VoterRules rules;
  rules.rule = wm::VoteRule::kSum;
  rules.full_information = true;
  rules.frame_mean = true;
  Options o;
  o.set_mode(wm::Mode::kReliable);
  o.alpha = 0.1;
  wm::Voter v({"A", "B", "C"}, o, 1.0, {}, rules);
  for (int i = 0; i < 30; ++i) {
    v.vote(i % 2 ? std::vector<std::string>{"A", "C"} : std::vector<std::string>{"B", "C"});
    v.feedback(i % 2 == 1);
  }
  v.flush();
  const std::string path = saved_voter(v, "rules");
  auto same = [&](wm::Voter l) {
    EXPECT_TRUE(l.rules() == rules);
    for (int code = 0; code < 6; ++code) EXPECT_EQ(l.single_value(code), v.single_value(code)) << code;  // bit for bit
    for (const auto& img : {std::vector<std::string>{"A", "C"}, {"B", "C"}, {"A", "B"}}) {
      const wm::Vote a = wm::Voter(l).vote(img), b = wm::Voter(v).vote(img);
      EXPECT_EQ(a.target, b.target);
      EXPECT_EQ(a.margin, b.margin);
    }
  };
  through_h5_and_wire(path, v, same);
  {
    auto f = util::h5::open_file(path);
    auto g = util::h5::open_group(f.id(), "voter", "voter");
    EXPECT_TRUE(model::load_voter(g.id(), "voter", false).rules() == wm::VoterRules{});  // format <= 3
  }
  {
    hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    hid_t g = H5Gopen2(f, "voter", H5P_DEFAULT);
    H5Adelete(g, "joint_mean");
    const wm::VoterRules old = model::load_voter(g, "voter", true).rules();
    EXPECT_FALSE(old.frame_mean);
    EXPECT_EQ(old.rule, rules.rule);
    EXPECT_TRUE(old.full_information);
    H5Gclose(g);
    H5Fclose(f);
  }
  expect_voter_refused(path, [](hid_t g) { util::h5::write_attr(g, "joint_mean", std::string("window")); }, "joint_mean");
  expect_voter_refused(path, [](hid_t g) {
    H5Adelete(g, "joint_mean");
    H5Adelete(g, "vote_rule");
    util::h5::write_attr(g, "vote_rule", std::string("median"));
  }, "vote_rule");
  auto restore_rule = [](hid_t g) {  // the corruptions accumulate in the file
    H5Adelete(g, "vote_rule");
    util::h5::write_attr(g, "vote_rule", std::string("sum"));
  };
  expect_voter_refused(path, [&](hid_t g) {
    restore_rule(g);
    H5Adelete(g, "full_information");
    util::h5::write_attr(g, "full_information", int64_t(7));
  }, "full_information");
  expect_voter_refused(path, [](hid_t g) { H5Adelete(g, "full_information"); }, "full_information");
  std::remove(path.c_str());
}

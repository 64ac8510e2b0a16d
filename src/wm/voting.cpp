#include "wm/voting.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "util/error.hpp"
#include "util/h5.hpp"
#include "util/wire.hpp"
#include "util/rng.hpp"
#include "util/timer.hpp"

namespace wmscene::wm {

void VotingOptions::Check() const {
  util::require(train_trials >= 0, "voting.train_trials", "must not be negative");
  util::require(test_trials >= 0, "voting.test_trials", "must not be negative");
  util::require(window >= 1, "voting.window", "must be at least 1");
  util::require(test_epsilon <= 1, "voting.test_epsilon", "must be <= 1 (< 0 = wm.epsilon)");
  util::require(std::isfinite(state_value), "voting.state_value", "must be finite");
  util::require(train_passes >= 1, "voting.train_passes", "must be at least 1");
}

void VotingOptions::set_mode(Mode m) {
  wm.set_mode(m);
  train_passes = m == Mode::kReliable ? kReliableTrainPasses : 1;
}

std::vector<std::string> percept_vocabulary(const std::vector<VotingImage>& images) {
  std::set<std::string> s;
  for (auto& im : images) s.insert(im.percepts.begin(), im.percepts.end());
  return {s.begin(), s.end()};
}

VotingSchedule voting_schedule(const std::vector<VotingImage>& images, const VotingOptions& o) {
  o.Check();
  std::vector<size_t> pos, neg;
  for (size_t i = 0; i < images.size(); ++i) (images[i].target ? pos : neg).push_back(i);
  util::require(!pos.empty() && !neg.empty(), "voting images",
                "need at least one target and one non-target image");
  VotingSchedule s;
  size_t ip = 0, in = 0;
  for (int t = 0; t < o.train_trials; ++t) {
    const bool want_target = (t % 2 == 0) == o.first_target;
    s.train.push_back(want_target ? pos[ip++ % pos.size()] : neg[in++ % neg.size()]);
  }
  util::Rng rng(o.seed);
  for (int t = 0; t < o.test_trials; ++t) s.test.push_back(rng.below(images.size()));
  return s;
}

std::vector<double> sliding_mean(const std::vector<uint8_t>& correct, int window) {
  std::vector<double> out;
  int sum = 0;
  for (size_t i = 0; i < correct.size(); ++i) {
    sum += correct[i];
    if (i >= size_t(window)) sum -= correct[i - size_t(window)];
    out.push_back(double(sum) / double(std::min<size_t>(i + 1, size_t(window))));
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
namespace {
Options task_options(Options wm, size_t k) {
  util::require(k >= 1, "voting percepts", "the vocabulary is empty");
  wm.chunk_size = static_cast<int>(2 * k);
  wm.state_size = 1;
  return wm;
}
std::vector<std::string> chunk_names(const std::vector<std::string>& percepts) {
  std::vector<std::string> n;
  for (auto& p : percepts) {
    n.push_back(p + "_L");
    n.push_back(p + "_NL");
  }
  return n;
}
}  // namespace

Voter::Voter(const std::vector<std::string>& percepts, const Options& wm, double state_value)
    : Voter(percepts, WorkingMemory(task_options(wm, percepts.size())), state_value) {}

Voter::Voter(std::vector<std::string> percepts, WorkingMemory wm, double state_value)
    : percepts_(std::move(percepts)), wm_(std::move(wm)), state_value_(state_value) {
  std::set<std::string> uniq(percepts_.begin(), percepts_.end());
  util::require(uniq.size() == percepts_.size(), "voting percepts", "names must be distinct");
  util::require(std::isfinite(state_value_), "voting.state_value", "must be finite");
  wm_.set_feature_names(chunk_names(percepts_));
  alpha_ = wm_.options().alpha;
}

int Voter::percept_id(const std::string& p) const {
  auto it = std::lower_bound(percepts_.begin(), percepts_.end(), p);
  if (it != percepts_.end() && *it == p) return static_cast<int>(it - percepts_.begin());
  auto lin = std::find(percepts_.begin(), percepts_.end(), p);  // an unsorted vocabulary
  util::require(lin != percepts_.end(), "percept '" + p + "'", "not in the voter's vocabulary");
  return static_cast<int>(lin - percepts_.begin());
}

Vote Voter::vote(const std::vector<std::string>& blob_percepts) {
  const int C = wm_.options().chunk_size;
  std::vector<Chunk> cands;
  cands.reserve(2 * blob_percepts.size());
  for (size_t b = 0; b < blob_percepts.size(); ++b) {
    const int id = percept_id(blob_percepts[b]);
    cands.push_back(Chunk::one_hot(blob_percepts[b] + "_L", C, 2 * id, int64_t(b)));
    cands.push_back(Chunk::one_hot(blob_percepts[b] + "_NL", C, 2 * id + 1, int64_t(b)));
  }
  wm_.start_episode({state_value_}, 0.0, true);
  const TickResult t = wm_.tick(cands, {}, learning_);
  Vote v;
  v.value = t.value;
  for (auto& c : wm_.contents()) {
    const bool l = c.type.size() >= 2 && c.type.compare(c.type.size() - 2, 2, "_L") == 0;
    (l ? v.landmark : v.non_landmark)++;
    v.selected.push_back(c.type);
    v.selected_blobs.push_back(c.tag);
  }
  v.target = v.landmark > v.non_landmark;
  wm_.set_reward(0.0);
  last_vote_ = v.target;
  return v;
}

void Voter::feedback(bool label) {
  util::require(last_vote_.has_value(), "voter feedback", "no vote to reward yet");
  wm_.set_reward(*last_vote_ == label ? 1.0 : wm_.options().signed_reward ? -1.0 : 0.0);
}

void Voter::flush() { wm_.end_episode(); }

void Voter::set_learning(bool on) {
  if (on == learning_) return;
  if (!on) alpha_ = wm_.options().alpha;
  wm_.set_alpha(on ? alpha_ : 0.0);
  learning_ = on;
}

void Voter::save(hid_t group) const {
  wm_.save(group);
  util::h5::write_strings(group, "percepts", percepts_);
  util::h5::write_attr(group, "state_value", state_value_);
}

Voter Voter::load(hid_t group, const std::string& where) {
  WorkingMemory wm = WorkingMemory::load(group, where);
  auto percepts = util::h5::read_strings(group, "percepts", where);
  const double sv = util::h5::read_attr_double(group, "state_value", where);
  return from_stored(std::move(wm), std::move(percepts), sv, where);
}

Voter Voter::from_stored(WorkingMemory wm, std::vector<std::string> percepts, double sv,
                         const std::string& where) {
  util::require(2 * percepts.size() == size_t(wm.options().chunk_size), where + " percepts",
                "has " + std::to_string(percepts.size()) + " names, chunk_size is " +
                    std::to_string(wm.options().chunk_size));
  util::require(wm.options().state_size == 1, where + " state_size", "a voter has one state");
  util::require(std::isfinite(sv), where + " state_value", "must be finite");
  return Voter(std::move(percepts), std::move(wm), sv);
}

void Voter::write(util::wire::Writer& w) const {
  wm_.write(w);
  w(percepts_);
  w(state_value_);
}

Voter Voter::read(util::wire::Reader& r, const std::string& where) {
  WorkingMemory wm = WorkingMemory::read(r, where);
  std::vector<std::string> percepts;
  r(percepts);
  double sv = 0;
  r(sv);
  return from_stored(std::move(wm), std::move(percepts), sv, where);
}

// ---------------------------------------------------------------------------------------------
VotingResult run_voting_experiment(const std::vector<VotingImage>& images,
                                   const VotingOptions& options) {
  const VotingSchedule sched = voting_schedule(images, options);
  std::vector<std::string> vocab =
      options.percepts.empty() ? percept_vocabulary(images) : options.percepts;
  Voter voter(vocab, options.wm, options.state_value);
  VotingResult res;
  std::vector<double> ms;
  auto trial = [&](size_t i) {
    util::Stopwatch sw;
    const Vote v = voter.vote(images[i].percepts);
    voter.feedback(images[i].target);
    ms.push_back(sw.ms());
    return uint8_t(v.target == images[i].target ? 1 : 0);
  };
  for (int pass = 0; pass < options.train_passes; ++pass)
    for (size_t i : sched.train) res.train_correct.push_back(trial(i));
  if (!options.learn_during_test) voter.set_learning(false);
  if (options.test_epsilon >= 0) voter.wm().set_epsilon(options.test_epsilon);
  for (size_t i : sched.test) res.test_correct.push_back(trial(i));
  voter.flush();
  res.train_curve = sliding_mean(res.train_correct, options.window);
  for (auto c : res.train_correct) res.train_total += c;
  for (auto c : res.test_correct) res.test_total += c;
  res.top_codes = voter.wm().top_codes(10);
  res.ms_per_trial = util::median(ms);
  return res;
}

}  // namespace wmscene::wm

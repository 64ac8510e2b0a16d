#include "wm/voting.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include "util/error.hpp"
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
  util::require(std::isfinite(joint_lstd_ridge) && joint_lstd_ridge >= 0.0, "voting.joint_lstd_ridge",
                "must be finite and >= 0 (0: off)");
  util::require(area_levels >= 1 && area_levels <= 64, "voting.area_levels", "must be 1..64");
  util::require(std::isnan(test_prior) || (std::isfinite(test_prior) && wm.visit_decay), "voting.test_prior",
                "must be finite and needs visit_decay (NaN: off)");
}

void VotingOptions::set_mode(Mode m) {
  wm.set_mode(m);
  train_passes = m == Mode::kReliable ? kReliableTrainPasses : 1;
  rules.full_information = m == Mode::kReliable;
}

int AreaLevels::level(size_t p, double area) const {
  if (levels <= 1) return 0;
  const auto& c = cuts[p];
  return static_cast<int>(std::upper_bound(c.begin(), c.end(), area) - c.begin());
}

void AreaLevels::Check(size_t k, const std::string& where) const {
  util::require(levels >= 1 && levels <= 64, where + " area levels", "must be 1..64");
  util::require(cuts.size() == (levels == 1 ? 0 : k), where + " area cuts",
                "has " + std::to_string(cuts.size()) + " rows for " + std::to_string(k) + " percepts");
  for (auto& c : cuts) {
    util::require(c.size() == size_t(levels - 1), where + " area cuts",
                  "need " + std::to_string(levels - 1) + " a percept");
    for (size_t j = 0; j < c.size(); ++j)
      util::require(std::isfinite(c[j]) && (j == 0 || c[j - 1] <= c[j]), where + " area cuts",
                    "must be finite and ascending");
  }
}

AreaLevels area_levels(const std::vector<VotingImage>& images, const std::vector<std::string>& vocab,
                       int q) {
  AreaLevels a;
  a.levels = q;
  util::require(q >= 1 && q <= 64, "area levels", "must be 1..64");
  if (q == 1) return a;
  std::vector<std::vector<double>> areas(vocab.size());
  for (auto& im : images) {
    util::require(im.areas.size() == im.percepts.size(), "area levels",
                  "every image needs one area per chunk");
    for (size_t b = 0; b < im.percepts.size(); ++b) {
      auto it = std::find(vocab.begin(), vocab.end(), im.percepts[b]);
      if (it != vocab.end()) areas[size_t(it - vocab.begin())].push_back(im.areas[b]);
    }
  }
  for (auto& v : areas) {
    std::sort(v.begin(), v.end());
    std::vector<double> c;
    for (int j = 1; j < q; ++j)
      // The lower quantile (nearest rank), so equal areas share a level.
      c.push_back(v.empty() ? 0.0 : v[std::min(v.size() - 1, size_t(j) * v.size() / size_t(q))]);
    a.cuts.push_back(std::move(c));
  }
  return a;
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

std::string to_string(VoteRule r) {
  return r == VoteRule::kJoint ? "joint" : r == VoteRule::kSum ? "sum" : "count";
}

VoteRule vote_rule_from_string(const std::string& s, const std::string& what) {
  if (s == "count") return VoteRule::kCount;
  if (s == "sum") return VoteRule::kSum;
  if (s == "joint") return VoteRule::kJoint;
  throw util::InputError(what + ": '" + s + "' is not a vote rule (count, sum or joint)");
}

// ---------------------------------------------------------------------------------------------
namespace {
Options task_options(Options wm, size_t k, int levels) {
  util::require(k >= 1, "voting percepts", "the vocabulary is empty");
  util::require(levels >= 1 && levels <= 64, "voting area levels", "must be 1..64");
  wm.chunk_size = static_cast<int>(2 * k * size_t(levels));
  wm.state_size = 1;
  return wm;
}
// A chunk type's name: the percept, its area level when there are several, the vote.
std::string type_name(const std::string& p, int level, int levels, bool landmark) {
  return (levels > 1 ? p + "@" + std::to_string(level) : p) + (landmark ? "_L" : "_NL");
}
std::vector<std::string> chunk_names(const std::vector<std::string>& percepts, int levels) {
  std::vector<std::string> n;
  for (auto& p : percepts)
    for (int l = 0; l < levels; ++l) {
      n.push_back(type_name(p, l, levels, true));
      n.push_back(type_name(p, l, levels, false));
    }
  return n;
}
}  // namespace

Voter::Voter(const std::vector<std::string>& percepts, const Options& wm, double state_value,
             AreaLevels levels, VoterRules rules)
    : Voter(percepts, WorkingMemory(task_options(wm, percepts.size(), levels.levels)), state_value,
            std::move(levels), rules) {}

Voter::Voter(std::vector<std::string> percepts, WorkingMemory wm, double state_value, AreaLevels levels,
             VoterRules rules)
    : percepts_(std::move(percepts)), wm_(std::move(wm)), state_value_(state_value),
      levels_(std::move(levels)), rules_(rules) {
  for (size_t i = 0; i < percepts_.size(); ++i) percept_index_.emplace(percepts_[i], static_cast<int>(i));
  util::require(percept_index_.size() == percepts_.size(), "voting percepts", "names must be distinct");
  util::require(std::isfinite(state_value_), "voting.state_value", "must be finite");
  levels_.Check(percepts_.size(), "voter");
  wm_.set_feature_names(chunk_names(percepts_, levels_.levels));
  alpha_ = wm_.options().alpha;
}

int Voter::percept_id(const std::string& p) const {
  const auto it = percept_index_.find(p);  // a hash: "percept_100" sorts before "percept_99"
  util::require(it != percept_index_.end(), "percept '" + p + "'", "not in the voter's vocabulary");
  return it->second;
}

double Voter::single_value(int code) const { return wm_.one_hot_value(code); }

void Voter::set_term_idf(std::vector<double> idf) {
  util::require(idf.empty() || idf.size() == percepts_.size(), "voter term weights",
                std::to_string(idf.size()) + " idf weights for " + std::to_string(percepts_.size()) + " percepts");
  for (double w : idf)
    util::require(std::isfinite(w) && w >= 0.0, "voter term weights", "an idf weight is negative or not finite");
  term_idf_ = std::move(idf);
}

std::vector<int> Voter::blob_types(const std::vector<std::string>& blob_percepts,
                                  const std::vector<double>& areas) const {
  const int q = levels_.levels;
  util::require(q == 1 || areas.size() == blob_percepts.size(), "voter",
                "chunks by area level need one area per blob");
  std::vector<int> types;
  types.reserve(blob_percepts.size());
  for (size_t b = 0; b < blob_percepts.size(); ++b) {
    const int id = percept_id(blob_percepts[b]);
    types.push_back(id * q + levels_.level(size_t(id), q == 1 ? 0.0 : areas[b]));
  }
  return types;
}

void Voter::distinct_terms(const std::vector<int>& types, const std::vector<double>& areas, std::vector<int>& out_types,
                           std::vector<double>& out_weights, std::vector<size_t>* first_blob) const {
  struct Typed {
    int type;
    size_t blob;
    double area;
  };
  std::vector<Typed> typed;
  for (size_t b = 0; b < types.size(); ++b) typed.push_back({types[b], b, areas.empty() ? 1.0 : areas[b]});
  std::sort(typed.begin(), typed.end(), [](const Typed& a, const Typed& b) { return a.type != b.type ? a.type < b.type : a.blob < b.blob; });
  out_types.clear();
  out_weights.clear();
  if (first_blob) first_blob->clear();
  for (const Typed& t : typed) {
    if (out_types.empty() || out_types.back() != t.type) {
      out_types.push_back(t.type);
      out_weights.push_back(0.0);
      if (first_blob) first_blob->push_back(t.blob);
    }
    out_weights.back() += t.area;
  }
  const int q = levels_.levels;
  for (size_t i = 0; i < out_types.size(); ++i)
    out_weights[i] *= term_idf_.empty() ? 1.0 : term_idf_[size_t(out_types[i] / q)];
}

Voter::Terms Voter::joint_terms(const std::vector<std::string>& blob_percepts, const std::vector<double>& areas) const {
  Terms t;
  distinct_terms(blob_types(blob_percepts, areas), areas, t.types, t.weights, nullptr);
  double total = 0.0;
  for (double w : t.weights) total += w;
  if (!(total > 0.0)) return {};
  t.weights = joint_weights(t.weights, areas);
  return t;
}

std::vector<double> Voter::joint_weights(const std::vector<double>& raw, const std::vector<double>& areas) const {
  double total = 0.0;
  for (double w : raw) total += w;
  const double share = covered_share(areas);
  std::vector<double> out;
  out.reserve(raw.size());
  for (double w : raw) out.push_back(total > 0.0 ? w / total * share : 0.0);
  return out;
}

double Voter::covered_share(const std::vector<double>& areas) const {
  if (!rules_.frame_mean || areas.empty()) return 1.0;
  double share = 0.0;
  for (double a : areas) share += a;
  return std::min(1.0, share);
}

Vote Voter::vote(const std::vector<std::string>& blob_percepts, const std::vector<double>& areas) {
  const int C = wm_.options().chunk_size;
  const int q = levels_.levels;
  std::vector<Chunk> cands;
  cands.reserve(2 * blob_percepts.size());
  last_types_ = blob_types(blob_percepts, areas);
  for (size_t b = 0; b < blob_percepts.size(); ++b) {
    const int type = last_types_[b];
    const int l = type % q;
    cands.push_back(Chunk::one_hot(type_name(blob_percepts[b], l, q, true), C, 2 * type, int64_t(b)));
    cands.push_back(Chunk::one_hot(type_name(blob_percepts[b], l, q, false), C, 2 * type + 1, int64_t(b)));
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
  // The distinct types, ascending, and their term weights (the joint rule's; docs/wm.md).
  std::vector<size_t> first_blob;  // per distinct type: its first blob
  const std::vector<int> per_blob = std::move(last_types_);
  distinct_terms(per_blob, areas, last_types_, last_weights_, &first_blob);
  const bool contents_vote = v.landmark > v.non_landmark;
  v.target = contents_vote;
  if (rules_.rule != VoteRule::kCount) {
    // kJoint: the weighted mean of the terms (over the frame: times its covered share); kSum: their sum.
    const std::vector<double> joint = rules_.rule == VoteRule::kJoint ? joint_weights(last_weights_, areas)
                                                                       : std::vector<double>(last_types_.size(), 1.0);
    std::vector<double> terms;
    for (size_t i = 0; i < last_types_.size(); ++i) {
      const int type = last_types_[i];
      const double w = joint[i];
      const double term = w * (single_value(2 * type) - single_value(2 * type + 1));
      v.margin += term;
      terms.push_back(term);
    }
    v.threshold = rules_.margin_threshold;
    v.target = v.margin > v.threshold;
    v.summed = true;
    // The lead: the term that pushed hardest toward the decision.
    for (size_t i = 0; i < terms.size(); ++i)
      if (v.lead_blob < 0 || (v.target ? terms[i] > v.lead_term : terms[i] < v.lead_term)) {
        v.lead_blob = int64_t(first_blob[i]);
        v.lead_term = terms[i];
      }
  }
  wm_.set_reward(0.0);
  last_vote_ = contents_vote;
  return v;
}

void Voter::feedback(bool label, bool replayed) {
  util::require(last_vote_.has_value(), "voter feedback", "no vote to reward yet");
  const double wrong = wm_.options().signed_reward ? -1.0 : 0.0;
  wm_.set_reward(*last_vote_ == label ? 1.0 : wrong);
  if (rules_.rule == VoteRule::kJoint) {
    // Each vote's terms learn together the error of their weighted mean, once a trial (a
    // replayed one counted at its first presentation, as full information does); terms of
    // weight 0 only (every percept in every training frame) carry nothing to learn.
    double total = 0.0;
    for (double w : last_weights_) total += w;
    if (learning_ && !replayed && total > 0.0)
      for (int vote_l = 1; vote_l >= 0; --vote_l) {
        std::vector<int> codes;
        for (int type : last_types_) codes.push_back(vote_l ? 2 * type : 2 * type + 1);
        wm_.learn_one_hot_mean(codes, (vote_l == 1) == label ? 1.0 : wrong, last_weights_);
      }
    last_types_.clear();
    return;
  }
  if (!rules_.full_information || !learning_ || replayed) return;
  // The held content learns at the next vote (the memory's own final-reward update).
  int held = -1;
  const auto& held_chunks = wm_.contents();
  if (held_chunks.size() == 1) held = held_chunks[0].first_one();
  for (int type : last_types_)
    for (int vote_l = 1; vote_l >= 0; --vote_l) {
      const int code = vote_l ? 2 * type : 2 * type + 1;
      if (code != held) wm_.learn_one_hot(code, (vote_l == 1) == label ? 1.0 : wrong);
    }
  last_types_.clear();  // once per vote
}

Voter::LstdFit Voter::fit_joint_lstd(const std::vector<const VotingImage*>& trials, double ridge) {
  util::require(std::isfinite(ridge) && ridge > 0.0, "least-squares TD ridge", "must be finite and > 0");
  // The trials' rows over the types they hold (columns numbered in order of appearance).
  std::unordered_map<int, size_t> column;
  std::vector<int> types;
  std::vector<std::vector<std::pair<size_t, double>>> rows;
  std::vector<double> h;
  const double wrong = wm_.options().signed_reward ? -1.0 : 0.0;
  double norm2 = 0.0;
  for (const VotingImage* img : trials) {
    const Terms t = joint_terms(img->percepts, img->areas);
    if (t.types.empty()) continue;
    std::vector<std::pair<size_t, double>> row;
    for (size_t k = 0; k < t.types.size(); ++k) {
      const auto it = column.emplace(t.types[k], types.size()).first;
      if (it->second == types.size()) types.push_back(t.types[k]);
      row.emplace_back(it->second, t.weights[k]);
      norm2 += t.weights[k] * t.weights[k];
    }
    rows.push_back(std::move(row));
    h.push_back((img->target ? 1.0 : -1.0) * (1.0 - wrong) / 2.0);
  }
  util::require(!rows.empty(), "least-squares TD", "no training trial has a term");
  const double lambda = ridge * norm2 / double(rows.size());
  const size_t m = types.size();
  // (P^T P + lambda I) d = P^T h by conjugate gradients, P applied row by row.
  auto normal = [&](const std::vector<double>& x, std::vector<double>& out) {
    out.assign(m, 0.0);
    for (const auto& row : rows) {
      double px = 0.0;
      for (const auto& [j, w] : row) px += w * x[j];
      for (const auto& [j, w] : row) out[j] += w * px;
    }
    for (size_t j = 0; j < m; ++j) out[j] += lambda * x[j];
  };
  std::vector<double> b(m, 0.0), d(m, 0.0), r, p, ap;
  for (size_t i = 0; i < rows.size(); ++i)
    for (const auto& [j, w] : rows[i]) b[j] += w * h[i];
  auto dot = [](const std::vector<double>& x, const std::vector<double>& y) {
    double s = 0.0;
    for (size_t j = 0; j < x.size(); ++j) s += x[j] * y[j];
    return s;
  };
  const double bnorm = std::sqrt(dot(b, b));
  r = b;
  p = r;
  double rr = dot(r, r);
  LstdFit fit;
  fit.types = m;
  const int max_iterations = int(std::min<size_t>(10 * m + 10, 100000));
  while (bnorm > 0.0 && std::sqrt(rr) > 1e-12 * bnorm && fit.iterations < max_iterations) {
    normal(p, ap);
    const double step = rr / dot(p, ap);
    for (size_t j = 0; j < m; ++j) d[j] += step * p[j], r[j] -= step * ap[j];
    const double rr_next = dot(r, r);
    for (size_t j = 0; j < m; ++j) p[j] = r[j] + (rr_next / rr) * p[j];
    rr = rr_next;
    ++fit.iterations;
  }
  fit.residual = bnorm > 0.0 ? std::sqrt(rr) / bnorm : 0.0;
  const double c = (1.0 + wrong) / 2.0;
  for (size_t j = 0; j < m; ++j) {
    wm_.set_one_hot_value(2 * types[j], c + d[j]);
    wm_.set_one_hot_value(2 * types[j] + 1, c - d[j]);
  }
  return fit;
}

void Voter::flush() { wm_.end_episode(); }

void Voter::set_margin_threshold(double t) {
  util::require(std::isfinite(t), "voter margin threshold", "must be finite");
  rules_.margin_threshold = t;
}

void Voter::set_learning(bool on) {
  if (on == learning_) return;
  if (!on) alpha_ = wm_.options().alpha;
  wm_.set_alpha(on ? alpha_ : 0.0);
  learning_ = on;
}

Voter Voter::from_stored(WorkingMemory wm, std::vector<std::string> percepts, double sv,
                         AreaLevels levels, VoterRules rules, const std::string& where) {
  util::require(levels.levels >= 1 && levels.levels <= 64, where + " area_levels", "must be 1..64");
  util::require(2 * percepts.size() * size_t(levels.levels) == size_t(wm.options().chunk_size),
                where + " percepts",
                "has " + std::to_string(percepts.size()) + " names and " + std::to_string(levels.levels) +
                    " area levels, chunk_size is " + std::to_string(wm.options().chunk_size));
  util::require(wm.options().state_size == 1, where + " state_size", "a voter has one state");
  util::require(std::isfinite(sv), where + " state_value", "must be finite");
  util::require(std::isfinite(rules.margin_threshold), where + " margin_threshold", "must be finite");
  levels.Check(percepts.size(), where);
  return Voter(std::move(percepts), std::move(wm), sv, std::move(levels), rules);
}

// ---------------------------------------------------------------------------------------------
VotingResult run_voting_experiment(const std::vector<VotingImage>& images,
                                   const VotingOptions& options) {
  const VotingSchedule sched = voting_schedule(images, options);
  std::vector<std::string> vocab =
      options.percepts.empty() ? percept_vocabulary(images) : options.percepts;
  Voter voter(vocab, options.wm, options.state_value, area_levels(images, vocab, options.area_levels),
              options.rules);
  VotingResult res;
  std::vector<double> ms;
  auto trial = [&](size_t i, bool replayed) {
    util::Stopwatch sw;
    const Vote v = voter.vote(images[i].percepts, images[i].areas);
    voter.feedback(images[i].target, replayed);
    ms.push_back(sw.ms());
    return uint8_t(v.target == images[i].target ? 1 : 0);
  };
  for (int pass = 0; pass < options.train_passes; ++pass)
    for (size_t i : sched.train) res.train_correct.push_back(trial(i, pass > 0));
  if (options.joint_lstd_ridge > 0.0 && options.rules.rule == VoteRule::kJoint) {
    voter.flush();  // the last training reward first
    std::vector<const VotingImage*> trials;
    for (size_t i : sched.train) trials.push_back(&images[i]);
    voter.fit_joint_lstd(trials, options.joint_lstd_ridge);
  }
  if (!std::isnan(options.test_prior)) {
    voter.flush();  // the last training reward first
    voter.wm().rebase_prior(options.test_prior);
  }
  if (!options.learn_during_test) voter.set_learning(false);
  if (options.test_epsilon >= 0) voter.wm().set_epsilon(options.test_epsilon);
  for (size_t i : sched.test) res.test_correct.push_back(trial(i, false));
  voter.flush();
  res.train_curve = sliding_mean(res.train_correct, options.window);
  for (auto c : res.train_correct) res.train_total += c;
  for (auto c : res.test_correct) res.test_total += c;
  res.top_codes = voter.wm().top_codes(10);
  res.ms_per_trial = util::median(ms);
  return res;
}

}  // namespace wmscene::wm

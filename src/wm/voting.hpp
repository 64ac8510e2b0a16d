// The paper's voting task (Experiments 2-4, WM-SPEC.md "The paper's voting task"): each blob's
// percept p is offered twice, as p_L (votes target) and p_NL (votes non-target); the image is
// target when more selected chunks are _L than _NL (a tie or nothing is non-target).
#pragma once
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "wm/working_memory.hpp"

namespace wmscene::wm {

// One labelled image as a list of chunk types (one percept name per blob; repeats allowed).
struct VotingImage {
  std::vector<std::string> percepts;
  bool target = false;
  // Per chunk (parallel to percepts): its windows' share of the frame's windows, for the
  // baselines' area code (baselines::input_vector); empty where only presence is known.
  std::vector<double> areas;
};

// Area levels (docs/wm.md "Area levels"): a chunk's type is its percept and the level of its
// area among the training chunks of that percept, so the memory can tell a door filling the
// frame from a sliver of the same percept. One level is the paper's types (a percept name).
struct AreaLevels {
  int levels = 1;
  std::vector<std::vector<double>> cuts;  // per vocabulary percept: levels - 1 ascending areas
  // The level 0..levels-1 of a chunk of percept p with this area (the cuts it reaches).
  int level(size_t p, double area) const;
  // InputError naming where unless levels >= 1 and cuts holds k rows of levels - 1 finite,
  // ascending values (no rows when levels is 1).
  void Check(size_t k, const std::string& where) const;
};
// Cuts at the quantiles j / q (j = 1..q-1) of the areas of each percept's chunks in images
// (a percept with no chunk: every cut 0, its chunks at the top level). InputError when an image
// has no areas for its chunks.
AreaLevels area_levels(const std::vector<VotingImage>& images, const std::vector<std::string>& vocab,
                       int q);

// How the voter turns what it learned into a decision, and what learns from each reward
// (docs/wm.md "Decision rules"). The defaults are the paper's.
enum class VoteRule { kCount, kSum, kJoint };
std::string to_string(VoteRule r);
VoteRule vote_rule_from_string(const std::string& s, const std::string& what);  // InputError if bad

struct VoterRules {
  // kCount: target when the memory holds more _L than _NL chunks (the paper). kSum: target when
  // the sum, over the image's distinct chunk types t, of V({t_L}) - V({t_NL}) is > 0 (the
  // values of the one-chunk contents); the memory still selects its contents and is rewarded
  // for what they vote. kJoint: the same decision over the weighted mean (Voter::set_term_idf:
  // idf times area), and the terms learn jointly: after each reward the image's one-chunk
  // contents of each vote move together by the error of their weighted mean
  // (WorkingMemory::learn_one_hot_mean, a linear critic's TD step), instead of each one alone
  // (full information, which kJoint replaces).
  VoteRule rule = VoteRule::kCount;
  // Full-information learning: with the reward of a trial, every one-chunk content {t_L} and
  // {t_NL} of the image's types that the memory does not hold learns the reward it would have
  // earned (WorkingMemory::learn_content). The replay's passes (trials presented again) teach
  // the held content only, so they correct the memory's own choices. Off: only the held
  // content learns (the paper).
  bool full_information = false;
  // Summed rules (kSum, kJoint): target when the margin is > this (0: the rule as written; a
  // cross-validated value: pipeline::cross_validated_thresholds). kCount ignores it.
  double margin_threshold = 0.0;
  // kJoint: the weighted mean over the frame instead of over its chunks. The frame's windows
  // that no chunk holds (unassigned) count as terms of value 0, so the term weights sum to the
  // share of the frame the chunks cover (their areas, at most 1), not to 1: a frame the model
  // recognises little of has a margin near 0 (docs/wm.md "The joint rule"). Off: the mean over
  // the chunks (before 2026-12-24).
  bool frame_mean = false;
  bool operator==(const VoterRules& o) const {
    return rule == o.rule && full_information == o.full_information && margin_threshold == o.margin_threshold &&
           frame_mean == o.frame_mean;
  }
};

// The reliable mode's replay: passes over the training trials (VotingOptions::set_mode; 20
// leaves no ground-truth error after training, docs/results/wm-learning.md).
constexpr int kReliableTrainPasses = 20;

struct VotingOptions {
  // Capacity, alpha, epsilon, init, seed, OR code, the learning changes. chunk_size is set to
  // 2K and state_size to 1 by the task; the values given there are ignored.
  Options wm;
  int train_trials = 80;          // alternating target / non-target
  int test_trials = 5000;         // images drawn at random
  bool first_target = true;       // training trial 0 is a target image
  bool learn_during_test = true;  // false: alpha = 0 while testing (truly frozen)
  double test_epsilon = -1;       // epsilon while testing; < 0 = wm.epsilon
  int window = 25;                // sliding window of the learning curve
  uint64_t seed = 1;              // the random test draws
  double state_value = 1.0;       // the one state value (the task has one state)
  std::vector<std::string> percepts;  // the vocabulary; empty = the images' names, sorted
  // Replay (a learning change, docs/wm.md): the training trials are presented this many times
  // in the same order before testing (1 = once, the paper's protocol).
  int train_passes = 1;
  // Least-squares TD for the joint rule (a learning change, docs/wm.md "Least-squares TD"):
  // > 0: after the training passes the one-chunk values are set to the ridge-regularised
  // least-squares solution over the training trials, this ridge relative to the trials' mean
  // squared term norm (Voter::fit_joint_lstd); 0 (the default here): the online steps only.
  // Other rules ignore it.
  double joint_lstd_ridge = 0.0;
  // Chunk types by percept and area level (AreaLevels, computed from the images); 1 = the paper.
  int area_levels = 1;
  // The decision rule and full-information learning; the defaults are the paper's.
  VoterRules rules;
  // The test prior (WorkingMemory::rebase_prior, docs/wm.md): after the training trials every
  // conjunctive weight is re-expressed with this prior instead of its initial value. NaN: off
  // (the paper). Needs visit_decay.
  double test_prior = std::numeric_limits<double>::quiet_NaN();

  // wm.set_mode(m), the mode's train_passes (faithful 1, reliable kReliableTrainPasses) and
  // full information (faithful off, reliable on); the vote rule is left as it is.
  void set_mode(Mode m);
  void Check() const;
};

// Order of the trials: image indices for training (alternating) and testing (random).
struct VotingSchedule {
  std::vector<size_t> train;
  std::vector<size_t> test;
};
// Throws InputError when there is no target or no non-target image.
VotingSchedule voting_schedule(const std::vector<VotingImage>& images, const VotingOptions& o);
// The sorted distinct percept names of the images.
std::vector<std::string> percept_vocabulary(const std::vector<VotingImage>& images);
// Mean of correct over the trailing window (the first window-1 points over what exists).
std::vector<double> sliding_mean(const std::vector<uint8_t>& correct, int window);

// One vote.
struct Vote {
  bool target = false;                    // the decision under the voter's rule
  int landmark = 0, non_landmark = 0;     // selected _L and _NL chunks
  double margin = 0.0;                    // VoteRule::kSum: the sum it decided by (else 0)
  bool summed = false;                    // decided by VoteRule::kSum
  std::vector<std::string> selected;      // chunk types, slot order
  std::vector<int64_t> selected_blobs;    // index of each selected chunk's blob in the image
  double value = 0.0;                     // critic value of the selected content
  // Summed votes (kSum, kJoint): the image's blob (its first of that type) whose type's term
  // pushed hardest toward the decision (the largest term of a target vote, the smallest of a
  // non-target one), and that term; -1 and 0 otherwise or without chunks.
  int64_t lead_blob = -1;
  double lead_term = 0.0;
  // What the decision thresholds at 0 (target when > 0): the margin less the threshold, or _L
  // minus _NL held.
  double threshold = 0.0;                 // summed: the voter's margin threshold (VoterRules)
  double score() const { return summed ? margin - threshold : double(landmark - non_landmark); }
};

// The online voter: one episode with one tick per image.
class Voter {
 public:
  // wm: capacity etc.; chunk_size / state_size are set from percepts and levels (2 K levels
  // chunk codes: p_L, p_NL per percept and level).
  Voter(const std::vector<std::string>& percepts, const Options& wm, double state_value = 1.0,
        AreaLevels levels = {}, VoterRules rules = {});
  // Starts an episode (absorbing the pending reward), offers p_L and p_NL per blob, votes.
  // areas: per blob, its share of the frame (needed with more than one area level).
  // InputError for a percept outside the vocabulary or missing areas.
  Vote vote(const std::vector<std::string>& blob_percepts, const std::vector<double>& areas = {});
  // The joint rule's terms of an image (whatever the voter's rule): its distinct chunk types,
  // ascending, and their term weights (idf x summed area, set_term_idf) normalised to sum 1,
  // times covered_share(areas) with VoterRules::frame_mean; both empty when the weights sum
  // to 0. Learns nothing. InputError as vote.
  struct Terms {
    std::vector<int> types;
    std::vector<double> weights;
  };
  Terms joint_terms(const std::vector<std::string>& blob_percepts, const std::vector<double>& areas = {}) const;
  // What the joint rule's term weights sum to: with VoterRules::frame_mean the share of the
  // frame the chunks cover (the sum of their areas, at most 1; 1 without areas), else 1.
  double covered_share(const std::vector<double>& areas) const;
  // Least-squares TD for the joint rule (docs/wm.md "Least-squares TD"; Bradtke & Barto 1996,
  // Boyan 2002, here with a ridge). Each trial i is one step: vote target earns r_i (1 on a
  // target, the wrong reward otherwise), vote non-target the other. With the term weights p_i
  // of its image, the values are V({t_L}) = c + d_t and V({t_NL}) = c - d_t, c the mean of the
  // two rewards, and d minimises
  //   sum_i (h_i - p_i . d)^2 + lambda |d|^2,  h_i = +-(1 - wrong) / 2,  lambda = ridge x mean_i |p_i|^2,
  // the TD fixed point of the two votes' linear critic, shrunk toward equal values. Solved by
  // conjugate gradients on the normal equations (sparse rows: linear in the trials' terms).
  // Every type of the trials gets its values set (set_one_hot_value); other types keep theirs.
  // The margin of a frame is then 2 p . d. InputError for a ridge that is not finite and > 0,
  // or no trial with terms.
  struct LstdFit {
    size_t types = 0;      // the types whose values were set
    int iterations = 0;    // conjugate-gradient iterations
    double residual = 0;   // |normal-equation residual| / |right-hand side| at the end
  };
  LstdFit fit_joint_lstd(const std::vector<const VotingImage*>& trials, double ridge);
  // Reward 1 / 0 (or 1 / -1 with Options::signed_reward) for what the last vote's contents
  // voted (more _L than _NL: target) against the image's label; applied at the next vote (or
  // flush()), as the toolkit does. With full_information and learning on, the image's other
  // one-chunk contents learn their own reward now, unless replayed: a trial presented again by
  // the replay (VotingOptions::train_passes) counted its evidence at its first presentation,
  // and only the held content learns.
  void feedback(bool label, bool replayed = false);
  void set_reward(double r) { wm_.set_reward(r); }
  // Applies the pending final-reward update now.
  void flush();
  // Learning off: no per-tick update and alpha 0 for the final update.
  void set_learning(bool on);
  bool learning() const { return learning_; }

  WorkingMemory& wm() { return wm_; }
  const WorkingMemory& wm() const { return wm_; }
  const std::vector<std::string>& percepts() const { return percepts_; }
  const AreaLevels& area_levels() const { return levels_; }
  double state_value() const { return state_value_; }
  const VoterRules& rules() const { return rules_; }
  void set_margin_threshold(double t);  // VoterRules::margin_threshold (finite, else InputError)
  // The value of the one-chunk content of chunk code `code` (0..2 K levels - 1; type t's
  // t_L is 2 t, its t_NL 2 t + 1), the terms of VoteRule::kSum.
  double single_value(int code) const;
  // The joint rule's term weights (VoteRule::kJoint): per vocabulary percept (in percepts()
  // order) its inverse document frequency (model::Model::idf_weights); a type's term weighs its
  // percept's idf times its chunks' summed area (1 a chunk when the vote has no areas), the
  // baselines' tfidf code. Empty (the default): idf 1. The model keeps the idf, not the voter:
  // whoever votes with a loaded voter sets it (pipeline::Runtime, model::term_idf). InputError
  // unless one finite value >= 0 per percept.
  void set_term_idf(std::vector<double> idf);
  const std::vector<double>& term_idf() const { return term_idf_; }
  // A stored voter (model/persist.hpp keeps the memory, the percepts, the state value, the
  // levels and the rules), checked against the memory's sizes; messages name where + field.
  static Voter from_stored(WorkingMemory wm, std::vector<std::string> percepts, double state_value,
                           AreaLevels levels, VoterRules rules, const std::string& where);

 private:
  Voter(std::vector<std::string> percepts, WorkingMemory wm, double state_value, AreaLevels levels,
        VoterRules rules);
  int percept_id(const std::string& p) const;
  // The image's chunk types per blob (percept x area level).
  std::vector<int> blob_types(const std::vector<std::string>& blob_percepts, const std::vector<double>& areas) const;
  // Distinct types ascending, their raw term weights (idf x summed area) and first blobs.
  void distinct_terms(const std::vector<int>& types, const std::vector<double>& areas, std::vector<int>& out_types,
                      std::vector<double>& out_weights, std::vector<size_t>* first_blob) const;
  // The joint rule's weights of raw term weights: each / their sum x covered_share(areas); all
  // 0 when they sum to 0.
  std::vector<double> joint_weights(const std::vector<double>& raw, const std::vector<double>& areas) const;
  std::vector<std::string> percepts_;
  std::unordered_map<std::string, int> percept_index_;  // name -> index in percepts_
  WorkingMemory wm_;
  double state_value_;
  AreaLevels levels_;
  VoterRules rules_;
  bool learning_ = true;
  double alpha_ = 0.0;
  std::optional<bool> last_vote_;     // what the last vote's contents voted
  std::vector<int> last_types_;       // the last image's distinct chunk types, ascending
  std::vector<double> last_weights_;  // their term weights (idf times summed area)
  std::vector<double> term_idf_;      // per vocabulary percept; empty = 1 each
};

struct VotingResult {
  std::vector<uint8_t> train_correct;  // per training trial (every pass, in order)
  std::vector<uint8_t> test_correct;   // per testing trial
  std::vector<double> train_curve;     // sliding mean over training trials
  int train_total = 0, test_total = 0; // correct trials
  std::vector<CodeWeight> top_codes;   // the 10 largest learned conjunctive weights
  double ms_per_trial = 0.0;           // median
};

VotingResult run_voting_experiment(const std::vector<VotingImage>& images,
                                   const VotingOptions& options);

}  // namespace wmscene::wm

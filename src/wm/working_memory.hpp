// Working memory with conjunctive coding and TD(lambda) content selection: the behaviour of the
// Working Memory Toolkit (WMtk 1.0.5) as ../shared/WM-SPEC.md states it, in our own design and
// fast. docs/wm.md describes the semantics, the API and the options.
//
// Mapping to WMtk: Chunk (type string + features) ~ Chunk + user_chunk_function;
// start_episode(state, reward) ~ newEpisode(); tick(candidates, state) ~ tickEpisodeClock();
// set_reward(r) after a tick ~ the reward function WMtk calls at the end of the tick;
// contents() ~ getChunk(i) / getNumberOfChunks().
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "util/rng.hpp"

namespace wmscene::wm {

// Open-addressing map unit -> weight for the changed conjunctive weights (keys < 2^63).
class UnitMap {
 public:
  const double* find(uint64_t key) const {
    if (n_ == 0) return nullptr;
    for (size_t i = slot(key);; i = (i + 1) & mask_) {
      if (keys_[i] == key) return &vals_[i];
      if (keys_[i] == kEmpty) return nullptr;
    }
  }
  // The stored value, inserting init when absent.
  double& at_or_insert(uint64_t key, double init);
  size_t size() const { return n_; }
  template <class F>
  void for_each(F&& f) const {
    for (size_t i = 0; i < keys_.size(); ++i)
      if (keys_[i] != kEmpty) f(keys_[i], vals_[i]);
  }

 private:
  static constexpr uint64_t kEmpty = ~uint64_t(0);
  size_t slot(uint64_t key) const {
    return static_cast<size_t>((key * 0x9E3779B97F4A7C15ULL) >> 17) & mask_;
  }
  void grow();
  std::vector<uint64_t> keys_;
  std::vector<double> vals_;
  size_t n_ = 0, mask_ = 0;
};

// How the OR code part of the critic's input is formed over the occupied slots.
enum class OrCode { kNone, kMax, kNoisyOr };
std::string to_string(OrCode c);
OrCode or_code_from_string(const std::string& s, const std::string& what);  // InputError if bad

// Which learning semantics a memory follows. kFaithful: WMtk 1.0.5 as ../shared/WM-SPEC.md
// states it (every learning change below off). kReliable: the set of changes measured in
// docs/results/wm-learning.md. Options::set_mode() applies one; Options::mode() names the set
// the fields hold now ("custom" when they match neither).
enum class Mode { kFaithful, kReliable };
std::string to_string(Mode m);
Mode mode_from_string(const std::string& s, const std::string& what);  // InputError if bad

struct Options {
  int capacity = 1;             // W: the most chunks held at once (1..10)
  int chunk_size = 1;           // C: features per chunk, each in [0, 1]
  int state_size = 0;           // S: length of the state vector (0 = no state)
  OrCode or_code = OrCode::kNone;  // OR code over the occupied slots
  double alpha = 1e-4;          // learning rate (WMtk default 0.0001); >= 0
  double gamma = 0.99;          // discount, in [0, 1]
  double lambda = 0.0;          // eligibility-trace decay, in [0, 1]
  double epsilon = 0.0;         // probability of a uniformly random content per tick, [0, 1]
  double init_mean = 0.25;      // m: initial weights uniform in [m - spread, m + spread]
  double init_spread = 0.001;   // WMtk's +-0.001; 0 makes every weight m (ties everywhere)
  uint64_t seed = 1;            // initial weights (hash of seed and index) and exploration
  // ---- learning changes (docs/wm.md "Modes and learning changes"; measured in
  // docs/results/wm-learning.md). Each has a value that keeps the toolkit's behaviour (the
  // default) and one the reliable mode uses; set_mode() sets them all. Three more are settings
  // above or elsewhere: the initial values (init_mean: 0.25 faithful, optimistic 1 - init_spread
  // reliable, 0 = zero-centred), eligibility traces (lambda > 0) and replay
  // (VotingOptions::train_passes).
  //
  // The input formed before the first selection of an episode uses its own unit instead of the
  // all-empty content's, so the per-tick update no longer drags "store nothing" toward
  // gamma * V(chosen). Reliable: on.
  bool separate_start_unit = false;
  // The voting task's reward for a wrong vote is -1 instead of 0 (a correct one stays 1), so
  // that a content that is right as often as wrong is worth 0, the value of an untried content
  // under zero-centred initial weights. Read by Voter::feedback; the memory itself takes
  // whatever reward it is given. Reliable: off (no effect with optimistic initial values).
  bool signed_reward = false;
  // > 0: exploration decays with the episodes started before this one, t:
  // epsilon_t = epsilon * h / (h + t) (h = epsilon_halflife: halved after h episodes, and
  // sum_t epsilon_t diverges, so it stays greedy in the limit with infinite exploration).
  // 0 = epsilon every tick (the toolkit). Reliable: 0, with epsilon 0.
  double epsilon_halflife = 0.0;
  // Per-weight step size that decays with that weight's visit count n (the inputs it was part
  // of when updated, this one included): alpha / (1 + (n - 1) alpha), which is alpha at the
  // first visit and tends to 1 / n, i.e. the sample average of the TD targets with
  // 1 / alpha - 1 pseudo-visits at the initial value. false = alpha for every update.
  // Reliable: on.
  bool visit_decay = false;
  // The state weights and the bias are 0 and stay 0 (the conjunctive, OR and start weights
  // learn as before), so the value of a content is its own conjunctive weight (plus its OR
  // part): a table of action values, as in tabular Sarsa, that starts at init_mean. Learned,
  // these weights are part of every input and move the value of every content by the same
  // amount: an untried content is then worth the running mean of the rewards instead of its
  // initial value, and greedy selection compares what it has tried against that moving mean.
  // false = they start at init_mean and learn (the toolkit). Reliable: on.
  bool freeze_shared = false;

  // Conjunctive weights are kept in a dense array when (C+1)^W is at most this, otherwise in
  // a hash map of the changed weights (the others are recomputed from the seed).
  uint64_t dense_limit = uint64_t(1) << 21;

  // Sets every learning change to the mode's value. Faithful: every flag off, init_mean 0.25,
  // lambda 0, epsilon 0, epsilon_halflife 0 (set epsilon after it for the paper's 0.05 rows).
  // Reliable: separate_start_unit, visit_decay and freeze_shared on, signed_reward off,
  // init_mean 1 - init_spread, lambda 0, epsilon 0, epsilon_halflife 0. Capacity, sizes, alpha,
  // gamma, OR code, seed, init_spread and dense_limit are left as they are (the reliable mode
  // was measured at alpha 0.1 to 1).
  void set_mode(Mode m);
  // "faithful" or "reliable" when the learning changes hold exactly that mode's values, else
  // "custom".
  std::string mode() const;

  // Throws util::InputError naming the field when a value cannot be honoured.
  void Check() const;
  // (C+1)^W, the number of conjunctive units.
  uint64_t conj_units() const;
};

// An item offered to the working memory: C features in [0, 1], given densely in features, or a
// one-hot chunk (Chunk::one_hot) that stores only the index of its 1 (features empty, hot set),
// so a chunk costs the same whatever C (a voter's chunks have C = 2 x percepts features, tens of
// thousands with keypoint percepts of a long pass).
struct Chunk {
  std::string type;              // the user's name for the chunk, e.g. "Object1_L"
  std::vector<double> features;  // C values in [0, 1]; empty for a one-hot chunk
  int64_t tag = -1;              // the user's id (e.g. a blob index), carried through untouched
  // With features empty: the index of the feature that is 1, the others being 0. With features
  // given, a hint the memory checks (it reads the features when features[hot] != 1); a chunk
  // whose features change must set it back to -1 or keep it true.
  int hot = -1;

  // Feature i (of C): features[i], or the one-hot value.
  double feature(size_t i) const { return features.empty() ? (int64_t(i) == hot ? 1.0 : 0.0) : features[i]; }
  // The index of the first feature equal to 1 (the one-hot index), or -1 when none is.
  int first_one() const;
  static Chunk one_hot(const std::string& type, int chunk_size, int hot, int64_t tag = -1);
};

// Number of candidate contents for a pool of n chunks and capacity W:
// sum over k = 0..min(n, W) of n! / (n - k)!.
uint64_t content_count(int n, int capacity);
// The r-th content (0-based) in enumeration order: pool indices for slots 0..k-1. Order: k
// ascending (all-empty first), then lexicographic with the last filled slot most significant
// (slot 0 varies fastest), pool indices ascending.
std::vector<int> content_at(int n, int capacity, uint64_t r);

// One conjunctive weight of the top-k listing (paper Tables 7-9).
struct CodeWeight {
  uint64_t unit = 0;              // conjunctive unit index (slot 0 most significant)
  std::vector<int> slot_codes;    // per slot: feature index 0..C-1, or C for empty
  std::vector<std::string> names; // per slot: feature name, or "Empty"
  double weight = 0.0;
};

// What a tick did.
struct TickResult {
  std::vector<int> chosen;  // pool indices (candidates first, then the previous contents)
  double value = 0.0;       // V of the chosen content (weights before this tick's update)
  double delta = 0.0;       // TD error of this tick's update (0 when none)
  bool explored = false;    // chosen at random (epsilon)
  uint64_t contents_considered = 0;  // distinct contents evaluated
};

// What persistence keeps of a memory (model/persist.hpp writes it to HDF5 and the wire): the
// options, the feature names, the weights (changed conjunctive weights only) and the state of
// the learning changes. Contents, traces and the exploration generator are not kept: a memory
// made from it is at the start of an episode with its exploration re-seeded.
struct StoredMemory {
  Options options;
  std::vector<double> state_weights;  // S
  std::vector<double> or_weights;     // C + 1
  std::vector<double> bias;           // the bias, then separate_start_unit's weight
  std::vector<uint64_t> conj_units;   // the changed conjunctive units, ascending
  std::vector<double> conj_weights;   // their weights
  std::optional<std::vector<std::string>> feature_names;  // C names, when they were set
  // The learning state of the changes: episodes started and, with visit_decay, the visit
  // counts (small weights: S + C + 3 values; the visited units ascending with their counts).
  uint64_t episodes = 0;
  std::vector<double> small_visits;
  std::vector<uint64_t> visit_units;
  std::vector<double> visit_counts;
};

class WorkingMemory {
 public:
  explicit WorkingMemory(const Options& options);

  const Options& options() const { return opt_; }
  void set_alpha(double a);    // InputError when negative or not finite
  void set_epsilon(double e);  // InputError outside [0, 1]
  // Names of the C features (for one-hot chunks: the chunk type of each hot index), used by
  // the inspection functions and saved with the weights. Size must be C.
  void set_feature_names(const std::vector<std::string>& names);
  const std::vector<std::string>& feature_names() const { return feature_names_; }

  // Starts an episode: first the final-reward update delta = r - V(x_T) on the last input
  // (r = the reward kept from the last tick), then clears traces and time, takes the state
  // (S values; empty = all zeros) and the reward kept for the first tick's update, empties
  // the memory when clear_contents, and forms x_0 without a selection.
  void start_episode(const std::vector<double>& state = {}, double reward = 0.0,
                     bool clear_contents = true);
  // Ends the episode without starting another: the final-reward update, then no input is
  // pending (the next start_episode makes no update).
  void end_episode();
  // One tick: pool = candidates + contents, selection, release, TD update with the previous
  // input (when learn). state: S values for this tick (empty = unchanged).
  TickResult tick(const std::vector<Chunk>& candidates, const std::vector<double>& state = {},
                  bool learn = true);
  // The reward of the tick just made (kept for the next update), WMtk's reward function.
  void set_reward(double r);
  // V of a content given as chunks in slots 0..k-1 (k <= W) under the current state; the
  // memory is unchanged.
  double content_value(const std::vector<Chunk>& slots) const;
  // A one-step update of a content the memory may not hold (the voter's full-information
  // learning, docs/wm.md): delta = target - V(x) on the content's input x alone, every weight
  // of x moved by its step size (alpha, or its visit-decayed value, visits counted) times
  // delta times its input value, as a final-reward update would. The contents, the traces
  // and the pending input of the episode are untouched. Returns delta (0 change at alpha 0).
  double learn_content(const std::vector<Chunk>& slots, double target);
  // The same for the content of one one-hot chunk with feature `code` hot (0..chunk_size-1),
  // equal to content_value / learn_content of {Chunk::one_hot(.., code)} without building the
  // chunk (the voter's sum rule and full information, per frame type). InputError off range.
  double one_hot_value(int code) const;
  double learn_one_hot(int code, double target);
  // Sets that content's value: its conjunctive weight moves so that one_hot_value(code) == v
  // (the other weights, the visit counts and the traces stay). The voter's least-squares fit
  // (Voter::fit_joint_lstd). InputError off range or for a v that is not finite.
  void set_one_hot_value(int code, double v);
  // The joint update of several one-chunk contents (the voter's joint rule, docs/wm.md): their
  // mean value Q = mean over codes of one_hot_value(code) is the critic's value of one action,
  // delta = target - Q, and each content's conjunctive weight moves by its step size (alpha, or
  // its visit-decayed value, visits counted) times delta; the state and bias weights stay. With
  // one code it moves that content's weight as learn_one_hot does. Semi-gradient TD(0) on a
  // linear critic whose features are the contents present, each step normalised by their
  // number (for a one-step episode TD is the Widrow-Hoff rule, Sutton 1988). Codes must be
  // distinct (InputError otherwise, or off range, or empty). Returns delta.
  double learn_one_hot_mean(const std::vector<int>& codes, double target,
                            const std::vector<double>& weights = {});

  const std::vector<Chunk>& contents() const { return contents_; }
  int episode_time() const { return time_; }
  // Episodes started so far (start_episode calls; saved with the memory).
  uint64_t episodes() const { return episodes_; }
  // The test prior (docs/wm.md): with visit_decay each conjunctive weight is a running mean of
  // its rewards with k = 1/alpha - 1 pseudo-visits at its initial value w0; this re-expresses
  // every one with the prior p instead, w <- w + k (p - w0) / (k + n) (a weight never visited:
  // p), and sets init_mean = p, init_spread = 0. After optimistic training, a content without
  // evidence then no longer outranks one with it. InputError without visit_decay or with alpha
  // outside (0, 1] (call it before freezing).
  void rebase_prior(double p);
  // The exploration probability of a tick now: epsilon, or its decayed value when
  // epsilon_halflife > 0.
  double current_epsilon() const;
  // visit_decay: how often the weight (global index, as weight()) was part of an updated
  // input while alpha > 0; 0 when visit_decay is off.
  uint64_t visits(uint64_t global) const;
  // The step size the next update of that weight would use (alpha, or its decayed value).
  double step_size(uint64_t global) const;

  // ---- the critic ----
  // Global weight index: [0, S) state, [S, S+U) conjunctive (U = (C+1)^W), then C+1 OR
  // weights, then the bias.
  uint64_t num_weights() const { return S_ + U_ + (C_ + 1) + 1; }
  double weight(uint64_t global) const;
  void set_weight(uint64_t global, double value);
  uint64_t conj_offset() const { return S_; }
  uint64_t or_offset() const { return S_ + U_; }
  uint64_t bias_index() const { return S_ + U_ + C_ + 1; }
  // Conjunctive unit of per-slot codes (size W; code C = empty), slot 0 most significant.
  uint64_t conj_unit(const std::vector<int>& slot_codes) const;
  std::vector<int> slot_codes_of(uint64_t unit) const;
  // The initial value of a weight (deterministic from seed and index).
  double initial_weight(uint64_t global) const;

  // The full input vector x (num_weights() - 1 values, bias excluded) of a content given as
  // chunks in slots 0..k-1 (k <= W). The reference (slow) path; tests use it.
  std::vector<double> input_vector(const std::vector<Chunk>& slots,
                                   const std::vector<double>& state) const;
  // V(x) = w . x + b for a full input vector.
  double value_of_input(const std::vector<double>& x) const;

  // The greedy choice a tick would make now (no exploration, nothing changed): pool indices
  // (candidates, then the contents) for slots 0..k-1, the argmax of V with ties to the first
  // content in enumeration order. exhaustive = true evaluates every distinct type tuple (the
  // plain enumeration); false is the pruned search tick() uses. Both give the same choice;
  // tests check it. considered (optional): the contents evaluated.
  std::vector<int> greedy_choice(const std::vector<Chunk>& candidates, bool exhaustive = false,
                                 uint64_t* considered = nullptr) const;

  // ---- inspection ----
  // The k largest conjunctive weights that learning has changed, largest first.
  std::vector<CodeWeight> top_codes(size_t k) const;
  std::string format_top_codes(size_t k) const;
  // State, OR and bias weights and the changed conjunctive weights, one row each.
  std::string format_weights(size_t max_conj_rows = 50) const;
  // Conjunctive units whose weight differs from its initial value (ascending).
  std::vector<uint64_t> changed_units() const;

  // ---- the stored form (model/persist.hpp) ----
  StoredMemory stored() const;
  // Checks every field (options, every shape against them, finite weights, units in range and
  // ascending, one name per feature, visit counts) and makes the memory; messages name
  // where + field.
  static WorkingMemory from_stored(const StoredMemory& s, const std::string& where);
  // Whether a learning change with state to store is on (then the HDF5 form is version 2).
  bool has_learning_changes() const;

 private:
  // The visit-decayed step alpha / (1 + m alpha) of a weight updated m times before (step_size
  // and td_update share it).
  double decayed_alpha(uint64_t earlier_visits) const;
  struct Input {  // a sparse input vector: global index -> value (bias included)
    std::vector<std::pair<uint64_t, double>> entries;
  };
  struct SlotCode {  // sparse code of one occupied slot (last element 0)
    int hot = -1;    // >= 0: one-hot feature index
    std::vector<std::pair<int, double>> nz;  // non-zero features (general path)
  };

  double conj_weight(uint64_t unit) const;
  void add_conj_weight(uint64_t unit, double delta);
  void set_conj_weight(uint64_t unit, double value);  // exactly value; the search bounds kept
  double value_of(const Input& x) const;
  Input make_input(const std::vector<const SlotCode*>& slots, bool start_unit) const;
  Input content_input(const std::vector<Chunk>& slots, const std::string& what) const;
  Input one_hot_input(int code, const std::string& what) const;
  double learn_input(const Input& x, double target);
  void td_update(double delta);
  void absorb(const Input& x_prev, double target_minus_value_sign);
  SlotCode code_of(const Chunk& c, const std::string& what) const;
  // Selection over a pool given by its slot codes (see greedy_choice).
  std::vector<int> choose(const std::vector<SlotCode>& codes, bool exhaustive,
                          uint64_t* considered) const;
  // The pruned search of choose() for one-hot pools, over groups of equal hot index.
  std::vector<int> choose_hot_pruned(const std::vector<std::vector<int>>& members,
                                     const std::vector<int>& hot, const std::vector<double>& orw,
                                     int kmax, uint64_t* considered) const;
  // Upper bound of every conjunctive weight whose unit starts with the prefix p (codes of
  // slots 0..d-1); *learned = whether some weight under it may differ from its initial value.
  double prefix_bound(int d, uint64_t p, bool* learned) const;
  void build_init_tree();  // init_tree_ for the sparse store
  void build_max_tree();   // max_tree_ for the dense store
  void raise_learned_max(uint64_t unit, double v);  // learned_max_ over the unit's prefixes (sparse store)

  Options opt_;
  uint64_t S_ = 0, C_ = 0, W_ = 0, U_ = 0;
  std::vector<uint64_t> pow_;         // (C+1)^i
  std::vector<uint64_t> empty_tail_;  // unit offset of i trailing empty slots
  std::vector<double> small_w_;       // state, OR, bias weights (S + C + 2)
  double start_unit_w_ = 0.0;         // separate_start_unit's weight
  bool dense_ = true;
  std::vector<double> conj_dense_;
  UnitMap conj_sparse_;
  // Search bounds (no effect on what is computed). Dense store: max_tree_[j][p] = the largest
  // conjunctive weight whose unit / (C+1)^j == p (j = 1..W; max_tree_[0] unused). Sparse
  // store: learned_max_[d] maps a prefix of d slot codes to the largest value any changed
  // weight under it has had (d = 0..W-1); unchanged weights are at most init_max_.
  std::vector<std::vector<double>> max_tree_;
  std::vector<UnitMap> learned_max_;
  double init_max_ = 0.0;
  // Sparse store, when (C+1)^W is small enough to scan once at construction: init_tree_[j][p]
  // bounds (rounded up to float) the initial weights of the units with unit / (C+1)^j == p,
  // for j = init_level_..W (empty below init_level_).
  std::vector<std::vector<float>> init_tree_;
  uint64_t init_level_ = 0;
  std::vector<std::string> feature_names_;

  std::vector<Chunk> contents_;
  std::vector<SlotCode> content_codes_;
  std::vector<double> state_;
  Input prev_;  // x_{t-1}
  bool has_prev_ = false;
  double kept_reward_ = 0.0;
  uint64_t episodes_ = 0;
  // visit_decay: visit counts of the small weights (state, OR, bias, then the start unit) and
  // of the conjunctive units visited (unit -> count).
  std::vector<double> small_visits_;
  UnitMap conj_visits_;
  void count_visits(const Input& x);
  std::unordered_map<uint64_t, double> trace_;
  int time_ = 0;
  util::Rng rng_;
};

}  // namespace wmscene::wm

#include "wm/working_memory.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

#include "util/error.hpp"

namespace wmscene::wm {

using util::InputError;

// ---------------------------------------------------------------------------------------------
double& UnitMap::at_or_insert(uint64_t key, double init) {
  if ((n_ + 1) * 2 > keys_.size()) grow();
  size_t i = slot(key);
  for (;; i = (i + 1) & mask_) {
    if (keys_[i] == key) return vals_[i];
    if (keys_[i] == kEmpty) break;
  }
  keys_[i] = key;
  vals_[i] = init;
  ++n_;
  return vals_[i];
}

void UnitMap::grow() {
  std::vector<uint64_t> old_k = std::move(keys_);
  std::vector<double> old_v = std::move(vals_);
  const size_t cap = std::max<size_t>(16, old_k.size() * 2);
  keys_.assign(cap, kEmpty);
  vals_.assign(cap, 0.0);
  mask_ = cap - 1;
  n_ = 0;
  for (size_t i = 0; i < old_k.size(); ++i)
    if (old_k[i] != kEmpty) at_or_insert(old_k[i], old_v[i]);
}

// ---------------------------------------------------------------------------------------------
std::string to_string(OrCode c) {
  switch (c) {
    case OrCode::kNone: return "none";
    case OrCode::kMax: return "max";
    case OrCode::kNoisyOr: return "noisy-or";
  }
  return "none";
}

OrCode or_code_from_string(const std::string& s, const std::string& what) {
  if (s == "none") return OrCode::kNone;
  if (s == "max") return OrCode::kMax;
  if (s == "noisy-or") return OrCode::kNoisyOr;
  throw InputError(what + ": '" + s + "' is not none, max or noisy-or");
}

std::string to_string(Mode m) { return m == Mode::kReliable ? "reliable" : "faithful"; }

Mode mode_from_string(const std::string& s, const std::string& what) {
  if (s == "faithful") return Mode::kFaithful;
  if (s == "reliable") return Mode::kReliable;
  throw InputError(what + ": '" + s + "' is not faithful or reliable");
}

namespace {
bool finite(double v) { return std::isfinite(v); }

// (C+1)^W or 0 when it exceeds 2^62.
uint64_t units_or_zero(int c, int w) {
  if (c < 1 || w < 1) return 0;
  uint64_t u = 1;
  for (int i = 0; i < w; ++i) {
    if (u > (uint64_t(1) << 62) / uint64_t(c + 1)) return 0;
    u *= uint64_t(c + 1);
  }
  return u;
}

uint64_t mix(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
}  // namespace

uint64_t Options::conj_units() const { return units_or_zero(chunk_size, capacity); }

namespace {
// The values of the learning changes in each mode (docs/wm.md "Modes and learning changes";
// the reliable set is the one docs/results/wm-learning.md measures best).
struct LearningSet {
  bool separate_start_unit, signed_reward, visit_decay, freeze_shared;
  double lambda, epsilon, epsilon_halflife;
};
constexpr LearningSet kFaithfulSet{false, false, false, false, 0.0, 0.0, 0.0};
constexpr LearningSet kReliableSet{true, false, true, true, 0.0, 0.0, 0.0};
constexpr double kFaithfulInitMean = 0.25;  // the paper's starting weights
// Reliable: optimistic initial values at most the largest reward (1), init_mean = 1 - spread,
// so that a content rewarded 1 every time it was chosen ends above every untried one.
double reliable_init_mean(const Options& o) { return 1.0 - o.init_spread; }

double init_of(const Options& o, Mode m) {
  return m == Mode::kReliable ? reliable_init_mean(o) : kFaithfulInitMean;
}

bool holds(const Options& o, Mode m) {
  const LearningSet& l = m == Mode::kReliable ? kReliableSet : kFaithfulSet;
  // epsilon is part of a mode only with a schedule (the faithful mode is run at 0 and 0.05).
  return o.separate_start_unit == l.separate_start_unit && o.signed_reward == l.signed_reward &&
         o.visit_decay == l.visit_decay && o.freeze_shared == l.freeze_shared &&
         o.init_mean == init_of(o, m) && o.lambda == l.lambda &&
         o.epsilon_halflife == l.epsilon_halflife && (l.epsilon_halflife == 0 || o.epsilon == l.epsilon);
}
}  // namespace

void Options::set_mode(Mode m) {
  const LearningSet& l = m == Mode::kReliable ? kReliableSet : kFaithfulSet;
  separate_start_unit = l.separate_start_unit;
  signed_reward = l.signed_reward;
  visit_decay = l.visit_decay;
  freeze_shared = l.freeze_shared;
  init_mean = init_of(*this, m);
  lambda = l.lambda;
  epsilon = l.epsilon;
  epsilon_halflife = l.epsilon_halflife;
}

std::string Options::mode() const {
  if (holds(*this, Mode::kFaithful)) return "faithful";
  if (holds(*this, Mode::kReliable)) return "reliable";
  return "custom";
}

void Options::Check() const {
  util::require(capacity >= 1 && capacity <= 10, "wm.capacity",
                std::to_string(capacity) + " is not in 1..10");
  util::require(chunk_size >= 1, "wm.chunk_size", "must be at least 1");
  util::require(state_size >= 0, "wm.state_size", "must not be negative");
  util::require(conj_units() != 0, "wm.capacity",
                "(chunk_size + 1)^capacity exceeds 2^62 conjunctive units");
  util::require(finite(alpha) && alpha >= 0, "wm.alpha", "must be finite and >= 0");
  util::require(finite(gamma) && gamma >= 0 && gamma <= 1, "wm.gamma", "must be in [0, 1]");
  util::require(finite(lambda) && lambda >= 0 && lambda <= 1, "wm.lambda", "must be in [0, 1]");
  util::require(finite(epsilon) && epsilon >= 0 && epsilon <= 1, "wm.epsilon",
                "is a probability, must be in [0, 1]");
  util::require(finite(init_mean), "wm.init_mean", "must be finite");
  util::require(finite(init_spread) && init_spread >= 0, "wm.init_spread",
                "must be finite and >= 0");
  util::require(finite(epsilon_halflife) && epsilon_halflife >= 0, "wm.epsilon_halflife",
                "must be finite and >= 0 (0 = constant epsilon)");
}

Chunk Chunk::one_hot(const std::string& type, int chunk_size, int hot, int64_t tag) {
  util::require(hot >= 0 && hot < chunk_size, "chunk '" + type + "'",
                "hot index " + std::to_string(hot) + " outside 0.." +
                    std::to_string(chunk_size - 1));
  Chunk c;
  c.type = type;
  c.features.assign(static_cast<size_t>(chunk_size), 0.0);
  c.features[static_cast<size_t>(hot)] = 1.0;
  c.tag = tag;
  return c;
}

// ---------------------------------------------------------------------------------------------
uint64_t content_count(int n, int capacity) {
  uint64_t total = 0, perm = 1;
  for (int k = 0; k <= std::min(n, capacity); ++k) {
    total += perm;
    perm *= uint64_t(n - k);
  }
  return total;
}

std::vector<int> content_at(int n, int capacity, uint64_t r) {
  uint64_t perm = 1;
  int k = 0;
  for (; k <= std::min(n, capacity); ++k) {
    if (r < perm) break;
    r -= perm;
    perm *= uint64_t(n - k);
  }
  util::require(k <= std::min(n, capacity), "content_at", "index beyond the content count");
  std::vector<int> slots(static_cast<size_t>(k));
  std::vector<int> avail(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) avail[size_t(i)] = i;
  // perm = n!/(n-k)!; slot k-1 is the most significant digit (radix n), then k-2 (n-1), ...
  uint64_t block = perm;
  for (int j = k - 1, left = n; j >= 0; --j, --left) {
    block /= uint64_t(left);
    const size_t d = static_cast<size_t>(r / block);
    r %= block;
    slots[size_t(j)] = avail[d];
    avail.erase(avail.begin() + static_cast<long>(d));
  }
  return slots;
}

// ---------------------------------------------------------------------------------------------
WorkingMemory::WorkingMemory(const Options& options) : opt_(options), rng_(options.seed) {
  opt_.Check();
  S_ = uint64_t(opt_.state_size);
  C_ = uint64_t(opt_.chunk_size);
  W_ = uint64_t(opt_.capacity);
  U_ = opt_.conj_units();
  pow_.assign(W_ + 1, 1);
  for (size_t i = 1; i <= W_; ++i) pow_[i] = pow_[i - 1] * (C_ + 1);
  empty_tail_.assign(W_ + 1, 0);
  for (size_t i = 1; i <= W_; ++i) empty_tail_[i] = empty_tail_[i - 1] * (C_ + 1) + C_;
  small_w_.resize(S_ + C_ + 2);
  for (uint64_t i = 0; i < S_; ++i) small_w_[i] = initial_weight(i);
  for (uint64_t i = 0; i < C_ + 2; ++i) small_w_[S_ + i] = initial_weight(S_ + U_ + i);
  if (opt_.freeze_shared) {  // the state weights and the bias: 0, fixed
    for (uint64_t i = 0; i < S_; ++i) small_w_[i] = 0.0;
    small_w_[S_ + C_ + 1] = 0.0;
  }
  start_unit_w_ = initial_weight(num_weights());
  dense_ = U_ <= opt_.dense_limit;
  // One ulp above m + spread: no initial weight exceeds it, with or without a fused multiply-add.
  init_max_ = std::nextafter(opt_.init_mean + opt_.init_spread,
                             std::numeric_limits<double>::infinity());
  if (dense_) {
    conj_dense_.resize(U_);
    for (uint64_t u = 0; u < U_; ++u) conj_dense_[u] = initial_weight(S_ + u);
    build_max_tree();
  } else {
    learned_max_.resize(W_);
    build_init_tree();
  }
  state_.assign(S_, 0.0);
  if (opt_.visit_decay) small_visits_.assign(small_w_.size() + 1, 0.0);
}

void WorkingMemory::build_max_tree() {
  max_tree_.assign(W_ + 1, {});
  for (size_t j = 1; j <= W_; ++j) {
    const std::vector<double>& below = j == 1 ? conj_dense_ : max_tree_[j - 1];
    std::vector<double>& level = max_tree_[j];
    level.resize(U_ / pow_[j]);
    for (uint64_t p = 0; p < level.size(); ++p) {
      double mx = below[p * (C_ + 1)];
      for (uint64_t c = 1; c <= C_; ++c) mx = std::max(mx, below[p * (C_ + 1) + c]);
      level[p] = mx;
    }
  }
}

void WorkingMemory::rebase_prior(double p) {
  util::require(finite(p), "wm prior", "must be finite");
  util::require(opt_.visit_decay, "wm prior", "needs visit_decay (the weights as running means)");
  util::require(opt_.alpha > 0 && opt_.alpha <= 1, "wm prior", "needs the training alpha, in (0, 1]");
  const double k = 1.0 / opt_.alpha - 1.0;  // the initial value's pseudo-visits
  // w = (k w0 + sum r) / (k + n)  ->  (k p + sum r) / (k + n); no visit: p.
  auto rebased = [&](uint64_t u, double w) {
    const double* v = conj_visits_.find(u);
    const double n = v ? *v : 0.0;
    return n == 0 ? p : w + k * (p - initial_weight(S_ + u)) / (k + n);
  };
  if (dense_) {
    for (uint64_t u = 0; u < U_; ++u) conj_dense_[u] = rebased(u, conj_dense_[u]);
  } else {
    // The stored weights and the visited ones (a visit that left a weight unchanged stores
    // nothing), each rebased from its value now.
    std::vector<std::pair<uint64_t, double>> changed;
    conj_sparse_.for_each([&](uint64_t u, double w) { changed.emplace_back(u, rebased(u, w)); });
    conj_visits_.for_each([&](uint64_t u, double) {
      if (!conj_sparse_.find(u)) changed.emplace_back(u, rebased(u, conj_weight(u)));
    });
    for (auto& [u, w] : changed) conj_sparse_.at_or_insert(u, w) = w;
  }
  // Every weight not stored now starts at p: the memory is one that began there.
  opt_.init_mean = p;
  opt_.init_spread = 0.0;
  init_max_ = std::nextafter(p, std::numeric_limits<double>::infinity());
  if (dense_) {
    build_max_tree();
  } else {
    learned_max_.assign(W_, UnitMap{});
    conj_sparse_.for_each([&](uint64_t u, double w) { raise_learned_max(u, w); });
    build_init_tree();
  }
}

double WorkingMemory::current_epsilon() const {
  if (opt_.epsilon_halflife <= 0) return opt_.epsilon;
  const double t = episodes_ > 0 ? double(episodes_ - 1) : 0.0;
  return opt_.epsilon * opt_.epsilon_halflife / (opt_.epsilon_halflife + t);
}

uint64_t WorkingMemory::visits(uint64_t g) const {
  util::require(g <= num_weights(), "wm visits",
                "weight index " + std::to_string(g) + " out of range");
  if (!opt_.visit_decay) return 0;
  if (g >= S_ && g < S_ + U_) {
    const double* v = conj_visits_.find(g - S_);
    return v ? uint64_t(*v) : 0;
  }
  return uint64_t(small_visits_[g < S_ ? g : g - U_]);
}

double WorkingMemory::step_size(uint64_t g) const {
  if (!opt_.visit_decay) return opt_.alpha;
  // The next update counts as a visit: n = visits + 1.
  return opt_.alpha / (1.0 + double(visits(g)) * opt_.alpha);
}

void WorkingMemory::count_visits(const Input& x) {
  for (auto& e : x.entries) {
    const uint64_t g = e.first;
    if (g >= S_ && g < S_ + U_)
      conj_visits_.at_or_insert(g - S_, 0.0) += 1.0;
    else
      small_visits_[g < S_ ? g : g - U_] += 1.0;
  }
}

double WorkingMemory::initial_weight(uint64_t global) const {
  const uint64_t z = mix(opt_.seed * 0x9E3779B97F4A7C15ULL + mix(global + 0x632BE59BD9B4E019ULL));
  const double u = static_cast<double>(z >> 11) * 0x1.0p-53;
  return opt_.init_mean + opt_.init_spread * (2.0 * u - 1.0);
}

void WorkingMemory::set_alpha(double a) {
  util::require(finite(a) && a >= 0, "wm.alpha", "must be finite and >= 0");
  opt_.alpha = a;
}
void WorkingMemory::set_epsilon(double e) {
  util::require(finite(e) && e >= 0 && e <= 1, "wm.epsilon", "must be in [0, 1]");
  opt_.epsilon = e;
}
void WorkingMemory::set_feature_names(const std::vector<std::string>& names) {
  util::require(names.size() == C_, "wm.feature_names",
                "has " + std::to_string(names.size()) + " names, chunk_size is " +
                    std::to_string(C_));
  feature_names_ = names;
}
void WorkingMemory::set_reward(double r) {
  util::require(finite(r), "reward", "must be finite");
  kept_reward_ = r;
}

double WorkingMemory::conj_weight(uint64_t unit) const {
  if (dense_) return conj_dense_[unit];
  const double* v = conj_sparse_.find(unit);
  return v ? *v : initial_weight(S_ + unit);
}
void WorkingMemory::add_conj_weight(uint64_t unit, double delta) {
  if (dense_) {
    conj_dense_[unit] += delta;
    // Refresh the maxima above the unit, stopping where a level does not change.
    for (size_t j = 1; j <= W_; ++j) {
      const std::vector<double>& below = j == 1 ? conj_dense_ : max_tree_[j - 1];
      const uint64_t p = unit / pow_[j];
      double mx = below[p * (C_ + 1)];
      for (uint64_t c = 1; c <= C_; ++c) mx = std::max(mx, below[p * (C_ + 1) + c]);
      if (mx == max_tree_[j][p]) break;
      max_tree_[j][p] = mx;
    }
  } else {
    double& w = conj_sparse_.at_or_insert(unit, initial_weight(S_ + unit));
    w += delta;
    raise_learned_max(unit, w);
  }
}
void WorkingMemory::raise_learned_max(uint64_t unit, double v) {
  for (size_t d = 0; d < W_; ++d) {
    double& mx = learned_max_[d].at_or_insert(unit / pow_[W_ - d], -std::numeric_limits<double>::infinity());
    mx = std::max(mx, v);
  }
}

namespace {
// Largest sparse store scanned for the initial-weight bounds, and the most entries of their
// finest level.
constexpr uint64_t kInitScanLimit = uint64_t(1) << 28;
constexpr uint64_t kInitLevelEntries = uint64_t(1) << 22;
float round_up(double v) {
  float f = static_cast<float>(v);
  if (static_cast<double>(f) < v) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}
}  // namespace

void WorkingMemory::build_init_tree() {
  init_tree_.clear();
  init_level_ = 0;
  if (U_ > kInitScanLimit) return;
  uint64_t L = 1;
  while (L < W_ && U_ / pow_[L] > kInitLevelEntries) ++L;
  init_level_ = L;
  init_tree_.resize(W_ + 1);
  const uint64_t block = pow_[L];
  std::vector<float>& fine = init_tree_[L];
  fine.resize(U_ / block);
  for (uint64_t p = 0; p < fine.size(); ++p) {
    const uint64_t first = S_ + p * block;
    double mx = -std::numeric_limits<double>::infinity();
    for (uint64_t i = 0; i < block; ++i) mx = std::max(mx, initial_weight(first + i));
    fine[p] = round_up(mx);
  }
  for (uint64_t j = L + 1; j <= W_; ++j) {
    const std::vector<float>& below = init_tree_[j - 1];
    std::vector<float>& level = init_tree_[j];
    level.resize(U_ / pow_[j]);
    for (uint64_t p = 0; p < level.size(); ++p) {
      float mx = below[p * (C_ + 1)];
      for (uint64_t c = 1; c <= C_; ++c) mx = std::max(mx, below[p * (C_ + 1) + c]);
      level[p] = mx;
    }
  }
}

double WorkingMemory::prefix_bound(int d, uint64_t p, bool* learned) const {
  if (dense_) {
    *learned = true;
    return d == int(W_) ? conj_dense_[p] : max_tree_[W_ - uint64_t(d)][p];
  }
  const double* mx = d == int(W_) ? conj_sparse_.find(p) : learned_max_[size_t(d)].find(p);
  *learned = mx != nullptr;
  const uint64_t j = W_ - uint64_t(d);
  const double init = init_level_ && j >= init_level_ ? double(init_tree_[j][p]) : init_max_;
  return mx ? std::max(*mx, init) : init;
}

double WorkingMemory::weight(uint64_t g) const {
  if (g < S_) return small_w_[g];
  if (g < S_ + U_) return conj_weight(g - S_);
  if (g <= bias_index()) return small_w_[S_ + (g - S_ - U_)];
  if (g == num_weights()) return start_unit_w_;
  throw InputError("wm weight index " + std::to_string(g) + " out of range");
}
void WorkingMemory::set_weight(uint64_t g, double value) {
  util::require(finite(value), "wm weight", "must be finite");
  if (g < S_)
    small_w_[g] = value;
  else if (g < S_ + U_)
    add_conj_weight(g - S_, value - conj_weight(g - S_));
  else if (g <= bias_index())
    small_w_[S_ + (g - S_ - U_)] = value;
  else if (g == num_weights())
    start_unit_w_ = value;
  else
    throw InputError("wm weight index " + std::to_string(g) + " out of range");
}

uint64_t WorkingMemory::conj_unit(const std::vector<int>& codes) const {
  util::require(codes.size() == W_, "conj_unit", "needs one code per slot");
  uint64_t u = 0;
  for (int c : codes) {
    util::require(c >= 0 && uint64_t(c) <= C_, "conj_unit", "code outside 0..C");
    u = u * (C_ + 1) + uint64_t(c);
  }
  return u;
}
std::vector<int> WorkingMemory::slot_codes_of(uint64_t unit) const {
  std::vector<int> codes(W_);
  for (size_t j = W_; j-- > 0;) {
    codes[j] = static_cast<int>(unit % (C_ + 1));
    unit /= (C_ + 1);
  }
  return codes;
}

WorkingMemory::SlotCode WorkingMemory::code_of(const Chunk& c, const std::string& what) const {
  if (c.features.size() != C_)
    throw InputError(what + ": chunk '" + c.type + "' has " + std::to_string(c.features.size()) +
                     " features, chunk_size is " + std::to_string(C_));
  SlotCode s;
  int ones = 0;
  for (size_t i = 0; i < C_; ++i) {
    const double v = c.features[i];
    if (!(finite(v) && v >= 0 && v <= 1))
      throw InputError(what + ": chunk '" + c.type + "' feature " + std::to_string(i) +
                       " not in [0, 1]");
    if (v != 0) s.nz.emplace_back(static_cast<int>(i), v);
    if (v == 1) ++ones;
  }
  if (s.nz.size() == 1 && ones == 1) s.hot = s.nz[0].first;
  return s;
}

WorkingMemory::Input WorkingMemory::make_input(const std::vector<const SlotCode*>& slots,
                                               bool start_unit) const {
  Input x;
  for (uint64_t i = 0; i < S_; ++i)
    if (state_[i] != 0) x.entries.emplace_back(i, state_[i]);
  const size_t k = slots.size();
  if (start_unit) {
    x.entries.emplace_back(num_weights(), 1.0);
  } else {
    // Outer product of the slot codes: recurse over the supports.
    std::vector<std::pair<uint64_t, double>> terms{{0, 1.0}};
    for (size_t j = 0; j < W_; ++j) {
      std::vector<std::pair<uint64_t, double>> next;
      if (j >= k) {
        for (auto& t : terms) next.emplace_back(t.first * (C_ + 1) + C_, t.second);
      } else {
        for (auto& t : terms)
          for (auto& f : slots[j]->nz)
            next.emplace_back(t.first * (C_ + 1) + uint64_t(f.first), t.second * f.second);
      }
      terms.swap(next);
    }
    for (auto& t : terms) x.entries.emplace_back(S_ + t.first, t.second);
  }
  if (opt_.or_code != OrCode::kNone && k > 0) {
    std::vector<double> orv(C_, opt_.or_code == OrCode::kMax ? 0.0 : 1.0);
    for (size_t j = 0; j < k; ++j) {
      std::vector<double> v(C_, 0.0);
      for (auto& f : slots[j]->nz) v[size_t(f.first)] = f.second;
      for (size_t i = 0; i < C_; ++i)
        orv[i] = opt_.or_code == OrCode::kMax ? std::max(orv[i], v[i]) : orv[i] * (1.0 - v[i]);
    }
    for (size_t i = 0; i < C_; ++i) {
      const double o = opt_.or_code == OrCode::kMax ? orv[i] : 1.0 - orv[i];
      if (o != 0) x.entries.emplace_back(or_offset() + i, o);
    }
  }
  x.entries.emplace_back(bias_index(), 1.0);
  return x;
}

double WorkingMemory::value_of(const Input& x) const {
  double v = 0;
  for (auto& e : x.entries) v += weight(e.first) * e.second;
  return v;
}

void WorkingMemory::absorb(const Input& x_prev, double delta) {
  const double decay = opt_.gamma * opt_.lambda;
  if (decay == 0)
    trace_.clear();
  else
    for (auto& t : trace_) t.second *= decay;
  for (auto& e : x_prev.entries) trace_[e.first] += e.second;
  if (opt_.visit_decay && opt_.alpha > 0) count_visits(x_prev);
  td_update(delta);
}

void WorkingMemory::td_update(double delta) {
  const double step = opt_.alpha * delta;
  if (step == 0) return;
  for (auto& t : trace_) {
    const uint64_t g = t.first;
    if (opt_.freeze_shared && (g < S_ || g == bias_index())) continue;
    // visit_decay: alpha / (1 + (n - 1) alpha) with n = this weight's visits (this one included).
    const double n = double(std::max<uint64_t>(visits(g), 1));
    const double d = opt_.visit_decay ? opt_.alpha / (1.0 + (n - 1.0) * opt_.alpha) * delta * t.second
                                      : step * t.second;
    if (g < S_)
      small_w_[g] += d;
    else if (g < S_ + U_)
      add_conj_weight(g - S_, d);
    else if (g <= bias_index())
      small_w_[S_ + (g - S_ - U_)] += d;
    else
      start_unit_w_ += d;
  }
}

void WorkingMemory::start_episode(const std::vector<double>& state, double reward,
                                  bool clear_contents) {
  util::require(state.empty() || state.size() == S_, "state",
                "has " + std::to_string(state.size()) + " values, state_size is " +
                    std::to_string(S_));
  for (double v : state) util::require(finite(v), "state", "values must be finite");
  util::require(finite(reward), "reward", "must be finite");
  if (has_prev_) absorb(prev_, kept_reward_ - value_of(prev_));
  trace_.clear();
  time_ = 0;
  ++episodes_;
  state_ = state.empty() ? std::vector<double>(S_, 0.0) : state;
  kept_reward_ = reward;
  if (clear_contents) {
    contents_.clear();
    content_codes_.clear();
  }
  std::vector<const SlotCode*> slots;
  for (auto& c : content_codes_) slots.push_back(&c);
  prev_ = make_input(slots, opt_.separate_start_unit);
  has_prev_ = true;
}

void WorkingMemory::end_episode() {
  if (has_prev_) absorb(prev_, kept_reward_ - value_of(prev_));
  trace_.clear();
  time_ = 0;
  has_prev_ = false;
  kept_reward_ = 0.0;
}

TickResult WorkingMemory::tick(const std::vector<Chunk>& candidates,
                               const std::vector<double>& state, bool learn) {
  static const std::string kCandidate = "tick candidate";
  if (!state.empty()) {
    util::require(state.size() == S_, "state",
                  "has " + std::to_string(state.size()) + " values, state_size is " +
                      std::to_string(S_));
    for (double v : state) util::require(finite(v), "state", "values must be finite");
    state_ = state;
  }
  // The pool: candidates first, then the current contents.
  std::vector<const Chunk*> pool;
  std::vector<SlotCode> codes;
  pool.reserve(candidates.size() + contents_.size());
  codes.reserve(candidates.size() + contents_.size());
  for (size_t i = 0; i < candidates.size(); ++i) {
    pool.push_back(&candidates[i]);
    codes.push_back(code_of(candidates[i], kCandidate));
  }
  for (size_t i = 0; i < contents_.size(); ++i) {
    pool.push_back(&contents_[i]);
    codes.push_back(content_codes_[i]);
  }
  const int n = static_cast<int>(pool.size());

  TickResult res;
  std::vector<int> chosen;
  const double epsilon = current_epsilon();
  if (epsilon > 0 && rng_.uniform() < epsilon) {
    chosen = content_at(n, static_cast<int>(W_), rng_.below(content_count(n, int(W_))));
    res.explored = true;
    res.contents_considered = 1;
  } else {
    chosen = choose(codes, false, &res.contents_considered);
  }

  // Release what was not chosen; the chosen chunks fill slots 0..k-1.
  std::vector<Chunk> new_contents;
  std::vector<SlotCode> new_codes;
  for (int i : chosen) {
    new_contents.push_back(*pool[size_t(i)]);
    new_codes.push_back(codes[size_t(i)]);
  }
  contents_ = std::move(new_contents);
  content_codes_ = std::move(new_codes);
  std::vector<const SlotCode*> slots;
  for (auto& c : content_codes_) slots.push_back(&c);
  Input x = make_input(slots, false);
  res.chosen = chosen;
  res.value = value_of(x);
  if (learn && has_prev_) {
    res.delta = kept_reward_ + opt_.gamma * res.value - value_of(prev_);
    absorb(prev_, res.delta);
  }
  prev_ = std::move(x);
  has_prev_ = true;
  ++time_;
  return res;
}

std::vector<int> WorkingMemory::greedy_choice(const std::vector<Chunk>& candidates,
                                              bool exhaustive, uint64_t* considered) const {
  std::vector<SlotCode> codes;
  codes.reserve(candidates.size() + contents_.size());
  for (auto& c : candidates) codes.push_back(code_of(c, "greedy_choice candidate"));
  for (auto& c : content_codes_) codes.push_back(c);
  uint64_t n = 0;
  auto r = choose(codes, exhaustive, &n);
  if (considered) *considered = n;
  return r;
}

std::vector<int> WorkingMemory::choose(const std::vector<SlotCode>& codes, bool exhaustive,
                                       uint64_t* considered_out) const {
  const int n = static_cast<int>(codes.size());
  const int kmax = std::min<int>(n, static_cast<int>(W_));
  // Group pool chunks with equal codes: equal codes give equal values, so the distinct
  // group tuples under the multiplicities cover every value.
  std::vector<std::vector<int>> members;  // pool indices per group, ascending
  bool all_hot = true;
  for (int i = 0; i < n; ++i) all_hot = all_hot && codes[size_t(i)].hot >= 0;
  if (all_hot) {  // group by the hot index
    std::vector<int> by_hot(C_, -1);
    for (int i = 0; i < n; ++i) {
      int& g = by_hot[size_t(codes[size_t(i)].hot)];
      if (g < 0) {
        g = static_cast<int>(members.size());
        members.emplace_back();
      }
      members[size_t(g)].push_back(i);
    }
  } else {
    std::map<std::vector<std::pair<int, double>>, int> seen;
    for (int i = 0; i < n; ++i) {
      auto it = seen.find(codes[size_t(i)].nz);
      if (it == seen.end()) {
        it = seen.emplace(codes[size_t(i)].nz, static_cast<int>(members.size())).first;
        members.emplace_back();
      }
      members[size_t(it->second)].push_back(i);
    }
  }
  const size_t G = members.size();
  std::vector<int> left(G);
  for (size_t g = 0; g < G; ++g) left[g] = static_cast<int>(members[g].size());
  std::vector<int> hot(G);
  std::vector<double> orw(G, 0.0);
  for (size_t g = 0; g < G; ++g) {
    hot[g] = codes[size_t(members[g][0])].hot;
    if (all_hot) orw[g] = small_w_[S_ + uint64_t(hot[g])];
  }
  if (all_hot && !exhaustive) return choose_hot_pruned(members, hot, orw, kmax, considered_out);
  const bool use_or = opt_.or_code != OrCode::kNone;

  // First chunk tuple of a group tuple in enumeration order, as its comparison key.
  auto first_key = [&](const std::vector<int>& gt, std::vector<int>& key) {
    key.assign(1, static_cast<int>(gt.size()));
    std::vector<size_t> used(G, 0);
    for (size_t j = gt.size(); j-- > 0;) key.push_back(members[size_t(gt[j])][used[size_t(gt[j])]++]);
  };
  double best = -std::numeric_limits<double>::infinity();
  std::vector<int> best_gt, cur, key_a, key_b;
  uint64_t considered = 0;
  auto offer = [&](double v) {
    ++considered;
    if (v > best) {
      best = v;
      best_gt = cur;
    } else if (v == best) {
      first_key(cur, key_a);
      first_key(best_gt, key_b);
      if (key_a < key_b) best_gt = cur;
    }
  };
  if (all_hot) {
    // Fast path: one weight lookup per content; OR part = sum of OR weights of the
    // distinct hot indices (groups are distinct hot indices here).
    cur.reserve(W_);
    auto dfs = [&](auto&& self, int depth, uint64_t prefix, double or_sum) -> void {
      const uint64_t unit = prefix * pow_[W_ - uint64_t(depth)] + empty_tail_[W_ - uint64_t(depth)];
      offer(conj_weight(unit) + or_sum);
      if (depth == kmax) return;
      for (size_t g = 0; g < G; ++g) {
        if (left[g] == 0) continue;
        const bool first_use = left[g] == static_cast<int>(members[g].size());
        --left[g];
        cur.push_back(static_cast<int>(g));
        self(self, depth + 1, prefix * (C_ + 1) + uint64_t(hot[g]),
             or_sum + (use_or && first_use ? orw[g] : 0.0));
        cur.pop_back();
        ++left[g];
      }
    };
    dfs(dfs, 0, 0, 0.0);
  } else {
    // General features: the value of each distinct group tuple from its sparse input.
    auto dfs = [&](auto&& self, int depth) -> void {
      std::vector<const SlotCode*> slots;
      for (int g : cur) slots.push_back(&codes[size_t(members[size_t(g)][0])]);
      offer(value_of(make_input(slots, false)));
      if (depth == kmax) return;
      for (size_t g = 0; g < G; ++g) {
        if (left[g] == 0) continue;
        --left[g];
        cur.push_back(static_cast<int>(g));
        self(self, depth + 1);
        cur.pop_back();
        ++left[g];
      }
    };
    dfs(dfs, 0);
  }
  first_key(best_gt, key_a);
  std::vector<int> chosen(key_a.rbegin(), key_a.rend() - 1);  // slots 0..k-1
  *considered_out = considered;
  return chosen;
}

// Branch and bound over the same group tuples as the plain enumeration of choose(): a subtree
// (every content extending a prefix) is skipped when an upper bound of its values is below the
// best value found, so only contents that cannot win or tie are left out. The values offered
// are computed exactly as in the plain enumeration (the same weight plus the same OR sum, added
// in the same order), and ties are resolved by the enumeration-order key, so the choice does
// not depend on the visiting order (children are visited best bound first).
std::vector<int> WorkingMemory::choose_hot_pruned(const std::vector<std::vector<int>>& members,
                                                  const std::vector<int>& hot,
                                                  const std::vector<double>& orw, int kmax,
                                                  uint64_t* considered_out) const {
  const size_t G = members.size();
  const bool use_or = opt_.or_code != OrCode::kNone;
  const uint64_t R = C_ + 1;
  std::vector<int> left(G), size(G), used(G, 0);
  for (size_t g = 0; g < G; ++g) left[g] = size[g] = static_cast<int>(members[g].size());
  // The largest OR addend (an OR weight, or 0 for a group already used).
  double or_pos = 0.0;
  if (use_or)
    for (size_t g = 0; g < G; ++g) or_pos = std::max(or_pos, orw[g]);
  // Floating-point addition is monotone, so adding or_pos r times bounds every OR sum of r
  // more slots computed from or_sum.
  auto or_upper = [&](double or_sum, int r) {
    if (use_or)
      for (; r > 0; --r) or_sum += or_pos;
    return or_sum;
  };

  double best = -std::numeric_limits<double>::infinity();
  int best_k = 0;
  std::vector<int> best_gt(W_ + 1), cur(W_ + 1), key_a(W_ + 1), key_b(W_ + 1);
  uint64_t considered = 0;
  // key[i] = pool index in slot k-1-i of the first chunk tuple of the group tuple gt.
  auto first_key = [&](const std::vector<int>& gt, int k, std::vector<int>& key) {
    for (int j = k - 1, i = 0; j >= 0; --j, ++i) {
      const size_t g = size_t(gt[size_t(j)]);
      key[size_t(i)] = members[g][size_t(used[g]++)];
    }
    for (int j = 0; j < k; ++j) used[size_t(gt[size_t(j)])] = 0;
  };
  auto offer = [&](double v, int k) {
    ++considered;
    if (v > best) {
      best = v;
      best_k = k;
      std::copy(cur.begin(), cur.begin() + k, best_gt.begin());
    } else if (v == best && k <= best_k) {
      bool less = k < best_k;
      if (!less) {
        first_key(cur, k, key_a);
        first_key(best_gt, k, key_b);
        less = std::lexicographical_compare(key_a.begin(), key_a.begin() + k, key_b.begin(),
                                            key_b.begin() + k);
      }
      if (less) {
        best_k = k;
        std::copy(cur.begin(), cur.begin() + k, best_gt.begin());
      }
    }
  };
  auto weight_at = [&](uint64_t unit, bool learned) {
    return learned ? conj_weight(unit) : initial_weight(S_ + unit);
  };
  struct Child {
    double bound, or_sum;
    int g;
    bool learned;
  };
  std::vector<uint64_t> leaf_unit(G);
  std::vector<double> leaf_or(G), leaf_w(G);
  std::vector<int> leaf_g(G);
  std::vector<std::vector<Child>> children(W_ + 1);
  for (auto& c : children) c.reserve(G);

  // learned: whether some weight under the prefix p may have changed (always for dense).
  auto visit = [&](auto&& self, int d, uint64_t p, double or_sum, bool learned) -> void {
    const uint64_t tail = W_ - uint64_t(d);
    offer(weight_at(p * pow_[tail] + empty_tail_[tail], learned) + or_sum, d);
    if (d == kmax) return;
    if (d + 1 == kmax) {  // the children are leaves: evaluate them directly
      const uint64_t t1 = tail - 1, base = p * R;
      size_t m = 0;
      for (size_t g = 0; g < G; ++g) {
        if (left[g] == 0) continue;
        leaf_unit[m] = S_ + (base + uint64_t(hot[g])) * pow_[t1] + empty_tail_[t1];
        leaf_or[m] = or_sum + (use_or && left[g] == size[g] ? orw[g] : 0.0);
        leaf_g[m++] = static_cast<int>(g);
      }
      if (learned)
        for (size_t i = 0; i < m; ++i) leaf_w[i] = weight(leaf_unit[i]);
      else  // a plain loop over the initial weights (vectorised)
        for (size_t i = 0; i < m; ++i) leaf_w[i] = initial_weight(leaf_unit[i]);
      considered += m;
      for (size_t i = 0; i < m; ++i) {
        const double v = leaf_w[i] + leaf_or[i];
        if (v < best) continue;
        cur[size_t(d)] = leaf_g[i];
        --considered;  // offer counts it again
        offer(v, d + 1);
      }
      return;
    }
    std::vector<Child>& ch = children[size_t(d)];
    ch.clear();
    for (size_t g = 0; g < G; ++g) {
      if (left[g] == 0) continue;
      const uint64_t pc = p * R + uint64_t(hot[g]);
      const double oc = or_sum + (use_or && left[g] == size[g] ? orw[g] : 0.0);
      bool lc = false;
      const double nb = prefix_bound(d + 1, pc, &lc);
      const double b = nb + or_upper(oc, kmax - d - 1);
      if (b < best) continue;
      ch.push_back({b, oc, static_cast<int>(g), lc});
    }
    std::sort(ch.begin(), ch.end(), [](const Child& a, const Child& b) {
      return a.bound > b.bound || (a.bound == b.bound && a.g < b.g);
    });
    for (size_t i = 0; i < ch.size(); ++i) {
      const Child c = ch[i];  // copy: deeper levels use their own vectors, but be plain
      if (c.bound < best) break;
      --left[size_t(c.g)];
      cur[size_t(d)] = c.g;
      self(self, d + 1, p * R + uint64_t(hot[size_t(c.g)]), c.or_sum, c.learned);
      ++left[size_t(c.g)];
    }
  };
  bool root_learned = false;
  prefix_bound(0, 0, &root_learned);
  visit(visit, 0, 0, 0.0, root_learned);

  first_key(best_gt, best_k, key_a);
  std::vector<int> chosen(static_cast<size_t>(best_k));
  for (int i = 0; i < best_k; ++i) chosen[size_t(best_k - 1 - i)] = key_a[size_t(i)];
  *considered_out = considered;
  return chosen;
}

std::vector<double> WorkingMemory::input_vector(const std::vector<Chunk>& slots,
                                                const std::vector<double>& state) const {
  util::require(slots.size() <= W_, "input_vector", "more slots than the capacity");
  util::require(state.size() == S_, "input_vector", "state size differs from state_size");
  std::vector<double> x(S_ + U_ + C_ + 1, 0.0);
  for (size_t i = 0; i < S_; ++i) x[i] = state[i];
  std::vector<std::vector<double>> code(W_, std::vector<double>(C_ + 1, 0.0));
  for (size_t j = 0; j < W_; ++j) {
    if (j < slots.size()) {
      util::require(slots[j].features.size() == C_, "input_vector", "chunk size differs");
      for (size_t i = 0; i < C_; ++i) code[j][i] = slots[j].features[i];
    } else {
      code[j][C_] = 1.0;
    }
  }
  for (uint64_t u = 0; u < U_; ++u) {  // the full tensor product, slot 0 most significant
    double p = 1.0;
    uint64_t rest = u;
    for (size_t j = W_; j-- > 0;) {
      p *= code[j][rest % (C_ + 1)];
      rest /= (C_ + 1);
    }
    x[S_ + u] = p;
  }
  if (opt_.or_code != OrCode::kNone && !slots.empty()) {
    for (size_t i = 0; i <= C_; ++i) {
      double o = opt_.or_code == OrCode::kMax ? 0.0 : 1.0;
      for (size_t j = 0; j < slots.size(); ++j)
        o = opt_.or_code == OrCode::kMax ? std::max(o, code[j][i]) : o * (1.0 - code[j][i]);
      x[S_ + U_ + i] = opt_.or_code == OrCode::kMax ? o : 1.0 - o;
    }
  }
  return x;
}

double WorkingMemory::value_of_input(const std::vector<double>& x) const {
  util::require(x.size() == num_weights() - 1, "value_of_input", "input size differs");
  double v = weight(bias_index());
  for (size_t i = 0; i < x.size(); ++i)
    if (x[i] != 0) v += weight(i) * x[i];
  return v;
}

// ---------------------------------------------------------------------------------------------
std::vector<uint64_t> WorkingMemory::changed_units() const {
  std::vector<uint64_t> out;
  if (dense_) {
    for (uint64_t u = 0; u < U_; ++u)
      if (conj_dense_[u] != initial_weight(S_ + u)) out.push_back(u);
  } else {
    conj_sparse_.for_each([&](uint64_t u, double v) {
      if (v != initial_weight(S_ + u)) out.push_back(u);
    });
    std::sort(out.begin(), out.end());
  }
  return out;
}

std::vector<CodeWeight> WorkingMemory::top_codes(size_t k) const {
  std::vector<CodeWeight> all;
  for (uint64_t u : changed_units()) {
    CodeWeight c;
    c.unit = u;
    c.slot_codes = slot_codes_of(u);
    for (int code : c.slot_codes)
      c.names.push_back(uint64_t(code) == C_ ? "Empty"
                        : feature_names_.empty() ? "f" + std::to_string(code)
                                                 : feature_names_[size_t(code)]);
    c.weight = conj_weight(u);
    all.push_back(std::move(c));
  }
  std::stable_sort(all.begin(), all.end(),
                   [](const CodeWeight& a, const CodeWeight& b) { return a.weight > b.weight; });
  if (all.size() > k) all.resize(k);
  return all;
}

std::string WorkingMemory::format_top_codes(size_t k) const {
  std::ostringstream os;
  os << "rank  weight     slots (0.." << W_ - 1 << ")\n";
  size_t r = 1;
  for (auto& c : top_codes(k)) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%-5zu %-10.6f", r++, c.weight);
    os << buf;
    for (size_t j = 0; j < c.names.size(); ++j) os << (j ? ", " : " ") << c.names[j];
    os << "\n";
  }
  return os.str();
}

std::string WorkingMemory::format_weights(size_t max_conj_rows) const {
  std::ostringstream os;
  char buf[96];
  os << "part   index  name                      weight\n";
  for (uint64_t i = 0; i < S_; ++i) {
    std::snprintf(buf, sizeof buf, "state  %-6llu %-25s %.6f\n", (unsigned long long)i,
                  ("s" + std::to_string(i)).c_str(), small_w_[i]);
    os << buf;
  }
  for (uint64_t i = 0; i <= C_; ++i) {
    const std::string name = i == C_ ? "Empty"
                             : feature_names_.empty() ? "f" + std::to_string(i)
                                                      : feature_names_[i];
    std::snprintf(buf, sizeof buf, "or     %-6llu %-25s %.6f\n", (unsigned long long)i,
                  name.c_str(), small_w_[S_ + i]);
    os << buf;
  }
  std::snprintf(buf, sizeof buf, "bias   -      %-25s %.6f\n", "", small_w_[S_ + C_ + 1]);
  os << buf;
  const auto changed = changed_units();
  size_t rows = 0;
  for (uint64_t u : changed) {
    if (rows++ == max_conj_rows) {
      os << "conj   ... " << changed.size() - max_conj_rows << " more changed units\n";
      break;
    }
    std::string names;
    for (int code : slot_codes_of(u)) {
      if (!names.empty()) names += ",";
      names += uint64_t(code) == C_ ? "Empty"
               : feature_names_.empty() ? "f" + std::to_string(code)
                                        : feature_names_[size_t(code)];
    }
    std::snprintf(buf, sizeof buf, "conj   %-6llu ", (unsigned long long)u);
    os << buf << names << "  " << conj_weight(u) << "\n";
  }
  os << "(" << U_ - changed.size() << " conjunctive units at their initial value)\n";
  return os.str();
}

// ---------------------------------------------------------------------------------------------
bool WorkingMemory::has_learning_changes() const {
  return opt_.signed_reward || opt_.epsilon_halflife > 0 || opt_.visit_decay || opt_.freeze_shared;
}

StoredMemory WorkingMemory::stored() const {
  StoredMemory s;
  s.options = opt_;
  s.state_weights.assign(small_w_.begin(), small_w_.begin() + long(S_));
  s.or_weights.assign(small_w_.begin() + long(S_), small_w_.begin() + long(S_ + C_ + 1));
  s.bias = {small_w_[S_ + C_ + 1], start_unit_w_};
  s.conj_units = changed_units();
  for (uint64_t u : s.conj_units) s.conj_weights.push_back(conj_weight(u));
  if (!feature_names_.empty()) s.feature_names = feature_names_;
  s.episodes = episodes_;
  if (opt_.visit_decay) {
    s.small_visits = small_visits_;
    std::vector<std::pair<uint64_t, double>> v;
    conj_visits_.for_each([&](uint64_t u, double n) { v.emplace_back(u, n); });
    std::sort(v.begin(), v.end());
    for (auto& e : v) {
      s.visit_units.push_back(e.first);
      s.visit_counts.push_back(e.second);
    }
  }
  return s;
}

namespace {
void require_finite(const std::vector<double>& v, const std::string& what) {
  for (size_t i = 0; i < v.size(); ++i)
    util::require(std::isfinite(v[i]), what, "value " + std::to_string(i) + " is not finite");
}
// A stored memory may not make the loader allocate more dense conjunctive weights than this
// (128 MiB; the default dense_limit is 2^21): a hostile model must not exhaust memory.
constexpr uint64_t kMaxStoredDense = uint64_t(1) << 24;
}  // namespace

WorkingMemory WorkingMemory::from_stored(const StoredMemory& s, const std::string& where) {
  const Options& o = s.options;
  const std::vector<double>& st = s.state_weights;
  const std::vector<double>& orw = s.or_weights;
  const std::vector<double>& bias = s.bias;
  const std::vector<uint64_t>& units = s.conj_units;
  const std::vector<double>& vals = s.conj_weights;
  try {
    o.Check();
  } catch (const InputError& e) {
    throw InputError(where + ": " + e.what());
  }
  // Shapes before the memory is made: its size follows the options, these follow the data.
  auto shape = [&](const std::vector<double>& v, uint64_t n, const char* name) {
    util::require(v.size() == n, where + " " + name,
                  "has " + std::to_string(v.size()) + " values, expected " + std::to_string(n));
  };
  shape(st, uint64_t(o.state_size), "state_weights");
  shape(orw, uint64_t(o.chunk_size) + 1, "or_weights");
  shape(bias, 2, "bias");
  shape(vals, units.size(), "conj_weights");
  util::require(!(o.conj_units() <= o.dense_limit && o.conj_units() > kMaxStoredDense), where + " dense_limit",
                "a dense store of " + std::to_string(o.conj_units()) + " conjunctive weights is larger than " +
                    std::to_string(kMaxStoredDense));
  require_finite(st, where + " state_weights");
  require_finite(orw, where + " or_weights");
  require_finite(bias, where + " bias");
  require_finite(vals, where + " conj_weights");
  WorkingMemory wm(o);
  for (size_t i = 0; i < units.size(); ++i) {
    util::require(units[i] < wm.U_, where + " conj_units",
                  "unit " + std::to_string(units[i]) + " >= (chunk_size+1)^capacity");
    util::require(i == 0 || units[i] > units[i - 1], where + " conj_units",
                  "not strictly ascending at " + std::to_string(i));
  }
  for (size_t i = 0; i < st.size(); ++i) wm.small_w_[i] = st[i];
  for (size_t i = 0; i < orw.size(); ++i) wm.small_w_[wm.S_ + i] = orw[i];
  wm.small_w_[wm.S_ + wm.C_ + 1] = bias[0];
  wm.start_unit_w_ = bias[1];
  for (size_t i = 0; i < units.size(); ++i)
    wm.add_conj_weight(units[i], vals[i] - wm.conj_weight(units[i]));
  if (s.feature_names) {
    util::require(s.feature_names->size() == wm.C_, where + " feature_names",
                  "has " + std::to_string(s.feature_names->size()) + " names, chunk_size is " +
                      std::to_string(wm.C_));
    wm.feature_names_ = *s.feature_names;
  }
  wm.episodes_ = s.episodes;
  auto count_ok = [](double n) {
    return finite(n) && n >= 0 && n <= 0x1.0p53 && n == std::floor(n);
  };
  if (o.visit_decay) {
    util::require(s.small_visits.size() == wm.small_visits_.size(), where + " small_visits",
                  "has " + std::to_string(s.small_visits.size()) + " values, expected " +
                      std::to_string(wm.small_visits_.size()));
    for (size_t i = 0; i < s.small_visits.size(); ++i)
      util::require(count_ok(s.small_visits[i]), where + " small_visits",
                    "value " + std::to_string(i) + " is not a count");
    util::require(s.visit_counts.size() == s.visit_units.size(), where + " visit_counts",
                  "has " + std::to_string(s.visit_counts.size()) + " values, visit_units " +
                      std::to_string(s.visit_units.size()));
    for (size_t i = 0; i < s.visit_units.size(); ++i) {
      util::require(s.visit_units[i] < wm.U_, where + " visit_units",
                    "unit " + std::to_string(s.visit_units[i]) + " >= (chunk_size+1)^capacity");
      util::require(i == 0 || s.visit_units[i] > s.visit_units[i - 1], where + " visit_units",
                    "not strictly ascending at " + std::to_string(i));
      util::require(count_ok(s.visit_counts[i]), where + " visit_counts",
                    "value " + std::to_string(i) + " is not a count");
    }
    wm.small_visits_ = s.small_visits;
    for (size_t i = 0; i < s.visit_units.size(); ++i)
      wm.conj_visits_.at_or_insert(s.visit_units[i], 0.0) = s.visit_counts[i];
  } else {
    util::require(s.small_visits.empty() && s.visit_units.empty() && s.visit_counts.empty(),
                  where + " visit counts", "stored without visit_decay");
  }
  return wm;
}

}  // namespace wmscene::wm

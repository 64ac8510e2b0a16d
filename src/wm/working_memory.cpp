// The memory's construction, its weight store (dense array or map of the changed weights, with
// the bounds the search prunes by), the test prior, the visit counts and the stored form. The
// TD updates and tick() are in td.cpp, the selection in search.cpp, the listings in format.cpp.
#include "wm/working_memory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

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

namespace {
bool finite(double v) { return std::isfinite(v); }

uint64_t mix(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}
}  // namespace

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

double WorkingMemory::decayed_alpha(uint64_t earlier_visits) const {
  return opt_.alpha / (1.0 + double(earlier_visits) * opt_.alpha);
}

double WorkingMemory::step_size(uint64_t g) const {
  if (!opt_.visit_decay) return opt_.alpha;
  return decayed_alpha(visits(g));  // the next update counts as a visit: n = visits + 1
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
  set_conj_weight(unit, conj_weight(unit) + delta);
}
void WorkingMemory::set_conj_weight(uint64_t unit, double value) {
  if (dense_) {
    double was = conj_dense_[unit], now = value;  // the changed child of the level below
    conj_dense_[unit] = value;
    // Refresh the maxima above the unit, stopping where a level does not change. A level's
    // maximum is rescanned only when its child held it and fell; a child that rises to or above
    // it is the new maximum, and one that neither held nor reaches it changes nothing.
    for (size_t j = 1; j <= W_; ++j) {
      const std::vector<double>& below = j == 1 ? conj_dense_ : max_tree_[j - 1];
      const uint64_t p = unit / pow_[j];
      double& cur = max_tree_[j][p];
      double mx;
      if (now >= cur) {
        mx = now;
      } else if (was < cur) {
        break;
      } else {
        mx = below[p * (C_ + 1)];
        for (uint64_t c = 1; c <= C_; ++c) mx = std::max(mx, below[p * (C_ + 1) + c]);
      }
      if (mx == cur) break;
      was = cur;
      now = mx;
      cur = mx;
    }
  } else {
    double& w = conj_sparse_.at_or_insert(unit, value);
    w = value;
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
    set_conj_weight(g - S_, value);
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
  if (wm.dense_) {  // every weight, then the maxima once (set_conj_weight refreshes them a weight)
    for (size_t i = 0; i < units.size(); ++i) wm.conj_dense_[units[i]] = vals[i];
    wm.build_max_tree();
  } else {
    for (size_t i = 0; i < units.size(); ++i) wm.set_conj_weight(units[i], vals[i]);
  }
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

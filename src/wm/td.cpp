// The TD(lambda) core: the input of a content, its value, the update with its eligibility
// traces, and the episode and tick protocol; the dense reference input of the tests.
#include "wm/working_memory.hpp"

#include <algorithm>
#include <cmath>

#include "util/error.hpp"

namespace wmscene::wm {

using util::InputError;

WorkingMemory::SlotCode WorkingMemory::code_of(const Chunk& c, const std::string& what) const {
  SlotCode s;
  if (c.features.empty()) {  // Chunk::one_hot's
    if (c.hot < 0 || size_t(c.hot) >= C_)
      throw InputError(what + ": chunk '" + c.type + "' has no features and its one-hot index " + std::to_string(c.hot) +
                       " is outside 0.." + std::to_string(C_ - 1));
    s.nz.emplace_back(c.hot, 1.0);
    s.hot = c.hot;
    return s;
  }
  if (c.features.size() != C_)
    throw InputError(what + ": chunk '" + c.type + "' has " + std::to_string(c.features.size()) +
                     " features, chunk_size is " + std::to_string(C_));
  if (c.hot >= 0 && size_t(c.hot) < C_ && c.features[size_t(c.hot)] == 1.0) {  // a true hint
    s.nz.emplace_back(c.hot, 1.0);
    s.hot = c.hot;
    return s;
  }
  int ones = 0;
  for (size_t i = 0; i < C_; ++i) {
    const double v = c.features[i];
    if (!(std::isfinite(v) && v >= 0 && v <= 1))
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
    const double d = opt_.visit_decay ? decayed_alpha(std::max<uint64_t>(visits(g), 1) - 1) * delta * t.second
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
  for (double v : state) util::require(std::isfinite(v), "state", "values must be finite");
  util::require(std::isfinite(reward), "reward", "must be finite");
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
    for (double v : state) util::require(std::isfinite(v), "state", "values must be finite");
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

WorkingMemory::Input WorkingMemory::content_input(const std::vector<Chunk>& slots,
                                                  const std::string& what) const {
  util::require(slots.size() <= W_, what, "more chunks than the capacity");
  std::vector<SlotCode> codes;
  for (auto& c : slots) codes.push_back(code_of(c, what));
  std::vector<const SlotCode*> ptrs;
  for (auto& c : codes) ptrs.push_back(&c);
  return make_input(ptrs, false);
}

double WorkingMemory::content_value(const std::vector<Chunk>& slots) const {
  return value_of(content_input(slots, "content"));
}

WorkingMemory::Input WorkingMemory::one_hot_input(int code, const std::string& what) const {
  util::require(code >= 0 && size_t(code) < C_, what,
                "code " + std::to_string(code) + " outside 0.." + std::to_string(C_ - 1));
  util::require(W_ >= 1, what, "more chunks than the capacity");
  SlotCode c;
  c.hot = code;
  c.nz.emplace_back(code, 1.0);
  return make_input({&c}, false);
}

double WorkingMemory::one_hot_value(int code) const { return value_of(one_hot_input(code, "content")); }

void WorkingMemory::set_one_hot_value(int code, double v) {
  util::require(std::isfinite(v), "one-hot value", "must be finite");
  const Input x = one_hot_input(code, "one-hot value");
  for (auto& e : x.entries)
    if (e.first >= S_ && e.first < S_ + U_) {  // the content's own unit (input 1)
      set_weight(e.first, weight(e.first) + (v - value_of(x)) / e.second);
      return;
    }
  throw util::Error("one-hot value: the content of code " + std::to_string(code) + " has no conjunctive unit");
}

double WorkingMemory::learn_content(const std::vector<Chunk>& slots, double target) {
  return learn_input(content_input(slots, "learned content"), target);
}

double WorkingMemory::learn_one_hot(int code, double target) {
  return learn_input(one_hot_input(code, "learned content"), target);
}

double WorkingMemory::learn_one_hot_mean(const std::vector<int>& codes, double target,
                                         const std::vector<double>& weights) {
  util::require(!codes.empty(), "learned mean", "no content to learn");
  util::require(std::isfinite(target), "learned mean", "target must be finite");
  util::require(weights.empty() || weights.size() == codes.size(), "learned mean",
                std::to_string(weights.size()) + " weights for " + std::to_string(codes.size()) + " contents");
  std::vector<double> p(codes.size(), 1.0 / double(codes.size()));
  if (!weights.empty()) {
    double sum = 0.0;
    for (double w : weights) {
      util::require(std::isfinite(w) && w >= 0.0, "learned mean", "a weight is negative or not finite");
      sum += w;
    }
    util::require(sum > 0.0, "learned mean", "the weights sum to 0");
    for (size_t i = 0; i < p.size(); ++i) p[i] = weights[i] / sum;
  }
  double q = 0.0, p2 = 0.0;  // the weighted mean and the squared norm of p
  std::unordered_map<uint64_t, double> episode_trace;
  episode_trace.swap(trace_);
  Input conj;  // the contents' conjunctive units only
  for (size_t i = 0; i < codes.size(); ++i) {
    const Input x = one_hot_input(codes[i], "learned mean");
    q += p[i] * value_of(x);
    p2 += p[i] * p[i];
    for (auto& e : x.entries)
      if (e.first >= S_ && e.first < S_ + U_) {
        if (trace_.find(e.first) != trace_.end()) {
          trace_.swap(episode_trace);
          throw util::InputError("learned mean: codes must be distinct");
        }
        trace_[e.first] = p[i];
        conj.entries.emplace_back(e.first, p[i]);
      }
  }
  // Normalised: the weighted mean moves by alpha delta (at a constant rate).
  for (auto& t : trace_) t.second /= p2;
  const double delta = target - q;
  if (opt_.visit_decay && opt_.alpha > 0) count_visits(conj);
  td_update(delta);
  trace_.swap(episode_trace);
  return delta;
}

double WorkingMemory::learn_input(const Input& x, double target) {
  util::require(std::isfinite(target), "learned content", "target must be finite");
  const double delta = target - value_of(x);
  // The update runs on x alone: the episode's traces are set aside and put back.
  std::unordered_map<uint64_t, double> episode_trace;
  episode_trace.swap(trace_);
  for (auto& e : x.entries) trace_[e.first] += e.second;
  if (opt_.visit_decay && opt_.alpha > 0) count_visits(x);
  td_update(delta);
  trace_.swap(episode_trace);
  return delta;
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
      const SlotCode c = code_of(slots[j], "input_vector");
      for (const auto& f : c.nz) code[j][size_t(f.first)] = f.second;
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

}  // namespace wmscene::wm

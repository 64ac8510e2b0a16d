// The options of a memory, its learning modes, the names of the OR codes and modes, and
// one-hot chunks.
#include <algorithm>
#include "wm/working_memory.hpp"

#include <cmath>

#include "util/error.hpp"

namespace wmscene::wm {

using util::InputError;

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
  c.tag = tag;
  c.hot = hot;
  return c;
}

int Chunk::first_one() const {
  if (features.empty()) return hot;
  const auto it = std::find(features.begin(), features.end(), 1.0);
  return it == features.end() ? -1 : static_cast<int>(it - features.begin());
}

}  // namespace wmscene::wm

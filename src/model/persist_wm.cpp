// The working memory and the voter as HDF5 groups and in the wire form (persist.hpp).
#include <cerrno>
#include <cstdlib>

#include "model/persist.hpp"
#include "util/error.hpp"
#include "util/h5.hpp"

namespace wmscene::model {

namespace h5 = util::h5;

namespace {
uint64_t parse_u64(const std::string& s, const std::string& what) {
  util::require(!s.empty() && s.size() <= 20 && s.find_first_not_of("0123456789") == std::string::npos,
                what, "'" + s + "' is not an unsigned integer");
  errno = 0;
  const unsigned long long v = std::strtoull(s.c_str(), nullptr, 10);
  util::require(errno == 0, what, "'" + s + "' out of range");
  return v;
}
}  // namespace

// ---- the working memory ---------------------------------------------------------------------
void save_memory(hid_t group, const wm::WorkingMemory& m) {
  const wm::StoredMemory s = m.stored();
  const wm::Options& o = s.options;
  h5::write_attr(group, "format", std::string("wmscene-wm"));
  // Version 1 (the toolkit's fields only) unless a learning change is on, so a faithful memory
  // is stored exactly as before the changes existed.
  const bool v2 = m.has_learning_changes();
  h5::write_attr(group, "format_version", int64_t(v2 ? 2 : 1));
  h5::write_attr(group, "capacity", int64_t(o.capacity));
  h5::write_attr(group, "chunk_size", int64_t(o.chunk_size));
  h5::write_attr(group, "state_size", int64_t(o.state_size));
  h5::write_attr(group, "or_code", wm::to_string(o.or_code));
  h5::write_attr(group, "alpha", o.alpha);
  h5::write_attr(group, "gamma", o.gamma);
  h5::write_attr(group, "lambda", o.lambda);
  h5::write_attr(group, "epsilon", o.epsilon);
  h5::write_attr(group, "init_mean", o.init_mean);
  h5::write_attr(group, "init_spread", o.init_spread);
  // As a decimal string: the seed is 64-bit unsigned.
  h5::write_attr(group, "seed", std::to_string(o.seed));
  h5::write_attr(group, "separate_start_unit", int64_t(o.separate_start_unit ? 1 : 0));
  h5::write_attr(group, "dense_limit", std::to_string(o.dense_limit));
  h5::write(group, "state_weights", s.state_weights);
  h5::write(group, "or_weights", s.or_weights);
  h5::write(group, "bias", s.bias);
  h5::write(group, "conj_units", s.conj_units);
  h5::write(group, "conj_weights", s.conj_weights);
  if (s.feature_names) h5::write_strings(group, "feature_names", *s.feature_names);
  if (v2) {
    h5::write_attr(group, "signed_reward", int64_t(o.signed_reward ? 1 : 0));
    h5::write_attr(group, "epsilon_halflife", o.epsilon_halflife);
    h5::write_attr(group, "visit_decay", int64_t(o.visit_decay ? 1 : 0));
    h5::write_attr(group, "freeze_shared", int64_t(o.freeze_shared ? 1 : 0));
    h5::write_attr(group, "episodes", std::to_string(s.episodes));
    if (o.visit_decay) {
      h5::write(group, "small_visits", s.small_visits);
      h5::write(group, "visit_units", s.visit_units);
      h5::write(group, "visit_counts", s.visit_counts);
    }
  }
}

wm::WorkingMemory load_memory(hid_t group, const std::string& where) {
  const std::string fmt = h5::read_attr_string(group, "format", where);
  util::require(fmt == "wmscene-wm", where + " format", "'" + fmt + "' is not wmscene-wm");
  const int64_t ver = h5::read_attr_int(group, "format_version", where);
  util::require(ver == 1 || ver == 2, where + " format_version",
                std::to_string(ver) + " is not 1 or 2");
  wm::StoredMemory s;
  wm::Options& o = s.options;
  auto int_attr = [&](const char* name, int64_t lo, int64_t hi) {
    const int64_t v = h5::read_attr_int(group, name, where);
    util::require(v >= lo && v <= hi, where + " " + name,
                  std::to_string(v) + " not in " + std::to_string(lo) + ".." + std::to_string(hi));
    return static_cast<int>(v);
  };
  o.capacity = int_attr("capacity", 1, 10);
  o.chunk_size = int_attr("chunk_size", 1, 1 << 30);
  o.state_size = int_attr("state_size", 0, 1 << 30);
  o.or_code = wm::or_code_from_string(h5::read_attr_string(group, "or_code", where), where + " or_code");
  o.alpha = h5::read_attr_double(group, "alpha", where);
  o.gamma = h5::read_attr_double(group, "gamma", where);
  o.lambda = h5::read_attr_double(group, "lambda", where);
  o.epsilon = h5::read_attr_double(group, "epsilon", where);
  o.init_mean = h5::read_attr_double(group, "init_mean", where);
  o.init_spread = h5::read_attr_double(group, "init_spread", where);
  o.seed = parse_u64(h5::read_attr_string(group, "seed", where), where + " seed");
  o.separate_start_unit = int_attr("separate_start_unit", 0, 1) == 1;
  o.dense_limit = parse_u64(h5::read_attr_string(group, "dense_limit", where), where + " dense_limit");
  s.state_weights = h5::read<double>(group, "state_weights", where, {hsize_t(o.state_size)});
  s.or_weights = h5::read<double>(group, "or_weights", where, {hsize_t(o.chunk_size) + 1});
  s.bias = h5::read<double>(group, "bias", where, {2});
  std::vector<hsize_t> dims;
  s.conj_units = h5::read<uint64_t>(group, "conj_units", where, {h5::kAny}, &dims);
  s.conj_weights = h5::read<double>(group, "conj_weights", where, {dims[0]});
  if (h5::has(group, "feature_names")) s.feature_names = h5::read_strings(group, "feature_names", where);
  if (ver == 2) {
    o.signed_reward = int_attr("signed_reward", 0, 1) == 1;
    o.epsilon_halflife = h5::read_attr_double(group, "epsilon_halflife", where);
    o.visit_decay = int_attr("visit_decay", 0, 1) == 1;
    o.freeze_shared = int_attr("freeze_shared", 0, 1) == 1;
    s.episodes = parse_u64(h5::read_attr_string(group, "episodes", where), where + " episodes");
    if (o.visit_decay) {
      s.small_visits = h5::read<double>(group, "small_visits", where, {h5::kAny});
      std::vector<hsize_t> vd;
      s.visit_units = h5::read<uint64_t>(group, "visit_units", where, {h5::kAny}, &vd);
      s.visit_counts = h5::read<double>(group, "visit_counts", where, {vd[0]});
    }
  }
  return wm::WorkingMemory::from_stored(s, where);
}

// The wire form: one list of fields for both directions (IO = wire::Writer with a const
// StoredMemory, or wire::Reader); the OR code travels as its enumerator, checked on reading.
namespace {
template <class IO, class S>
void memory_fields(IO& io, S& s, const std::string& where) {
  auto& o = s.options;
  io(o.capacity);
  io(o.chunk_size);
  io(o.state_size);
  if constexpr (IO::kReading) {
    int32_t or_code = 0;
    io(or_code);
    util::require(or_code >= 0 && or_code <= static_cast<int32_t>(wm::OrCode::kNoisyOr), where + " or_code",
                  std::to_string(or_code) + " is not an OR code");
    o.or_code = static_cast<wm::OrCode>(or_code);
  } else {
    io(static_cast<int32_t>(o.or_code));
  }
  io(o.alpha);
  io(o.gamma);
  io(o.lambda);
  io(o.epsilon);
  io(o.init_mean);
  io(o.init_spread);
  io(o.seed);
  io(o.separate_start_unit);
  io(o.dense_limit);
  io(o.signed_reward);
  io(o.epsilon_halflife);
  io(o.visit_decay);
  io(o.freeze_shared);
  io(s.state_weights);
  io(s.or_weights);
  io(s.bias);
  io(s.conj_units);
  io(s.conj_weights);
  // A flag, then the names (none when the flag is off).
  if constexpr (IO::kReading) {
    bool has_names = false;
    io(has_names);
    std::vector<std::string> names;
    io(names);
    if (has_names) s.feature_names = std::move(names);
  } else {
    io(s.feature_names.has_value());
    io(s.feature_names ? *s.feature_names : std::vector<std::string>{});
  }
  io(s.episodes);
  io(s.small_visits);
  io(s.visit_units);
  io(s.visit_counts);
}
}  // namespace

void write_memory(util::wire::Writer& w, const wm::WorkingMemory& m) {
  const wm::StoredMemory s = m.stored();
  memory_fields(w, s, "");
}

wm::WorkingMemory read_memory(util::wire::Reader& r, const std::string& where) {
  wm::StoredMemory s;
  memory_fields(r, s, where);
  return wm::WorkingMemory::from_stored(s, where);
}

// ---- the voter ------------------------------------------------------------------------------
void save_voter(hid_t group, const wm::Voter& v) {
  save_memory(group, v.wm());
  h5::write_strings(group, "percepts", v.percepts());
  h5::write_attr(group, "state_value", v.state_value());
  h5::write_attr(group, "vote_rule", wm::to_string(v.rules().rule));
  h5::write_attr(group, "full_information", int64_t(v.rules().full_information ? 1 : 0));
  if (v.rules().margin_threshold != 0.0) h5::write_attr(group, "margin_threshold", v.rules().margin_threshold);
  if (v.rules().frame_mean) h5::write_attr(group, "joint_mean", std::string("frame"));
  const wm::AreaLevels& levels = v.area_levels();
  if (levels.levels > 1) {  // a voter without levels is stored as before
    h5::write_attr(group, "area_levels", int64_t(levels.levels));
    std::vector<double> flat;
    for (auto& c : levels.cuts) flat.insert(flat.end(), c.begin(), c.end());
    h5::write(group, "area_cuts", flat, {hsize_t(levels.cuts.size()), hsize_t(levels.levels - 1)});
  }
}

wm::Voter load_voter(hid_t group, const std::string& where, bool has_rules) {
  wm::WorkingMemory m = load_memory(group, where);
  auto percepts = h5::read_strings(group, "percepts", where);
  const double sv = h5::read_attr_double(group, "state_value", where);
  wm::VoterRules rules;  // without: the paper's
  if (has_rules) {
    rules.rule = wm::vote_rule_from_string(h5::read_attr_string(group, "vote_rule", where), where + " vote_rule");
    const int64_t fi = h5::read_attr_int(group, "full_information", where);
    util::require(fi == 0 || fi == 1, where + " full_information", std::to_string(fi) + " is not 0 or 1");
    rules.full_information = fi == 1;
    if (h5::has_attr(group, "joint_mean")) {  // absent: the mean over the chunks (models before 2026-12-24)
      const std::string mean = h5::read_attr_string(group, "joint_mean", where);
      util::require(mean == "frame" || mean == "chunks", where + " joint_mean", "'" + mean + "' is not frame or chunks");
      rules.frame_mean = mean == "frame";
    }
  }
  if (h5::has_attr(group, "margin_threshold")) {  // absent: 0, the rule as written
    rules.margin_threshold = h5::read_attr_double(group, "margin_threshold", where);
  }
  wm::AreaLevels levels;
  if (h5::has_attr(group, "area_levels")) {
    const int64_t q = h5::read_attr_int(group, "area_levels", where);
    util::require(q >= 2 && q <= 64, where + " area_levels", "must be 2..64");
    levels.levels = int(q);
    const auto flat = h5::read<double>(group, "area_cuts", where, {hsize_t(percepts.size()), hsize_t(q - 1)});
    for (size_t p = 0; p < percepts.size(); ++p)
      levels.cuts.emplace_back(flat.begin() + long(p * size_t(q - 1)), flat.begin() + long((p + 1) * size_t(q - 1)));
  }
  return wm::Voter::from_stored(std::move(m), std::move(percepts), sv, std::move(levels), rules, where);
}

void write_voter(util::wire::Writer& w, const wm::Voter& v) {
  write_memory(w, v.wm());
  w(v.percepts());
  w(v.state_value());
  w(v.area_levels().levels);
  w(v.area_levels().cuts);
  w(static_cast<int32_t>(v.rules().rule));
  w(v.rules().full_information);
  w(v.rules().margin_threshold);
  w(v.rules().frame_mean);
}

wm::Voter read_voter(util::wire::Reader& r, const std::string& where) {
  wm::WorkingMemory m = read_memory(r, where);
  std::vector<std::string> percepts;
  r(percepts);
  double sv = 0;
  r(sv);
  wm::AreaLevels levels;
  r(levels.levels);
  r(levels.cuts);
  int32_t rule = 0;
  r(rule);
  util::require(rule >= int32_t(wm::VoteRule::kCount) && rule <= int32_t(wm::VoteRule::kJoint), where + " vote_rule",
                std::to_string(rule) + " is not a vote rule");
  wm::VoterRules rules;
  rules.rule = static_cast<wm::VoteRule>(rule);
  r(rules.full_information);
  r(rules.margin_threshold);
  r(rules.frame_mean);
  return wm::Voter::from_stored(std::move(m), std::move(percepts), sv, std::move(levels), rules, where);
}

}  // namespace wmscene::model

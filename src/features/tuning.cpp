#include "features/tuning.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"
#include "util/rng.hpp"

namespace wmscene::features {

namespace {

constexpr const char* kFormat = "wmscene-tuning";
constexpr int kFormatVersion = 1;
constexpr size_t kMaxFileBytes = 1 << 20;
constexpr int kMaxDepth = 8;
constexpr size_t kMaxEntries = 1000;
constexpr size_t kMaxKeyChars = 256;

std::string join(const std::vector<int>& v) {
  std::string s;
  for (int x : v) s += (s.empty() ? "" : " ") + std::to_string(x);
  return s;
}

std::string upper(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// Whether a tunable shapes a kernel (its kernel list names it).
bool shapes(const TunableParam& p, const std::string& kernel) {
  std::istringstream names(p.kernel);
  for (std::string k; names >> k;)
    if (k == kernel) return true;
  return false;
}

}  // namespace

const std::vector<TunableParam>& tunables() {
  static const std::vector<TunableParam> table = {
      {"prepare_wg_x", "prepare", &Tuning::prepare_wg_x, {0, 8, 16, 32, 64, 128, 256}, "work-group width in work-items (0: the runtime's choice)"},
      {"prepare_wg_y", "prepare", &Tuning::prepare_wg_y, {1, 2, 4, 8}, "work-group height (> 1 only with a width)"},
      {"prepare_pixels", "prepare", &Tuning::prepare_pixels, {1, 16}, "pixels of a row a work-item computes: 1, or 16 as vectors (three uchar16 loads, the channels deinterleaved, the HSV bin's divisions as corrected float quotients)"},
      {"hist_mem", "hist_windows", &Tuning::hist_mem, {0, 1}, "0: private-memory bitonic sort of LANES windows a work-item; 1: local memory, a work-group a window"},
      {"hist_lanes", "hist_windows", &Tuning::hist_lanes, {1, 2, 4, 8, 16}, "private: windows a work-item (ushortN lanes; NP * LANES * 2 bytes of private memory)"},
      {"hist_wg", "hist_windows", &Tuning::hist_wg, {0, 1, 2, 4, 8, 16, 32, 64, 128, 256}, "private: work-group size (0: the runtime's choice)"},
      {"hist_local_wg", "hist_windows", &Tuning::hist_local_wg, {16, 32, 64, 128, 256}, "local: work-items sorting one window"},
      {"gabor_vec", "gabor_rows gabor_cols", &Tuning::gabor_vec, {4, 8, 16}, "pixels of a row a work-item computes (floatN)"},
      {"gabor_band", "", &Tuning::gabor_band, {0, 16, 32, 64, 128, 256}, "output rows per row/column band: the row pass of a band, then its column pass, so the row planes stay in cache (0: one band)"},
      {"gabor_rows_wg_x", "gabor_rows", &Tuning::gabor_rows_wg_x, {0, 1, 2, 4, 8, 16, 32, 64}, "work-group width in work-items (0: the runtime's choice)"},
      {"gabor_rows_wg_y", "gabor_rows", &Tuning::gabor_rows_wg_y, {1, 2, 4, 8, 16}, "work-group height in rows (> 1 only with a width)"},
      {"gabor_cols_wg_x", "gabor_cols", &Tuning::gabor_cols_wg_x, {0, 1, 2, 4, 8, 16, 32, 64}, "work-group width in work-items (0: the runtime's choice)"},
      {"gabor_cols_wg_y", "gabor_cols", &Tuning::gabor_cols_wg_y, {1, 2, 4, 8, 16}, "work-group height in rows (> 1 only with a width)"},
      {"gabor_cols_rows", "gabor_cols", &Tuning::gabor_cols_rows, {1, 2, 4}, "output rows a work-item computes: a plane row is loaded once for every output its taps reach (TAPS + ROWS - 1 loads instead of ROWS x TAPS)"},
      {"gabor_sums", "gabor_cols window_column_sums window_texture_rows", &Tuning::gabor_sums, {0, 1}, "1: the column pass sums its magnitudes over blocks of gcd(N, M) rows and writes those (1/5 of the magnitude planes at N = 15, M = 10), which the window texture adds up; segment-aware windows, which need every pixel's magnitude, keep 0"},
      {"colsum_vec", "window_column_sums", &Tuning::colsum_vec, {4, 8, 16}, "columns a work-item sums (floatN)"},
      {"colsum_wg_x", "window_column_sums", &Tuning::colsum_wg_x, {0, 4, 8, 16, 32, 64}, "work-group width (0: the runtime's choice)"},
      {"texture_wg", "window_texture window_texture_masked", &Tuning::texture_wg, {0, 16, 32, 64, 128, 256}, "work-group size (0: the runtime's choice)"},
      {"texture_rows", "window_texture_rows", &Tuning::texture_rows, {0, 1, 2, 4}, "0: the window texture in two passes (column sums through memory, then windows); 1, 2, 4: one kernel, that many window rows a work-item over every plane, the column sums in the work-item's scratch row"},
  };
  return table;
}

std::string Tuning::problem() const {
  for (const auto& p : tunables()) {
    const int v = this->*p.field;
    if (!std::binary_search(p.legal.begin(), p.legal.end(), v))
      return std::string(p.name) + " = " + std::to_string(v) + " is not one of " + join(p.legal);
  }
  auto shape = [](const char* name, int x, int y) -> std::string {
    if (x == 0 && y != 1) return std::string(name) + "_y = " + std::to_string(y) + " needs " + name + "_x > 0";
    if (x * y > kMaxTunedGroup)
      return std::string(name) + "_x * " + name + "_y = " + std::to_string(x * y) + " > " + std::to_string(kMaxTunedGroup);
    return "";
  };
  for (const std::string& s : {shape("prepare_wg", prepare_wg_x, prepare_wg_y), shape("gabor_rows_wg", gabor_rows_wg_x, gabor_rows_wg_y),
                               shape("gabor_cols_wg", gabor_cols_wg_x, gabor_cols_wg_y)})
    if (!s.empty()) return s;
  return "";
}

bool Tuning::operator==(const Tuning& o) const {
  for (const auto& p : tunables())
    if (this->*p.field != o.*p.field) return false;
  return true;
}

std::string Tuning::str() const {
  std::string s;
  for (const auto& p : tunables()) s += (s.empty() ? "" : " ") + std::string(p.name) + "=" + std::to_string(this->*p.field);
  return s;
}

std::string tuning_defines(const Tuning& t, const std::string& kernel, bool isolate) {
  // gabor.cl holds the kernels named gabor_*, features.cl the others; a tunable is a define of
  // every file one of its kernels is in.
  auto in_gabor_file = [](const std::string& k) { return k.rfind("gabor_", 0) == 0; };
  const bool gabor_file = in_gabor_file(kernel);
  std::string s;
  for (const auto& p : tunables()) {
    std::istringstream names(p.kernel);
    bool this_file = false;
    for (std::string k; names >> k;) this_file = this_file || in_gabor_file(k) == gabor_file;
    if (!this_file) continue;  // host-only, or the other file's
    s += " -D " + upper(p.name) + "=" + std::to_string(!isolate || shapes(p, kernel) ? t.*p.field : Tuning{}.*p.field);
  }
  return s;
}

std::string DeviceKey::str() const {
  return platform + " / " + device + " / " + driver + " / " + size_class + (cpu.empty() ? "" : " / " + cpu);
}

std::string host_cpu_id() {
  std::ifstream in("/proc/cpuinfo");
  std::string line, vendor, family, model;
  auto value = [](const std::string& l) {
    const auto colon = l.find(':');
    std::string v = colon == std::string::npos ? "" : l.substr(colon + 1);
    v.erase(0, v.find_first_not_of(" \t"));
    return v;
  };
  while (std::getline(in, line) && line.find_first_not_of(" \t") != std::string::npos) {  // the first processor
    const std::string name = line.substr(0, line.find_first_of(":\t"));
    if (name == "vendor_id") vendor = value(line);
    else if (name == "cpu family") family = value(line);
    else if (name == "model") model = value(line);
  }
  if (vendor.empty() || family.empty() || model.empty() || vendor.size() + family.size() + model.size() > 64) return "";
  return vendor + " family " + family + " model " + model;
}

int key_fit(const DeviceKey& entry, const DeviceKey& key, bool any_driver) {
  if (entry.platform != key.platform || entry.device != key.device || entry.size_class != key.size_class) return -1;
  const bool exact_driver = entry.driver == key.driver;
  if (!exact_driver && !(any_driver && entry.driver.empty())) return -1;
  const bool cpu_fits = entry.cpu.empty() || entry.cpu == key.cpu ||
                        (key.cpu.size() > entry.cpu.size() && key.cpu.compare(0, entry.cpu.size(), entry.cpu) == 0 &&
                         key.cpu[entry.cpu.size()] == ' ');
  if (!cpu_fits) return -1;
  return (exact_driver ? 1000 : 0) + static_cast<int>(entry.cpu.size());
}

std::string frame_size_class(int width, int height) {
  const long px = static_cast<long>(width) * height;
  return px <= 320L * 240 ? "small" : px <= 1024L * 768 ? "medium" : "large";
}

std::string default_tuning_path() {
  const char* xdg = std::getenv("XDG_CACHE_HOME");
  if (xdg && *xdg == '/') return std::string(xdg) + "/wmscene/feature-tuning.json";
  const char* home = std::getenv("HOME");
  if (home && *home) return std::string(home) + "/.cache/wmscene/feature-tuning.json";
  return "";
}

namespace {

// Deepest nesting of [ and { outside strings: refused before parsing, so a hostile file
// cannot make the parser or the destructor recurse deeply.
int nesting_depth(const std::string& text) {
  int depth = 0, worst = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '[' || c == '{') worst = std::max(worst, ++depth);
    else if (c == ']' || c == '}') --depth;
  }
  return worst;
}

std::string key_string(const nlohmann::json& e, const char* field, const std::string& where) {
  if (!e.contains(field) || !e[field].is_string()) throw util::InputError(where + "." + field + ": missing or not a string");
  std::string s = e[field].get<std::string>();
  if (s.size() > kMaxKeyChars) throw util::InputError(where + "." + field + ": longer than " + std::to_string(kMaxKeyChars) + " characters");
  return s;
}

TuningEntry parse_entry(const nlohmann::json& e, const std::string& where) {
  if (!e.is_object()) throw util::InputError(where + ": not an object");
  TuningEntry out;
  out.key.platform = key_string(e, "platform", where);
  out.key.device = key_string(e, "device", where);
  out.key.driver = key_string(e, "driver", where);
  out.key.size_class = key_string(e, "size_class", where);
  if (e.contains("cpu")) out.key.cpu = key_string(e, "cpu", where);  // absent (older files): any processor
  if (out.key.size_class != "small" && out.key.size_class != "medium" && out.key.size_class != "large")
    throw util::InputError(where + ".size_class: '" + out.key.size_class + "' is not small, medium or large");
  if (!e.contains("tuning") || !e["tuning"].is_object()) throw util::InputError(where + ".tuning: missing or not an object");
  const auto& t = e["tuning"];
  for (auto it = t.begin(); it != t.end(); ++it) {
    const auto& params = tunables();
    if (std::none_of(params.begin(), params.end(), [&](const TunableParam& p) { return it.key() == p.name; }))
      throw util::InputError(where + ".tuning." + it.key() + ": not a tunable");
  }
  for (const auto& p : tunables()) {
    if (!t.contains(p.name)) continue;  // absent: the default
    const auto& v = t[p.name];
    if (!v.is_number_integer()) throw util::InputError(where + ".tuning." + p.name + ": not an integer");
    const auto x = v.get<int64_t>();
    if (!std::binary_search(p.legal.begin(), p.legal.end(), x))
      throw util::InputError(where + ".tuning." + p.name + ": " + std::to_string(x) + " is not one of " + join(p.legal));
    out.tuning.*p.field = static_cast<int>(x);
  }
  if (const std::string bad = out.tuning.problem(); !bad.empty()) throw util::InputError(where + ".tuning: " + bad);
  for (const char* f : {"tuned_ms", "default_ms"})
    if (e.contains(f) && e[f].is_number()) (f[0] == 't' ? out.tuned_ms : out.default_ms) = e[f].get<double>();
  return out;
}

bool same_key(const DeviceKey& a, const DeviceKey& b) {
  return a.platform == b.platform && a.device == b.device && a.driver == b.driver && a.size_class == b.size_class && a.cpu == b.cpu;
}

// The best-fitting entry of entries for key (key_fit), nullptr when none fits.
const TuningEntry* best_fit(const std::vector<TuningEntry>& entries, const DeviceKey& key, bool any_driver) {
  const TuningEntry* best = nullptr;
  int best_score = -1;
  for (const auto& e : entries) {
    const int f = key_fit(e.key, key, any_driver);
    if (f > best_score && e.tuning.problem().empty()) best = &e, best_score = f;
  }
  return best;
}

}  // namespace

std::vector<TuningEntry> read_tuning_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return {};
  if (const std::string kind = util::special_file_kind(path); !kind.empty()) throw util::InputError(path + ": is " + kind + ", not a tuning file");
  if (static_cast<size_t>(st.st_size) > kMaxFileBytes) throw util::InputError(path + ": larger than 1 MiB, not a tuning file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw util::InputError(path + ": cannot be read");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (text.size() > kMaxFileBytes) throw util::InputError(path + ": larger than 1 MiB, not a tuning file");
  if (nesting_depth(text) > kMaxDepth) throw util::InputError(path + ": nested deeper than " + std::to_string(kMaxDepth) + ", not a tuning file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw util::InputError(path + ": not JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_object() || !j.contains("format") || j["format"] != kFormat)
    throw util::InputError(path + ": format is not \"" + std::string(kFormat) + "\"");
  if (!j.contains("format_version") || j["format_version"] != kFormatVersion)
    throw util::InputError(path + ": format_version is not " + std::to_string(kFormatVersion));
  if (!j.contains("entries") || !j["entries"].is_array()) throw util::InputError(path + ": entries missing or not an array");
  if (j["entries"].size() > kMaxEntries) throw util::InputError(path + ": more than " + std::to_string(kMaxEntries) + " entries");
  std::vector<TuningEntry> out;
  for (size_t i = 0; i < j["entries"].size(); ++i) out.push_back(parse_entry(j["entries"][i], path + ": entries[" + std::to_string(i) + "]"));
  return out;
}

void write_tuning_file(const std::string& path, const std::vector<TuningEntry>& entries) {
  nlohmann::json j = {{"format", kFormat}, {"format_version", kFormatVersion}, {"entries", nlohmann::json::array()}};
  for (const auto& e : entries) {
    nlohmann::json t = nlohmann::json::object();
    for (const auto& p : tunables()) t[p.name] = e.tuning.*p.field;
    nlohmann::json entry = {{"platform", e.key.platform}, {"device", e.key.device}, {"driver", e.key.driver},
                            {"size_class", e.key.size_class}, {"tuning", t}, {"tuned_ms", e.tuned_ms}, {"default_ms", e.default_ms}};
    if (!e.key.cpu.empty()) entry["cpu"] = e.key.cpu;
    j["entries"].push_back(entry);
  }
  const auto slash = path.rfind('/');
  if (slash != std::string::npos && slash > 0) util::make_dirs(path.substr(0, slash));
  util::write_file_atomically(path, j.dump(2) + "\n");
}

void store_tuning(const std::string& path, const TuningEntry& e) {
  std::vector<TuningEntry> entries;
  try {
    entries = read_tuning_file(path);
  } catch (const util::InputError& err) {
    util::log().warn("replacing the malformed tuning file: {}", err.what());
  }
  entries.erase(std::remove_if(entries.begin(), entries.end(), [&](const TuningEntry& x) { return same_key(x.key, e.key); }),
                entries.end());
  entries.push_back(e);
  write_tuning_file(path, entries);
}

TuningLookup lookup_tuning(const DeviceKey& key, const std::string& path) {
  TuningLookup out;
  if (!path.empty()) {
    try {
      const auto entries = read_tuning_file(path);
      if (const TuningEntry* e = best_fit(entries, key, false)) {
        out.tuning = e->tuning;
        out.source = "file " + path;
        return out;
      }
    } catch (const std::exception& err) {
      out.warning = err.what();
    }
  }
  if (const TuningEntry* e = best_fit(shipped_tunings(), key, true)) {
    out.tuning = e->tuning;
    out.source = e->key.cpu.empty() ? "shipped table" : "shipped table, " + e->key.cpu;
  }
  if (!out.warning.empty())
    out.warning = std::string("tuning file ignored, ") + (out.tuned() ? "the shipped table's tuning" : "defaults") + " used: " + out.warning;
  return out;
}

const std::vector<std::string>& tuning_groups() {
  static const std::vector<std::string> groups = {"gabor_vec", "gabor_band", "gabor_rows_wg", "gabor_cols_rows", "gabor_sums", "gabor_cols_wg", "hist_lanes",
                                                  "hist_wg", "hist_local", "texture_rows", "colsum", "texture_wg", "prepare"};
  return groups;
}

std::vector<Tuning> tuning_candidates(const std::string& group, const Tuning& base) {
  std::vector<Tuning> out;
  auto add = [&](const Tuning& t) {
    if (t.problem().empty() && std::find(out.begin(), out.end(), t) == out.end()) out.push_back(t);
  };
  auto vary = [&](int Tuning::*f, std::initializer_list<int> values) {
    for (int v : values) {
      Tuning t = base;
      t.*f = v;
      add(t);
    }
  };
  // Work-group shapes a pruned grid offers: the runtime's choice, rows of x, two 2-D tiles.
  const std::vector<std::pair<int, int>> shapes = {{0, 1}, {4, 1}, {8, 1}, {16, 1}, {32, 1}, {8, 4}, {16, 4}};
  auto vary_shape = [&](int Tuning::*fx, int Tuning::*fy, bool wide) {
    for (auto [x, y] : shapes) {
      Tuning t = base;
      t.*fx = x > 0 && wide ? 2 * x : x, t.*fy = y;
      add(t);
    }
  };
  add(base);
  if (group == "gabor_vec") vary(&Tuning::gabor_vec, {16, 8, 4});
  else if (group == "gabor_band") vary(&Tuning::gabor_band, {0, 32, 64, 128, 256});
  else if (group == "gabor_rows_wg") vary_shape(&Tuning::gabor_rows_wg_x, &Tuning::gabor_rows_wg_y, false);
  else if (group == "gabor_cols_rows") vary(&Tuning::gabor_cols_rows, {1, 2, 4});
  else if (group == "gabor_sums") vary(&Tuning::gabor_sums, {0, 1});
  else if (group == "gabor_cols_wg") vary_shape(&Tuning::gabor_cols_wg_x, &Tuning::gabor_cols_wg_y, false);
  else if (group == "hist_lanes") {
    for (int lanes : {16, 8, 4, 2}) {
      Tuning t = base;
      t.hist_mem = 0, t.hist_lanes = lanes;
      add(t);
    }
  } else if (group == "hist_wg") {
    if (base.hist_mem == 0) vary(&Tuning::hist_wg, {0, 4, 16, 64});
  } else if (group == "hist_local") {
    for (int wg : {64, 256}) {
      Tuning t = base;
      t.hist_mem = 1, t.hist_local_wg = wg;
      add(t);
    }
  } else if (group == "texture_rows") vary(&Tuning::texture_rows, {0, 1, 2, 4});
  else if (group == "colsum") {
    if (base.texture_rows == 0) {  // the fused kernel has no column-sum pass
      vary(&Tuning::colsum_vec, {16, 8, 4});
      vary(&Tuning::colsum_wg_x, {0, 8, 32});
    }
  } else if (group == "texture_wg") vary(&Tuning::texture_wg, {0, 16, 64, 256});
  else if (group == "prepare") {
    vary(&Tuning::prepare_pixels, {16, 1});
    vary_shape(&Tuning::prepare_wg_x, &Tuning::prepare_wg_y, true);
  }
  else throw util::Error("tuning_candidates: unknown group '" + group + "'");
  return out;
}

std::vector<Tuning> tuning_sample(int n, uint64_t seed) {
  std::vector<Tuning> out;
  const auto& params = tunables();
  auto legalise = [](Tuning t) {  // the smallest change that makes a shape legal
    if (t.prepare_wg_x == 0) t.prepare_wg_y = 1;
    if (t.gabor_rows_wg_x == 0) t.gabor_rows_wg_y = 1;
    if (t.gabor_cols_wg_x == 0) t.gabor_cols_wg_y = 1;
    while (t.prepare_wg_x * t.prepare_wg_y > kMaxTunedGroup) t.prepare_wg_y /= 2;
    while (t.gabor_rows_wg_x * t.gabor_rows_wg_y > kMaxTunedGroup) t.gabor_rows_wg_y /= 2;
    while (t.gabor_cols_wg_x * t.gabor_cols_wg_y > kMaxTunedGroup) t.gabor_cols_wg_y /= 2;
    return t;
  };
  for (const auto& p : params)
    for (int v : {p.legal.front(), p.legal.back()}) {
      Tuning t;
      t.*p.field = v;
      // a height needs a width: pair it with the smallest legal width
      if (p.field == &Tuning::prepare_wg_y && t.prepare_wg_y > 1) t.prepare_wg_x = 8;
      if (p.field == &Tuning::gabor_rows_wg_y && t.gabor_rows_wg_y > 1) t.gabor_rows_wg_x = 1;
      if (p.field == &Tuning::gabor_cols_wg_y && t.gabor_cols_wg_y > 1) t.gabor_cols_wg_x = 1;
      if (p.field == &Tuning::hist_local_wg) t.hist_mem = 1;
      t = legalise(t);
      if (t.problem().empty() && std::find(out.begin(), out.end(), t) == out.end()) out.push_back(t);
    }
  util::Rng rng(seed);
  for (int guard = 0; static_cast<int>(out.size()) < n && guard < 100 * n; ++guard) {
    Tuning t;
    for (const auto& p : params) t.*p.field = p.legal[rng.below(p.legal.size())];
    t = legalise(t);
    if (t.problem().empty() && std::find(out.begin(), out.end(), t) == out.end()) out.push_back(t);
  }
  return out;
}

std::string features_difference(const FeatureSet& a, const FeatureSet& b, double tol) {
  if (a.rows() != b.rows()) return "windows " + std::to_string(a.rows()) + " != " + std::to_string(b.rows());
  for (size_t r = 0; r < a.rows(); ++r) {
    const auto ab = a.hist_indptr[r], ae = a.hist_indptr[r + 1], bb = b.hist_indptr[r], be = b.hist_indptr[r + 1];
    bool same = ae - ab == be - bb;
    for (int64_t i = 0; same && i < ae - ab; ++i)
      same = a.hist_indices[ab + i] == b.hist_indices[bb + i] && a.hist_counts[ab + i] == b.hist_counts[bb + i];
    if (!same) return "window " + std::to_string(r) + ": histograms differ";
  }
  if (a.texture.size() != b.texture.size()) return "texture sizes " + std::to_string(a.texture.size()) + " != " + std::to_string(b.texture.size());
  for (size_t i = 0; i < a.texture.size(); ++i)
    if (!(std::fabs(double(a.texture[i]) - double(b.texture[i])) <= tol))  // NaN counts as a difference
      return "texture value " + std::to_string(i) + ": " + std::to_string(a.texture[i]) + " vs " + std::to_string(b.texture[i]);
  return "";
}

}  // namespace wmscene::features

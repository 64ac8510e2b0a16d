// Per-device tuning of the OpenCL feature engine: every performance parameter of every
// kernel, its default (what the engine used before it was tunable) and its legal values,
// declared once in kTunables; the tuning file (JSON in the user's cache folder) and the
// table of shipped devices; the lookup the engine does at start.
//
// A tunable reaches its kernel as `-D NAME=value` (tuning_defines); the host reads the same
// Tuning for local sizes and the Gabor bands, so the tuner, the tests and the engine build the
// very same programs. Nothing outside the declared values is ever used: a file's value, or a
// combination, that Tuning::problem() rejects gives the defaults and a warning.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "features/feature_set.hpp"

namespace wmscene::features {

// The tunables (field order = kTunables order). 0 for a work-group size: the runtime
// chooses (a NULL local size, no reqd_work_group_size).
struct Tuning {
  int prepare_wg_x = 0, prepare_wg_y = 1;  // prepare: work-group shape
  int prepare_pixels = 16;  // prepare: pixels of a row a work-item computes (16: as vectors)
  int hist_mem = 0;         // hist_windows: 0 private memory (bitonic over LANES windows), 1 local memory (a work-group a window)
  int hist_lanes = 16;      // private: windows a work-item (the lanes of ushortN)
  int hist_wg = 0;          // private: work-group size (work-items of LANES windows)
  int hist_local_wg = 128;  // local: work-items of the group that sorts one window
  int gabor_vec = 16;       // gabor_rows / gabor_cols: pixels a work-item (floatN)
  int gabor_band = 0;       // output rows per row-pass / column-pass band (0: the whole frame in one band)
  int gabor_rows_wg_x = 0, gabor_rows_wg_y = 1;  // gabor_rows work-group shape
  int gabor_cols_wg_x = 0, gabor_cols_wg_y = 1;  // gabor_cols work-group shape
  int gabor_cols_rows = 1;  // gabor_cols: output rows a work-item (each plane row loaded once for all of them)
  int gabor_sums = 0;       // gabor_cols + window_column_sums: 1, the column pass writes sums of gcd(N, M)-row blocks, not magnitudes
  int colsum_vec = 16;      // window_column_sums: columns a work-item
  int colsum_wg_x = 0;      // window_column_sums: work-group width
  int texture_wg = 0;       // window_texture (and the masked twin): work-group size
  int texture_rows = 2;     // > 0: window_texture_rows, that many window rows a work-item, instead of the two passes (0)

  // "" when every value is one of its legal values and the combination is legal, else what
  // is wrong ("hist_lanes = 3 is not one of 1 2 4 8 16", "prepare_wg_x * prepare_wg_y = 512 > 256").
  std::string problem() const;
  bool operator==(const Tuning& o) const;
  bool operator!=(const Tuning& o) const { return !(*this == o); }
  // "prepare_wg_x=0 prepare_wg_y=1 ..." (every field, kTunables order).
  std::string str() const;
};

// The largest work-group (product of a shape) any tunable may ask for: the smallest
// CL_DEVICE_MAX_WORK_GROUP_SIZE among common GPUs (AMD: 256).
constexpr int kMaxTunedGroup = 256;

struct TunableParam {
  const char* name;    // the field, the JSON key and (upper-cased) the -D name
  const char* kernel;  // the kernel(s) it shapes, space-separated; "" for the host (how the passes are run)
  int Tuning::*field;
  std::vector<int> legal;  // ascending; the default is one of them
  const char* what;
};

// Every tunable, once (legal values, kernel, meaning). Defaults are Tuning{}'s.
const std::vector<TunableParam>& tunables();

// " -D PREPARE_WG_X=0 -D PREPARE_WG_Y=1 ..." for building one kernel ("hist_windows",
// "gabor_rows", ...): every tunable of its file (features.cl or gabor.cl) with t's value.
// isolate: t's value only where the tunable shapes this kernel, the default elsewhere, so
// kernels whose tunables are at their defaults share a program and a tuner's candidate
// rebuilds only the kernels it changes (the engine, not isolated, builds one program a file
// and wavelength for any tuning, so a tuned start builds as many programs as a default one).
// Host-only tunables (gabor_band) are no defines.
std::string tuning_defines(const Tuning& t, const std::string& kernel, bool isolate = false);

// The key a tuning is stored under. size_class: frame_size_class(w, h). cpu: for a CPU
// device, the host processor (host_cpu_id()), since a CPU runtime's device name need not tell
// two micro-architectures apart (PoCL names a Zen 4 and a Zen 5 EPYC alike); "" for other
// devices, and in an entry: any processor.
struct DeviceKey {
  std::string platform, device, driver, size_class, cpu;
  std::string str() const;  // "platform / device / driver / class[ / cpu]"
};
// "VENDOR family F model M" of the host processor (/proc/cpuinfo: vendor_id, cpu family,
// model); "" when it cannot be read.
std::string host_cpu_id();
// How well an entry's key fits a device's key: -1 when it does not (another platform, device
// or size class; another driver unless any_driver and the entry's is ""; another processor
// unless the entry's cpu is "" or the device's up to a word boundary, "AuthenticAMD family
// 26" fitting "AuthenticAMD family 26 model 2"), else higher for an exact driver and a longer
// cpu. Lookups take the best-fitting entry.
int key_fit(const DeviceKey& entry, const DeviceKey& key, bool any_driver);
// "small" (<= 320x240 pixels), "medium" (<= 1024x768), "large".
std::string frame_size_class(int width, int height);

// Where the user's tuning file lives: $XDG_CACHE_HOME/wmscene/feature-tuning.json, else
// $HOME/.cache/wmscene/feature-tuning.json; "" when neither variable is set.
std::string default_tuning_path();

struct TuningEntry {
  DeviceKey key;
  Tuning tuning;
  double tuned_ms = 0, default_ms = 0;  // the tuner's full-frame medians (information only)
};

// What a lookup found: source "file" / "shipped" (tuned) or "default", and warning non-empty
// when something was wrong with the file (missing is not wrong: no warning).
struct TuningLookup {
  Tuning tuning;
  std::string source = "default";
  std::string warning;
  bool tuned() const { return source != "default"; }
};

// Reads a tuning file; throws util::InputError naming the file and what is wrong (not a
// regular file, larger than 1 MiB, bad JSON, nesting deeper than 8, wrong format tag or
// version, a field of the wrong type, a value outside its legal range, an illegal
// combination, an unknown tunable). A missing file gives an empty list.
std::vector<TuningEntry> read_tuning_file(const std::string& path);
// Writes entries atomically (util::AtomicFile), creating the folder.
void write_tuning_file(const std::string& path, const std::vector<TuningEntry>& entries);
// Adds or replaces the entry of e.key in the file at path (a malformed file is replaced,
// with a warning in the log).
void store_tuning(const std::string& path, const TuningEntry& e);

// The devices the project ships tunings for (tuning_table.cpp). An entry's driver "" matches
// any driver.
const std::vector<TuningEntry>& shipped_tunings();

// The engine's lookup: the entry of key in the file at path (an exact match), else the
// shipped table's, else the defaults. Never throws: a malformed file gives the shipped or
// default tuning and a one-line warning.
TuningLookup lookup_tuning(const DeviceKey& key, const std::string& path);

// Which tuning an engine runs with.
struct EngineTuning {
  // Set: this tuning for every frame size (the tuner, the tests); it must pass problem().
  std::optional<Tuning> fixed;
  // Else the entry of the device and frame size class in this file (default_tuning_path()),
  // then the shipped table, then the defaults (lookup_tuning).
  std::string file = default_tuning_path();
  // A program a kernel (tuning_defines' isolate): the tuner, on a shared context.
  bool program_per_kernel = false;
};

// The tuner's coordinates, in search order: gabor_vec, gabor_band, gabor_rows_wg,
// gabor_cols_rows, gabor_sums, gabor_cols_wg, hist_lanes, hist_wg, hist_local, texture_rows, colsum,
// texture_wg, prepare.
const std::vector<std::string>& tuning_groups();
// The pruned grid of one coordinate as whole Tunings derived from base (base first). Every
// candidate passes problem().
std::vector<Tuning> tuning_candidates(const std::string& group, const Tuning& base);
// A deterministic sample of the whole space (seeded), first every parameter at its smallest
// and largest legal value (the rest default), then random legal combinations, n in all.
std::vector<Tuning> tuning_sample(int n, uint64_t seed);

// "" when a and b have identical histograms (row pointers, bins, counts) and texture values
// within tol of each other (NaN: a difference); else the first difference, in words. The
// rule every tuning candidate is held to (the tuner and the tests).
std::string features_difference(const FeatureSet& a, const FeatureSet& b, double tol = 1e-5);

}  // namespace wmscene::features

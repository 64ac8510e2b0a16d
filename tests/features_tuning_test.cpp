// Per-device tuning of the OpenCL feature engine: the declared space, the tuning file (good,
// for another device, malformed, hostile, missing), and every candidate of a sample of the
// space against the scalar path (histograms identical, texture within 1e-5: the rule of
// features_difference, the tuner's own check).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "features/extract.hpp"
#include "features/tuning.hpp"
#ifdef WMSCENE_HAVE_OPENCL
#include "features/ocl_engine.hpp"
#include "ocl/ocl.hpp"
#endif
#include "util/error.hpp"

using namespace wmscene;
using namespace wmscene::features;
namespace fs = std::filesystem;

namespace {

// Flat patches, stripes and noise: runs of equal bins (the run-length code) and texture.
cv::Mat patch_frame(int w, int h, uint64_t seed) {
  cv::Mat m(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if ((x / 23 + y / 17) % 2 == 0) m.at<cv::Vec3b>(y, x) = cv::Vec3b(40, static_cast<uint8_t>(100 + (x % 7) * 20), 200);
  return m;
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("wmscene_tuning_test_" + std::to_string(::getpid()) + "_" +
                                        std::to_string(reinterpret_cast<uintptr_t>(this)));
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path / name, std::ios::binary) << text;
    return (path / name).string();
  }
};

const DeviceKey kKey{"Some Platform", "Some Device", "1.0", "medium", ""};

}  // namespace

TEST(Tuning, DefaultsAreLegalAndEveryParameterIsDeclaredOnce) {
  EXPECT_EQ(Tuning{}.problem(), "");
  std::set<std::string> names;
  for (const auto& p : tunables()) {
    EXPECT_TRUE(names.insert(p.name).second) << p.name;
    EXPECT_TRUE(std::is_sorted(p.legal.begin(), p.legal.end())) << p.name;
    EXPECT_TRUE(std::binary_search(p.legal.begin(), p.legal.end(), Tuning{}.*p.field)) << p.name << ": the default is not legal";
  }
  EXPECT_EQ(names.size(), 19u);
  // Every tunable of a kernel reaches it as a -D with its value; the host-only one (the bands)
  // reaches none.
  Tuning t;
  for (const auto& p : tunables()) t.*p.field = p.legal.back();
  t.prepare_wg_y = 1, t.gabor_rows_wg_y = t.gabor_cols_wg_y = 1;  // legal shapes
  for (const auto& p : tunables()) {
    std::string up = p.name;
    for (auto& c : up) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    std::istringstream kernels(p.kernel);
    int n = 0;
    for (std::string k; kernels >> k; ++n)
      for (bool isolate : {false, true})
        EXPECT_NE((tuning_defines(t, k, isolate) + " ").find(" -D " + up + "=" + std::to_string(t.*p.field) + " "), std::string::npos)
            << p.name << " in " << k << ": " << tuning_defines(t, k, isolate);
    if (n == 0) {
      EXPECT_EQ(tuning_defines(t, "gabor_rows").find(up), std::string::npos) << p.name;
    }
  }
}

TEST(Tuning, IllegalValuesAndCombinationsAreNamed) {
  Tuning t;
  t.hist_lanes = 3;
  EXPECT_NE(t.problem().find("hist_lanes = 3"), std::string::npos) << t.problem();
  t = Tuning{};
  t.prepare_wg_y = 4;  // a height without a width
  EXPECT_NE(t.problem().find("prepare_wg_y"), std::string::npos) << t.problem();
  t = Tuning{};
  t.gabor_rows_wg_x = 64, t.gabor_rows_wg_y = 16;
  EXPECT_NE(t.problem().find("> 256"), std::string::npos) << t.problem();
}

TEST(Tuning, SampleCoversEveryExtremeAndIsDeterministic) {
  const auto a = tuning_sample(24, 7), b = tuning_sample(24, 7);
  ASSERT_GE(a.size(), 20u);
  EXPECT_EQ(a, b);
  for (const auto& t : a) EXPECT_EQ(t.problem(), "") << t.str();
  for (const auto& p : tunables())
    for (int v : {p.legal.front(), p.legal.back()})
      EXPECT_TRUE(std::any_of(a.begin(), a.end(), [&](const Tuning& t) { return t.*p.field == v; })) << p.name << " = " << v;
  for (const auto& g : tuning_groups()) {
    const auto cands = tuning_candidates(g, Tuning{});
    EXPECT_EQ(cands.front(), Tuning{}) << g;
    for (const auto& t : cands) EXPECT_EQ(t.problem(), "") << g << ": " << t.str();
  }
}

TEST(Tuning, FileRoundTripAndLookup) {
  TempDir dir;
  const std::string path = (dir.path / "sub" / "tuning.json").string();
  TuningEntry e;
  e.key = kKey;
  e.tuning.hist_mem = 1, e.tuning.gabor_vec = 8, e.tuning.gabor_band = 64;
  store_tuning(path, e);
  TuningEntry other = e;
  other.key.device = "Another Device";
  other.tuning = Tuning{};
  other.tuning.texture_wg = 64;
  store_tuning(path, other);
  store_tuning(path, e);  // replaces, does not add
  const auto entries = read_tuning_file(path);
  ASSERT_EQ(entries.size(), 2u);
  const TuningLookup found = lookup_tuning(kKey, path);
  EXPECT_TRUE(found.tuned());
  EXPECT_EQ(found.tuning, e.tuning);
  EXPECT_EQ(found.warning, "");
  // Another driver, another size class, another device: not this entry.
  DeviceKey driver = kKey, size = kKey, device = kKey;
  driver.driver = "2.0", size.size_class = "large", device.device = "Another Device Still";
  for (const DeviceKey& k : {driver, size, device}) {
    const TuningLookup l = lookup_tuning(k, path);
    EXPECT_FALSE(l.tuned()) << k.str();
    EXPECT_EQ(l.tuning, Tuning{});
    EXPECT_EQ(l.warning, "");
  }
  // Missing file: defaults, no warning.
  const TuningLookup missing = lookup_tuning(kKey, (dir.path / "none.json").string());
  EXPECT_FALSE(missing.tuned());
  EXPECT_EQ(missing.warning, "");
}

TEST(Tuning, MalformedAndHostileFilesGiveDefaultsAndOneWarning) {
  TempDir dir;
  const std::string good_entry =
      R"({"platform":"Some Platform","device":"Some Device","driver":"1.0","size_class":"medium","tuning":%T%})";
  auto file = [&](const std::string& tuning) {
    std::string e = good_entry;
    e.replace(e.find("%T%"), 3, tuning);
    return R"({"format":"wmscene-tuning","format_version":1,"entries":[)" + e + "]}";
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"not JSON", "this is not json {"},
      {"empty", ""},
      {"binary", std::string("\x00\xff\xfe\x01", 4)},
      {"wrong format", R"({"format":"other","format_version":1,"entries":[]})"},
      {"wrong version", R"({"format":"wmscene-tuning","format_version":99,"entries":[]})"},
      {"entries not an array", R"({"format":"wmscene-tuning","format_version":1,"entries":{}})"},
      {"out of range", file(R"({"hist_lanes":3})")},
      {"huge value", file(R"({"gabor_vec":1e300})")},
      {"negative", file(R"({"prepare_wg_x":-8})")},
      {"string value", file(R"({"gabor_vec":"16"})")},
      {"illegal combination", file(R"({"gabor_cols_wg_x":64,"gabor_cols_wg_y":16})")},
      {"height without width", file(R"({"prepare_wg_y":8})")},
      {"unknown tunable", file(R"({"gabor_vec":16,"unroll":4})")},
      {"deep nesting", std::string(100000, '[') + std::string(100000, ']')},
      {"too large", std::string(2 << 20, ' ')},
  };
  for (const auto& [what, text] : cases) {
    const std::string path = dir.write("bad.json", text);
    const TuningLookup l = lookup_tuning(kKey, path);
    EXPECT_FALSE(l.tuned()) << what;
    EXPECT_EQ(l.tuning, Tuning{}) << what;
    EXPECT_NE(l.warning.find("defaults used"), std::string::npos) << what << ": " << l.warning;
    EXPECT_NE(l.warning.find(path), std::string::npos) << what << ": the warning names the file: " << l.warning;
    EXPECT_EQ(l.warning.find('\n'), std::string::npos) << what << ": one line";
    EXPECT_THROW(read_tuning_file(path), util::InputError) << what;
  }
  // A folder where the file should be.
  fs::create_directories(dir.path / "folder.json");
  EXPECT_NE(lookup_tuning(kKey, (dir.path / "folder.json").string()).warning, "");
  // The good file parses (the cases above differ from it only where they say).
  EXPECT_TRUE(lookup_tuning(kKey, dir.write("good.json", file(R"({"hist_lanes":4})"))).tuned());
}

TEST(Tuning, CachePathFollowsXdg) {
  const char* old_xdg = std::getenv("XDG_CACHE_HOME");
  const std::string saved = old_xdg ? old_xdg : "";
  ::setenv("XDG_CACHE_HOME", "/some/cache", 1);
  EXPECT_EQ(default_tuning_path(), "/some/cache/wmscene/feature-tuning.json");
  ::setenv("XDG_CACHE_HOME", "relative", 1);  // not absolute: ignored (XDG base directory rule)
  EXPECT_NE(default_tuning_path().find("/.cache/wmscene/feature-tuning.json"), std::string::npos);
  if (old_xdg) ::setenv("XDG_CACHE_HOME", saved.c_str(), 1);
  else ::unsetenv("XDG_CACHE_HOME");
}

// A CPU device's key carries the host processor: an entry for another processor is not used,
// the most specific fitting entry is, and an entry without a processor (older files, GPUs)
// fits any.
TEST(Tuning, TheProcessorsOwnEntryWinsAndAnotherProcessorsIsNotUsed) {
  TempDir dir;
  const std::string path = (dir.path / "tuning.json").string();
  auto entry = [](const std::string& cpu, int texture_wg) {
    TuningEntry e;
    e.key = kKey;
    e.key.cpu = cpu;
    e.tuning.texture_wg = texture_wg;
    return e;
  };
  for (const auto& e : {entry("", 16), entry("VendorX family 6", 32), entry("VendorX family 6 model 85", 64),
                        entry("VendorX family 60", 128)})
    store_tuning(path, e);
  ASSERT_EQ(read_tuning_file(path).size(), 4u);  // four processors, four entries
  auto picked = [&](const std::string& cpu) {
    DeviceKey k = kKey;
    k.cpu = cpu;
    const TuningLookup l = lookup_tuning(k, path);
    EXPECT_TRUE(l.tuned()) << cpu;
    return l.tuning.texture_wg;
  };
  EXPECT_EQ(picked("VendorX family 6 model 85"), 64);  // its own
  EXPECT_EQ(picked("VendorX family 6 model 106"), 32);  // its family's
  EXPECT_EQ(picked("VendorX family 60 model 1"), 128);  // not "family 6": a word boundary
  EXPECT_EQ(picked("VendorY family 6 model 85"), 16);   // another vendor: the entry for any
  EXPECT_EQ(picked(""), 16);                            // a GPU
  // The processor is written and read back; an entry without one reads as "".
  const auto back = read_tuning_file(path);
  EXPECT_EQ(back[2].key.cpu, "VendorX family 6 model 85");
  EXPECT_EQ(back[0].key.cpu, "");
  // Without the entry for any processor, another processor's entries give the defaults.
  std::vector<TuningEntry> specific(back.begin() + 1, back.end());
  write_tuning_file(path, specific);
  DeviceKey other = kKey;
  other.cpu = "VendorY family 6 model 85";
  EXPECT_FALSE(lookup_tuning(other, path).tuned());
  EXPECT_EQ(key_fit(specific[0].key, other, true), -1);
  EXPECT_GT(key_fit(specific[1].key, DeviceKey{kKey.platform, kKey.device, kKey.driver, kKey.size_class, "VendorX family 6 model 85"}, true),
            key_fit(specific[0].key, DeviceKey{kKey.platform, kKey.device, kKey.driver, kKey.size_class, "VendorX family 6 model 85"}, true));
}

TEST(Tuning, HostProcessorIdNamesVendorFamilyAndModel) {
  const std::string id = host_cpu_id();
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string text((std::istreambuf_iterator<char>(cpuinfo)), std::istreambuf_iterator<char>());
  if (text.find("vendor_id") == std::string::npos || text.find("cpu family") == std::string::npos) {
    EXPECT_EQ(id, "") << "this processor's /proc/cpuinfo has no vendor_id / cpu family";
    return;
  }
  std::istringstream words(id);
  std::string vendor, family, f, model, m, rest;
  words >> vendor >> family >> f >> model >> m;
  EXPECT_FALSE(vendor.empty()) << id;
  EXPECT_EQ(family, "family") << id;
  EXPECT_EQ(model, "model") << id;
  EXPECT_FALSE(f.empty() || m.empty()) << id;
  EXPECT_TRUE(std::all_of(f.begin(), f.end(), ::isdigit) && std::all_of(m.begin(), m.end(), ::isdigit)) << id;
  EXPECT_FALSE(words >> rest) << id;
  EXPECT_NE(text.find(vendor), std::string::npos) << id;
}

TEST(Tuning, ShippedTableIsLegalAndHasOneEntryAKey) {
  std::set<std::string> keys;
  for (const auto& e : shipped_tunings()) {
    EXPECT_EQ(e.tuning.problem(), "") << e.key.str();
    EXPECT_TRUE(keys.insert(e.key.str()).second) << e.key.str();
  }
}

#ifdef WMSCENE_HAVE_OPENCL
namespace {

bool have_opencl() { return !ocl::list_devices().empty(); }

const ocl::DeviceInfo& first_device() {
  static const auto devs = ocl::list_devices();
  for (const auto& d : devs)
    if (d.type == "GPU") return d;
  return devs.front();
}

// isolate: a program a kernel, as the tuner builds them; else a program a file, as the engine.
EngineTuning fixed(const Tuning& t, bool isolate = false) {
  EngineTuning e;
  e.fixed = t;
  e.program_per_kernel = isolate;
  return e;
}

}  // namespace

// Every candidate of a deterministic sample (each parameter's extremes, then seeded random
// combinations) on frames whose widths are no multiple of any vector width or band, with
// and without segment-aware windows: exactly the scalar path's histograms, texture within 1e-5.
// Built as the tuner builds them (a program a kernel) and, with segments, as the engine does.
TEST(TuningOpenCL, EverySampledCandidateGivesTheScalarResult) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  const auto sample = tuning_sample(24, 20261217);
  ASSERT_GE(sample.size(), 20u);
  auto ctx = std::make_shared<ocl::Context>(first_device());
  const cv::Mat frame = patch_frame(97, 83, 3);
  FeatureParams plain, seg;
  seg.segments = "graph";
  const FeatureSet ref_plain = extract_scalar(frame, plain).set, ref_seg = extract_scalar(frame, seg).set;
  for (size_t i = 0; i < sample.size(); ++i) {
    OclEngine engine(plain, ctx, fixed(sample[i], true));
    EXPECT_EQ(features_difference(engine.extract(frame, nullptr).set, ref_plain), "") << sample[i].str();
    if (i % 3 == 0 || sample[i].hist_mem == 1) {  // segments: the masked kernels and the local sort's kept prefix
      OclEngine masked(seg, ctx, fixed(sample[i]));
      EXPECT_EQ(features_difference(masked.extract(frame, nullptr).set, ref_seg), "") << "segments: " << sample[i].str();
    }
  }
  for (const auto& e : shipped_tunings()) {  // every shipped entry, on whatever device is here
    OclEngine engine(plain, ctx, fixed(e.tuning, true));
    EXPECT_EQ(features_difference(engine.extract(frame, nullptr).set, ref_plain), "") << "shipped " << e.key.str();
  }
}

// The column pass over several output rows a work-item sums each output's taps in the one-row
// kernel's order: the same texture values, bit for bit, for every band (heights that no band
// and no row count divides) and vector width; and the scalar path's within 1e-5. The block sums
// (gabor_sums) add the same magnitudes in another order: within 1e-6 of the magnitudes' path,
// with bands that are no multiple of the block (16 rows, blocks of 5) and a frame whose last
// rows no window covers (79 rows: 7 window rows reach row 75).
TEST(TuningOpenCL, ColumnPassRowsAndBlockSumsGiveTheOneRowResult) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  auto ctx = std::make_shared<ocl::Context>(first_device());
  const cv::Mat frame = patch_frame(101, 79, 5);
  FeatureParams params;
  const FeatureSet ref = extract_scalar(frame, params).set;
  // (Every program here is compiled on a cold cache in CI: the cases are few. The sampled
  // candidates above cover the other vector widths and row counts against the scalar path.)
  for (int band : {0, 16, 64}) {
    Tuning one;
    one.gabor_band = band;
    const FeatureSet a = OclEngine(params, ctx, fixed(one, true)).extract(frame, nullptr).set;
    EXPECT_EQ(features_difference(a, ref), "") << one.str();
    {
      Tuning t = one;
      t.gabor_cols_rows = 4;
      const FeatureSet b = OclEngine(params, ctx, fixed(t, true)).extract(frame, nullptr).set;
      EXPECT_EQ(features_difference(b, a, 0.0), "") << t.str();
      EXPECT_EQ(b.texture, a.texture) << t.str();
    }
    for (int rows : band == 16 ? std::vector<int>{1, 4} : std::vector<int>{4}) {  // blocks of 5: 5 x 1 rows, 4 + 1
      Tuning t = one;
      t.gabor_sums = 1, t.gabor_cols_rows = rows;
      const FeatureSet c = OclEngine(params, ctx, fixed(t, true)).extract(frame, nullptr).set;
      EXPECT_EQ(features_difference(c, a, 1e-6), "") << t.str();
      EXPECT_EQ(features_difference(c, ref), "") << t.str();
    }
  }
  // A window and shift whose gcd is 1 (blocks of one row) and one whose gcd is 8 (blocks of 8
  // rows: two chunks of 4).
  for (auto [win, shift] : std::vector<std::pair<int, int>>{{15, 8}, {16, 8}}) {
    FeatureParams p = params;
    p.window = win, p.shift = shift;
    const FeatureSet r = extract_scalar(frame, p).set;
    Tuning t;
    t.gabor_sums = 1, t.gabor_cols_rows = 4, t.gabor_band = 16;
    EXPECT_EQ(features_difference(OclEngine(p, ctx, fixed(t, true)).extract(frame, nullptr).set, r), "") << win << "/" << shift;
  }
}

// The one-kernel window texture (texture_rows 1, 2, 4 window rows a work-item) adds a window's
// column sums in blocks of gcd(N, M) columns: within 1e-6 of the two passes, and the scalar
// path's within 1e-5, over magnitude planes and block sums, for blocks of 5 columns, of 1 (15 / 8),
// of 8 and of 24 (more than a vector: the zeros beyond the row), on a frame whose window rows no
// row count divides (7), and with segment-aware windows (whose masked texture runs after it).
TEST(TuningOpenCL, TheOneKernelTextureGivesTheTwoPassResult) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  auto ctx = std::make_shared<ocl::Context>(first_device());
  const cv::Mat frame = patch_frame(101, 79, 5);
  struct Case {
    int window, shift;
    std::string segments;
    std::vector<int> sums, rows;
  };
  // (Few cases: every program here is compiled on a cold cache in CI.)
  for (const Case& c : std::vector<Case>{{15, 10, "none", {0, 1}, {1, 2, 4}},
                                         {15, 8, "none", {1}, {4}},
                                         {16, 8, "none", {1}, {2}},
                                         {24, 24, "none", {0, 1}, {2}},
                                         {15, 10, "graph", {0}, {2}}}) {
    FeatureParams p;
    p.window = c.window, p.shift = c.shift, p.segments = c.segments;
    const FeatureSet ref = extract_scalar(frame, p).set;
    ASSERT_GT(ref.rows(), 2u);
    for (int sums : c.sums) {
      Tuning two;
      two.gabor_sums = sums;
      const FeatureSet a = OclEngine(p, ctx, fixed(two, true)).extract(frame, nullptr).set;
      for (int rows : c.rows) {
        Tuning one = two;
        one.texture_rows = rows;
        const FeatureSet b = OclEngine(p, ctx, fixed(one, true)).extract(frame, nullptr).set;
        const std::string what = std::to_string(c.window) + "/" + std::to_string(c.shift) + " " + c.segments + " " + one.str();
        EXPECT_EQ(features_difference(b, a, 1e-6), "") << what;
        EXPECT_EQ(features_difference(b, ref), "") << what;
      }
    }
  }
}

// The local-memory histograms for every group size, on window sizes whose sort slots (NP)
// are smaller than, equal to and larger than the group.
TEST(TuningOpenCL, LocalMemoryHistogramsEqualTheScalarPath) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  auto ctx = std::make_shared<ocl::Context>(first_device());
  const cv::Mat frame = patch_frame(90, 70, 5);
  for (int n : {5, 15, 16, 32}) {
    FeatureParams p;
    p.window = n, p.shift = std::max(1, n / 2), p.gabor_set = 0;  // colour only: the histogram kernel
    const FeatureSet ref = extract_scalar(frame, p).set;
    for (int wg : {16, 256}) {
      Tuning t;
      t.hist_mem = 1, t.hist_local_wg = wg;
      OclEngine engine(p, ctx, fixed(t));
      EXPECT_EQ(features_difference(engine.extract(frame, nullptr).set, ref), "") << "N=" << n << " wg " << wg;
    }
  }
}

// A fixed histogram group whose private sort slots a CPU runtime could not hold on one stack
// (window 32: 1024 slots x 16 lanes x 2 bytes = 32 KiB a work-item, x 256 = 8 MiB) is refused
// with its reason instead of crashing; a tuning file holding it gives the fallback and a warning.
TEST(TuningOpenCL, AHistogramGroupTooLargeForAStackIsRefused) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  const auto& dev = first_device();
  FeatureParams p;
  p.window = 32, p.shift = 16, p.gabor_set = 0;
  Tuning big;
  big.hist_wg = 256;
  try {
    OclEngine e(p, dev, fixed(big));
    ADD_FAILURE() << "a group of 8 MiB of private slots was accepted";
  } catch (const util::Error& e) {
    EXPECT_NE(std::string(e.what()).find("hist_wg 256"), std::string::npos) << e.what();
  }
  Tuning fits = big;
  fits.hist_wg = 64;  // 2 MiB
  const cv::Mat frame = patch_frame(200, 150, 3);
  OclEngine ok(p, dev, fixed(fits));
  EXPECT_EQ(features_difference(ok.extract(frame, nullptr).set, extract_scalar(frame, p).set), "");
  TempDir dir;
  const std::string path = (dir.path / "tuning.json").string();
  TuningEntry entry;
  entry.key = DeviceKey{dev.platform_name, dev.device_name, dev.driver, "medium", ""};  // chosen at construction
  entry.tuning = big;
  write_tuning_file(path, {entry});
  EngineTuning from_file;
  from_file.file = path;
  OclEngine e(p, dev, from_file);
  EXPECT_NE(e.tuning().source, "file " + path);
  EXPECT_NE(e.tuning().warning.find("hist_wg 256"), std::string::npos) << e.tuning().warning;
}

TEST(TuningOpenCL, EngineLoadsItsEntryAndFallsBackWithAWarning) {
  if (!have_opencl()) GTEST_SKIP() << "no OpenCL platform";
  TempDir dir;
  const auto& dev = first_device();
  FeatureParams p;
  p.gabor_set = 0;  // quick to build: the lookup is what is tested
  const std::string path = (dir.path / "tuning.json").string();
  EngineTuning from_file;
  from_file.file = path;
  TuningEntry entry;
  entry.key = OclEngine(p, dev, fixed(Tuning{})).key(720, 480);  // with the host processor on a CPU device
  EXPECT_EQ(entry.key.cpu, dev.type == "CPU" ? host_cpu_id() : "");
  // Without a usable file: the shipped table's entry for this device where there is one, else the defaults.
  const TuningLookup fallback = lookup_tuning(entry.key, "");
  EXPECT_EQ(fallback.source == "default", fallback.tuning == Tuning{});
  {  // missing file: the fallback, no warning
    OclEngine e(p, dev, from_file);
    EXPECT_EQ(e.tuning().source, fallback.source);
    EXPECT_EQ(e.tuning().tuning, fallback.tuning);
    EXPECT_EQ(e.tuning().warning, "");
  }
  entry.tuning.hist_lanes = 8, entry.tuning.gabor_vec = 4;
  TuningEntry elsewhere = entry;
  elsewhere.key.device = "a device that is not this one";
  elsewhere.tuning.hist_lanes = 4;
  write_tuning_file(path, {elsewhere});
  {  // another device's entry only: the fallback
    OclEngine e(p, dev, from_file);
    EXPECT_EQ(e.tuning().source, fallback.source);
    EXPECT_EQ(e.tuning().tuning, fallback.tuning);
  }
  write_tuning_file(path, {elsewhere, entry});
  {  // this device's entry
    OclEngine e(p, dev, from_file);
    EXPECT_EQ(e.tuning().source, "file " + path);
    EXPECT_EQ(e.tuning().tuning, entry.tuning);
    const cv::Mat frame = patch_frame(400, 300, 9);  // medium
    EXPECT_EQ(features_difference(e.extract(frame, nullptr).set, extract_scalar(frame, p).set), "");
  }
  dir.write("tuning.json", "{\"format\":\"wmscene-tuning\",\"format_version\":1,\"entries\":[{\"platform\":");
  {  // malformed: the fallback and the warning
    OclEngine e(p, dev, from_file);
    EXPECT_EQ(e.tuning().source, fallback.source);
    EXPECT_EQ(e.tuning().tuning, fallback.tuning);
    EXPECT_NE(e.tuning().warning.find("tuning file ignored"), std::string::npos) << e.tuning().warning;
    EXPECT_NE(e.tuning().warning.find(path), std::string::npos) << e.tuning().warning;
  }
  {  // the Extractor reports the same
    Extractor ex(p, DeviceSpec::parse("opencl"), from_file);
    EXPECT_EQ(ex.tuning_source(), fallback.source);
  }
}
#endif

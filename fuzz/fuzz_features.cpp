// libFuzzer target: features::read_features_file (the isolated reader) on arbitrary bytes; as
// fuzz_model.cpp.
#include "features/distance.hpp"
#include "features/features_file.hpp"
#include "fuzz/fuzz_common.hpp"
#include "util/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = wmscene::fuzz::write_input(data, size, ".h5");
  std::string child_stderr;
  bool timed_out = false;
  try {
    const wmscene::features::FrameFeatures f =
        wmscene::features::read_features_file(path, wmscene::fuzz::isolate_options(&child_stderr));
    // A file that loads must be consistent: one row per grid window, distances computable.
    if (f.set.rows() != static_cast<size_t>(f.grid.count())) std::abort();
    if (f.set.rows() > 1) (void)wmscene::features::distance(f.set, 0, f.set, f.set.rows() - 1);
    ++wmscene::fuzz::outcomes().loaded;
  } catch (const wmscene::util::Error& e) {
    timed_out = wmscene::fuzz::outcomes().count(e.what());
  }
  wmscene::fuzz::check_child_report(child_stderr, timed_out);
  return 0;
}

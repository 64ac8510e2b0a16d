// libFuzzer target: features::read_features_file on arbitrary bytes.
#include "features/features_file.hpp"
#include "fuzz/fuzz_common.hpp"
#include "util/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = wmscene::fuzz::write_input(data, size, ".h5");
  try {
    const wmscene::features::FrameFeatures f = wmscene::features::read_features_file(path);
    // A file that loads must be consistent: one row per grid window, distances computable.
    if (f.set.rows() != static_cast<size_t>(f.grid.count())) std::abort();
    if (f.set.rows() > 1) (void)wmscene::features::distance(f.set, 0, f.set, f.set.rows() - 1);
  } catch (const wmscene::util::Error&) {
  }
  return 0;
}

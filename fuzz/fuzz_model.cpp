// libFuzzer target: model::load_model (the isolated loader the executables call) on arbitrary
// bytes. Bad files must end in an exception (InputError), never a crash, hang, leak or huge
// allocation in this process; a crash inside libhdf5 in the child is contained (InputError),
// a sanitizer report from the child that blames our code fails the run (fuzz_common.hpp).
// libFuzzer sees the coverage of this process only (decoding and validating the child's
// result), not the child's.
#include "fuzz/fuzz_common.hpp"
#include "model/model.hpp"
#include "util/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = wmscene::fuzz::write_input(data, size, ".h5");
  std::string child_stderr;
  bool timed_out = false;
  try {
    const wmscene::model::Model m = wmscene::model::load_model(path, wmscene::fuzz::isolate_options(&child_stderr));
    // A model that loads must be usable: the search tree and the percept names.
    (void)m.search_tree();
    for (const int label : m.labels) (void)m.percept_name(label);
    ++wmscene::fuzz::outcomes().loaded;
  } catch (const wmscene::util::Error& e) {
    timed_out = wmscene::fuzz::outcomes().count(e.what());
  }
  wmscene::fuzz::check_child_report(child_stderr, timed_out);
  return 0;
}

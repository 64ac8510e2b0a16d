// libFuzzer target: model::load_model on arbitrary bytes. Bad files must end in an exception
// (InputError), never a crash, hang, leak or huge allocation.
#include "fuzz/fuzz_common.hpp"
#include "model/model.hpp"
#include "util/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = wmscene::fuzz::write_input(data, size, ".h5");
  try {
    const wmscene::model::Model m = wmscene::model::load_model(path);
    // A model that loads must be usable: the search tree and the percept names.
    (void)m.search_tree();
    for (const int label : m.labels) (void)m.percept_name(label);
  } catch (const wmscene::util::Error&) {
  }
  return 0;
}

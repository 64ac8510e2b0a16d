// libFuzzer target: io::parse_labels (the label CSV parser) and binary_column on every column.
#include <string>

#include "io/labels.hpp"
#include "util/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const wmscene::io::LabelTable t = wmscene::io::parse_labels(text, "fuzz/labels.csv", false);
    if (t.files.size() != t.paths.size() || t.files.size() != t.cells.size()) std::abort();
    for (const auto& row : t.cells)
      if (row.size() != t.columns.size()) std::abort();
    for (const auto& c : t.columns) {
      try {
        const auto v = t.binary_column(c);
        if (v.size() != t.cells.size()) std::abort();
      } catch (const wmscene::util::InputError&) {
      }
    }
    if (!t.files.empty() && t.row_of(t.files[0]) < 0) std::abort();
  } catch (const wmscene::util::InputError&) {
  }
  return 0;
}

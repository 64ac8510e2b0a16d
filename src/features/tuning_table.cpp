// Tunings shipped with the library, for the devices the project has measured
// (bench-features --tune; docs/performance.md "Tuning"). The user's tuning file wins over
// this table; an entry's driver "" matches any driver version.
#include "features/tuning.hpp"

namespace wmscene::features {

const std::vector<TuningEntry>& shipped_tunings() {
  static const std::vector<TuningEntry> table = [] {
    std::vector<TuningEntry> t;
    return t;
  }();
  return table;
}

}  // namespace wmscene::features

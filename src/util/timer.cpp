#include "util/timer.hpp"

#include <fstream>
#include <string>

namespace wmscene::util {

double peak_rss_mib() {
  std::ifstream in("/proc/self/status");
  std::string key;
  while (in >> key) {
    if (key == "VmHWM:") {
      double kib = 0;
      in >> kib;
      return kib / 1024.0;
    }
    std::getline(in, key);
  }
  return 0.0;
}

}  // namespace wmscene::util

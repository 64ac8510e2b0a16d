// Inspection: the changed conjunctive weights, the top-k listing of the paper's Tables 7-9 and
// the weight tables.
#include "wm/working_memory.hpp"

#include <algorithm>
#include <cstdio>
#include <sstream>

namespace wmscene::wm {

// ---------------------------------------------------------------------------------------------
std::vector<uint64_t> WorkingMemory::changed_units() const {
  std::vector<uint64_t> out;
  if (dense_) {
    for (uint64_t u = 0; u < U_; ++u)
      if (conj_dense_[u] != initial_weight(S_ + u)) out.push_back(u);
  } else {
    conj_sparse_.for_each([&](uint64_t u, double v) {
      if (v != initial_weight(S_ + u)) out.push_back(u);
    });
    std::sort(out.begin(), out.end());
  }
  return out;
}

std::vector<CodeWeight> WorkingMemory::top_codes(size_t k) const {
  std::vector<CodeWeight> all;
  for (uint64_t u : changed_units()) {
    CodeWeight c;
    c.unit = u;
    c.slot_codes = slot_codes_of(u);
    for (int code : c.slot_codes)
      c.names.push_back(uint64_t(code) == C_ ? "Empty"
                        : feature_names_.empty() ? "f" + std::to_string(code)
                                                 : feature_names_[size_t(code)]);
    c.weight = conj_weight(u);
    all.push_back(std::move(c));
  }
  std::stable_sort(all.begin(), all.end(),
                   [](const CodeWeight& a, const CodeWeight& b) { return a.weight > b.weight; });
  if (all.size() > k) all.resize(k);
  return all;
}

std::string WorkingMemory::format_top_codes(size_t k) const {
  std::ostringstream os;
  os << "rank  weight     slots (0.." << W_ - 1 << ")\n";
  size_t r = 1;
  for (auto& c : top_codes(k)) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%-5zu %-10.6f", r++, c.weight);
    os << buf;
    for (size_t j = 0; j < c.names.size(); ++j) os << (j ? ", " : " ") << c.names[j];
    os << "\n";
  }
  return os.str();
}

std::string WorkingMemory::format_weights(size_t max_conj_rows) const {
  std::ostringstream os;
  char buf[96];
  os << "part   index  name                      weight\n";
  for (uint64_t i = 0; i < S_; ++i) {
    std::snprintf(buf, sizeof buf, "state  %-6llu %-25s %.6f\n", (unsigned long long)i,
                  ("s" + std::to_string(i)).c_str(), small_w_[i]);
    os << buf;
  }
  for (uint64_t i = 0; i <= C_; ++i) {
    const std::string name = i == C_ ? "Empty"
                             : feature_names_.empty() ? "f" + std::to_string(i)
                                                      : feature_names_[i];
    std::snprintf(buf, sizeof buf, "or     %-6llu %-25s %.6f\n", (unsigned long long)i,
                  name.c_str(), small_w_[S_ + i]);
    os << buf;
  }
  std::snprintf(buf, sizeof buf, "bias   -      %-25s %.6f\n", "", small_w_[S_ + C_ + 1]);
  os << buf;
  const auto changed = changed_units();
  size_t rows = 0;
  for (uint64_t u : changed) {
    if (rows++ == max_conj_rows) {
      os << "conj   ... " << changed.size() - max_conj_rows << " more changed units\n";
      break;
    }
    std::string names;
    for (int code : slot_codes_of(u)) {
      if (!names.empty()) names += ",";
      names += uint64_t(code) == C_ ? "Empty"
               : feature_names_.empty() ? "f" + std::to_string(code)
                                        : feature_names_[size_t(code)];
    }
    std::snprintf(buf, sizeof buf, "conj   %-6llu ", (unsigned long long)u);
    os << buf << names << "  " << conj_weight(u) << "\n";
  }
  os << "(" << U_ - changed.size() << " conjunctive units at their initial value)\n";
  return os.str();
}

}  // namespace wmscene::wm

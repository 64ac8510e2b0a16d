// bench-wm: ms per working-memory tick (median) for W = 1..6, K = 6 / 12 new candidates,
// C = 12 / 24 one-hot features, pool = K new + W held (WM full), beside WMtk 1.0.5's figures
// (../shared/WM-SPEC.md). Prints a table, or JSON with --json.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "util/error.hpp"
#include "util/rng.hpp"
#include "util/timer.hpp"
#include "wm/working_memory.hpp"

using namespace wmscene;

namespace {
// WMtk 1.0.5 ms per tick from WM-SPEC.md (negative: not measured).
double toolkit_ms(int W, int K, int C) {
  const double t[4][3] = {{0.012, 0.017, 0.025}, {0.22, 0.64, 2.0}, {26, 108, 844},
                          {3559, 36740, 618230}};
  if (W > 4) return -1;
  if (K == 6 && C == 12) return t[W - 1][0];
  if (K == 12 && C == 12) return t[W - 1][1];
  if (K == 12 && C == 24) return t[W - 1][2];
  return -1;
}
}  // namespace

int main(int argc, char** argv) {
  return util::run_main("bench-wm", [&] {
    CLI::App app{"Working memory tick time"};
    bool json = false;
    int max_w = 6;
    double budget_s = 2.0;
    uint64_t seed = 1;
    app.add_flag("--json", json, "print JSON");
    app.add_option("--max-capacity", max_w, "largest W (1..6)")->check(CLI::Range(1, 6));
    app.add_option("--budget", budget_s, "seconds per configuration (at least 3 ticks)");
    app.add_option("--seed", seed, "candidate draws and weights");
    try {
      app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      return app.exit(e) == 0 ? 0 : 2;
    }
    nlohmann::json rows = nlohmann::json::array();
    if (!json)
      std::printf("%-3s %-3s %-3s %-10s %-10s %-12s %-12s %-10s\n", "W", "K", "C", "ms/tick",
                  "toolkit", "ratio", "contents", "store");
    for (int W = 1; W <= max_w; ++W)
      for (int K : {6, 12})
        for (int C : {12, 24}) {
          wm::Options o;
          o.capacity = W; o.chunk_size = C; o.state_size = 1; o.alpha = 1e-4; o.seed = seed;
          wm::WorkingMemory m(o);
          util::Rng rng(seed * 1000 + uint64_t(W * 100 + K * 10 + C));
          std::vector<double> ms;
          uint64_t considered = 0;
          util::Stopwatch total;
          while (ms.size() < 3 || (total.seconds() < budget_s && ms.size() < 2000)) {
            std::vector<wm::Chunk> c;  // K new + W that stand for the held contents
            for (int i = 0; i < K + W; ++i)
              c.push_back(wm::Chunk::one_hot("c", C, int(rng.below(uint64_t(C)))));
            m.start_episode({1.0}, 0.0);
            util::Stopwatch sw;
            const auto r = m.tick(c);
            ms.push_back(sw.ms());
            considered = r.contents_considered;
            m.set_reward(rng.bernoulli(0.5) ? 1.0 : 0.0);
          }
          const double med = util::median(ms), tk = toolkit_ms(W, K, C);
          const char* store = o.conj_units() <= o.dense_limit ? "dense" : "sparse";
          if (json) {
            rows.push_back({{"capacity", W}, {"new_candidates", K}, {"chunk_size", C},
                            {"ms_per_tick_median", med}, {"ticks", ms.size()},
                            {"toolkit_ms", tk < 0 ? nlohmann::json() : nlohmann::json(tk)},
                            {"contents_considered", considered}, {"store", store}});
          } else {
            char tks[32] = "-", ratio[32] = "-";
            if (tk >= 0) {
              std::snprintf(tks, sizeof tks, "%g", tk);
              std::snprintf(ratio, sizeof ratio, "%.3g x", tk / med);
            }
            std::printf("%-3d %-3d %-3d %-10.4g %-10s %-12s %-12llu %-10s\n", W, K, C, med, tks,
                        ratio, (unsigned long long)considered, store);
            std::fflush(stdout);
          }
        }
    if (json) std::printf("%s\n", nlohmann::json{{"bench", "wm"}, {"rows", rows}}.dump(2).c_str());
    return 0;
  });
}

// bench-wm: ms per working-memory tick (median) for W = 1..6, K = 6 / 12 new candidates,
// C = 12 / 24 one-hot features, WM full (pool = the K new candidates + the W chunks held),
// beside WMtk 1.0.5's figures (../shared/WM-SPEC.md). Prints a table, or JSON with --json.
//
// Each timed tick: a new episode, an untimed tick offering W chunks that fills the memory
// (repeated until all W are held), then the timed tick offering K new one-hot chunks, learning
// on (alpha 1e-4; --mode reliable: the reliable mode's learning changes and build-model's alpha
// 0.1), a random 0/1 reward after it. Chunk types of the K new
// candidates: "repeated" draws each uniformly from the C types (types repeat and are grouped);
// "distinct" draws them without repetition, avoiding the held types while C allows (when
// K + W > C every type is used and the rest repeat as little as possible).
#include <CLI/CLI.hpp>

#include "util/cli.hpp"
#include <algorithm>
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

// K new candidate types (see the file comment).
std::vector<int> draw_types(util::Rng& rng, int K, int C, bool distinct,
                            const std::vector<wm::Chunk>& held) {
  std::vector<int> out;
  if (!distinct) {
    for (int i = 0; i < K; ++i) out.push_back(int(rng.below(uint64_t(C))));
    return out;
  }
  std::vector<int> uses(size_t(C), 0);
  for (auto& h : held)
    for (int i = 0; i < C; ++i)
      if (h.feature(size_t(i)) == 1.0) ++uses[size_t(i)];
  for (int i = 0; i < K; ++i) {  // a least-used type, uniformly among the ties
    const int lo = *std::min_element(uses.begin(), uses.end());
    std::vector<int> cand;
    for (int t = 0; t < C; ++t)
      if (uses[size_t(t)] == lo) cand.push_back(t);
    const int t = cand[size_t(rng.below(cand.size()))];
    ++uses[size_t(t)];
    out.push_back(t);
  }
  return out;
}
}  // namespace

int main(int argc, char** argv) {
  return util::run_main("bench-wm", [&] {
    CLI::App app{"Working memory tick time"};
    bool json = false;
    int max_w = 6, only_w = 0, only_k = 0, only_c = 0;
    double budget_s = 2.0;
    uint64_t seed = 1;
    std::string types = "both", mode_name = "faithful";
    app.add_flag("--json", json, "print JSON");
    app.add_option("--max-capacity", max_w, "largest W (1..6)")->check(CLI::Range(1, 6));
    app.add_option("--capacity", only_w, "only this W (0 = 1..max)")->check(CLI::Range(0, 10));
    app.add_option("--new", only_k, "only this K (0 = 6 and 12)")->check(CLI::Range(0, 64));
    app.add_option("--chunk-size", only_c, "only this C (0 = 12 and 24)")->check(CLI::Range(0, 1000));
    app.add_option("--types", types, "candidate types: repeated, distinct or both")
        ->check(CLI::IsMember({"repeated", "distinct", "both"}));
    app.add_option("--budget", budget_s, "seconds per configuration (at least 5 ticks)");
    app.add_option("--seed", seed, "candidate draws and weights");
    app.add_option("--mode", mode_name, "WM learning mode: faithful (WMtk, alpha 1e-4) or reliable (docs/wm.md, alpha 0.1)")
        ->check(CLI::IsMember({"faithful", "reliable"}));
    if (int rc = 0; !wmscene::util::parse_command_line(app, argc, argv, "bench-wm", rc)) return rc;
    std::vector<int> Ws, Ks = {6, 12}, Cs = {12, 24};
    if (only_w) Ws = {only_w};
    else for (int W = 1; W <= max_w; ++W) Ws.push_back(W);
    if (only_k) Ks = {only_k};
    if (only_c) Cs = {only_c};
    std::vector<bool> modes;
    if (types != "distinct") modes.push_back(false);
    if (types != "repeated") modes.push_back(true);
    nlohmann::json rows = nlohmann::json::array();
    if (!json)
      std::printf("%-3s %-3s %-3s %-9s %-10s %-10s %-12s %-10s %-9s %-10s %-10s %-7s %-9s\n",
                  "W", "K", "C", "types", "ms/tick", "toolkit", "ratio", "plain_ms", "speedup",
                  "contents", "all", "store", "setup_ms");
    for (int W : Ws)
      for (int K : Ks)
        for (int C : Cs)
          for (bool distinct : modes) {
            wm::Options o;
            o.set_mode(wm::mode_from_string(mode_name, "--mode"));
            o.capacity = W; o.chunk_size = C; o.state_size = 1; o.seed = seed;
            o.alpha = mode_name == "reliable" ? 0.1 : 1e-4;
            util::Stopwatch setup;
            wm::WorkingMemory m(o);
            const double setup_ms = setup.ms();
            util::Rng rng(seed * 1000 + uint64_t(W * 100 + K * 10 + C) + (distinct ? 7 : 0));
            std::vector<double> ms, plain;
            double plain_s = 0;
            uint64_t considered = 0, all = 0;
            int fills = 0;
            util::Stopwatch total;
            auto chunks = [&](const std::vector<int>& ts) {
              std::vector<wm::Chunk> c;
              for (int t : ts) c.push_back(wm::Chunk::one_hot("c" + std::to_string(t), C, t));
              return c;
            };
            while (ms.size() < 5 || (total.seconds() < budget_s && ms.size() < 2000)) {
              // Fill the memory: a new episode, a tick offering W chunks (no update), until
              // all W are held.
              do {
                if (++fills > 100 + 50 * int(ms.size()))
                  throw util::Error("bench-wm: cannot fill the memory at W = " +
                                    std::to_string(W));
                m.start_episode({1.0}, 0.0);
                m.tick(chunks(draw_types(rng, W, C, distinct, {})), {}, false);
              } while (int(m.contents().size()) != W);
              const auto c = chunks(draw_types(rng, K, C, distinct, m.contents()));
              all = wm::content_count(K + W, W);
              if (plain_s < budget_s / 2 || plain.size() < 3) {  // the peer, same state
                util::Stopwatch sp;
                m.greedy_choice(c, true);
                plain.push_back(sp.ms());
                plain_s += sp.seconds();
              }
              util::Stopwatch sw;
              const auto r = m.tick(c);  // pool: the K new, then the W held
              ms.push_back(sw.ms());
              considered = r.contents_considered;
              m.set_reward(rng.bernoulli(0.5) ? 1.0 : 0.0);
            }
            const double plain_med = util::median(plain);
            const double med = util::median(ms), tk = toolkit_ms(W, K, C);
            const char* store = o.conj_units() <= o.dense_limit ? "dense" : "sparse";
            const char* tname = distinct ? "distinct" : "repeated";
            if (json) {
              rows.push_back({{"capacity", W}, {"new_candidates", K}, {"chunk_size", C},
                              {"types", tname}, {"mode", mode_name}, {"ms_per_tick_median", med},
                              {"ticks", ms.size()}, {"fill_ticks", fills},
                              {"toolkit_ms", tk < 0 ? nlohmann::json() : nlohmann::json(tk)},
                              {"contents_considered", considered}, {"contents_all", all},
                              {"plain_argmax_ms_median", plain_med}, {"plain_ticks", plain.size()},
                              {"construct_ms", setup_ms},
                              {"store", store}});
            } else {
              char tks[32] = "-", ratio[32] = "-";
              if (tk >= 0) {
                std::snprintf(tks, sizeof tks, "%g", tk);
                std::snprintf(ratio, sizeof ratio, "%.3g x", tk / med);
              }
              char sp[32];
              std::snprintf(sp, sizeof sp, "%.3g x", plain_med / med);
              std::printf("%-3d %-3d %-3d %-9s %-10.4g %-10s %-12s %-10.4g %-9s %-10llu %-10llu "
                          "%-7s %-9.3g\n",
                          W, K, C, tname, med, tks, ratio, plain_med, sp,
                          (unsigned long long)considered, (unsigned long long)all, store,
                          setup_ms);
              std::fflush(stdout);
            }
          }
    if (json) std::printf("%s\n", nlohmann::json{{"bench", "wm"}, {"rows", rows}}.dump(2).c_str());
    return 0;
  });
}

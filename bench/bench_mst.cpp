// bench-mst: exact MST over the real frames' vectors (and a synthetic set), plain Prim vs the
// lower-bound filter in the same run; median of repeats, share of exact pairs, peak RSS.
// --mst approx times the approximate tree instead; --compare times both and prints the weight
// ratio and the adjusted Rand index of the condensed cut's percepts (defaults) of the two trees.
#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <filesystem>

#include "features/extract.hpp"
#include "percepts/approx_mst.hpp"
#include "percepts/cluster.hpp"
#include "percepts/mst.hpp"
#include "percepts/synthetic.hpp"
#include "util/error.hpp"
#include "util/timer.hpp"

using namespace wmscene;

static features::FeatureSet load_frames(const std::string& dir, int max_frames, const std::string& device,
                                        int* grid_cols) {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".jpg" || e.path().extension() == ".png") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (max_frames > 0 && files.size() > static_cast<size_t>(max_frames)) files.resize(max_frames);
  util::require(!files.empty(), "--images", "no .jpg/.png frames in " + dir);
  const features::FeatureParams paper;  // named: GCC 12 warns of a temporary's strings
  features::Extractor ex(paper, features::DeviceSpec::parse(device));
  features::FeatureSet all;
  for (size_t i = 0; i < files.size(); ++i) {
    const cv::Mat img = cv::imread(files[i]);
    util::require(!img.empty(), files[i], "cannot be read");
    auto f = ex.extract(img, files[i]);
    if (i == 0) {
      all = f.set;
      *grid_cols = f.grid.cols;
    } else {
      all.append(f.set);
      if (*grid_cols != f.grid.cols) *grid_cols = 0;  // frames of other sizes: no common grid
    }
  }
  return all;
}

int main(int argc, char** argv) {
  return util::run_main("bench-mst", [&]() {
    CLI::App app{"MST benchmark: plain Prim vs lower-bound filter, or the approximate tree against the exact one"};
    std::string images = "../shared/data/rtabmap-hallway/lap1", device = "auto";
    size_t synthetic = 66740;
    int repeats = 3, plain_repeats = 1, threads = 2, frames = 0, core_k = 0;
    bool json = false, compare = false;
    std::string method = "exact";
    percepts::ApproxMstOptions approx;
    percepts::MstOptions defaults;
    int hist_groups = defaults.hist_groups, texture_groups = defaults.texture_groups;
    app.add_option("--images", images, "folder of real frames ('' to skip)");
    app.add_option("--frames", frames, "use at most this many frames (0: all)");
    app.add_option("--device", device, "feature device: auto|opencl|scalar");
    app.add_option("--synthetic", synthetic, "rows of the synthetic set (0 to skip)");
    app.add_option("--repeats", repeats, "runs of the filtered MST (median reported)");
    app.add_option("--plain-repeats", plain_repeats, "runs of the plain Prim (0 to skip)");
    app.add_option("--threads", threads, "MST threads");
    app.add_option("--core-k", core_k, "also time a mutual-reachability tree with this k (0: no)");
    app.add_option("--hist-groups", hist_groups, "histogram groups of the lower bound");
    app.add_option("--texture-groups", texture_groups, "texture groups of the lower bound");
    app.add_option("--mst", method, "the timed tree: exact (plain Prim vs filter) or approx");
    app.add_option("--mst-k", approx.k, "approx: neighbours per vector in the kNN graph");
    app.add_option("--mst-checks", approx.checks, "approx: search-tree leaves searched per vector");
    app.add_option("--mst-rounds", approx.rounds, "approx: NN-descent rounds at most");
    app.add_option("--mst-window", approx.window, "approx: neighbouring rows offered to each row");
    app.add_option("--mst-leaf-size", approx.leaf_size, "approx: the search tree's largest leaf");
    app.add_option("--mst-branching", approx.branching, "approx: the search tree's centres per node");
    app.add_flag("--compare", compare, "time exact and approx; weight ratio and percept ARI (condensed cut, defaults)");
    app.add_flag("--json", json, "print one JSON line per data set");
    CLI11_PARSE(app, argc, argv);
    std::setvbuf(stdout, nullptr, _IOLBF, 0);  // one line at a time, also into a pipe
    util::require(method == "exact" || method == "approx", "--mst", "must be exact or approx, not '" + method + "'");
    approx.Check();
    std::vector<std::pair<std::string, features::FeatureSet>> sets;
    if (!images.empty() && std::filesystem::is_directory(images)) sets.push_back({"real", load_frames(images, frames, device, &approx.grid_cols)});
    if (synthetic > 0) {
      percepts::SyntheticOptions o;
      o.rows = synthetic;
      o.clusters = 12;
      sets.push_back({"synthetic", percepts::synthetic_windows(o)});
    }
    for (auto& [name, set] : sets) {
      auto run = [&](bool filter, int reps, int k, bool approximate = false) {
        std::vector<double> secs;
        percepts::Mst last;
        for (int r = 0; r < reps; ++r) {
          percepts::MstOptions o;
          o.threads = threads;
          o.lower_bound_filter = filter;
          o.core_k = k;
          o.hist_groups = hist_groups;
          o.texture_groups = texture_groups;
          util::Stopwatch clock;
          last = approximate ? percepts::approximate_spanning_tree(set, o, approx) : percepts::minimum_spanning_tree(set, o);
          secs.push_back(clock.seconds());
        }
        return std::make_pair(util::median(secs), last);
      };
      if (compare || method == "approx") {
        const auto [as, a] = run(true, repeats, 0, true);
        std::printf("%-9s rows %zu  approx k %d, %d leaves: %.2f s (median of %d, %d threads; kNN graph %.2f s, "
                    "%llu exact distances = %.1f a row, %llu pieces joined exactly)  total weight %.9g\n",
                    name.c_str(), set.rows(), approx.k, approx.checks, as, repeats, threads, a.stats.knn_seconds,
                    static_cast<unsigned long long>(a.stats.knn_exact), double(a.stats.knn_exact) / set.rows(),
                    static_cast<unsigned long long>(a.stats.knn_pieces), a.total_weight);
        double es = 0, ratio = 0, ari = 0;
        if (compare) {
          const auto [e_s, e] = run(true, repeats, 0);
          es = e_s;
          ratio = a.total_weight / e.total_weight;
          percepts::ClusterOptions co;
          co.threads = threads;
          const auto ce = percepts::cluster_percepts(set, e, co), ca = percepts::cluster_percepts(set, a, co);
          ari = percepts::adjusted_rand_index(ce.labels, ca.labels);
          std::printf("          exact: %.2f s (median of %d)  speed-up %.1fx  weight ratio approx/exact %.6f  "
                      "percepts %d vs %d, ARI %.4f\n",
                      es, repeats, es / as, ratio, ce.clusters, ca.clusters, ari);
        }
        std::printf("          peak RSS %.0f MiB\n", util::peak_rss_mib());
        if (json)
          std::printf("{\"set\":\"%s\",\"rows\":%zu,\"threads\":%d,\"k\":%d,\"checks\":%d,\"approx_s\":%.3f,"
                      "\"knn_s\":%.3f,\"pieces\":%llu,\"exact_s\":%.3f,\"weight_ratio\":%.6f,\"ari\":%.4f,"
                      "\"peak_rss_mib\":%.0f}\n",
                      name.c_str(), set.rows(), threads, approx.k, approx.checks, as, a.stats.knn_seconds,
                      static_cast<unsigned long long>(a.stats.knn_pieces), es, ratio, ari, util::peak_rss_mib());
        continue;
      }
      const auto [fs, f] = run(true, repeats, 0);
      std::printf("%-9s rows %zu  filtered: %.2f s (median of %d, %d threads)  total weight %.9g\n", name.c_str(),
                  set.rows(), fs, repeats, threads, f.total_weight);
      std::printf("          exact histogram term %.3f%% of pairs, full distance %.3f%%\n",
                  100.0 * f.stats.hist_exact / f.stats.pairs, 100.0 * f.stats.full_exact / f.stats.pairs);
      double ps = 0;
      bool same = true;
      if (plain_repeats > 0) {
        const auto [p_s, p] = run(false, plain_repeats, 0);
        ps = p_s;
        same = p.total_weight == f.total_weight;
        for (size_t i = 0; same && i < p.edges.size(); ++i)
          same = p.edges[i].u == f.edges[i].u && p.edges[i].v == f.edges[i].v;
        std::printf("          plain Prim: %.2f s (median of %d)  ratio %.1fx  same tree: %s\n", ps, plain_repeats, ps / fs,
                    same ? "yes" : "NO");
      }
      double ms = 0, cs = 0;
      if (core_k > 0) {
        const auto [m_s, m] = run(true, 1, core_k);
        ms = m_s;
        cs = m.stats.core_seconds;
        std::printf("          mutual reachability k=%d: %.2f s (core distances %.2f s)\n", core_k, ms, cs);
      }
      std::printf("          peak RSS %.0f MiB\n", util::peak_rss_mib());
      if (json)
        std::printf("{\"set\":\"%s\",\"rows\":%zu,\"threads\":%d,\"filtered_s\":%.3f,\"plain_s\":%.3f,\"hist_exact_share\":%.5f,"
                    "\"full_exact_share\":%.5f,\"same_tree\":%s,\"mr_s\":%.3f,\"core_s\":%.3f,\"peak_rss_mib\":%.0f}\n",
                    name.c_str(), set.rows(), threads, fs, ps, double(f.stats.hist_exact) / f.stats.pairs,
                    double(f.stats.full_exact) / f.stats.pairs, same ? "true" : "false", ms, cs, util::peak_rss_mib());
    }
    return 0;
  });
}

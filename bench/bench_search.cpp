// bench-search: the 3-way search tree vs exact NN vs FLANN on the real frames. The first
// frames form the labelled database (labels: exact MST + condensed tree + join, the default
// percept rule), the last --test-frames frames are queried. One core.
#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include "features/cli_options.hpp"
#include "features/extract.hpp"
#include "index/flann_baseline.hpp"
#include "index/nearest.hpp"
#include "index/search_tree.hpp"
#include "percepts/cluster.hpp"
#include "percepts/mst.hpp"
#include "util/error.hpp"
#include "util/timer.hpp"

using namespace wmscene;

int main(int argc, char** argv) {
  return util::run_main("bench-search", [&]() {
    CLI::App app{"Search benchmark: 3-way tree, exact NN, FLANN"};
    std::string images = "../shared/data/rtabmap-hallway/lap1", device = "auto";
    int test_frames = 9, repeats = 3;
    double min_cluster = 0.01;
    index::SearchTreeOptions tree_options;
    bool json = false;
    app.add_option("--images", images, "folder of real frames");
    app.add_option("--device", device, "feature device: auto|opencl|scalar");
    app.add_option("--test-frames", test_frames, "last frames used as queries");
    app.add_option("--repeats", repeats, "timing runs (median reported)");
    app.add_option("--min-cluster-size", min_cluster, "condensed-tree minimum cluster size (fraction)");
    app.add_option("--branching", tree_options.branching, "tree branching");
    app.add_option("--leaf-size", tree_options.leaf_size, "tree leaf size");
    app.add_option("--seed", tree_options.seed, "tree seed");
    std::vector<int> flann_checks{1, 50, 200, 800};
    app.add_option("--flann-checks", flann_checks, "FLANN leaf budgets measured (none: skip FLANN)");
    // Tree variants measured beside the paper's, each "trials:spill:max_leaves" (branching and
    // leaf size from --branching / --leaf-size).
    std::vector<std::string> variants{"1:0.05:8", "1:0.1:8", "4:0:1", "4:0.05:8", "4:0.1:8", "8:0.1:8"};
    app.add_option("--variants", variants, "tree variants centre_trials:spill:max_leaves");
    app.add_flag("--json", json, "print one JSON line");
    features::FeatureParams params;
    features::add_histogram_options(app, params);
    CLI11_PARSE(app, argc, argv);
    std::setvbuf(stdout, nullptr, _IOLBF, 0);  // one line at a time, also into a pipe
    std::vector<std::string> files;
    for (const auto& e : std::filesystem::directory_iterator(images))
      if (e.path().extension() == ".jpg" || e.path().extension() == ".png") files.push_back(e.path().string());
    std::sort(files.begin(), files.end());
    util::require(files.size() > static_cast<size_t>(test_frames), "--images", "needs more frames than --test-frames");
    features::Extractor ex(params, features::DeviceSpec::parse(device));
    std::printf("features: %s\n", params.describe().c_str());
    auto db = std::make_shared<features::FeatureSet>();
    std::vector<features::FeatureSet> queries;
    for (size_t i = 0; i < files.size(); ++i) {
      auto f = ex.extract(cv::imread(files[i]), files[i]);
      if (i + test_frames < files.size()) {
        if (i == 0) *db = f.set;
        else db->append(f.set);
      } else {
        queries.push_back(std::move(f.set));
      }
    }
    util::Stopwatch clock;
    const auto mst = percepts::minimum_spanning_tree(*db);
    percepts::ClusterOptions co;
    co.min_cluster_size = min_cluster;
    const auto cl = percepts::cluster_percepts(*db, mst, co);
    std::printf("database: %zu rows from %zu frames, %d percepts, %zu labelled (%.1f s MST + cut)\n", db->rows(),
                files.size() - test_frames, cl.clusters,
                db->rows() - std::count(cl.labels.begin(), cl.labels.end(), 0), clock.seconds());
    clock.restart();
    index::SearchTree tree(db, cl.labels, tree_options);
    const double tree_build = clock.seconds();
    std::printf("tree: %zu nodes, %zu leaves, depth %d, built in %.2f s\n", tree.nodes(), tree.leaves(), tree.depth(),
                tree_build);
    clock.restart();
    std::unique_ptr<index::FlannBaseline> flann;
    if (!flann_checks.empty()) {
      flann = std::make_unique<index::FlannBaseline>(db, cl.labels);
      std::printf("FLANN: reduced dense form %zu dims, built in %.2f s\n", flann->dense_dims(), clock.seconds());
    }
    index::BruteForce exact(db, cl.labels);
    std::vector<std::vector<int>> truth(queries.size());
    size_t windows = 0;
    for (size_t f = 0; f < queries.size(); ++f)
      for (size_t r = 0; r < queries[f].rows(); ++r) truth[f].push_back(exact.search(queries[f], r).label), ++windows;
    const double per_frame = static_cast<double>(windows) / queries.size();
    struct Row {
      std::string name;
      double ms_frame, ms_3337, agree, comps;
    };
    std::vector<Row> rows;
    auto measure = [&](const std::string& name, auto&& search) {
      std::vector<double> times;
      size_t agree = 0, comps = 0;
      for (int rep = 0; rep < repeats; ++rep) {
        agree = comps = 0;
        for (size_t f = 0; f < queries.size(); ++f) {
          util::Stopwatch c;
          for (size_t r = 0; r < queries[f].rows(); ++r) {
            const auto nb = search(queries[f], r);
            agree += nb.label == truth[f][r];
            comps += nb.distance_computations;
          }
          times.push_back(c.ms());
        }
      }
      const double ms = util::median(times);
      rows.push_back({name, ms, ms * 3337.0 / per_frame, 100.0 * agree / windows, double(comps) / windows});
    };
    measure("tree checks=1", [&](const features::FeatureSet& q, size_t r) { return tree.search(q, r, 1); });
    measure("tree checks=4", [&](const features::FeatureSet& q, size_t r) { return tree.search(q, r, 4); });
    measure("tree checks=16", [&](const features::FeatureSet& q, size_t r) { return tree.search(q, r, 16); });
    for (const std::string& v : variants) {
      index::SearchTreeOptions o = tree_options;
      char sep1 = 0, sep2 = 0;
      std::istringstream in(v);
      in >> o.centre_trials >> sep1 >> o.spill >> sep2 >> o.max_leaves;
      util::require(in && sep1 == ':' && sep2 == ':', "--variants", "expected trials:spill:max_leaves, got " + v);
      clock.restart();
      index::SearchTree vt(db, cl.labels, o);
      std::printf("tree %s: %zu nodes, depth %d, built in %.2f s\n", v.c_str(), vt.nodes(), vt.depth(), clock.seconds());
      measure("tree " + v, [&](const features::FeatureSet& q, size_t r) { return vt.search(q, r, 1); });
    }
    for (int checks : flann_checks)
      measure("FLANN checks=" + std::to_string(checks),
              [&](const features::FeatureSet& q, size_t r) { return flann->search(q, r, checks); });
    std::printf("%zu query frames, %.0f windows each; exact-NN labels are the reference\n", queries.size(), per_frame);
    std::printf("%-20s %12s %16s %12s %14s\n", "method", "ms/frame", "ms/3337 windows", "agree %", "dist/query");
    for (const auto& r : rows)
      std::printf("%-20s %12.2f %16.2f %12.2f %14.1f\n", r.name.c_str(), r.ms_frame, r.ms_3337, r.agree, r.comps);
    if (json) {
      std::printf("{\"db_rows\":%zu,\"percepts\":%d,\"tree_nodes\":%zu,\"tree_depth\":%d,\"results\":[", db->rows(),
                  cl.clusters, tree.nodes(), tree.depth());
      for (size_t i = 0; i < rows.size(); ++i)
        std::printf("%s{\"method\":\"%s\",\"ms_frame\":%.3f,\"ms_3337\":%.3f,\"agree\":%.3f,\"dist_per_query\":%.2f}",
                    i ? "," : "", rows[i].name.c_str(), rows[i].ms_frame, rows[i].ms_3337, rows[i].agree, rows[i].comps);
      std::printf("]}\n");
    }
    return 0;
  });
}

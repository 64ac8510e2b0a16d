// bench-segmentation: percept quality against make-hallway ground truth, per class and cut rule.
// Features of the training frames (once), the exact MST (plain, and mutual reachability for the
// rules that ask for it), percepts with each rule, the search tree of the labelled database,
// then every window of the test frames labelled through the tree (the model's single descent,
// as pipeline::Perceiver does). A window's ground-truth class is the majority class of its
// mask pixels that its features describe: every pixel of the window; with --segments graph
// those of its centre's segment; with --segment-pool segment those of every window pooled into
// its segment (counted as often as the pooled histogram counts them). Per class: the best percept's purity (share of its test windows of that class)
// and coverage (share of the class's test windows it holds); the goal (issue 4) is purity >=
// 0.8 and coverage >= 0.6 for each of the paper's six classes. With --segment-pool segment the
// MST and the cut run over one row per segment, as build-model does (features::group_equal_rows). Optionally (--real DIR) the same
// rules on unlabelled real frames: unassigned share, percept sizes, frames they recur in.
#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include <array>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <thread>

#include "features/cli_options.hpp"
#include "features/coarsen.hpp"
#include "features/extract.hpp"
#include "features/segment.hpp"
#include "index/nearest.hpp"
#include "index/search_tree.hpp"
#include "io/image.hpp"
#include "percepts/cluster.hpp"
#include "percepts/mst.hpp"
#include "percepts/table.hpp"
#include "sim/classes.hpp"
#include "util/error.hpp"
#include "util/timer.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

namespace {

struct Frames {
  features::FeatureSet set;
  std::vector<int> frame_of;  // per row
  std::vector<int> truth;     // per row: majority mask class, -1 without masks
  std::vector<float> share;   // per row: that class's share of the window's pixels
  size_t frames = 0;
};

Frames load(const std::string& dir, bool masks, features::Extractor& ex, const features::CoarsenOptions& co) {
  Frames out;
  const auto files = io::list_images(dir);
  util::require(!files.empty(), dir, "holds no images");
  features::FeatureSet all;
  for (size_t i = 0; i < files.size(); ++i) {
    const cv::Mat img = io::load_image(files[i]);
    auto f = ex.extract(img, files[i]);
    if (i == 0) all = f.set;
    else all.append(f.set);
    out.frame_of.insert(out.frame_of.end(), f.set.rows(), static_cast<int>(i));
    if (masks) {
      const fs::path mp = fs::path(dir) / "masks" / (fs::path(files[i]).stem().string() + ".png");
      const cv::Mat mask = cv::imread(mp.string(), cv::IMREAD_UNCHANGED);
      util::require(!mask.empty() && mask.type() == CV_8UC1 && mask.size() == img.size(), mp.string(),
                    "missing or not an 8-bit mask of the frame's size");
      // The class counts of the pixels each window describes.
      const features::FeatureParams& fp = ex.params();
      const bool masked = fp.segments != "none", pooled = masked && fp.segment.pool == "segment";
      cv::Mat seg;
      if (masked) seg = features::segment_graph(features::normalise_colour(features::to_bgr8(img, files[i]), fp), fp.segment);
      const int n = f.grid.window;
      std::vector<std::array<int, 256>> count(static_cast<size_t>(f.grid.count()));
      for (int w = 0; w < f.grid.count(); ++w) {
        auto& c = count[static_cast<size_t>(w)];
        c.fill(0);
        const int centre = masked ? seg.at<int32_t>(f.grid.y(w) + n / 2, f.grid.x(w) + n / 2) : 0;
        for (int y = f.grid.y(w); y < f.grid.y(w) + n; ++y)
          for (int x = f.grid.x(w); x < f.grid.x(w) + n; ++x)
            if (!masked || seg.at<int32_t>(y, x) == centre) ++c[mask.at<uint8_t>(y, x)];
      }
      if (pooled) {  // every window of a segment describes the pooled pixels
        std::map<int32_t, std::array<int, 256>> per_segment;
        for (int w = 0; w < f.grid.count(); ++w) {
          auto [it, fresh] = per_segment.try_emplace(seg.at<int32_t>(f.grid.y(w) + n / 2, f.grid.x(w) + n / 2));
          if (fresh) it->second.fill(0);
          for (int k = 0; k < 256; ++k) it->second[static_cast<size_t>(k)] += count[static_cast<size_t>(w)][static_cast<size_t>(k)];
        }
        for (int w = 0; w < f.grid.count(); ++w)
          count[static_cast<size_t>(w)] = per_segment[seg.at<int32_t>(f.grid.y(w) + n / 2, f.grid.x(w) + n / 2)];
      }
      for (const auto& c : count) {
        const auto top = std::max_element(c.begin(), c.end());
        int total = 0;
        for (int v : c) total += v;
        out.truth.push_back(static_cast<int>(top - c.begin()));
        out.share.push_back(static_cast<float>(*top) / float(std::max(1, total)));
      }
    }
  }
  out.frames = files.size();
  out.set = co.identity() ? std::move(all) : features::coarsen(all, ex.params(), co);
  return out;
}

struct Rule {
  std::string name;
  percepts::ClusterOptions options;
  bool mutual = false;  // mutual-reachability tree
};

std::string pct(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f", 100.0 * x);
  return b;
}

// The exact 1-NN class of sampled test windows: how separable the classes are per window under
// the distance, before any clustering.
void nn_ceiling(const Frames& tr, const Frames& te, size_t sample, int threads) {
  auto db = std::make_shared<const features::FeatureSet>(tr.set);
  const index::BruteForce bf(db, tr.truth);
  std::vector<size_t> rows;
  const size_t step = std::max<size_t>(1, te.set.rows() / sample);
  for (size_t w = 0; w < te.set.rows(); w += step) rows.push_back(w);
  std::vector<int> got(rows.size());
  util::Stopwatch c;
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      for (size_t i = static_cast<size_t>(t); i < rows.size(); i += static_cast<size_t>(threads))
        got[i] = bf.search(te.set, rows[i]).label;
    });
  for (auto& th : pool) th.join();
  std::vector<size_t> n(sim::kNumClasses, 0), hit(sim::kNumClasses, 0), as(sim::kNumClasses, 0);
  size_t all = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const int truth = te.truth[rows[i]];
    ++n[static_cast<size_t>(truth)];
    ++as[static_cast<size_t>(got[i])];
    if (got[i] == truth) ++hit[static_cast<size_t>(truth)], ++all;
  }
  std::printf("exact 1-NN class of %zu test windows (%.1f s): %s%% agree;", rows.size(), c.seconds(),
              pct(double(all) / rows.size()).c_str());
  for (int k = 1; k < sim::kNumClasses; ++k)
    if (n[k]) std::printf(" %s %s/%s (n=%zu)", sim::class_names()[k].substr(0, 5).c_str(),
                          pct(double(hit[k]) / n[k]).c_str(), pct(as[k] ? double(hit[k]) / as[k] : 0).c_str(), n[k]);
  std::printf("  [recall/precision %%]\n");
}

}  // namespace

int main(int argc, char** argv) {
  return util::run_main("bench-segmentation", [&]() {
    CLI::App app{"Segmentation against make-hallway ground truth, per class and cut rule"};
    std::string train, test, real, device = "auto", only;
    int threads = 2, core_k = 10, nn_sample = 0;
    features::CoarsenOptions co;  // the histogram the distance sees (identity: the paper's)
    app.add_option("--train", train, "training frames with masks/ (make-hallway --preset percepts: DIR/train)")->required();
    app.add_option("--test", test, "test frames with masks/ (DIR/test)")->required();
    app.add_option("--real", real, "also run the rules on these unlabelled frames ('' to skip)");
    app.add_option("--device", device, "feature device: auto|opencl|scalar");
    features::FeatureParams fp;
    features::add_segment_options(app, fp);
    app.add_option("--threads", threads, "threads");
    app.add_option("--core-k", core_k, "k of the mutual-reachability tree");
    app.add_option("--only", only, "run only the rules whose name contains one of these comma-separated strings");
    app.add_option("--h-merge", co.h_merge, "coarsen: hue bins merged");
    app.add_option("--s-merge", co.s_merge, "coarsen: saturation bins merged");
    app.add_option("--v-merge", co.v_merge, "coarsen: value bins merged");
    app.add_option("--soft", co.soft_axes, "coarsen: soft-binned axes (subset of hsv)");
    app.add_flag("--achromatic", co.achromatic, "coarsen: the lowest saturation bin (after merging) in hue bin 0");
    app.add_option("--nn-sample", nn_sample,
                   "also label this many test windows (evenly spaced) by the true class of their exact nearest "
                   "training window: the per-class ceiling of any clustering under this distance (0: skip)");
    CLI11_PARSE(app, argc, argv);
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
    features::Extractor ex(fp, features::DeviceSpec::parse(device));
    co.Check(ex.params());
    std::printf("histogram for the distance: %s\n", co.describe().c_str());

    std::vector<Rule> rules;
    auto add = [&](const std::string& name, auto edit, bool mutual = false) {
      Rule r{name, {}, mutual};
      r.options.threads = threads;
      edit(r.options);
      bool hit = only.empty();
      for (size_t a = 0; !hit && a <= only.size();) {  // comma-separated substrings
        const size_t b = std::min(only.find(',', a), only.size());
        hit = b > a && name.find(only.substr(a, b - a)) != std::string::npos;
        a = b + 1;
      }
      if (hit) rules.push_back(r);
    };
    add("condensed (default)", [](auto&) {});
    add("condensed m=0.005", [](auto& o) { o.min_cluster_size = 0.005; });
    add("condensed m=0.02", [](auto& o) { o.min_cluster_size = 0.02; });
    add("condensed m=0.05", [](auto& o) { o.min_cluster_size = 0.05; });
    add("condensed join=none", [](auto& o) { o.join = "none"; });
    add("condensed join 1.5", [](auto& o) { o.join_factor = 1.5; });
    add("condensed join 2.0", [](auto& o) { o.join_factor = 2.0; });
    add("condensed join 3.0", [](auto& o) { o.join_factor = 3.0; });
    add("eom m=0.01", [](auto& o) { o.select = "eom"; });
    add("eom m=0.005", [](auto& o) { o.select = "eom"; o.min_cluster_size = 0.005; });
    add("eom m=0.005 join 2.0", [](auto& o) { o.select = "eom"; o.min_cluster_size = 0.005; o.join_factor = 2.0; });
    add("eom m=0.002", [](auto& o) { o.select = "eom"; o.min_cluster_size = 0.002; });
    add("eom m=0.01 max=0.1", [](auto& o) { o.select = "eom"; o.max_cluster_size = 0.1; });
    for (int k = 6; k <= 12; k += 2)
      add("longest-edges K=" + std::to_string(k), [k](auto& o) { o.rule = "longest-edges"; o.clusters = k; });
    add("mutual k=" + std::to_string(core_k) + " condensed", [](auto&) {}, true);

    const std::vector<int> classes{1, 2, 3, 4, 5, 6};
    util::Stopwatch clock;
    Frames tr = load(train, true, ex, co), te = load(test, true, ex, co);
    std::printf("features: %zu train rows (%zu frames), %zu test rows (%zu frames), %.1f s\n", tr.set.rows(),
                tr.frames, te.set.rows(), te.frames, clock.seconds());
    {  // How mixed the test windows are: no per-window rule can be pure on mixed windows.
      std::printf("test windows whose majority class holds >= 80%% of the pixels, per class:");
      for (int c = 1; c < sim::kNumClasses; ++c) {
        size_t n = 0, pure = 0;
        for (size_t w = 0; w < te.truth.size(); ++w)
          if (te.truth[w] == c) ++n, pure += te.share[w] >= 0.8f;
        if (n) std::printf(" %s %s%% (n=%zu)", sim::class_names()[c].substr(0, 5).c_str(), pct(double(pure) / n).c_str(), n);
      }
      std::printf("\n");
    }
    if (nn_sample > 0) nn_ceiling(tr, te, static_cast<size_t>(nn_sample), threads);
    // --segment-pool segment: the MST and the cut over one row per segment, every window then
    // taking its segment's label (as pipeline::learn_percepts does).
    const bool pooled = ex.params().segments != "none" && ex.params().segment.pool == "segment";
    struct Units {
      features::RowGroups groups;
      features::FeatureSet set;
    };
    auto units_of = [&](const features::FeatureSet& set) {
      Units u;
      if (!pooled) return u;
      u.groups = features::group_equal_rows(set);
      u.set = set.subset(u.groups.first);
      std::printf("segment pooling: %zu segment vectors from %zu windows\n", u.set.rows(), set.rows());
      return u;
    };
    auto cluster = [&](const features::FeatureSet& set, const Units& u, const percepts::Mst& tree,
                       const percepts::ClusterOptions& options) {
      percepts::Clustering cl = percepts::cluster_percepts(pooled ? u.set : set, tree, options);
      if (pooled) {
        std::vector<int> per_window(set.rows());
        for (size_t r = 0; r < per_window.size(); ++r) per_window[r] = cl.labels[u.groups.of[r]];
        cl.labels = std::move(per_window);
      }
      return cl;
    };
    const Units tr_units = units_of(tr.set);
    std::map<bool, percepts::Mst> trees;
    auto tree_of = [&](const features::FeatureSet& set, bool mutual) {
      percepts::MstOptions mo;
      mo.threads = threads;
      mo.core_k = mutual ? core_k : 0;
      if (set.texture_dims > 0) mo.texture_groups = std::min(mo.texture_groups, set.texture_dims);
      util::Stopwatch c;
      auto t = percepts::minimum_spanning_tree(set, mo);
      std::printf("mst (%s): %.1f s\n", mutual ? "mutual" : "plain", c.seconds());
      return t;
    };
    auto db = std::make_shared<const features::FeatureSet>(tr.set);

    std::printf("\n| rule | P | test unassigned %% |");
    for (int c : classes) std::printf(" %s pur/cov |", sim::class_names()[c].c_str());
    std::printf(" goal |\n|---|---|---|");
    for (size_t i = 0; i < classes.size(); ++i) std::printf("---|");
    std::printf("---|\n");
    std::vector<std::string> details, clean_rows;
    for (const Rule& r : rules) {
      if (!trees.count(r.mutual)) trees[r.mutual] = tree_of(pooled ? tr_units.set : tr.set, r.mutual);
      const percepts::Clustering cl = cluster(tr.set, tr_units, trees[r.mutual], r.options);
      index::SearchTree st(db, cl.labels, index::SearchTreeOptions{});
      const int P = cl.clusters;
      // Counts over every test window, and over the clean ones (majority class >= 80% of the
      // window's pixels): a mixed window's majority is a coin toss for any per-window rule.
      using Counts = std::vector<std::vector<size_t>>;
      Counts cnt(static_cast<size_t>(P + 1), std::vector<size_t>(sim::kNumClasses, 0)), cnt_clean = cnt;
      for (size_t w = 0; w < te.set.rows(); ++w) {
        const int l = st.search(te.set, w).label;
        ++cnt[static_cast<size_t>(l)][static_cast<size_t>(te.truth[w])];
        if (te.share[w] >= 0.8f) ++cnt_clean[static_cast<size_t>(l)][static_cast<size_t>(te.truth[w])];
      }
      // " pur/cov |" per class (the best percept: the purity >= 80% one with the largest
      // coverage, else the largest coverage) and " met/6 |".
      auto score = [&](const Counts& n) {
        std::vector<size_t> per_class(sim::kNumClasses, 0), per_percept(static_cast<size_t>(P + 1), 0);
        for (int p = 0; p <= P; ++p)
          for (int c = 0; c < sim::kNumClasses; ++c) per_class[c] += n[p][c], per_percept[p] += n[p][c];
        std::string row;
        int met = 0;
        for (int c : classes) {
          int best = 0;
          bool best_pure = false;
          double best_cov = -1;
          for (int p = 1; p <= P; ++p) {
            if (!per_percept[p] || !per_class[c]) continue;
            const double pur = double(n[p][c]) / per_percept[p], cov = double(n[p][c]) / per_class[c];
            const bool pure = pur >= 0.8;
            if ((pure && !best_pure) || (pure == best_pure && cov > best_cov)) best = p, best_pure = pure, best_cov = cov;
          }
          if (best == 0) {
            row += " - |";
            continue;
          }
          const double pur = double(n[best][c]) / per_percept[best], cov = double(n[best][c]) / per_class[c];
          const bool ok = pur >= 0.8 && cov >= 0.6;
          met += ok;
          row += " " + pct(pur) + "/" + pct(cov) + (ok ? " ok" : "") + " |";
        }
        size_t all = 0;
        for (size_t x : per_percept) all += x;
        return "| " + r.name + " | " + std::to_string(P) + " | " + pct(all ? double(per_percept[0]) / all : 0) + " |" +
               row + " " + std::to_string(met) + "/6 |";
      };
      std::printf("%s\n", score(cnt).c_str());
      clean_rows.push_back(score(cnt_clean));
      std::vector<size_t> per_percept(static_cast<size_t>(P + 1), 0);
      for (int p = 0; p <= P; ++p)
        for (size_t x : cnt[p]) per_percept[p] += x;
      // Details: every percept's test share and majority class.
      std::string d = r.name + ": train unassigned " + pct(double(std::count(cl.labels.begin(), cl.labels.end(), 0)) / cl.labels.size()) + "%;";
      for (int p = 1; p <= P; ++p) {
        const auto& row = cnt[p];
        const int maj = static_cast<int>(std::max_element(row.begin(), row.end()) - row.begin());
        d += " " + std::to_string(p) + ":" + pct(double(per_percept[p]) / te.set.rows()) + "%" +
             sim::class_names()[maj].substr(0, 5) + "(" + pct(per_percept[p] ? double(row[maj]) / per_percept[p] : 0) + ")";
      }
      details.push_back(d);
    }
    std::printf("\nthe same, clean test windows only (majority class >= 80%% of the pixels)\n");
    for (const auto& row : clean_rows) std::printf("%s\n", row.c_str());
    std::printf("\nper rule: test share of each percept, its majority class (purity %%)\n");
    for (const auto& d : details) std::printf("  %s\n", d.c_str());

    if (real.empty()) return 0;
    Frames re = load(real, false, ex, co);
    std::printf("\nreal frames %s: %zu rows, %zu frames\n", real.c_str(), re.set.rows(), re.frames);
    trees.clear();
    const Units re_units = units_of(re.set);
    std::printf("| rule | P | unassigned %% | largest %% | percepts: %% of rows / frames |\n|---|---|---|---|---|\n");
    for (const Rule& r : rules) {
      if (r.options.rule == "longest-edges" && r.options.clusters != 12) continue;
      if (!trees.count(r.mutual)) trees[r.mutual] = tree_of(pooled ? re_units.set : re.set, r.mutual);
      const percepts::Clustering cl = cluster(re.set, re_units, trees[r.mutual], r.options);
      const auto table = percepts::percept_table(re.set, cl.labels, re.frame_of, {});
      size_t un = std::count(cl.labels.begin(), cl.labels.end(), 0), largest = 0;
      std::string s;
      for (const auto& t : table) {
        largest = std::max(largest, static_cast<size_t>(t.size));
        char b[48];
        std::snprintf(b, sizeof b, " %.1f/%zu", 100.0 * static_cast<double>(t.size) / re.set.rows(), t.frames.size());
        s += b;
      }
      std::printf("| %s | %d | %s | %.1f |%s |\n", r.name.c_str(), cl.clusters, pct(double(un) / re.set.rows()).c_str(),
                  100.0 * largest / re.set.rows(), s.c_str());
    }
    return 0;
  });
}

// bench-keypoint-percepts: the paper's percept stage and classifiers on keypoint descriptors
// instead of the window grid (issue 12, docs/results/percepts.md "keypoint percepts").
//
// What it measures: whether percepts carry the place when the unit they are learned from is a
// descriptor that repeats across views (ORB at detected keypoints), with everything after the
// descriptor as in build-model and evaluate:
//  * the exact minimum spanning tree of the training descriptors under the Hamming distance
//    (Prim, O(n^2); the 42 real folds of about 15 000 descriptors each take 26 s in all, classifiers included);
//  * the condensed cut of percepts::cut_tree (the smallest percept in descriptors, no join);
//  * a query descriptor takes the percept of its nearest training descriptor when that one is
//    in a core and within join_factor x the core's longest internal edge, else none;
//  * a frame's chunks: one per percept present, its area the share of the frame's keypoints,
//    the K of largest area x idf (0: every one);
//  * pipeline::train_voting_classifiers (the reliable WM, the perceptron, the SVM on tfidf),
//    frozen, with build-model's defaults.
// Protocols as evaluate's: --labels CSV (leave-one-out: each fold's percepts learned without
// the held-out frame) or --train-labels / --test-labels; frames with margin = 1 feed the
// percepts but are neither trained on nor scored.
//
// A measurement, not the pipeline: build-model and the runtime still learn percepts of windows.
#include <CLI/CLI.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "baselines/baselines.hpp"
#include "eval/peers_internal.hpp"
#include "eval/scoring.hpp"
#include "io/image.hpp"
#include "io/labels.hpp"
#include "percepts/cluster.hpp"
#include "pipeline/builder.hpp"
#include "util/cli.hpp"
#include "util/error.hpp"
#include "util/timer.hpp"

using namespace wmscene;

namespace {

using eval::detail::Bits;  // an ORB descriptor, with eval::detail::hamming (the orb peers')
using eval::detail::hamming;

struct Frame {
  std::vector<Bits> descriptors;
  std::vector<int> label;  // per target
  bool margin = false;
};

std::vector<Frame> load_frames(const std::string& csv, const std::vector<std::string>& targets, int features) {
  const io::LabelTable table = io::read_labels(csv);
  std::vector<std::vector<int>> columns;
  for (const auto& t : targets) columns.push_back(table.binary_column(t));
  const std::vector<int> margin = table.column_index("margin") >= 0 ? table.binary_column("margin")
                                                                   : std::vector<int>(table.paths.size(), 0);
  cv::Ptr<cv::ORB> orb = cv::ORB::create(features);
  std::vector<Frame> out;
  for (size_t r = 0; r < table.paths.size(); ++r) {
    Frame f;
    for (const auto& c : columns) f.label.push_back(c[r]);
    f.margin = margin[r] == 1;
    cv::Mat grey, desc;
    cv::cvtColor(io::load_image(table.paths[r]), grey, cv::COLOR_BGR2GRAY);
    std::vector<cv::KeyPoint> keypoints;
    orb->detectAndCompute(grey, cv::noArray(), keypoints, desc);
    for (int i = 0; i < desc.rows; ++i) f.descriptors.push_back(eval::detail::load_bits(desc.ptr(i)));
    out.push_back(std::move(f));
  }
  return out;
}

// Prim's algorithm over the complete Hamming graph; ties by the smaller row.
std::vector<percepts::MstEdge> hamming_mst(const std::vector<Bits>& rows) {
  const size_t n = rows.size();
  std::vector<percepts::MstEdge> edges;
  if (n < 2) return edges;
  std::vector<int> best(n, std::numeric_limits<int>::max());
  std::vector<uint32_t> from(n, 0);
  std::vector<char> in(n, 0);
  size_t cur = 0;
  in[0] = 1;
  for (size_t step = 1; step < n; ++step) {
    size_t next = n;
    for (size_t j = 0; j < n; ++j) {
      if (in[j]) continue;
      const int d = hamming(rows[cur], rows[j]);
      if (d < best[j]) best[j] = d, from[j] = static_cast<uint32_t>(cur);
      if (next == n || best[j] < best[next]) next = j;
    }
    in[next] = 1;
    edges.push_back({from[next], static_cast<uint32_t>(next), static_cast<double>(best[next])});
    cur = next;
  }
  return edges;
}

struct Learned {
  std::vector<Bits> rows;
  percepts::Clustering clustering;
  std::vector<std::string> vocab;  // percept names, label l at l - 1
  std::vector<double> idf;
};

Learned learn(const std::vector<const Frame*>& frames, int min_rows, std::vector<std::vector<int>>& frame_labels) {
  Learned l;
  std::vector<size_t> owner;
  for (size_t f = 0; f < frames.size(); ++f)
    for (const auto& d : frames[f]->descriptors) l.rows.push_back(d), owner.push_back(f);
  util::require(l.rows.size() >= 2 * size_t(min_rows), "bench-keypoint-percepts",
                "the training frames have " + std::to_string(l.rows.size()) + " descriptors, fewer than twice --min-cluster-rows");
  percepts::ClusterOptions co;
  co.min_cluster_size = std::min(0.5, double(min_rows) / double(l.rows.size()));
  co.join = "none";
  l.clustering = percepts::cut_tree(l.rows.size(), hamming_mst(l.rows), co);
  frame_labels.assign(frames.size(), {});
  for (size_t r = 0; r < l.rows.size(); ++r) frame_labels[owner[r]].push_back(l.clustering.labels[r]);
  const int P = l.clustering.clusters;
  std::vector<int> df(size_t(P), 0);
  for (const auto& labels : frame_labels) {
    std::vector<char> seen(size_t(P) + 1, 0);
    for (int x : labels)
      if (x > 0 && !seen[size_t(x)]) seen[size_t(x)] = 1, ++df[size_t(x - 1)];
  }
  for (int p = 1; p <= P; ++p) {
    l.vocab.push_back("k" + std::to_string(p));
    l.idf.push_back(std::log(double(frames.size()) / double(std::max(1, df[size_t(p - 1)]))));
  }
  return l;
}

std::vector<int> label_query(const Learned& l, const Frame& q, double join_factor) {
  std::vector<int> out;
  for (const auto& d : q.descriptors) {
    int best = std::numeric_limits<int>::max();
    size_t at = 0;
    for (size_t r = 0; r < l.rows.size(); ++r)
      if (const int h = hamming(d, l.rows[r]); h < best) best = h, at = r;
    const int p = l.clustering.labels[at];
    out.push_back(p > 0 && best <= join_factor * l.clustering.core_scale[size_t(p - 1)] ? p : 0);
  }
  return out;
}

// One chunk per percept present; area = share of the frame's keypoints; the k of largest
// area x idf (k <= 0: all), in percept order.
wm::VotingImage chunks(const Learned& l, const std::vector<int>& labels, int k, bool target) {
  std::map<int, int> count;
  for (int x : labels)
    if (x > 0) ++count[x];
  std::vector<std::pair<double, int>> ranked;
  for (auto [p, c] : count) ranked.push_back({-double(c) * l.idf[size_t(p - 1)], p});
  std::sort(ranked.begin(), ranked.end());
  if (k > 0 && ranked.size() > size_t(k)) ranked.resize(size_t(k));
  std::sort(ranked.begin(), ranked.end(), [](auto a, auto b) { return a.second < b.second; });
  wm::VotingImage im;
  im.target = target;
  for (auto [score, p] : ranked) {
    (void)score;
    im.percepts.push_back(l.vocab[size_t(p - 1)]);
    im.areas.push_back(double(count[p]) / double(std::max<size_t>(1, labels.size())));
  }
  return im;
}

}  // namespace

int main(int argc, char** argv) {
  return util::run_main("bench-keypoint-percepts", [&] {
    CLI::App app{"Percepts of ORB keypoint descriptors through the MST cut and the classifiers"};
    std::string labels, train_labels, test_labels, targets_arg;
    int features = 500, min_rows = 8, max_chunks = 0, wm_size = pipeline::kDefaultWmSize;
    double join_factor = 1.25;
    uint64_t seed = 1;
    bool json = false;
    app.add_option("--labels", labels, "label CSV: leave-one-out over its frames");
    app.add_option("--train-labels", train_labels, "label CSV of the training pass");
    app.add_option("--test-labels", test_labels, "label CSV of the test pass");
    app.add_option("--target", targets_arg, "comma-separated label columns")->required();
    app.add_option("--features", features, "ORB keypoints a frame")->check(CLI::Range(10, 100000));
    app.add_option("--min-cluster-rows", min_rows, "smallest percept, in descriptors")->check(CLI::Range(2, 1000000));
    app.add_option("--join-factor", join_factor, "a query descriptor's percept: within this multiple of its core's longest edge")
        ->check(CLI::Range(0.0, 100.0));
    app.add_option("--max-chunks", max_chunks, "chunks a frame: the K of largest area x idf (0: every percept present)")
        ->check(CLI::Range(0, 100000));
    app.add_option("--wm-size", wm_size, "working memory capacity W")->check(CLI::Range(1, 6));
    app.add_option("--seed", seed, "the classifiers' seed");
    app.add_flag("--json", json, "print JSON");
    if (int rc = 0; !util::parse_command_line(app, argc, argv, "bench-keypoint-percepts", rc)) return rc;
    const bool loo = !labels.empty();
    util::require(loo != (!train_labels.empty() && !test_labels.empty()), "bench-keypoint-percepts",
                  "give --labels (leave-one-out) or both --train-labels and --test-labels");
    std::vector<std::string> targets;
    std::stringstream target_list(targets_arg);
    for (std::string t; std::getline(target_list, t, ',');)
      if (!t.empty()) targets.push_back(t);
    util::require(!targets.empty(), "--target", "names no column");
    util::Stopwatch clock;
    const std::vector<Frame> train_all = load_frames(loo ? labels : train_labels, targets, features);
    const std::vector<Frame> test_all = loo ? train_all : load_frames(test_labels, targets, features);
    const size_t T = targets.size();
    std::vector<std::array<eval::Confusion, 3>> confusion(T);  // wm, perceptron, svm
    double percepts_sum = 0, unassigned_sum = 0;
    size_t folds = 0, scored = 0;
    for (size_t fold = 0; fold < (loo ? train_all.size() : 1); ++fold) {
      if (loo && train_all[fold].margin) continue;
      std::vector<const Frame*> train, queries;
      for (size_t f = 0; f < train_all.size(); ++f)
        if (!loo || f != fold) train.push_back(&train_all[f]);
      if (loo) queries.push_back(&test_all[fold]);
      else
        for (const auto& f : test_all)
          if (!f.margin) queries.push_back(&f);
      std::vector<std::vector<int>> train_labels_of;
      const Learned l = learn(train, min_rows, train_labels_of);
      percepts_sum += l.clustering.clusters, ++folds;
      std::vector<std::vector<int>> query_labels;
      for (const Frame* q : queries) {
        query_labels.push_back(label_query(l, *q, join_factor));
        const auto& ql = query_labels.back();
        unassigned_sum += ql.empty() ? 1.0 : double(std::count(ql.begin(), ql.end(), 0)) / double(ql.size());
        ++scored;
      }
      for (size_t t = 0; t < T; ++t) {
        std::vector<wm::VotingImage> images;
        for (size_t f = 0; f < train.size(); ++f)
          if (!train[f]->margin) images.push_back(chunks(l, train_labels_of[f], max_chunks, train[f]->label[t] == 1));
        pipeline::ClassifierOptions co;
        co.wm_size = wm_size;
        pipeline::VotingClassifiers c = pipeline::train_voting_classifiers(l.vocab, images, co, seed, l.idf);
        c.voter.set_learning(false);
        c.voter.wm().set_epsilon(0.0);
        for (size_t k = 0; k < queries.size(); ++k) {
          const wm::VotingImage q = chunks(l, query_labels[k], max_chunks, false);
          const bool truth = queries[k]->label[t] == 1;
          const auto x = baselines::input_vector(q, l.vocab, co.baseline_input, l.idf);
          confusion[t][0].add(c.voter.vote(q.percepts, q.areas).target, truth);
          confusion[t][1].add(c.perceptron.predict(x), truth);
          confusion[t][2].add(c.svm.predict(x), truth);
        }
      }
    }
    const char* names[3] = {"wm", "perceptron", "svm"};
    const double percepts_mean = percepts_sum / double(std::max<size_t>(1, folds));
    const double unassigned = unassigned_sum / double(std::max<size_t>(1, scored));
    const double seconds = clock.seconds();
    if (json) {
      nlohmann::json rows = nlohmann::json::array();
      for (size_t t = 0; t < T; ++t)
        for (int k = 0; k < 3; ++k) {
          const auto& c = confusion[t][size_t(k)];
          rows.push_back({{"target", targets[t]}, {"classifier", names[k]}, {"balanced_accuracy", c.balanced_accuracy()},
                          {"tp", c.tp}, {"fp", c.fp}, {"tn", c.tn}, {"fn", c.fn}});
        }
      std::printf("%s\n", nlohmann::json{{"bench", "keypoint-percepts"}, {"protocol", loo ? "leave-one-out" : "train-test"},
                                         {"features", features}, {"min_cluster_rows", min_rows}, {"join_factor", join_factor},
                                         {"max_chunks", max_chunks}, {"wm_size", wm_size}, {"percepts_mean", percepts_mean},
                                         {"query_keypoints_unassigned", unassigned}, {"scored_frames", scored},
                                         {"seconds", seconds}, {"rows", rows}}
                              .dump(2)
                              .c_str());
      return 0;
    }
    std::printf("%s, %zu scored frames, %d ORB keypoints a frame, smallest percept %d descriptors: %.0f percepts (mean), "
                "%.0f%% of the scored frames' keypoints unassigned, %.1f s\n",
                loo ? "leave-one-out" : "train / test", scored, features, min_rows, percepts_mean, 100 * unassigned, seconds);
    std::printf("%-12s", "classifier");
    for (const auto& t : targets) std::printf(" %-28s", t.c_str());
    std::printf("\n");
    for (int k = 0; k < 3; ++k) {
      std::printf("%-12s", names[k]);
      for (size_t t = 0; t < T; ++t) {
        const auto& c = confusion[t][size_t(k)];
        char cell[64];
        std::snprintf(cell, sizeof cell, "%.2f (%lld/%lld/%lld/%lld)", c.balanced_accuracy(), (long long)c.tp,
                      (long long)c.fp, (long long)c.tn, (long long)c.fn);
        std::printf(" %-28s", cell);
      }
      std::printf("\n");
    }
    std::printf("balanced accuracy (TP/FP/TN/FN)\n");
    return 0;
  });
}

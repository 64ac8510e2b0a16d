// bench-wm-tasks: the working memory's learning on the tasks of issue 13, beside the
// perceptron and the linear SVM, in the faithful and the reliable mode (and any mix of the
// learning changes, for the ablation of docs/results/wm-learning.md).
//
// Tasks:
//   exp2-gt, exp3-gt, exp4-gt: ground-truth chunks of the paper's Experiments 2-4. The presets
//     are planned and their class masks rendered in memory at --width x --height (default
//     180 x 120; sim::plan_preset + render_mask); a frame's chunks are the classes 1-9 present
//     in its mask (one chunk per class; --chunks blobs: one per blob of the window grid, as
//     bench_paper's control, which needs the full 720 x 480 frames). The paper's protocol: 80
//     alternating training trials, then 5000 test trials drawn at random, learning on;
//     score = correct of 5000. --frozen-test: testing greedy with learning off instead.
//   biconditional (AB+, CD+, AC-, BD-) and conjunction (ABX+, AX-, BX-, X-), the configural
//     tasks of tests/wm_test.cpp: --small-train alternating training trials, then 1000 test
//     trials, greedy and frozen; score = percent correct.
// Classifiers: wm (W = 1, 2, 3; alpha 0.1, the settings of bench_paper's control), perceptron
// (frozen after training) and svm (both "mode": "none", "wm_size": 0). Each cell: mean, min
// and max over seeds 1..N (the seed of the weights, exploration and test draws).
//
// A mode is "faithful", "reliable", or one of them followed by changes: "+name" turns a
// learning change on, "-name" off, "name=value" sets its value (e.g. "faithful+signed_reward",
// "reliable-visit_decay", "faithful+traces=0.9"). Names (docs/wm.md "Modes and learning
// changes"):
// start_unit, signed_reward, freeze_shared, visit_decay (on / off); zero_init (init_mean =
// value, default 0) and optimistic_init (default 1 - init_spread), off = the faithful 0.25;
// epsilon_decay (epsilon = value, default 0.3, halflife --halflife; off = epsilon 0); traces
// (lambda = value, default 0.9); replay (train_passes = value, default the reliable mode's);
// test_prior (the weights re-expressed with this prior after training, default 0.5);
// sum_vote, joint_vote and full_information (the voter's rules, wm::VoterRules: on / off);
// and the settings alpha=value and epsilon=value (constant exploration).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>
#include <sstream>

#include "baselines/baselines.hpp"
#include "eval/masks.hpp"
#include "features/params.hpp"
#include "scene/blobs.hpp"
#include "sim/classes.hpp"
#include "sim/hallway.hpp"
#include "sim/presets.hpp"
#include "util/cli.hpp"
#include "util/error.hpp"
#include "util/timer.hpp"
#include "wm/voting.hpp"

using namespace wmscene;

namespace {

struct Task {
  std::string name;
  std::vector<wm::VotingImage> images;
  std::vector<std::string> vocab;
  bool small = false;  // a configural task: percent of 1000 frozen test trials
};

// The blob chunks of bench_paper's control: each window of the feature grid gets the majority
// class of its pixels (ties to the smaller id), 4-connected blobs of equal class, one chunk per
// blob of a class 1-9.
std::vector<std::string> blob_chunks(const cv::Mat& mask) {
  const features::FeatureParams paper;  // named: GCC 12 warns of a temporary's strings
  const auto g = features::WindowGrid::of(mask.cols, mask.rows, paper);
  scene::LabelGrid lg;
  lg.cols = g.cols;
  lg.rows = g.rows;
  lg.labels = eval::window_classes(mask, g, "a rendered mask");
  std::vector<std::string> out;
  for (const auto& ch : scene::find_chunks(lg, scene::BlobOptions{}))
    if (ch.percept < int(sim::ClassId::Door)) out.push_back(sim::class_name(sim::ClassId(ch.percept)));
  return out;
}

// The ground-truth chunks of a preset: per frame, the classes 1-9 its mask shows (or, with
// blobs, one chunk per blob as bench_paper's control).
Task ground_truth_task(const std::string& preset, cv::Size size, uint64_t seed, bool blobs) {
  Task t;
  t.name = preset + "-gt";
  for (int c = 1; c < int(sim::ClassId::Door); ++c) t.vocab.push_back(sim::class_name(sim::ClassId(c)));
  const sim::PresetPlan plan = sim::plan_preset(preset, seed, size);
  for (const auto& f : plan.sets.at(0).frames) {
    const cv::Mat mask = sim::render_mask(plan.hallway.with_ball(f.ball), f.pose, plan.render);
    wm::VotingImage im;
    im.target = f.target;
    if (blobs) {
      im.percepts = blob_chunks(mask);
    } else {
      const sim::MaskStats st = sim::mask_stats(mask);
      for (int c = 1; c < int(sim::ClassId::Door); ++c)
        if (st.pixels[size_t(c)] > 0) im.percepts.push_back(sim::class_name(sim::ClassId(c)));
    }
    t.images.push_back(std::move(im));
  }
  return t;
}

Task small_task(const std::string& name) {
  Task t;
  t.name = name;
  t.small = true;
  if (name == "biconditional")
    t.images = {{{"A", "B"}, true, {}}, {{"C", "D"}, true, {}}, {{"A", "C"}, false, {}}, {{"B", "D"}, false, {}}};
  else
    t.images = {{{"A", "B", "X"}, true, {}}, {{"A", "X"}, false, {}}, {{"B", "X"}, false, {}}, {{"X"}, false, {}}};
  t.vocab = wm::percept_vocabulary(t.images);
  return t;
}

// The protocol of a task (mode-independent settings).
wm::VotingOptions protocol(const Task& t, int W, uint64_t seed, int small_train, bool frozen) {
  wm::VotingOptions o;
  o.wm.capacity = W;
  o.wm.alpha = 0.1;
  o.wm.init_mean = 0.25;
  o.wm.seed = seed;
  o.seed = seed;
  o.percepts = t.vocab;
  if (frozen) {  // --frozen-test: no learning while testing
    o.learn_during_test = false;
    o.test_epsilon = 0.0;
  }
  if (t.small) {
    o.train_trials = small_train;
    o.test_trials = 1000;
    o.learn_during_test = false;
    o.test_epsilon = 0.0;
  }
  return o;
}

double number(const std::string& v, const std::string& what) {
  const std::optional<double> x = util::whole_number(v);
  if (!x) throw util::InputError("--modes: '" + what + "' needs a number");
  return *x;
}

// Applies a mode spec (see the file comment) to the protocol's options.
void apply_mode(const std::string& spec, wm::VotingOptions& o, double halflife) {
  size_t i = 0;
  auto next = [&](size_t from) {
    size_t j = from;
    // A '-' before a digit belongs to a number (alpha=1e-4).
    while (j < spec.size() && spec[j] != '+' &&
           !(spec[j] == '-' && j + 1 < spec.size() && std::isalpha(static_cast<unsigned char>(spec[j + 1]))))
      ++j;
    return j;
  };
  size_t j = next(0);
  const std::string base = spec.substr(0, j);
  o.set_mode(wm::mode_from_string(base, "--modes '" + spec + "'"));
  i = j;
  while (i < spec.size()) {
    const bool on = spec[i] == '+';
    j = next(i + 1);
    std::string tok = spec.substr(i + 1, j - i - 1), val;
    if (const size_t eq = tok.find('='); eq != std::string::npos) {
      val = tok.substr(eq + 1);
      tok = tok.substr(0, eq);
    }
    const bool has = !val.empty();
    if (tok == "start_unit") {
      o.wm.separate_start_unit = on;
    } else if (tok == "signed_reward") {
      o.wm.signed_reward = on;
    } else if (tok == "freeze_shared") {
      o.wm.freeze_shared = on;
    } else if (tok == "visit_decay") {
      o.wm.visit_decay = on;
    } else if (tok == "zero_init") {
      o.wm.init_mean = on ? (has ? number(val, tok) : 0.0) : 0.25;  // off: the faithful 0.25
    } else if (tok == "optimistic_init") {
      o.wm.init_mean = on ? (has ? number(val, tok) : 1.0 - o.wm.init_spread) : 0.25;
    } else if (tok == "epsilon_decay") {
      o.wm.epsilon = on ? (has ? number(val, tok) : 0.3) : 0.0;
      o.wm.epsilon_halflife = on ? halflife : 0.0;
    } else if (tok == "traces") {
      o.wm.lambda = on ? (has ? number(val, tok) : 0.9) : 0.0;
    } else if (tok == "replay") {
      o.train_passes = on ? (has ? int(number(val, tok)) : wm::kReliableTrainPasses) : 1;
    } else if (tok == "test_prior") {
      o.test_prior = on ? (has ? number(val, tok) : 0.5) : std::numeric_limits<double>::quiet_NaN();
    } else if (tok == "sum_vote") {
      o.rules.rule = on ? wm::VoteRule::kSum : wm::VoteRule::kCount;
    } else if (tok == "joint_vote") {
      o.rules.rule = on ? wm::VoteRule::kJoint : wm::VoteRule::kCount;
    } else if (tok == "full_information") {
      o.rules.full_information = on;
    } else if (tok == "epsilon") {
      if (!has) throw util::InputError("--modes: epsilon needs a value (+epsilon=0.05)");
      o.wm.epsilon = number(val, tok);
    } else if (tok == "alpha") {
      if (!has) throw util::InputError("--modes: alpha needs a value (+alpha=0.3)");
      o.wm.alpha = number(val, tok);
    } else {
      throw util::InputError("--modes '" + spec + "': '" + tok + "' is not a learning change");
    }
    i = j;
  }
  o.Check();
  o.wm.Check();
}

struct Cell {
  std::vector<double> v;
  double mean() const { return std::accumulate(v.begin(), v.end(), 0.0) / double(v.size()); }
  double min() const { return *std::min_element(v.begin(), v.end()); }
  double max() const { return *std::max_element(v.begin(), v.end()); }
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string t; std::getline(ss, t, sep);)
    if (!t.empty()) out.push_back(t);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  return util::run_main("bench-wm-tasks", [&] {
    CLI::App app{"Working memory learning on the ground-truth and configural tasks"};
    bool json = false, no_baselines = false, frozen = false;
    int seeds = 10, small_train = 80, width = 180, height = 120;
    uint64_t preset_seed = 1;
    double halflife = 20;
    std::string tasks_arg = "exp2-gt,exp3-gt,exp4-gt,biconditional,conjunction";
    std::string modes_arg = "faithful,reliable", sizes_arg = "1,2,3", chunks = "classes";
    app.add_flag("--json", json, "print {\"rows\": [...]} as JSON");
    app.add_option("--seeds", seeds, "seeds 1..N per cell")->check(CLI::Range(1, 1000));
    app.add_option("--tasks", tasks_arg, "comma-separated tasks");
    app.add_option("--modes", modes_arg, "comma-separated modes (see the source's comment)");
    app.add_option("--sizes", sizes_arg, "comma-separated WM sizes W");
    app.add_option("--small-train", small_train, "training trials of the configural tasks")
        ->check(CLI::Range(2, 100000));
    app.add_option("--width", width, "rendered mask width")->check(CLI::Range(32, 2000));
    app.add_option("--height", height, "rendered mask height")->check(CLI::Range(24, 2000));
    app.add_option("--preset-seed", preset_seed, "seed of the presets' plans");
    app.add_option("--chunks", chunks,
                   "ground-truth chunks: classes (one per class present) or blobs (one per blob, "
                   "as bench_paper's control; use --width 720 --height 480)")
        ->check(CLI::IsMember({"classes", "blobs"}));
    app.add_option("--halflife", halflife, "epsilon_decay's halflife in episodes")
        ->check(CLI::Range(1e-9, 1e9));
    app.add_flag("--no-baselines", no_baselines, "skip the perceptron and the SVM");
    app.add_flag("--frozen-test", frozen,
                 "exp*-gt: test greedy with learning off (the paper's protocol learns on)");
    if (int rc = 0; !util::parse_command_line(app, argc, argv, "bench-wm-tasks", rc)) return rc;

    const auto task_names = split(tasks_arg, ',');
    const auto modes = split(modes_arg, ',');
    std::vector<int> sizes;
    for (auto& s : split(sizes_arg, ',')) sizes.push_back(int(number(s, "--sizes")));
    util::Stopwatch total;
    std::vector<Task> tasks;
    for (auto& n : task_names) {
      if (n == "exp2-gt" || n == "exp3-gt" || n == "exp4-gt")
        tasks.push_back(ground_truth_task(n.substr(0, 4), {width, height}, preset_seed, chunks == "blobs"));
      else if (n == "biconditional" || n == "conjunction")
        tasks.push_back(small_task(n));
      else
        throw util::InputError("--tasks: '" + n +
                               "' is not exp2-gt, exp3-gt, exp4-gt, biconditional or conjunction");
    }
    for (auto& m : modes) {  // refuse a bad spec before the work
      wm::VotingOptions o = protocol(tasks.at(0), 1, 1, small_train, frozen);
      apply_mode(m, o, halflife);
    }
    const double setup_s = total.seconds();

    nlohmann::json rows = nlohmann::json::array();
    auto row = [&](const Task& t, const std::string& cls, int W, const std::string& mode, const Cell& c) {
      rows.push_back({{"task", t.name}, {"classifier", cls}, {"wm_size", W}, {"mode", mode},
                      {"mean", c.mean()}, {"min", c.min()}, {"max", c.max()}});
      if (!json) {
        std::printf("%-14s %-11s %-2d %-40s %9.1f %9.1f %9.1f\n", t.name.c_str(), cls.c_str(), W,
                    mode.c_str(), c.mean(), c.min(), c.max());
        std::fflush(stdout);
      }
    };
    if (!json) {
      std::printf("# chunks per image (median):");
      for (auto& t : tasks) {
        std::vector<size_t> n;
        for (auto& im : t.images) n.push_back(im.percepts.size());
        std::nth_element(n.begin(), n.begin() + long(n.size() / 2), n.end());
        std::printf(" %s %zu", t.name.c_str(), n[n.size() / 2]);
      }
      std::printf("\n%-14s %-11s %-2s %-40s %9s %9s %9s\n", "task", "classifier", "W", "mode", "mean",
                  "min", "max");
    }
    for (const Task& t : tasks) {
      // Correct of 5000, or percent of the 1000 test trials of a configural task.
      auto score = [&](int correct) { return t.small ? correct / 10.0 : double(correct); };
      for (const auto& m : modes)
        for (int W : sizes) {
          Cell c;
          for (int sd = 1; sd <= seeds; ++sd) {
            wm::VotingOptions o = protocol(t, W, uint64_t(sd), small_train, frozen);
            apply_mode(m, o, halflife);
            c.v.push_back(score(wm::run_voting_experiment(t.images, o).test_total));
          }
          row(t, "wm", W, m, c);
        }
      if (no_baselines) continue;
      Cell p, s;
      for (int sd = 1; sd <= seeds; ++sd) {
        wm::VotingOptions o = protocol(t, 1, uint64_t(sd), small_train, frozen);
        o.learn_during_test = false;  // the perceptron frozen after training, as bench_paper's control
        p.v.push_back(score(baselines::run_perceptron_experiment(t.images, o).test_total));
        s.v.push_back(score(baselines::run_svm_experiment(t.images, o).test_total));
      }
      row(t, "perceptron", 0, "none", p);
      row(t, "svm", 0, "none", s);
    }
    if (json)
      std::printf("%s\n", nlohmann::json{{"bench", "wm-tasks"}, {"seeds", seeds}, {"size", {width, height}},
                                         {"chunks", chunks}, {"frozen_test", frozen},
                                         {"small_train", small_train}, {"setup_s", setup_s},
                                         {"seconds", total.seconds()}, {"rows", rows}}
                              .dump(2)
                              .c_str());
    else
      std::printf("# %.1f s (tasks built in %.1f s)\n", total.seconds(), setup_s);
    return 0;
  });
}

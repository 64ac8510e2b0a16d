// The options of `evaluate`, declared once for the executable (evaluate/evaluate.cpp) and the
// Python module's evaluate() (python/wmscene.cpp), which parses its keywords through them.
// Header-only: the executables and the module link CLI11, the library does not.
#pragma once
#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "eval/evaluate.hpp"
#include "pipeline/cli_options.hpp"
#include "util/error.hpp"

namespace wmscene::eval {

// "a,b, c" -> {"a", "b", "c"} (empty items and spaces dropped).
inline std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : text + ",") {
    if (ch == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else if (ch != ' ') {
      cur += ch;
    }
  }
  return out;
}

struct EvaluateCli {
  EvaluateOptions o;
  std::string targets, wm_sizes = "1,2,3", peers = "orb,orb_bow,hsv,percepts_tfidf,window_nn", percepts = "fold",
              cut = "condensed";

  // Every option of the evaluation (not the executable's output options).
  void bind(CLI::App& app) {
    app.add_option("--train", o.train, "two passes: images of the training pass (DIR or CSV; default: --train-labels' files)");
    app.add_option("--train-labels", o.train_labels, "two passes: label CSV of the training pass");
    app.add_option("--test", o.test, "two passes: images of the test pass (DIR or CSV; default: --test-labels' files)");
    app.add_option("--test-labels", o.test_labels, "two passes: label CSV of the test pass (margin 1 = not scored)");
    app.add_flag("--leave-one-out", o.leave_one_out, "hold out each scored frame of --labels in turn");
    app.add_option("--images", o.images, "leave-one-out: images of the percepts (default: --labels' files)");
    app.add_option("--labels", o.labels, "leave-one-out: label CSV (margin 1 = not scored)");
    app.add_option("--folds", o.folds, "leave-one-out: K interleaved folds (frame i held out in fold i % K) instead of one a frame");
    app.add_option("--percepts", percepts, "leave-one-out: fold (percepts learned per fold, default) or all (one model)");
    app.add_option("--target", targets, "label column(s) to evaluate, comma-separated")->required();
    app.add_option("--model", o.model, "evaluate the percepts of this model instead of learning them");
    app.add_option("--wm-sizes", wm_sizes,
                   "WM capacities, comma-separated (default 1,2,3; with keypoint units 1: their joint vote does not "
                   "read what the memory holds)");
    app.add_option("--wm-seeds", o.wm_seeds, "WM seeds per capacity; the scores are their mean (default 3)");
    app.add_flag("--learn", o.learn, "two passes: also learn online from the test labels (the paper's protocol)");
    app.add_option("--online-perceptron", o.online_perceptron,
                   "with --learn, the perceptron's online step: balanced (default: alpha x 0.5 / the training share of "
                   "the frame's class) or plain (alpha, the paper's)");
    app.add_option("--peers", peers, "peers, comma-separated, or none (default orb,orb_bow,hsv,percepts_tfidf,window_nn)");
    app.add_option("--orb-features", o.peer.orb_features, "ORB features a frame for the orb peers (default 1000)");
    app.add_option("--masks", o.masks,
                   "auto (default), on or off: the percepts against make-hallway's masks (DIR/masks/NAME.png beside "
                   "each scored frame): each class's units, their unassigned share, pure coverage and best percept; "
                   "auto measures them when every scored frame has a mask, on requires it");
    pipeline::add_percept_options(app, o.build, cut);
    o.classifier.wm_size = 1;
    pipeline::add_classifier_options(app, o.classifier);
  }

  // After parsing: the lists and the cut into o. InputError naming the option.
  void finish(const CLI::App& app) {
    pipeline::finish_percept_options(app, o.build, cut);
    o.min_size_given = app.count("--min-cluster-rows") + app.count("--min-cluster-size") > 0;
    o.max_chunks_given = app.count("--max-chunks") > 0;
    o.targets = split_list(targets);
    o.wm_sizes_given = app.count("--wm-sizes") > 0;
    o.wm_sizes.clear();
    for (const auto& w : split_list(wm_sizes)) {
      try {
        size_t used = 0;
        o.wm_sizes.push_back(std::stoi(w, &used));
        if (used != w.size()) throw std::invalid_argument(w);
      } catch (const std::exception&) {
        throw util::InputError("--wm-sizes: '" + w + "' is not an integer");
      }
    }
    o.peers = peers == "none" ? std::vector<std::string>{} : split_list(peers);
    util::require(percepts == "fold" || percepts == "all", "--percepts", "must be fold or all");
    o.percepts_all = percepts == "all";
  }
};

}  // namespace wmscene::eval

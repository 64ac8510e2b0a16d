// evaluate: place recognition scored on frames the model has not seen, beside retrieval peers
// in the same run (eval::evaluate; docs/evaluate.md). Thin front end: binds the command line.
//   evaluate --train DIR|CSV --train-labels CSV --test DIR|CSV --test-labels CSV --target COL[,COL]
//   evaluate --leave-one-out [--images DIR|CSV] --labels CSV --target COL[,COL]
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include "eval/evaluate.hpp"
#include "pipeline/cli_options.hpp"
#include "util/cli.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/signals.hpp"

using namespace wmscene;

namespace {

std::vector<std::string> split_list(const std::string& text) {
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

}  // namespace

int main(int argc, char** argv) {
  return util::run_main("evaluate", [&]() -> int {
    util::install_stop_handlers();
    CLI::App app{"Scores place recognition on a second pass (or leave-one-out) beside retrieval peers"};
    eval::EvaluateOptions o;
    std::string targets, wm_sizes = "1,2,3", peers = "orb,orb_bow,hsv,percepts_tfidf,window_nn", percepts = "fold", cut = "condensed",
                report, log_level = "quiet";
    bool json = false;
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
    app.add_option("--wm-sizes", wm_sizes, "WM capacities, comma-separated (default 1,2,3)");
    app.add_option("--wm-seeds", o.wm_seeds, "WM seeds per capacity; the scores are their mean (default 3)");
    app.add_flag("--learn", o.learn, "two passes: also learn online from the test labels (the paper's protocol)");
    app.add_option("--peers", peers, "peers, comma-separated, or none (default orb,orb_bow,hsv,percepts_tfidf,window_nn)");
    app.add_option("--orb-features", o.peer.orb_features, "ORB features a frame for the orb peers (default 1000)");
    app.add_flag("--json", json, "print one JSON object instead of the table");
    app.add_option("--report", report, "write report.md, pr-curves.png and decisions.png into this folder");
    app.add_option("--log-level", log_level, "quiet (default: warnings only), info or debug");
    pipeline::add_percept_options(app, o.build, cut);
    o.classifier.wm_size = 1;
    pipeline::add_classifier_options(app, o.classifier);
    if (int rc = 0; !util::parse_command_line(app, argc, argv, "evaluate", rc)) return rc;
    util::set_log_level(log_level);
    pipeline::apply_cut(o.build, cut);
    o.targets = split_list(targets);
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
    std::string command = "evaluate";
    for (int i = 1; i < argc; ++i) command += std::string(" ") + argv[i];
    eval::EvaluationResult r;
    try {
      r = eval::evaluate(o);
    } catch (const util::Error& e) {
      if (!util::stop_requested()) throw;
      std::fprintf(stderr, "evaluate: %s\n", e.what());
      return util::stop_exit_code();
    }
    if (!report.empty()) eval::write_report(r, report, command);
    if (json) std::cout << r.to_json().dump() << "\n";
    else std::cout << r.table();
    return 0;
  });
}

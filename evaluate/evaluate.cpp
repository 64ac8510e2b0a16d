// evaluate: place recognition scored on frames the model has not seen, beside retrieval peers
// in the same run (eval::evaluate; docs/evaluate.md). Thin front end: binds the command line.
//   evaluate --train DIR|CSV --train-labels CSV --test DIR|CSV --test-labels CSV --target COL[,COL]
//   evaluate --leave-one-out [--images DIR|CSV] --labels CSV --target COL[,COL]
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>

#include "eval/cli_options.hpp"
#include "eval/evaluate.hpp"
#include "util/cli.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/signals.hpp"

using namespace wmscene;

int main(int argc, char** argv) {
  return util::run_main("evaluate", [&]() -> int {
    util::install_stop_handlers();
    CLI::App app{"Scores place recognition on a second pass (or leave-one-out) beside retrieval peers"};
    eval::EvaluateCli cli;
    std::string report, log_level = "quiet";
    bool json = false;
    cli.bind(app);
    app.add_flag("--json", json, "print one JSON object instead of the table");
    app.add_option("--report", report, "write report.md, pr-curves.png, decisions.png and decisions.csv into this folder");
    app.add_option("--log-level", log_level, "quiet (default: warnings only), info or debug");
    if (int rc = 0; !util::parse_command_line(app, argc, argv, "evaluate", rc)) return rc;
    util::set_log_level(log_level);
    cli.finish(app);
    const eval::EvaluateOptions& o = cli.o;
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

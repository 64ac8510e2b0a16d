// make-conditions: a labelled frame set under other imaging conditions (darker, brighter,
// blurred, noisier, tinted), for robustness tests of a model trained on the frames as they are.
// Thin front end: options -> eval::write_condition_set (docs/evaluate.md "Other cameras").
#include <CLI/CLI.hpp>

#include <sstream>

#include "eval/conditions.hpp"
#include "util/cli.hpp"
#include "util/error.hpp"
#include "util/log.hpp"

int main(int argc, char** argv) {
  return wmscene::util::run_main("make-conditions", [&]() -> int {
    namespace eval = wmscene::eval;
    std::string labels, out, conditions_text, rows_text = "all", log_level = "info";
    uint64_t seed = 1;
    std::string standard;
    for (const auto& n : eval::standard_conditions()) standard += (standard.empty() ? "" : ",") + n;
    CLI::App app{"Write a labelled frame set under other imaging conditions, one folder a condition"};
    app.add_option("--labels", labels, "the label CSV of the frames (file,<column>,...)")->required();
    app.add_option("--out", out, "output folder: OUT/<condition>/ holds the frames and a labels.csv")->required();
    app.add_option("--conditions", conditions_text,
                   "comma-separated: none, dark, dark3, bright, blur, noise, warm, gain=G, gamma=E, blur=S, "
                   "noise=S (default " + standard + ")");
    app.add_option("--rows", rows_text, "which rows: all (default), odd or even (the first data row is row 1)");
    app.add_option("--seed", seed, "seed of the noise (default 1; frame k uses seed + k)");
    app.add_option("--log-level", log_level, "quiet, info or debug");
    if (int rc = 0; !wmscene::util::parse_command_line(app, argc, argv, "make-conditions", rc)) return rc;
    wmscene::util::set_log_level(log_level);
    if (conditions_text.empty()) conditions_text = standard;
    std::vector<eval::Condition> conditions;
    std::stringstream list(conditions_text);
    for (std::string item; std::getline(list, item, ',');) conditions.push_back(eval::Condition::parse(item));
    const eval::RowSelection rows = eval::parse_rows(rows_text);
    for (const auto& c : conditions) {
      const auto r = eval::write_condition_set(labels, out, c, rows, seed);
      wmscene::util::log().info("{}: {} frames, {}", c.name, r.frames, r.labels_csv);
    }
    return 0;
  });
}

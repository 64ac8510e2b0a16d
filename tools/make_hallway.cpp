// make-hallway: renders the simulated hallway's frame sets (presets) with ground truth.
// Thin front end: options -> sim::write_preset / sim::write_contact_sheet.
#include <CLI/CLI.hpp>

#include "util/cli.hpp"
#include <opencv2/core/utility.hpp>

#include "sim/presets.hpp"
#include "util/error.hpp"
#include "util/log.hpp"

int main(int argc, char** argv) {
  return wmscene::util::run_main("make-hallway", [&]() -> int {
    namespace sim = wmscene::sim;
    std::string preset, out, size_text = "720x480", sheet, thumb_text = "180x120",
                log_level = "info", changes_text = "all";
    uint64_t seed = 1;
    int threads = 0, sheet_frames = 12, sheet_columns = 6;
    std::string names;
    for (const auto& n : sim::preset_names()) names += (names.empty() ? "" : ", ") + n;
    CLI::App app{"Render the simulated hallway (frames, class masks, labels.csv) for a preset"};
    app.add_option("--preset", preset, "frame set: " + names)->required();
    app.add_option("--out", out, "output folder")->required();
    app.add_option("--seed", seed, "seed: poses, lighting, noise (default 1)");
    app.add_option("--size", size_text, "frame size WIDTHxHEIGHT (default 720x480)");
    app.add_option("--threads", threads, "render threads (0 = all cores); output is the same");
    app.add_option("--contact-sheet", sheet, "also write a PNG contact sheet of the frames");
    app.add_option("--sheet-frames", sheet_frames, "frames on the contact sheet (default 12)");
    app.add_option("--sheet-columns", sheet_columns, "thumbnails per row (default 6)");
    app.add_option("--thumb", thumb_text, "thumbnail size WIDTHxHEIGHT (default 180x120)");
    app.add_option("--revisit-changes", changes_text,
                   "revisit: what pass 2 changes, all (default), none or a subset of light,pose,ball");
    app.add_option("--log-level", log_level, "quiet, info or debug");
    if (int rc = 0; !wmscene::util::parse_command_line(app, argc, argv, "make-hallway", rc)) return rc;
    wmscene::util::set_log_level(log_level);
    wmscene::util::require(threads >= 0, "--threads", "must not be negative");
    if (threads > 0) cv::setNumThreads(threads);
    const cv::Size size = sim::parse_size(size_text, "--size");
    sim::ContactSheetOptions sheet_options;
    sheet_options.max_frames = sheet_frames;
    sheet_options.columns = sheet_columns;
    sheet_options.thumb = sim::parse_size(thumb_text, "--thumb");
    sheet_options.Check();
    const auto changes = sim::RevisitChanges::parse(changes_text, "--revisit-changes");
    sim::write_preset(preset, out, seed, size, changes);
    if (!sheet.empty()) sim::write_contact_sheet(out, sheet, sheet_options);
    return 0;
  });
}

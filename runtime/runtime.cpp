// runtime: binds the command line onto pipeline::RuntimeOptions and runs the library's
// Runtime over a frame stream.
#include <CLI/CLI.hpp>

#include "util/cli.hpp"
#include <filesystem>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "io/frames.hpp"
#include "io/labels.hpp"
#include "model/model.hpp"
#ifdef WMSCENE_HAVE_OPENCL
#include "ocl/ocl.hpp"
#endif
#include "pipeline/runtime.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"
#include "util/progress.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"

using namespace wmscene;
namespace fs = std::filesystem;

int main(int argc, char** argv) {
  return util::run_main("runtime", [&]() -> int {
    util::install_stop_handlers();
    CLI::App app{"Recognises a target place on a frame stream with a wmscene model"};
    std::string model_path, input, output, overlay, labels_csv, target, save_model, on_bad = "fail", log_level = "info";
    bool list_devices = false;
    pipeline::RuntimeOptions o;
    double camera_timeout = 5.0;
    long long max_frames = -1;
    app.add_flag("--list-devices", list_devices, "print the OpenCL platforms and devices and exit");
    app.add_option("--model", model_path, "the model (HDF5)");
    app.add_option("--input", input, "a folder, a manifest CSV, a video file or camera:N");
    app.add_option("--output", output, "JSON Lines results, one object per frame, then a summary");
    app.add_option("--overlay", overlay, "a folder (PNG per frame) or a video file (.avi/.mp4)");
    app.add_option("--labels", labels_csv, "label CSV of the input frames");
    app.add_option("--target", target, "the label column of --labels");
    app.add_flag("--learn", o.learn, "keep learning from the reward of labelled frames");
    app.add_option("--save-model", save_model, "write the model with the updated WM here (atomic)");
    app.add_option("--wm-size", o.wm_size, "working memory size (a fresh WM when it differs from the model's)");
    app.add_option("--epsilon", o.epsilon, "exploration probability while voting");
    app.add_option("--device", o.perceive.device, "auto|opencl|opencl:N|scalar");
    app.add_option("--threads", o.perceive.threads, "threads for the window searches");
    app.add_option("--min-blob-size", o.perceive.blobs.min_blob_size, "smallest blob, in windows");
    app.add_option("--connectivity", o.perceive.blobs.connectivity, "4 or 8");
    app.add_option("--on-bad-image", on_bad, "skip or fail (default) on an unreadable image");
    app.add_option("--camera-timeout", camera_timeout, "seconds to wait for a camera frame before ending");
    app.add_option("--max-frames", max_frames, "stop after this many frames");
    app.add_option("--log-level", log_level, "quiet, info or debug");
    if (int rc = 0; !wmscene::util::parse_command_line(app, argc, argv, "runtime", rc)) return rc;
    util::set_log_level(log_level);
    if (list_devices) {
#ifdef WMSCENE_HAVE_OPENCL
      std::cout << ocl::describe_devices();
#else
      std::cout << "built without OpenCL (WMSCENE_OPENCL=OFF)\n";
#endif
      return 0;
    }
    if (model_path.empty()) throw util::InputError("--model: required");
    if (input.empty()) throw util::InputError("--input: required");
    if (labels_csv.empty() != target.empty()) throw util::InputError("--labels and --target go together");
    if (o.learn && labels_csv.empty()) throw util::InputError("--learn: needs --labels and --target (the reward)");
    io::SourceOptions so;
    so.on_bad_image = io::parse_on_bad_image(on_bad);
    so.camera_timeout_s = camera_timeout;
    std::optional<io::LabelTable> labels;
    std::vector<int> truth;
    if (!labels_csv.empty()) {
      labels = io::read_labels(labels_csv, false);
      truth = labels->binary_column(target);
    }
    // Open everything that can fail on bad input before the first frame.
    util::Stopwatch load_clock;
    model::Model loaded = model::load_model(model_path);
    const double load_ms = load_clock.ms();
    pipeline::Runtime rt(std::move(loaded), o);
    auto source = io::open_source(input, so);
    std::unique_ptr<util::AtomicFile> out_file;
    std::ofstream out;
    if (!output.empty()) {
      out_file = std::make_unique<util::AtomicFile>(output);
      out.open(out_file->temp_path());
      if (!out) throw util::InputError("--output: cannot write " + output);
    }
    const bool overlay_video = !overlay.empty() && (fs::path(overlay).extension() == ".avi" || fs::path(overlay).extension() == ".mp4");
    cv::VideoWriter video;
    if (!overlay.empty() && !overlay_video) util::make_dirs(overlay);
    util::log().info("model {} ({} percepts, {} database rows) loaded in {:.0f} ms; device {}", model_path,
                     rt.model().percepts.size(), rt.model().database->rows(), load_ms, rt.device_name());

    pipeline::RunSummary summary;
    util::Progress progress("frames", source->size_hint() > 0 ? static_cast<size_t>(source->size_hint()) : 0);
    io::Frame frame;
    size_t skipped_frames = 0;  // decoded but not processable (--on-bad-image skip)
    while ((max_frames < 0 || static_cast<long long>(summary.frames) < max_frames) && source->next(frame)) {
      std::optional<bool> label;
      if (labels) {
        const int row = labels->row_of(frame.source);
        if (row >= 0) label = truth[static_cast<size_t>(row)] == 1;
      }
      pipeline::FrameResult r;
      try {
        r = rt.process(frame.image, frame.source, label);
      } catch (const util::InputError& e) {  // e.g. a frame smaller than the model's window
        const std::string what = frame.source + ": " + e.what();
        if (so.on_bad_image == io::OnBadImage::Fail) throw util::InputError(what);
        util::log().warn("skipping {}", what);
        ++skipped_frames;
        if (util::stop_requested()) {
          summary.interrupted = true;
          break;
        }
        continue;
      }
      summary.add(r);
      if (out.is_open()) out << rt.to_json(r).dump() << "\n";
      if (!overlay.empty()) {
        const cv::Mat img = rt.overlay(frame.image, r);
        if (overlay_video) {
          if (!video.isOpened()) {
            video.open(overlay, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, img.size());
            if (!video.isOpened()) throw util::InputError("--overlay: cannot write video " + overlay);
          }
          video.write(img);
        } else {
          char name[64];
          std::snprintf(name, sizeof name, "overlay_%05zu.png", r.index);
          cv::imwrite((fs::path(overlay) / name).string(), img);
        }
      }
      progress.step();
      if (util::stop_requested()) {
        summary.interrupted = true;
        break;
      }
    }
    progress.done();
    summary.skipped = source->skipped() + skipped_frames;
    if (summary.frames == 0 && summary.skipped > 0 && !summary.interrupted)
      throw util::InputError("--input: no readable image in '" + input + "' (" + std::to_string(summary.skipped) + " skipped)");
    if (out.is_open()) {
      out << summary.to_json().dump() << "\n";
      out.close();
      out_file->commit();
    }
    if (!save_model.empty()) model::save_model(rt.model(), save_model);
    std::cout << summary.text() << "\n";
    return summary.interrupted ? util::stop_exit_code() : 0;
  });
}

// runtime: binds the command line onto pipeline::RuntimeOptions and runs the library's
// Runtime over a frame stream.
#include <CLI/CLI.hpp>

#include "util/cli.hpp"
#include "pipeline/cli_options.hpp"
#include <csignal>
#include <filesystem>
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
    // Past a file-size limit (ulimit -f) a write fails with EFBIG instead of killing the
    // process, so every writer, OpenCV's video writer included, reports it and no temporary
    // file is left behind.
    std::signal(SIGXFSZ, SIG_IGN);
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
    app.add_option("--min-blob-size", o.perceive.blobs.min_blob_size, "smallest blob, in windows (default: the model's)");
    app.add_option("--max-chunks", o.perceive.max_chunks, "offer only the K chunks of largest area x idf (0: every chunk; default: the model's)");
    app.add_option("--connectivity", o.perceive.blobs.connectivity, "4 or 8 (default: the model's)");
    pipeline::add_chunk_options(app, o.perceive.blobs);
    app.add_option("--on-bad-image", on_bad, "skip or fail (default) on an unreadable image");
    app.add_option("--camera-timeout", camera_timeout, "seconds to wait for a camera frame before ending");
    app.add_option("--max-frames", max_frames, "stop after this many frames");
    app.add_option("--log-level", log_level, "quiet, info or debug");
    if (int rc = 0; !wmscene::util::parse_command_line(app, argc, argv, "runtime", rc)) return rc;
    util::set_log_level(log_level);
    // The chunks are made as the model's classifiers were trained unless an option says otherwise.
    o.chunks_from_model = !(app.count("--chunks") || app.count("--min-blob-size") || app.count("--max-chunks") ||
                            app.count("--connectivity"));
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
    // Every output goes through util::AtomicFile: written beside its target, every write and
    // the close checked, fsynced, renamed into place at the end. A full disk or a read-only
    // folder ends the run with exit 1 naming the file, and the earlier file stays as it was.
    std::unique_ptr<util::AtomicFile> out;
    if (!output.empty()) out = std::make_unique<util::AtomicFile>(output);
    const bool overlay_video = !overlay.empty() && (fs::path(overlay).extension() == ".avi" || fs::path(overlay).extension() == ".mp4");
    cv::VideoWriter video;
    std::unique_ptr<util::AtomicFile> video_file;  // the video is written under its temporary name
    size_t video_frames = 0;
    if (overlay_video) video_file = std::make_unique<util::AtomicFile>(overlay, fs::path(overlay).extension().string());
    if (!overlay.empty() && !overlay_video) util::make_dirs(overlay);
    // A folder that cannot take an output fails now, before the first frame, not at the end
    // of a long run (each probe creates its temporary file and removes it).
    if (!overlay.empty() && !overlay_video) util::AtomicFile probe((fs::path(overlay) / "overlay_00000.png").string());
    if (!save_model.empty()) util::AtomicFile probe(save_model);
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
      if (out) out->write(rt.to_json(r).dump() + "\n");
      if (!overlay.empty()) {
        const cv::Mat img = rt.overlay(frame.image, r);
        if (overlay_video) {
          if (!video.isOpened()) {
            video.open(video_file->temp_path(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, img.size());
            if (!video.isOpened()) throw util::Error(overlay + ": cannot write the overlay video");
          }
          video.write(img);
          ++video_frames;
        } else {
          char name[64];
          std::snprintf(name, sizeof name, "overlay_%05zu.png", r.index);
          const std::string png_path = (fs::path(overlay) / name).string();
          std::vector<uchar> png;
          if (!cv::imencode(".png", img, png)) throw util::Error(png_path + ": cannot encode the overlay image");
          util::write_file_atomically(png_path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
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
    if (video.isOpened()) {
      // cv::VideoWriter reports no write errors: the finished file must open and hold every
      // frame, or it does not replace the earlier video.
      video.release();
      // Read back with a named backend (CAP_ANY would try GStreamer first and print its
      // errors for a file it cannot parse).
      cv::VideoCapture check(video_file->temp_path(), fs::path(overlay).extension() == ".avi" ? cv::CAP_OPENCV_MJPEG : cv::CAP_FFMPEG);
      const double stored = check.isOpened() ? check.get(cv::CAP_PROP_FRAME_COUNT) : 0.0;
      if (stored != static_cast<double>(video_frames))
        throw util::Error(overlay + ": the overlay video was not written completely (" + std::to_string(static_cast<long long>(stored)) +
                          " of " + std::to_string(video_frames) + " frames readable; disk full?); nothing was replaced");
      video_file->commit();
    }
    if (out) {
      out->write(summary.to_json().dump() + "\n");
      out->commit();
    }
    if (!save_model.empty()) model::save_model(rt.model(), save_model);
    std::cout << summary.text() << "\n";
    return summary.interrupted ? util::stop_exit_code() : 0;
  });
}

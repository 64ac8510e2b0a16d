// runtime: binds the command line onto pipeline::StreamJob and runs the library's stream
// runner (pipeline/stream.hpp) over a frame stream.
#include <CLI/CLI.hpp>

#include <csignal>
#include <iostream>

#include "pipeline/cli_options.hpp"
#include "pipeline/stream.hpp"
#ifdef WMSCENE_HAVE_OPENCL
#include "ocl/ocl.hpp"
#endif
#include "util/cli.hpp"
#include "util/log.hpp"
#include "util/signals.hpp"

using namespace wmscene;

int main(int argc, char** argv) {
  return util::run_main("runtime", [&]() -> int {
    util::install_stop_handlers();
    // Past a file-size limit (ulimit -f) a write fails with EFBIG instead of killing the
    // process, so every writer, OpenCV's video writer included, reports it and no temporary
    // file is left behind.
    std::signal(SIGXFSZ, SIG_IGN);
    CLI::App app{"Recognises a target place on a frame stream with a wmscene model"};
    pipeline::StreamJob job;
    pipeline::RuntimeOptions& o = job.runtime;
    std::string on_bad = "fail", log_level = "info";
    bool list_devices = false;
    app.add_flag("--list-devices", list_devices, "print the OpenCL platforms and devices and exit");
    app.add_option("--model", job.model, "the model (HDF5)");
    app.add_option("--input", job.input, "a folder, a manifest CSV, a video file or camera:N");
    app.add_option("--output", job.output, "JSON Lines results, one object per frame, then a summary");
    app.add_option("--overlay", job.overlay, "a folder (PNG per frame) or a video file (.avi/.mp4)");
    app.add_option("--labels", job.labels_csv, "label CSV of the input frames");
    app.add_option("--target", job.target, "the label column of --labels");
    app.add_flag("--learn", o.learn, "keep learning from the reward of labelled frames");
    app.add_option("--save-model", job.save_model, "write the model with the updated WM here (atomic)");
    app.add_option("--wm-size", o.wm_size, "working memory size (a fresh WM when it differs from the model's)");
    app.add_option("--epsilon", o.epsilon, "exploration probability while voting");
    app.add_option("--device", o.perceive.device, "auto|opencl|opencl:N|scalar");
    app.add_option("--threads", o.perceive.threads, "threads for the window searches");
    app.add_option("--min-blob-size", o.perceive.blobs.min_blob_size, "smallest blob, in windows (default: the model's)");
    app.add_option("--max-chunks", o.perceive.max_chunks, "offer only the K chunks of largest area x idf (0: every chunk; default: the model's)");
    app.add_option("--connectivity", o.perceive.blobs.connectivity, "4 or 8 (default: the model's)");
    pipeline::add_chunk_options(app, o.perceive.blobs);
    app.add_option("--on-bad-image", on_bad, "skip or fail (default) on an unreadable image");
    app.add_option("--camera-timeout", job.source.camera_timeout_s, "seconds to wait for a camera frame before ending");
    app.add_option("--max-frames", job.max_frames, "stop after this many frames");
    app.add_option("--log-level", log_level, "quiet, info or debug");
    if (int rc = 0; !util::parse_command_line(app, argc, argv, "runtime", rc)) return rc;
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
    job.Check();
    job.source.on_bad_image = io::parse_on_bad_image(on_bad);
    const pipeline::RunSummary summary = pipeline::run_stream(job);
    std::cout << summary.text() << "\n";
    return summary.interrupted ? util::stop_exit_code() : 0;
  });
}

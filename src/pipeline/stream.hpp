// The stream runner: a Runtime over a frame source (io::FrameSource), each result handed to
// the sinks (JSON Lines, overlays as PNG files or a video, a callback). The runtime executable
// binds its options onto StreamJob and calls run_stream; a C++ user with a Runtime of their own
// runs a StreamRunner directly:
//
//   pipeline::Runtime rt(model::load_model("model.h5"), {});
//   auto source = io::open_source("frames/");
//   pipeline::StreamRunner runner(rt, *source);
//   runner.add_sink(std::make_unique<pipeline::JsonLinesSink>("results.jsonl"));
//   pipeline::RunSummary s = runner.run();
#pragma once
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "io/frames.hpp"
#include "io/labels.hpp"
#include "pipeline/runtime.hpp"
#include "util/fs.hpp"

namespace wmscene::pipeline {

// Where each frame's result goes. write() is called once per processed frame, in stream
// order; finish() once after the last frame when the run ended without an error (the end of
// the stream, --max-frames, or a stop signal). A sink that has not finished leaves no output.
class ResultSink {
 public:
  virtual ~ResultSink() = default;
  virtual void write(const io::Frame& frame, const FrameResult& result, Runtime& runtime) = 0;
  virtual void finish(const RunSummary& /*summary*/, Runtime& /*runtime*/) {}
};

// One JSON object per frame (Runtime::to_json), then the summary line; written through
// util::AtomicFile, so the file appears whole at finish() or not at all (the earlier file
// stays). The file's folder is checked when the sink is made.
class JsonLinesSink : public ResultSink {
 public:
  explicit JsonLinesSink(const std::string& path);
  ~JsonLinesSink() override;
  void write(const io::Frame& frame, const FrameResult& result, Runtime& runtime) override;
  void finish(const RunSummary& summary, Runtime& runtime) override;

 private:
  std::unique_ptr<util::AtomicFile> file_;
};

// Runtime::overlay of each frame: into a folder (overlay_00000.png, ..., each file atomic)
// or, for a path ending in .avi or .mp4, into an MJPG video at 10 frames per second, written
// under a temporary name and renamed at finish() once it reads back with every frame. The
// folder (or the video's folder) is checked when the sink is made.
class OverlaySink : public ResultSink {
 public:
  explicit OverlaySink(const std::string& path);
  ~OverlaySink() override;
  static bool is_video(const std::string& path);
  void write(const io::Frame& frame, const FrameResult& result, Runtime& runtime) override;
  void finish(const RunSummary& summary, Runtime& runtime) override;

 private:
  struct Video;
  std::string path_;
  std::unique_ptr<Video> video_;  // null: a PNG folder
};

// Calls a function with each frame and its result (finish: nothing).
class CallbackSink : public ResultSink {
 public:
  using Callback = std::function<void(const io::Frame&, const FrameResult&)>;
  explicit CallbackSink(Callback callback) : callback_(std::move(callback)) {}
  void write(const io::Frame& frame, const FrameResult& result, Runtime&) override { callback_(frame, result); }

 private:
  Callback callback_;
};

// The truth of one 0/1 column of a label CSV, looked up by a frame's source path.
class FrameLabels {
 public:
  FrameLabels(const std::string& csv_path, const std::string& column);
  std::optional<bool> of(const std::string& source) const;

 private:
  io::LabelTable table_;
  std::vector<int> truth_;
};

struct StreamOptions {
  long long max_frames = -1;  // stop after this many processed frames (< 0: no limit)
  // A decoded frame the runtime refuses (InputError, e.g. smaller than the model's window):
  // Fail ends the run with an InputError naming the frame, Skip warns and counts it.
  io::OnBadImage on_bad_frame = io::OnBadImage::Fail;
};

class StreamRunner {
 public:
  // runtime and source must outlive the runner.
  StreamRunner(Runtime& runtime, io::FrameSource& source, StreamOptions options = {});
  // Frame labels: the reward of a learning runtime, and the summary's accuracy.
  void set_labels(FrameLabels labels) { labels_.emplace(std::move(labels)); }
  void add_sink(std::unique_ptr<ResultSink> sink) { sinks_.push_back(std::move(sink)); }
  // Runs to the end of the stream, max_frames, or a stop signal (util::stop_requested, checked
  // at frame boundaries: summary.interrupted). Then the sinks finish, the last added first.
  // InputError when no frame of a stream with skipped images was readable ("what" names the
  // input in that message).
  RunSummary run(const std::string& what = "the input");

 private:
  Runtime& runtime_;
  io::FrameSource& source_;
  StreamOptions options_;
  std::optional<FrameLabels> labels_;
  std::vector<std::unique_ptr<ResultSink>> sinks_;
};

// Everything the runtime executable binds: a model file, an input, the outputs.
struct StreamJob {
  std::string model;              // MODEL.h5
  std::string input;              // DIR, MANIFEST.csv, VIDEO or camera:N
  std::string output;             // JSON Lines ("" none)
  std::string overlay;            // folder or .avi/.mp4 ("" none)
  std::string labels_csv, target; // frame labels and their column (together or neither)
  std::string save_model;         // the model with the updated WM, written at the end ("" none)
  RuntimeOptions runtime;
  io::SourceOptions source;       // on_bad_image applies to unreadable files and refused frames
  long long max_frames = -1;
  void Check() const;             // InputError naming the option at fault
};

// Reads the labels, loads the model, opens the input and every output (each output's folder
// is probed, so a bad one fails before the first frame), runs, then writes the outputs and
// the saved model. Extra sinks (a callback) run after the file sinks.
RunSummary run_stream(const StreamJob& job, std::vector<std::unique_ptr<ResultSink>> extra_sinks = {});

}  // namespace wmscene::pipeline

#include "pipeline/stream.hpp"

#include <cstdio>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "model/model.hpp"
#include "util/error.hpp"
#include "util/log.hpp"
#include "util/progress.hpp"
#include "util/signals.hpp"
#include "util/timer.hpp"

namespace wmscene::pipeline {
namespace fs = std::filesystem;

// ---- JSON Lines ------------------------------------------------------------------------------

JsonLinesSink::JsonLinesSink(const std::string& path) : file_(std::make_unique<util::AtomicFile>(path)) {}
JsonLinesSink::~JsonLinesSink() = default;

void JsonLinesSink::write(const io::Frame&, const FrameResult& result, Runtime& runtime) {
  file_->write(runtime.to_json(result).dump() + "\n");
}

void JsonLinesSink::finish(const RunSummary& summary, Runtime&) {
  file_->write(summary.to_json().dump() + "\n");
  file_->commit();
}

// ---- overlays --------------------------------------------------------------------------------

struct OverlaySink::Video {
  util::AtomicFile file;  // the video is written under its temporary name
  cv::VideoWriter writer;
  size_t frames = 0;
  explicit Video(const std::string& path) : file(path, fs::path(path).extension().string()) {}
};

bool OverlaySink::is_video(const std::string& path) {
  const auto ext = fs::path(path).extension();
  return ext == ".avi" || ext == ".mp4";
}

OverlaySink::OverlaySink(const std::string& path) : path_(path) {
  if (is_video(path)) {
    video_ = std::make_unique<Video>(path);
  } else {
    util::make_dirs(path);
    // A folder that cannot take an output fails now, before the first frame, not at the end
    // of a long run (the probe creates its temporary file and removes it).
    util::AtomicFile probe((fs::path(path) / "overlay_00000.png").string());
  }
}

OverlaySink::~OverlaySink() = default;

void OverlaySink::write(const io::Frame& frame, const FrameResult& result, Runtime& runtime) {
  const cv::Mat img = runtime.overlay(frame.image, result);
  if (video_) {
    if (!video_->writer.isOpened()) {
      video_->writer.open(video_->file.temp_path(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10.0, img.size());
      if (!video_->writer.isOpened()) throw util::Error(path_ + ": cannot write the overlay video");
    }
    video_->writer.write(img);
    ++video_->frames;
    return;
  }
  char name[64];
  std::snprintf(name, sizeof name, "overlay_%05zu.png", result.index);
  const std::string png_path = (fs::path(path_) / name).string();
  std::vector<uchar> png;
  if (!cv::imencode(".png", img, png)) throw util::Error(png_path + ": cannot encode the overlay image");
  util::write_file_atomically(png_path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

void OverlaySink::finish(const RunSummary&, Runtime&) {
  if (!video_ || !video_->writer.isOpened()) return;
  // cv::VideoWriter reports no write errors: the finished file must open and hold every
  // frame, or it does not replace the earlier video.
  video_->writer.release();
  // Read back with a named backend (CAP_ANY would try GStreamer first and print its errors
  // for a file it cannot parse).
  cv::VideoCapture check(video_->file.temp_path(),
                         fs::path(path_).extension() == ".avi" ? cv::CAP_OPENCV_MJPEG : cv::CAP_FFMPEG);
  const double stored = check.isOpened() ? check.get(cv::CAP_PROP_FRAME_COUNT) : 0.0;
  if (stored != static_cast<double>(video_->frames))
    throw util::Error(path_ + ": the overlay video was not written completely (" +
                      std::to_string(static_cast<long long>(stored)) + " of " + std::to_string(video_->frames) +
                      " frames readable; disk full?); nothing was replaced");
  video_->file.commit();
}

// ---- labels ----------------------------------------------------------------------------------

FrameLabels::FrameLabels(const std::string& csv_path, const std::string& column)
    : table_(io::read_labels(csv_path, false)), truth_(table_.binary_column(column)) {}

std::optional<bool> FrameLabels::of(const std::string& source) const {
  const int row = table_.row_of(source);
  if (row < 0) return std::nullopt;
  return truth_[static_cast<size_t>(row)] == 1;
}

// ---- the runner ------------------------------------------------------------------------------

StreamRunner::StreamRunner(Runtime& runtime, io::FrameSource& source, StreamOptions options)
    : runtime_(runtime), source_(source), options_(options) {}

RunSummary StreamRunner::run(const std::string& what) {
  RunSummary summary;
  util::Progress progress("frames", source_.size_hint() > 0 ? static_cast<size_t>(source_.size_hint()) : 0);
  io::Frame frame;
  size_t refused = 0;  // decoded but not processable (on_bad_frame Skip)
  while ((options_.max_frames < 0 || static_cast<long long>(summary.frames) < options_.max_frames) &&
         source_.next(frame)) {
    std::optional<bool> label;
    if (labels_) label = labels_->of(frame.source);
    FrameResult r;
    try {
      r = runtime_.process(frame.image, frame.source, label);
    } catch (const util::InputError& e) {  // e.g. a frame smaller than the model's window
      const std::string message = frame.source + ": " + e.what();
      if (options_.on_bad_frame == io::OnBadImage::Fail) throw util::InputError(message);
      util::log().warn("skipping {}", message);
      ++refused;
      if (util::stop_requested()) {
        summary.interrupted = true;
        break;
      }
      continue;
    }
    summary.add(r);
    for (auto& sink : sinks_) sink->write(frame, r, runtime_);
    progress.step();
    if (util::stop_requested()) {
      summary.interrupted = true;
      break;
    }
  }
  progress.done();
  summary.skipped = source_.skipped() + refused;
  if (summary.frames == 0 && summary.skipped > 0 && !summary.interrupted)
    throw util::InputError("--input: no readable image in '" + what + "' (" + std::to_string(summary.skipped) +
                           " skipped)");
  for (auto it = sinks_.rbegin(); it != sinks_.rend(); ++it) (*it)->finish(summary, runtime_);
  return summary;
}

// ---- the whole job ---------------------------------------------------------------------------

void StreamJob::Check() const {
  if (model.empty()) throw util::InputError("--model: required");
  if (input.empty()) throw util::InputError("--input: required");
  if (labels_csv.empty() != target.empty()) throw util::InputError("--labels and --target go together");
  if (runtime.learn && labels_csv.empty()) throw util::InputError("--learn: needs --labels and --target (the reward)");
}

RunSummary run_stream(const StreamJob& job, std::vector<std::unique_ptr<ResultSink>> extra_sinks) {
  job.Check();
  std::optional<FrameLabels> labels;
  if (!job.labels_csv.empty()) labels.emplace(job.labels_csv, job.target);
  // Open everything that can fail on bad input before the first frame.
  util::Stopwatch load_clock;
  model::Model loaded = model::load_model(job.model);
  const double load_ms = load_clock.ms();
  Runtime rt(std::move(loaded), job.runtime);
  auto source = io::open_source(job.input, job.source);
  StreamOptions so;
  so.max_frames = job.max_frames;
  so.on_bad_frame = job.source.on_bad_image;
  StreamRunner runner(rt, *source, so);
  if (labels) runner.set_labels(std::move(*labels));
  // Every output goes through util::AtomicFile: written beside its target, every write and the
  // close checked, fsynced, renamed into place at the end. A full disk or a read-only folder
  // ends the run with an Error naming the file, and the earlier file stays as it was.
  if (!job.output.empty()) runner.add_sink(std::make_unique<JsonLinesSink>(job.output));
  if (!job.overlay.empty()) runner.add_sink(std::make_unique<OverlaySink>(job.overlay));
  if (!job.save_model.empty()) util::AtomicFile probe(job.save_model);
  for (auto& s : extra_sinks) runner.add_sink(std::move(s));
  util::log().info("model {} ({} percepts, {} database rows) loaded in {:.0f} ms; device {}", job.model,
                   rt.model().percepts.size(), rt.model().database_rows(), load_ms, rt.device_name());
  RunSummary summary = runner.run(job.input);
  if (!job.save_model.empty()) model::save_model(rt.model(), job.save_model);
  return summary;
}

}  // namespace wmscene::pipeline

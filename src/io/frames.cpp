#include "io/frames.hpp"

#include <chrono>
#include <filesystem>
#include <thread>
#include <opencv2/videoio.hpp>

#include "io/image.hpp"
#include "io/labels.hpp"
#include "util/error.hpp"
#include "util/fs.hpp"
#include "util/log.hpp"
#include "util/timer.hpp"

namespace wmscene::io {

namespace fs = std::filesystem;

OnBadImage parse_on_bad_image(const std::string& text) {
  if (text == "skip") return OnBadImage::Skip;
  if (text == "fail") return OnBadImage::Fail;
  throw util::InputError("--on-bad-image: '" + text + "' is not skip or fail");
}

namespace {

class FileListSource : public FrameSource {
 public:
  FileListSource(std::vector<std::string> files, OnBadImage on_bad) : files_(std::move(files)), on_bad_(on_bad) {}
  bool next(Frame& f) override {
    while (pos_ < files_.size()) {
      const size_t i = pos_++;
      try {
        f.image = load_image(files_[i]);
        f.source = files_[i];
        f.index = i;
        return true;
      } catch (const util::InputError& e) {
        if (on_bad_ == OnBadImage::Fail) throw;
        ++skipped_;
        util::log().warn("skipping {}", e.what());
      }
    }
    return false;
  }
  long long size_hint() const override { return static_cast<long long>(files_.size()); }

 private:
  std::vector<std::string> files_;
  OnBadImage on_bad_;
  size_t pos_ = 0;
};

class VideoSource : public FrameSource {
 public:
  VideoSource(const std::string& spec, const SourceOptions& o)
      : spec_(spec), timeout_s_(o.camera_timeout_s), max_pixels_(o.max_frame_pixels) {
    if (spec.rfind("camera:", 0) == 0) {
      const std::string n = spec.substr(7);
      if (n.empty() || n.find_first_not_of("0123456789") != std::string::npos || n.size() > 3)
        throw util::InputError("--input: '" + spec + "' is not camera:N");
      live_ = true;
      cap_.open(std::stoi(n));
    } else {
      cap_.open(spec);
    }
    if (!cap_.isOpened()) throw util::InputError("--input: cannot open '" + spec + "' as a video or camera");
    // The size the stream declares, before any frame is decoded into our memory.
    const double w = cap_.get(cv::CAP_PROP_FRAME_WIDTH), h = cap_.get(cv::CAP_PROP_FRAME_HEIGHT);
    if (w > 0 && h > 0 && w * h > static_cast<double>(max_pixels_))
      throw util::InputError("--input: '" + spec + "' has frames of " + std::to_string(static_cast<long long>(w)) + "x" +
                             std::to_string(static_cast<long long>(h)) + ", larger than the limit of " +
                             std::to_string(max_pixels_) + " pixels");
    if (!live_) count_ = static_cast<long long>(cap_.get(cv::CAP_PROP_FRAME_COUNT));
  }
  bool next(Frame& f) override {
    // A file that ends (or ends early) is the end of the stream; a camera that stops
    // delivering is given timeout_s before the stream ends.
    auto read = [&] { return cap_.read(f.image) && !f.image.empty(); };
    if (!(live_ ? read_with_timeout(read, timeout_s_) : read())) {
      if (live_) util::log().warn("{}: no frame for {} s (--camera-timeout); ending the stream", spec_, timeout_s_);
      return false;
    }
    if (static_cast<long long>(f.image.cols) * f.image.rows > max_pixels_)  // a stream that grew
      throw util::InputError(spec_ + "#" + std::to_string(index_) + ": frame of " + std::to_string(f.image.cols) + "x" +
                             std::to_string(f.image.rows) + " is larger than the limit of " + std::to_string(max_pixels_) +
                             " pixels");
    f.source = spec_ + "#" + std::to_string(index_);
    f.index = index_++;
    return true;
  }
  long long size_hint() const override { return count_ > 0 ? count_ : -1; }

 private:
  std::string spec_;
  cv::VideoCapture cap_;
  bool live_ = false;
  double timeout_s_;
  long long max_pixels_;
  size_t index_ = 0;
  long long count_ = -1;
};

}  // namespace

bool read_with_timeout(const std::function<bool()>& read, double timeout_s, int poll_ms, int* tries) {
  util::Stopwatch waited;
  int n = 0;
  for (;;) {
    ++n;
    if (read()) break;
    if (waited.seconds() >= timeout_s) {
      if (tries) *tries = n;
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(std::max(1, poll_ms)));
  }
  if (tries) *tries = n;
  return true;
}

std::unique_ptr<FrameSource> open_source(const std::string& spec, const SourceOptions& opts) {
  std::error_code ec;
  if (spec.rfind("camera:", 0) == 0) return std::make_unique<VideoSource>(spec, opts);
  if (fs::is_directory(spec, ec)) {
    auto files = list_images(spec);
    if (files.empty()) throw util::InputError("--input: folder '" + spec + "' holds no images");
    return std::make_unique<FileListSource>(std::move(files), opts.on_bad_image);
  }
  if (!fs::exists(spec, ec)) throw util::InputError("--input: '" + spec + "' does not exist");
  if (const std::string kind = util::special_file_kind(spec); kind == "a named pipe (FIFO)" || kind == "a socket")
    throw util::InputError("--input: '" + spec + "' is " + kind +
                           ", not a folder, manifest, image or video file (a pipe would block until written to)");
  if (fs::path(spec).extension() == ".csv") {
    const LabelTable t = read_labels(spec, opts.on_bad_image == OnBadImage::Fail);
    if (t.paths.empty()) throw util::InputError("--input: manifest '" + spec + "' lists no files");
    return std::make_unique<FileListSource>(t.paths, opts.on_bad_image);
  }
  if (is_image_file(spec)) return std::make_unique<FileListSource>(std::vector<std::string>{spec}, opts.on_bad_image);
  return std::make_unique<VideoSource>(spec, opts);
}

}  // namespace wmscene::io

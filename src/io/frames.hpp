// Frame sources: an image folder (sorted by name), a manifest CSV (its `file` column), a video
// file or camera:N, all through OpenCV. Bad images are skipped (reported) or stop the run.
#pragma once
#include <functional>
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "io/image.hpp"

namespace wmscene::io {

struct Frame {
  cv::Mat image;       // as decoded (8/16-bit, grey/colour)
  std::string source;  // file path, or "video.avi#12", or "camera:0#12"
  size_t index = 0;    // 0-based position in the stream (counting skipped files)
};

enum class OnBadImage { Skip, Fail };
OnBadImage parse_on_bad_image(const std::string& text);  // skip|fail, InputError otherwise

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // The next frame; false at the end of the stream.
  virtual bool next(Frame& frame) = 0;
  // Frames known in advance (folders, manifests, videos with a frame count), -1 otherwise.
  virtual long long size_hint() const { return -1; }
  size_t skipped() const { return skipped_; }

 protected:
  size_t skipped_ = 0;
};

struct SourceOptions {
  OnBadImage on_bad_image = OnBadImage::Fail;
  // camera / live video: how long to wait for a frame before ending the stream (seconds).
  double camera_timeout_s = 5.0;
  // Largest video or camera frame (pixels), as for image files (io::kMaxImagePixels): a stream
  // that declares larger frames is refused when it is opened, a larger frame read later ends
  // the run with an InputError naming the stream and frame.
  long long max_frame_pixels = kMaxImagePixels;
};

// How a live source waits for its next frame: read() is called until it returns true, sleeping
// poll_ms between tries (never spinning), and given up when timeout_s has passed since the first
// try (at least one try is always made). Returns whether a frame came; *tries (optional) gets
// the number of calls. The camera's --camera-timeout.
bool read_with_timeout(const std::function<bool()>& read, double timeout_s, int poll_ms = 10, int* tries = nullptr);

// DIR, MANIFEST.csv, VIDEO (any other file), or camera:N. InputError naming the input when it
// cannot be opened (missing folder, empty folder, unreadable video, no camera). A named pipe or
// socket is refused before it is opened (it would block until a writer appears); a device
// (/dev/video0) is opened as a video.
std::unique_ptr<FrameSource> open_source(const std::string& spec, const SourceOptions& opts = {});

}  // namespace wmscene::io

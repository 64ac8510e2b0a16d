// The whole-frame colour peer: the HSV histogram of describe_frame and the hsv peer.
#include <algorithm>
#include <array>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "eval/peers_internal.hpp"
#include "util/error.hpp"

namespace wmscene::eval::detail {

using util::require;

std::vector<float> hsv_histogram(const cv::Mat& bgr, const PeerOptions& options) {
  // OpenCV's 8-bit HSV: H in [0, 180), S and V in [0, 256).
  cv::Mat hsv;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  const int nh = options.hsv_h, ns = options.hsv_s, nv = options.hsv_v;
  std::array<int, 256> hb{}, sb{}, vb{};
  for (int x = 0; x < 256; ++x) {
    hb[x] = std::min(x * nh / 180, nh - 1);
    sb[x] = x * ns / 256 * nv;
    vb[x] = x * nv / 256;
  }
  std::vector<int64_t> counts(static_cast<size_t>(nh) * ns * nv, 0);
  for (int y = 0; y < hsv.rows; ++y) {
    const uint8_t* p = hsv.ptr<uint8_t>(y);
    for (int x = 0; x < hsv.cols; ++x, p += 3) ++counts[static_cast<size_t>(hb[p[0]] * ns * nv + sb[p[1]] + vb[p[2]])];
  }
  const double total = static_cast<double>(hsv.rows) * hsv.cols;
  std::vector<float> out(counts.size());
  for (size_t i = 0; i < counts.size(); ++i) out[i] = static_cast<float>(counts[i] / total);
  return out;
}

namespace {

// Similarity = 1 - 0.5 * L1 distance of the whole-frame histograms (in [0, 1]; the same order
// as -L1).
class HsvPeer : public RetrievalPeer {
 public:
  std::string name() const override { return "hsv"; }

  void train(const std::vector<const FrameDescriptors*>& frames) override {
    check_frames(frames, name());
    const size_t bins = frames[0]->hsv.size();
    require(bins > 0, "hsv peer: training frame 0", "no HSV histogram");
    for (size_t i = 0; i < frames.size(); ++i)
      require(frames[i]->hsv.size() == bins, "hsv peer: training frame " + std::to_string(i),
              "HSV histogram of " + std::to_string(frames[i]->hsv.size()) + " bins, frame 0 has " +
                  std::to_string(bins));
    train_.clear();
    for (const auto* f : frames) train_.push_back(&f->hsv);
  }

  std::vector<double> similarities(const FrameDescriptors& query) const override {
    require_trained(!train_.empty(), name());
    require(query.hsv.size() == train_[0]->size(), "hsv peer: query",
            "HSV histogram of " + std::to_string(query.hsv.size()) + " bins, training frames have " +
                std::to_string(train_[0]->size()));
    std::vector<double> out(train_.size());
    for (size_t t = 0; t < train_.size(); ++t) {
      const std::vector<float>& h = *train_[t];
      double l1 = 0.0;
      for (size_t b = 0; b < h.size(); ++b) l1 += std::abs(static_cast<double>(query.hsv[b]) - h[b]);
      out[t] = 1.0 - 0.5 * l1;
    }
    return out;
  }

 private:
  std::vector<const std::vector<float>*> train_;
};

}  // namespace

std::unique_ptr<RetrievalPeer> make_hsv_peer() { return std::make_unique<HsvPeer>(); }

}  // namespace wmscene::eval::detail

// Keyframes: the training frames of a long sequence (build-model --keyframes). A robot's log
// holds thousands of frames, most of them near copies of their neighbours; the percepts need
// the views, not the copies.
//   all        every frame (the default)
//   every:K    frames 0, K, 2K, ... of the sequence's order
//   change:T   the first frame, then each frame whose change score against the last kept frame
//              is >= T (T in (0, 1]): the score is the mean absolute difference of the two
//              frames' grey thumbnails (64 x 48, area average), divided by 255.
#pragma once
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/frames.hpp"

namespace wmscene::pipeline {

struct KeyframeSpec {
  std::string rule = "all";  // all | every | change
  int every = 1;
  double threshold = 0.0;
  // "all", "every:K" (K in 1..1000000) or "change:T" (T in (0, 1]); InputError naming
  // --keyframes otherwise.
  static KeyframeSpec parse(const std::string& text);
  std::string str() const;
};

// The change score of two frames (any size, 8-bit grey or BGR): mean |a - b| of their 64 x 48
// grey thumbnails, / 255, in [0, 1].
double change_score(const cv::Mat& a, const cv::Mat& b);

// The frames of files (in order) that spec keeps. change:T decodes every frame (an unreadable
// one stops with InputError naming it, or is left out with a warning under OnBadImage::Skip);
// logs how many were kept.
std::vector<std::string> select_keyframes(const std::vector<std::string>& files, const KeyframeSpec& spec,
                                          io::OnBadImage on_bad_image = io::OnBadImage::Fail);

}  // namespace wmscene::pipeline

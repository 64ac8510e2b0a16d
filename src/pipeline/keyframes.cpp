#include "pipeline/keyframes.hpp"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "features/extract.hpp"
#include "io/image.hpp"
#include "util/error.hpp"
#include "util/log.hpp"

namespace wmscene::pipeline {

namespace {

const cv::Size kThumb(64, 48);

cv::Mat thumbnail(const cv::Mat& frame) {
  const cv::Mat bgr = features::to_bgr8(frame, "keyframes");
  cv::Mat grey, small;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::resize(grey, small, kThumb, 0, 0, cv::INTER_AREA);
  return small;
}

double thumb_score(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  return cv::mean(d)[0] / 255.0;
}

}  // namespace

KeyframeSpec KeyframeSpec::parse(const std::string& text) {
  KeyframeSpec s;
  auto bad = [&](const std::string& why) {
    throw util::InputError("--keyframes: '" + text + "' " + why + " (all, every:K or change:T)");
  };
  if (text == "all") return s;
  const size_t colon = text.find(':');
  if (colon == std::string::npos) bad("is not a rule");
  const std::string rule = text.substr(0, colon), value = text.substr(colon + 1);
  if (value.empty() || value.size() > 12) bad("has no value after ':'");
  size_t used = 0;
  if (rule == "every") {
    if (value.find_first_not_of("0123456789") != std::string::npos) bad("needs a whole number K");
    const long long k = std::stoll(value, &used);
    if (k < 1 || k > 1000000) bad("needs K in 1..1000000");
    s.rule = rule, s.every = static_cast<int>(k);
    return s;
  }
  if (rule == "change") {
    double t = 0;
    try {
      t = std::stod(value, &used);
    } catch (const std::exception&) {
      bad("needs a number T");
    }
    if (used != value.size() || !std::isfinite(t) || t <= 0 || t > 1) bad("needs T in (0, 1]");
    s.rule = rule, s.threshold = t;
    return s;
  }
  bad("is not a rule");
  return s;
}

std::string KeyframeSpec::str() const {
  if (rule == "every") return "every:" + std::to_string(every);
  if (rule == "change") {
    char b[32];
    std::snprintf(b, sizeof b, "change:%g", threshold);
    return b;
  }
  return "all";
}

double change_score(const cv::Mat& a, const cv::Mat& b) { return thumb_score(thumbnail(a), thumbnail(b)); }

std::vector<std::string> select_keyframes(const std::vector<std::string>& files, const KeyframeSpec& spec,
                                          io::OnBadImage on_bad_image) {
  std::vector<std::string> kept;
  if (spec.rule == "all") return files;
  if (spec.rule == "every") {
    for (size_t i = 0; i < files.size(); i += static_cast<size_t>(spec.every)) kept.push_back(files[i]);
  } else {
    util::require(spec.rule == "change", "--keyframes", "unknown rule '" + spec.rule + "'");
    cv::Mat last;
    for (const auto& f : files) {
      cv::Mat thumb;
      try {
        thumb = thumbnail(io::load_image(f));
      } catch (const util::InputError& e) {
        if (on_bad_image == io::OnBadImage::Fail) throw;
        util::log().warn("keyframes: skipping {}", e.what());
        continue;
      }
      if (last.empty() || thumb_score(thumb, last) >= spec.threshold) {
        kept.push_back(f);
        last = thumb;
      }
    }
  }
  util::log().info("keyframes ({}): kept {} of {} frames", spec.str(), kept.size(), files.size());
  return kept;
}

}  // namespace wmscene::pipeline

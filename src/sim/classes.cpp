#include "sim/classes.hpp"

#include "util/error.hpp"

namespace wmscene::sim {

const std::vector<std::string>& class_names() {
  static const std::vector<std::string> names = {
      "Unknown",   "BlackStripe", "LightWindow", "WoodPanel",    "WhiteFloor",
      "YellowFloor", "GreenBall", "Ceiling",     "CeilingLight", "EndWall",
      "Door",      "Poster"};
  return names;
}

const std::string& class_name(ClassId id) {
  const auto i = static_cast<size_t>(id);
  if (i >= class_names().size())
    throw util::InputError("class id " + std::to_string(i) + ": outside 0.." +
                           std::to_string(kNumClasses - 1));
  return class_names()[i];
}

cv::Vec3b class_color(ClassId id) {
  static const cv::Vec3b colors[kNumClasses] = {
      {255, 0, 255},    // Unknown: magenta
      {0, 0, 0},        // BlackStripe: black
      {215, 215, 215},  // LightWindow: light grey
      {40, 90, 150},    // WoodPanel: brown
      {255, 255, 255},  // WhiteFloor: white
      {0, 220, 255},    // YellowFloor: yellow
      {0, 200, 0},      // GreenBall: green
      {150, 130, 120},  // Ceiling: slate
      {0, 140, 255},    // CeilingLight: orange
      {110, 110, 110},  // EndWall: dark grey
      {30, 30, 200},    // Door: red
      {200, 110, 20},   // Poster: blue
  };
  const auto i = static_cast<size_t>(id);
  return i < static_cast<size_t>(kNumClasses) ? colors[i] : colors[0];
}

cv::Mat colorize_mask(const cv::Mat& mask) {
  util::require(mask.type() == CV_8UC1, "mask", "expected an 8-bit single-channel image");
  cv::Mat out(mask.size(), CV_8UC3);
  for (int r = 0; r < mask.rows; ++r) {
    const uint8_t* m = mask.ptr<uint8_t>(r);
    auto* o = out.ptr<cv::Vec3b>(r);
    for (int c = 0; c < mask.cols; ++c) o[c] = class_color(static_cast<ClassId>(m[c]));
  }
  return out;
}

}  // namespace wmscene::sim

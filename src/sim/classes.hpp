// Ground-truth classes of the hallway simulator: the values of the per-pixel mask (8-bit PNG).
// Other modules depend on these numbers; never renumber them. Classes 1-6 are the percepts
// of the paper's Table 1; 7-9 are the other surfaces of the corridor; 10-11 are optional wall
// landmarks (Hallway::Options::door / poster, off by default).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace wmscene::sim {

enum class ClassId : uint8_t {
  Unknown = 0,       // nothing hit (never produced inside the closed corridor)
  BlackStripe = 1,   // the stripes of black floor tiles across the corridor
  LightWindow = 2,   // the bright window in the end wall at the window end
  WoodPanel = 3,     // the side walls (wood panels with grain)
  WhiteFloor = 4,    // white floor tiles
  YellowFloor = 5,   // yellow floor tiles
  GreenBall = 6,     // the green ball on the floor (distractor)
  Ceiling = 7,       // light-grey ceiling tiles
  CeilingLight = 8,  // the rectangular lights in the ceiling
  EndWall = 9,       // both end walls, except the window
  Door = 10,         // the door in a side wall (leaf, frame, handle), when present
  Poster = 11,       // the notice board on a side wall (frame, board, sheets), when present
};

constexpr int kNumClasses = 12;

// Names indexed by class id: "Unknown", "BlackStripe", ..., "EndWall", "Door", "Poster".
const std::vector<std::string>& class_names();
const std::string& class_name(ClassId id);

// Display colour (BGR) of a class, for mask previews and contact sheets.
cv::Vec3b class_color(ClassId id);

// A mask (CV_8UC1 class ids) as a colour image (CV_8UC3) with class_color.
cv::Mat colorize_mask(const cv::Mat& mask);

}  // namespace wmscene::sim

// The percepts measured against the simulator's ground truth (issue 12's first goal): make-hallway
// writes beside each frame DIR/<name>.jpg a mask DIR/masks/<name>.png, one class id per pixel
// (8-bit; the numbers of sim::ClassId). Each unit a model perceives gets the class of its pixels
// (unit_truth), and the units' (model, percept, class) triples give per class how purely and how
// fully the percepts hold it (mask_quality). evaluate (eval/evaluate.hpp, --masks) runs both on
// its scored frames; both are pure functions, testable without a run.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "features/params.hpp"

namespace wmscene::eval {

// A percept is pure for a class when at least this share of its units have that class.
constexpr double kPurePercept = 0.8;
// The half side of the square a keypoint's class is read from (15 x 15 pixels).
constexpr int kPointHalfSide = 7;

// The name of a mask class: those of sim::ClassId ("Unknown", "BlackStripe", ..., "Door",
// "Poster"; the numbers are the mask file format), "class N" for a value outside them.
std::string mask_class_name(int id);
// The number of named mask classes (sim::kNumClasses).
int mask_class_count();

// The mask of a frame: DIR/masks/<stem>.png beside DIR/<stem>.<ext>.
std::string mask_path(const std::string& frame);

// Reads a mask: InputError naming the file when it cannot be read, is not 8-bit one-channel, or
// (when size is given, width > 0) differs in size from it.
cv::Mat read_mask(const std::string& path, cv::Size size = {0, 0});

// A unit's ground truth: the majority class of its pixels (ties: the smaller class id) and that
// class's share of them.
struct UnitTruth {
  int cls = 0;
  float share = 0;
};
// Window units: per window of grid (row-major), over its window x window pixels. InputError when
// the grid does not fit in the mask.
std::vector<UnitTruth> window_truth(const cv::Mat& mask, const features::WindowGrid& grid);
// The windows' majority classes (window_truth's cls), for tools that take the mask's classes as
// their chunks (bench-paper's and bench-wm-tasks' ground-truth control): InputError naming
// `what` when a window's class is none of the named classes (a mask make-hallway did not write).
std::vector<int> window_classes(const cv::Mat& mask, const features::WindowGrid& grid, const std::string& what);
// Keypoint units (x, y per unit, pixels): over the (2 half + 1)^2 square centred on the rounded
// position, clipped at the mask's border.
std::vector<UnitTruth> point_truth(const cv::Mat& mask, const std::vector<float>& points, int half = kPointHalfSide);

// One scored unit: the model that perceived it (percept ids are per model: each fold's own, or
// one shared model), its percept (0: unassigned) and its true class.
struct MaskUnit {
  uint32_t model = 0;
  int32_t percept = 0;
  int32_t truth = 0;
};

// One class over the scored units.
struct ClassQuality {
  int id = 0;
  std::string name;
  size_t units = 0;       // units of this class
  size_t unassigned = 0;  // of them, unassigned
  size_t pure = 0;        // of them, in a percept >= 80% of this class (purity within the unit's model)
  // The best percept per model holding the class: among its percepts >= 80% pure for the class
  // the one holding most of the class's units of that model (ties: the smaller id); where none is
  // pure, the one holding most (ties: the purer, then the smaller id). Its purity and coverage
  // (share of the class's units of the model it holds) are means over the models holding the
  // class; pure: it was pure in every one of them. 0 / 0 / not pure in a model whose units of
  // the class are all unassigned.
  double best_purity = 0, best_coverage = 0;
  bool best_pure = false;
  size_t models = 0;                // models holding units of the class
  std::vector<int> best_percepts;   // per such model (ascending model): the best percept (0: none)
  double unassigned_share() const { return units ? double(unassigned) / double(units) : 0.0; }
  double pure_coverage() const { return units ? double(pure) / double(units) : 0.0; }
  bool pure_coverage_met() const { return units > 0 && pure * 10 >= units * 7; }  // >= 70%
};

struct MaskQuality {
  size_t units = 0, unassigned = 0, models = 0;
  std::vector<ClassQuality> classes;  // the classes present, ascending id
  double unassigned_share() const { return units ? double(unassigned) / double(units) : 0.0; }
  const ClassQuality* find(int id) const;  // nullptr when absent

  // Issue 12's first goal, in three checks:
  //  * at most 20% of the units unassigned;
  bool unassigned_goal() const;
  //  * pure coverage >= 70% for each of the paper's classes 1-6 present (false when none is);
  bool pure_coverage_goal() const;
  //  * for a landmark class (BlackStripe, LightWindow, GreenBall): one percept >= 80% pure
  //    holding >= 50% of the class (best_pure and mean best coverage >= 0.5; false when absent).
  bool landmark_goal(int id) const;
};

// The classes 1-6 (the paper's percepts) and the landmark classes of the goal.
const std::vector<int>& paper_mask_classes();
const std::vector<int>& landmark_mask_classes();

// The quality of the percepts against the truth of their units.
MaskQuality mask_quality(const std::vector<MaskUnit>& units);

}  // namespace wmscene::eval

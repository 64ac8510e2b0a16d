// The percepts against the simulator's masks: a unit's class from its pixels, and per class the
// purity and coverage of the percepts holding it (eval/masks.hpp).
#include "eval/masks.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <tuple>

#include "io/image.hpp"
#include "util/error.hpp"

namespace wmscene::eval {

namespace fs = std::filesystem;

namespace {

// The mask file format's class numbers (sim::ClassId, src/sim/classes.hpp). The library does
// not link the simulator, so the names are repeated here; tests check them against
// sim::class_names().
const std::vector<std::string>& names() {
  static const std::vector<std::string> n{"Unknown", "BlackStripe", "LightWindow", "WoodPanel", "WhiteFloor", "YellowFloor",
                                          "GreenBall", "Ceiling", "CeilingLight", "EndWall", "Door", "Poster"};
  return n;
}

// The majority class of mask's pixels in [x0, x1) x [y0, y1) (ties: the smaller value).
UnitTruth majority(const cv::Mat& mask, int x0, int y0, int x1, int y1) {
  std::array<int, 256> count{};
  for (int y = y0; y < y1; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    for (int x = x0; x < x1; ++x) ++count[row[x]];
  }
  int best = 0;
  for (int c = 1; c < 256; ++c)
    if (count[size_t(c)] > count[size_t(best)]) best = c;
  const int n = (x1 - x0) * (y1 - y0);
  return {best, n > 0 ? float(double(count[size_t(best)]) / double(n)) : 0.0f};
}

}  // namespace

std::string mask_class_name(int id) {
  return id >= 0 && size_t(id) < names().size() ? names()[size_t(id)] : "class " + std::to_string(id);
}

int mask_class_count() { return static_cast<int>(names().size()); }

std::string mask_path(const std::string& frame) {
  const fs::path p(frame);
  return (p.parent_path() / "masks" / (p.stem().string() + ".png")).string();
}

cv::Mat read_mask(const std::string& path, cv::Size size) {
  cv::Mat m;
  try {
    m = io::load_image(path);
  } catch (const util::Error& e) {
    throw util::InputError(std::string("mask: ") + e.what());
  }
  if (m.type() != CV_8UC1)
    throw util::InputError("mask " + path + ": not an 8-bit one-channel image (" + std::to_string(m.channels()) +
                           " channels, depth " + std::to_string(m.depth()) + "); make-hallway writes one class id per pixel");
  if (size.width > 0 && m.size() != size)
    throw util::InputError("mask " + path + ": " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                           ", its frame is " + std::to_string(size.width) + "x" + std::to_string(size.height));
  return m;
}

std::vector<UnitTruth> window_truth(const cv::Mat& mask, const features::WindowGrid& grid) {
  util::require(mask.type() == CV_8UC1, "window_truth", "the mask must be 8-bit one-channel");
  std::vector<UnitTruth> out;
  if (grid.count() == 0) return out;
  const int last_x = (grid.cols - 1) * grid.shift + grid.window, last_y = (grid.rows - 1) * grid.shift + grid.window;
  if (last_x > mask.cols || last_y > mask.rows)
    throw util::InputError("mask of " + std::to_string(mask.cols) + "x" + std::to_string(mask.rows) + ": the window grid (" +
                           std::to_string(grid.cols) + " x " + std::to_string(grid.rows) + " windows) needs " +
                           std::to_string(last_x) + "x" + std::to_string(last_y) + " pixels");
  out.reserve(size_t(grid.count()));
  for (int i = 0; i < grid.count(); ++i)
    out.push_back(majority(mask, grid.x(i), grid.y(i), grid.x(i) + grid.window, grid.y(i) + grid.window));
  return out;
}

std::vector<int> window_classes(const cv::Mat& mask, const features::WindowGrid& grid, const std::string& what) {
  std::vector<int> out;
  for (const UnitTruth& t : window_truth(mask, grid)) {
    if (t.cls >= mask_class_count())
      throw util::InputError(what + ": a window's class is " + std::to_string(t.cls) + ", the masks name classes 0.." +
                             std::to_string(mask_class_count() - 1));
    out.push_back(t.cls);
  }
  return out;
}

std::vector<UnitTruth> point_truth(const cv::Mat& mask, const std::vector<float>& points, int half) {
  util::require(mask.type() == CV_8UC1, "point_truth", "the mask must be 8-bit one-channel");
  util::require(points.size() % 2 == 0, "point_truth", "points are x, y pairs");
  util::require(half >= 0, "point_truth", "the half side must be >= 0");
  std::vector<UnitTruth> out;
  out.reserve(points.size() / 2);
  for (size_t k = 0; k + 1 < points.size(); k += 2) {
    const int x = static_cast<int>(std::lround(points[k])), y = static_cast<int>(std::lround(points[k + 1]));
    const int x0 = std::clamp(x - half, 0, mask.cols), x1 = std::clamp(x + half + 1, 0, mask.cols);
    const int y0 = std::clamp(y - half, 0, mask.rows), y1 = std::clamp(y + half + 1, 0, mask.rows);
    out.push_back(majority(mask, x0, y0, x1, y1));
  }
  return out;
}

const std::vector<int>& paper_mask_classes() {
  static const std::vector<int> c{1, 2, 3, 4, 5, 6};
  return c;
}

const std::vector<int>& landmark_mask_classes() {
  static const std::vector<int> c{1, 6, 2};  // BlackStripe, GreenBall, LightWindow
  return c;
}

const ClassQuality* MaskQuality::find(int id) const {
  for (const auto& c : classes)
    if (c.id == id) return &c;
  return nullptr;
}

bool MaskQuality::unassigned_goal() const { return units > 0 && unassigned * 5 <= units; }

bool MaskQuality::pure_coverage_goal() const {
  bool any = false;
  for (int id : paper_mask_classes()) {
    const ClassQuality* c = find(id);
    if (!c) continue;
    any = true;
    if (!c->pure_coverage_met()) return false;
  }
  return any;
}

bool MaskQuality::landmark_goal(int id) const {
  const ClassQuality* c = find(id);
  return c && c->best_pure && c->best_coverage >= 0.5;
}

MaskQuality mask_quality(const std::vector<MaskUnit>& units) {
  MaskQuality q;
  // (model, percept, class) -> units; (model, percept) -> units; (model, class) -> units.
  std::map<std::tuple<uint32_t, int32_t, int32_t>, size_t> n_pc;
  std::map<std::pair<uint32_t, int32_t>, size_t> n_p, n_mc;
  std::map<int32_t, ClassQuality> classes;
  for (const MaskUnit& u : units) {
    ClassQuality& c = classes[u.truth];
    ++c.units;
    ++n_mc[{u.model, u.truth}];
    ++q.units;
    if (u.percept <= 0) {
      ++c.unassigned;
      ++q.unassigned;
      continue;
    }
    ++n_pc[{u.model, u.percept, u.truth}];
    ++n_p[{u.model, u.percept}];
  }
  auto pure = [](size_t of_class, size_t of_percept) { return of_class * 5 >= of_percept * 4; };  // >= 80%
  // Pure coverage: the units of a class in a percept pure for it.
  for (const auto& [key, n] : n_pc) {
    const auto [m, p, cls] = key;
    if (pure(n, n_p.at({m, p}))) classes[cls].pure += n;
  }
  // The best percept per model holding the class.
  std::map<uint32_t, bool> models;
  for (const auto& [key, n] : n_mc) models[key.first] = true;
  q.models = models.size();
  for (const auto& [key, of_class] : n_mc) {
    const auto [m, cls] = key;
    ClassQuality& c = classes[cls];
    int best = 0;
    bool best_pure = false;
    size_t best_n = 0, best_np = 1;
    for (auto it = n_pc.lower_bound({m, 1, std::numeric_limits<int32_t>::min()}); it != n_pc.end() && std::get<0>(it->first) == m;
         ++it) {
      if (std::get<2>(it->first) != cls) continue;
      const int p = std::get<1>(it->first);
      const size_t n = it->second, np = n_p.at({m, p});
      const bool is_pure = pure(n, np);
      // Pure ones first; then more units of the class; then (among impure ones) the purer: n / np
      // against best_n / best_np, exactly; percepts come in ascending id, so ties keep the smaller.
      bool better;
      if (best == 0 || is_pure != best_pure) better = best == 0 || is_pure;
      else if (n != best_n) better = n > best_n;
      else better = !is_pure && n * best_np > best_n * np;
      if (better) best = p, best_pure = is_pure, best_n = n, best_np = np;
    }
    ++c.models;
    c.best_percepts.push_back(best);
    if (best != 0) {
      c.best_purity += double(best_n) / double(best_np);
      c.best_coverage += double(best_n) / double(of_class);
    }
    c.best_pure = (c.models == 1 || c.best_pure) && best_pure;
  }
  for (auto& [cls, c] : classes) {
    c.id = cls;
    c.name = mask_class_name(cls);
    if (c.models > 0) c.best_purity /= double(c.models), c.best_coverage /= double(c.models);
    q.classes.push_back(c);
  }
  return q;
}

}  // namespace wmscene::eval

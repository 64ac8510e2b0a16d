// Imaging conditions for robustness tests: the same labelled frames as another camera, another
// exposure or another lens would give them (darker, brighter, softer, noisier, tinted). A model
// trained on frames as shared and tested on them under a condition measures what a change of
// camera costs each classifier without a second recording (docs/results/percepts.md, twentieth
// and twenty-first rounds). make-conditions (tools/) writes such sets; evaluate, build-model
// and runtime read them like any other labelled folder.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace wmscene::eval {

// One condition, parsed from its name:
//   none                 the frame as it is (a set of it is a byte copy of the files)
//   gain=G               every channel times G (G in (0, 4]); dark = gain=0.5, dark3 = gain=0.3
//   gamma=E              255 (v / 255)^E (E in (0, 4]); bright = gamma=0.6
//   blur=S               Gaussian blur of standard deviation S pixels (S in (0, 20]); blur = 1.5
//   noise=S              additive Gaussian noise of standard deviation S grey levels on every
//                        channel, seeded (S in (0, 100]); noise = noise=10
//   warm                 blue x 0.75, red x 1.1 (a warmer white balance)
// Values are saturated to 0..255. InputError naming the text for anything else.
struct Condition {
  enum class Kind { None, Gain, Gamma, Blur, Noise, Warm };
  Kind kind = Kind::None;
  double value = 0.0;  // G, E or S; 0 for none and warm
  std::string name;    // as given (the set's folder name)

  static Condition parse(const std::string& text);
};

// The named conditions of the robustness protocol, in its order: dark, dark3, bright, blur,
// noise, warm.
std::vector<std::string> standard_conditions();

// The frame under the condition: 8-bit BGR in, 8-bit BGR out, the same size. seed makes the
// noise reproducible (the same seed, frame and condition give the same pixels); the other
// conditions do not use it. InputError for a frame that is not 8-bit with 3 channels.
cv::Mat apply_condition(const cv::Mat& bgr8, const Condition& c, uint64_t seed);

// Which rows of a label CSV a set keeps: all, or the odd or even ones by position (the first
// data row is row 1, odd), so that one half trains and the other half, changed, tests.
enum class RowSelection { All, Odd, Even };
RowSelection parse_rows(const std::string& text);  // "all", "odd", "even"; InputError otherwise

struct ConditionSetResult {
  std::string labels_csv;  // OUT/<condition name>/labels.csv
  size_t frames = 0;
};

// Writes the frames of labels_csv chosen by rows under the condition into OUT/<name>/, with a
// labels.csv of the same columns and cells whose `file` names the new frames. A frame k of the
// CSV (0-based data row) is written as <k + 1, 4 digits>-<its file name>, JPEG at quality 95
// for a JPEG input, PNG otherwise; the noise's seed for it is seed + k. Every file is written
// atomically and labels.csv last, so a folder with a labels.csv is complete. InputError naming
// the CSV, the frame or the folder: an unreadable CSV or frame, a folder that cannot be written,
// no row selected, an OUT/<name>/labels.csv that is the input CSV itself (refused before anything
// is written).
ConditionSetResult write_condition_set(const std::string& labels_csv, const std::string& out_dir,
                                       const Condition& c, RowSelection rows, uint64_t seed);

}  // namespace wmscene::eval

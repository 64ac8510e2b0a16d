// The frame sets make-hallway writes (presets), their on-disk layout and contact sheets.
//
// Layout of write_preset(name, DIR, ...), for every preset except "percepts":
//   DIR/<name>_NNNN.jpg, DIR/masks/<name>_NNNN.png (ClassId per pixel), DIR/labels.csv with
//   file,target,stripe_foreground,window_visible,ball_visible,stripe_visible,x,y,heading_deg,pitch_deg
// "percepts": DIR/train/ (train_NNNN, 20 frames) and DIR/test/ (test_NNNN, 9 frames), each
// laid out as above. "drive" also writes DIR/drive.avi (MJPG).
// "revisit": two passes through a hallway with a door and a notice board, DIR/pass1/ and
// DIR/pass2/ (pass1_NNNN, pass2_NNNN, 40 frames each), each with masks/, labels.csv
//   file,door,poster,window_end,margin        (the places of revisit_places(), then margin)
// and poses.csv (file, pose, exposure, ball, each place's landmark share and distance).
// See docs/hallway.md.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sim/hallway.hpp"

namespace wmscene::sim {

// A target place of the "revisit" preset: one 0/1 column of its labels.csv, defined by the
// share of the frame its landmark class covers and the camera's distance to the landmark.
// A frame that is not a target is on the place's edge (margin, not scored) when
//   share >= margin_share and distance <= max_distance + margin_distance (nearly there), or
//   share > 0 and distance <= max_distance (at the place, the landmark only partly in view).
struct PlaceRule {
  std::string name;        // column name
  ClassId landmark;        // Door, Poster or LightWindow
  double target_share;     // target: share >= target_share and distance <= max_distance
  double margin_share;     // see above
  double max_distance;     // m, camera to the landmark's centre on the floor plan
  double margin_distance;  // m beyond max_distance where the share band is still the edge
};

// door (Door >= 1.2% of the frame, within 7 m), poster (Poster >= 1.2%, within 7 m),
// window_end (LightWindow >= 2.5%, within 10 m); margin from 0.4%, 0.4%, 1.8% of the frame
// up to 2 m further.
const std::vector<PlaceRule>& revisit_places();

// The centre (x, y) on the floor plan of a landmark class of the hallway (the door's or the
// poster's centre on its wall, the window's centre in the end wall); InputError for a class
// that is not a landmark or not present.
cv::Point2d landmark_position(const Hallway& hallway, ClassId landmark);

// The place labels of one frame from its mask statistics and pose.
struct PlaceLabels {
  std::vector<bool> target;       // per rule: the frame is at that place
  bool margin = false;            // some rule is on its edge: the frame is not scored
  std::vector<double> share;      // per rule: the landmark's share of the frame
  std::vector<double> distance;   // per rule: m, camera to the landmark
};
PlaceLabels place_labels(const Hallway& hallway, const CameraPose& pose, const MaskStats& stats,
                         const std::vector<PlaceRule>& rules = revisit_places());

// One planned frame of a preset.
struct PresetFrame {
  std::string stem;    // file name without extension, e.g. "exp2_0007"
  CameraPose pose;     // where the camera is
  Ball ball;           // the ball of this frame (present or not)
  double gain = 1.0;   // exposure gain before the per-frame jitter
  uint64_t seed = 0;   // render seed (lighting jitter, noise)
  bool target = false; // the preset's target label
  // This frame's rendering (lighting, noise) where it differs from the plan's (revisit's
  // second pass); its size and field of view are the plan's. gain above still applies.
  std::optional<RenderOptions> render;
  std::vector<bool> places;  // revisit: per place of PresetPlan::places, planned from the mask
  bool margin = false;       // revisit: on a place's edge (not scored)
};

// One folder of frames ("" = the output folder itself; "train" / "test" for percepts,
// "pass1" / "pass2" for revisit).
struct PresetSet {
  std::string folder;
  std::vector<PresetFrame> frames;
};

struct PresetPlan {
  std::string name;
  Hallway hallway;
  RenderOptions render;
  std::vector<PresetSet> sets;
  bool video = false;  // write <folder>/drive.avi too
  std::vector<PlaceRule> places;  // revisit: the place columns of labels.csv (else empty)
};

// "percepts", "exp2", "exp3", "exp4", "drive", "revisit".
const std::vector<std::string>& preset_names();

// What the revisit preset's second pass changes against the first (docs/hallway.md), each on
// by default; turning some off measures which change a method does not survive. Off, a change
// gives pass 2 pass 1's rule for it (with its own random draws).
struct RevisitChanges {
  bool light = true;  // darker, warmer light, more falloff, vignetting and noise
  bool pose = true;   // half a step on, 0.25-0.35 m to the right, more heading and pitch jitter
  bool ball = true;   // the ball by the other wall, further on
  bool all() const { return light && pose && ball; }
  // "all", "none" or a comma-separated subset of light, pose, ball; InputError naming where.
  static RevisitChanges parse(const std::string& text, const std::string& where);
  std::string str() const;  // the form parse reads ("all", "none", "light,ball", ...)
};

// Chooses every pose of a preset (with mask checks, so the labels hold by construction).
// Unknown name -> InputError naming --preset and listing the valid names.
// changes: the revisit preset's second pass; anything but all for another preset is an
// InputError naming --revisit-changes.
PresetPlan plan_preset(const std::string& name, uint64_t seed, cv::Size size = {720, 480},
                       const RevisitChanges& changes = {});

// Renders one planned frame.
Frame render_planned(const PresetPlan& plan, const PresetFrame& frame);

// Writes a preset into out_dir (layout above); byte-identical for the same name, seed, size.
void write_preset(const std::string& name, const std::string& out_dir, uint64_t seed,
                  cv::Size size = {720, 480}, const RevisitChanges& changes = {});

struct ContactSheetOptions {
  int max_frames = 12;      // frames shown, chosen evenly over the preset's frames
  int columns = 6;          // thumbnails per row
  cv::Size thumb{180, 120}; // thumbnail size
  bool masks = true;        // show each frame's colour-coded mask under its image

  // Throws InputError naming the field.
  void Check() const;
};

// A PNG contact sheet of a folder written by write_preset (reads its labels.csv files, here
// or in train/, test/, pass1/, pass2/); a target frame's caption ends in " T", a revisit
// frame's caption names its places and ends in " ~" when it is on a place's edge (margin).
void write_contact_sheet(const std::string& preset_dir, const std::string& png_path,
                         const ContactSheetOptions& options = {});

}  // namespace wmscene::sim

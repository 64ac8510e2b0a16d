// The frame sets make-hallway writes (presets), their on-disk layout and contact sheets.
//
// Layout of write_preset(name, DIR, ...), for every preset except "percepts":
//   DIR/<name>_NNNN.jpg, DIR/masks/<name>_NNNN.png (ClassId per pixel), DIR/labels.csv with
//   file,target,stripe_foreground,window_visible,ball_visible,stripe_visible,x,y,heading_deg,pitch_deg
// "percepts": DIR/train/ (train_NNNN, 20 frames) and DIR/test/ (test_NNNN, 9 frames), each
// laid out as above. "drive" also writes DIR/drive.avi (MJPG). See docs/hallway.md.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sim/hallway.hpp"

namespace wmscene::sim {

// One planned frame of a preset.
struct PresetFrame {
  std::string stem;    // file name without extension, e.g. "exp2_0007"
  CameraPose pose;     // where the camera is
  Ball ball;           // the ball of this frame (present or not)
  double gain = 1.0;   // exposure gain before the per-frame jitter
  uint64_t seed = 0;   // render seed (lighting jitter, noise)
  bool target = false; // the preset's target label
};

// One folder of frames ("" = the output folder itself; "train" / "test" for percepts).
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
};

// "percepts", "exp2", "exp3", "exp4", "drive".
const std::vector<std::string>& preset_names();

// Chooses every pose of a preset (with mask checks, so the labels hold by construction).
// Unknown name -> InputError naming --preset and listing the valid names.
PresetPlan plan_preset(const std::string& name, uint64_t seed, cv::Size size = {720, 480});

// Renders one planned frame.
Frame render_planned(const PresetPlan& plan, const PresetFrame& frame);

// Writes a preset into out_dir (layout above); byte-identical for the same name, seed, size.
void write_preset(const std::string& name, const std::string& out_dir, uint64_t seed,
                  cv::Size size = {720, 480});

struct ContactSheetOptions {
  int max_frames = 12;      // frames shown, chosen evenly over the preset's frames
  int columns = 6;          // thumbnails per row
  cv::Size thumb{180, 120}; // thumbnail size
  bool masks = true;        // show each frame's colour-coded mask under its image

  // Throws InputError naming the field.
  void Check() const;
};

// A PNG contact sheet of a folder written by write_preset (reads its labels.csv files);
// a target frame's caption ends in " T".
void write_contact_sheet(const std::string& preset_dir, const std::string& png_path,
                         const ContactSheetOptions& options = {});

}  // namespace wmscene::sim

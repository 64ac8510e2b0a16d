// The hallway scene and its renderer: a straight corridor (floor, ceiling, two side walls, two
// end walls) and an optional ball, ray cast per pixel. World frame: x along the corridor in
// metres from the dark end (x = 0) to the window end (x = length), y across (0 on the centre
// line, positive to the left when facing the window end), z up from the floor.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "sim/classes.hpp"

namespace wmscene::sim {

// The green ball on the floor (the distractor of the paper's Experiment 3).
struct Ball {
  bool present = false;  // false: no ball in the scene
  double x = 14.0;       // centre along the corridor (m)
  double y = 0.5;        // centre across the corridor (m)
  double radius = 0.16;  // m; it rests on the floor (centre at z = radius)
};

// A door in a side wall (optional landmark, class Door): a painted leaf with two raised panels,
// a kick plate and a lever handle, in a light frame. The revisit preset turns it on.
struct Door {
  bool present = false;  // false: plain wood panels there
  double x = 5.0;        // centre of the leaf along the corridor (m)
  int side = -1;         // -1: right wall (y = -width / 2), +1: left wall (y = +width / 2)
  double width = 0.9;    // m, the leaf
  double height = 2.0;   // m, the leaf
  double frame = 0.07;   // m, the frame round the leaf's sides and top (class Door too)
};

// A notice board on a side wall (optional landmark, class Poster): a blue board in an aluminium
// frame with coloured sheets of paper pinned on it (headlines, lines of text, a large disc).
struct Poster {
  bool present = false;  // false: plain wood panels there
  double x = 15.0;       // centre along the corridor (m)
  int side = +1;         // -1: right wall, +1: left wall
  double width = 1.6;    // m, frame included
  double bottom = 0.75;  // m above the floor
  double top = 1.65;     // m above the floor
};

// The fixed description of one corridor.
class Hallway {
 public:
  struct Options {
    double length = 30.0;   // m, dark end (x = 0) to window end (x = length)
    double width = 2.4;     // m, wall to wall
    double height = 2.7;    // m, floor to ceiling
    double tile = 0.4;      // m, side of a square floor tile
    // Start (m along the corridor, snapped to the tile grid) of each black stripe.
    std::vector<double> stripes = {9.0, 20.0};
    int stripe_rows = 2;          // tile rows per stripe (stripe depth = rows * tile)
    double panel_width = 1.2;     // m, width of one wood panel on the side walls
    double light_spacing = 3.0;   // m between ceiling lights along the corridor
    double light_length = 1.2;    // m, ceiling light along the corridor
    double light_width = 0.5;     // m, ceiling light across the corridor
    double window_width = 1.5;    // m, window in the end wall at x = length
    double window_bottom = 0.85;  // m above the floor
    double window_top = 2.25;     // m above the floor
    Ball ball;                    // the optional ball
    Door door;                    // optional landmark (off by default)
    Poster poster;                // optional landmark (off by default)
    uint64_t texture_seed = 1;    // seeds the procedural textures (wood grain, tile tones)

    // Throws InputError naming the field when the corridor cannot be built.
    void Check() const;
  };

  explicit Hallway(Options options);
  const Options& options() const { return o_; }
  // [x0, x1) of stripe i along the corridor, on the tile grid.
  std::pair<double, double> stripe_span(size_t i) const;
  size_t stripe_count() const { return o_.stripes.size(); }
  // A copy with another ball (the scene is otherwise unchanged).
  Hallway with_ball(const Ball& ball) const;

 private:
  Options o_;
};

// Where the camera is and where it looks.
struct CameraPose {
  double x = 2.0;            // m along the corridor (from the dark end)
  double y = 0.0;            // m across (0 = centre line, positive = left facing the window)
  double height = 0.9;       // m above the floor (a robot's camera)
  double heading_deg = 0.0;  // 0 = facing the window end, 180 = facing the dark end, + = left
  double pitch_deg = -8.0;   // + = up

  // Throws InputError naming the field when the camera is outside the corridor.
  void Check(const Hallway& hallway) const;
};

// How a frame is rendered (camera model and the realism effects).
struct RenderOptions {
  cv::Size size{720, 480};     // frame size in pixels
  double hfov_deg = 62.0;      // horizontal field of view
  int supersample = 2;         // s x s colour samples per pixel (the mask uses the centre ray)
  double gain = 1.0;           // exposure gain before the per-frame jitter
  cv::Vec3d tint{1.0, 1.0, 1.0};  // colour balance (B, G, R factors) before the per-frame jitter
  double gain_jitter = 0.12;   // log-normal sd of the per-frame gain change
  double tint_jitter = 0.03;   // sd of the per-frame colour balance change per channel
  double falloff = 0.015;      // light lost per metre from the camera: 1 / (1 + falloff * t)
  double vignette = 0.25;      // brightness lost at the frame corners
  double blur_sigma = 0.6;     // Gaussian blur (pixels) of the optics; 0 = none
  double noise_sigma = 2.5;    // sensor noise sd in 8-bit levels (grows with brightness)

  // Throws InputError naming the field.
  void Check() const;
};

// One rendered frame.
struct Frame {
  cv::Mat image;  // CV_8UC3 BGR
  cv::Mat mask;   // CV_8UC1 ClassId per pixel, same size
};

// Renders a frame. seed drives the per-frame lighting (gain, tint) and the sensor noise; the
// same inputs give the same bytes whatever the number of threads.
Frame render(const Hallway& hallway, const CameraPose& pose, const RenderOptions& options,
             uint64_t seed);

// Only the class mask (no shading): cheap, for choosing poses.
cv::Mat render_mask(const Hallway& hallway, const CameraPose& pose, const RenderOptions& options);

// Pixel counts of a mask.
struct MaskStats {
  std::array<int64_t, kNumClasses> pixels{};  // per class id
  int64_t stripe_lower = 0;                   // BlackStripe pixels in the lower half of the rows
  int64_t total = 0;                          // all pixels
  int64_t count(ClassId id) const { return pixels[static_cast<size_t>(id)]; }
};
MaskStats mask_stats(const cv::Mat& mask);

// The label columns of labels.csv, all derived from the mask:
//   stripe_foreground: BlackStripe pixels in the lower half >= kStripeForegroundFraction of all
//   stripe_visible / window_visible / ball_visible: at least one pixel of that class.
constexpr double kStripeForegroundFraction = 0.01;
struct FrameLabels {
  bool stripe_foreground = false;
  bool window_visible = false;
  bool ball_visible = false;
  bool stripe_visible = false;
};
FrameLabels frame_labels(const MaskStats& stats);

// "720x480" -> cv::Size; InputError naming option when malformed or outside 32..8192.
cv::Size parse_size(const std::string& text, const std::string& option = "--size");

}  // namespace wmscene::sim

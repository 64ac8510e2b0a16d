// The HSV bin of one pixel (DESIGN.md, paper eq. 1), computed exactly in integers:
// with d = MAX - MIN and H = 60 X / d degrees (X in [0, 6d)), h = H / 360 and
// floor(h * hb) = floor(hb X / (6 d)); S = d / MAX and V = MAX / 255 likewise.
// achromatic: a pixel of the lowest saturation bin goes to hue bin 0 (FeatureParams).
// kernels/features.cl holds the same arithmetic for the device.
#pragma once
#include <algorithm>
#include <cstdint>

namespace wmscene::features {

inline int hsv_bin(int b, int g, int r, int h_bins, int s_bins, int v_bins, bool achromatic) {
  const int mx = std::max(r, std::max(g, b));
  const int mn = std::min(r, std::min(g, b));
  const int d = mx - mn;
  int hb = 0;
  if (d > 0) {
    int x;
    if (r == mx) {
      x = g - b;
      if (x < 0) x += 6 * d;
    } else if (g == mx) {
      x = 2 * d + (b - r);
    } else {
      x = 4 * d + (r - g);
    }
    hb = std::min(static_cast<int>((int64_t(h_bins) * x) / (6 * d)), h_bins - 1);
  }
  const int sb = mx == 0 ? 0 : std::min((s_bins * d) / mx, s_bins - 1);
  const int vb = std::min((v_bins * mx) / 255, v_bins - 1);
  if (achromatic && sb == 0) hb = 0;
  return (hb * s_bins + sb) * v_bins + vb;
}

// The grey value in [0, 1] of an 8-bit pixel (ITU-R BT.601 weights): what the Gabor filters and
// the gradient block see.
inline double grey_value(int b, int g, int r) { return (0.299 * r + 0.587 * g + 0.114 * b) / 255.0; }

}  // namespace wmscene::features

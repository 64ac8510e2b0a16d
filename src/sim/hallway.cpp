#include "sim/hallway.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "sim/raytrace.hpp"
#include "util/error.hpp"
#include "util/rng.hpp"

namespace wmscene::sim {

using namespace raytrace;

namespace {

void check_positive(double v, const std::string& field) {
  util::require(std::isfinite(v) && v > 0.0, field, "must be a positive number");
}

// Approximately standard normal from one draw: the sum of four 16-bit uniforms (Irwin-Hall),
// cheap enough for three values per pixel.
inline float sensor_normal(util::Rng& rng) {
  const uint64_t v = rng.next();
  const float sum = float(v & 0xFFFF) + float((v >> 16) & 0xFFFF) + float((v >> 32) & 0xFFFF) +
                    float(v >> 48);
  return (sum - 131070.0f) * (1.0f / 37837.23f);
}

uint64_t row_seed(uint64_t seed, int row) {
  return seed * 0x9E3779B97F4A7C15ULL + static_cast<uint64_t>(row) * 0xD1B54A32D192ED03ULL + 1;
}

}  // namespace

// ---- options ----------------------------------------------------------------------------

void Hallway::Options::Check() const {
  check_positive(length, "Hallway.length");
  check_positive(width, "Hallway.width");
  check_positive(height, "Hallway.height");
  check_positive(tile, "Hallway.tile");
  util::require(stripe_rows >= 1, "Hallway.stripe_rows", "must be at least 1");
  for (double s : stripes)
    util::require(std::isfinite(s) && s >= 0.0 && s + stripe_rows * tile <= length,
                  "Hallway.stripes", "every stripe must lie inside the corridor");
  check_positive(panel_width, "Hallway.panel_width");
  check_positive(light_spacing, "Hallway.light_spacing");
  check_positive(light_length, "Hallway.light_length");
  check_positive(light_width, "Hallway.light_width");
  util::require(light_length < light_spacing, "Hallway.light_length",
                "must be shorter than light_spacing");
  util::require(light_width < width, "Hallway.light_width", "must be narrower than the corridor");
  util::require(window_width > 0 && window_width < width, "Hallway.window_width",
                "must be positive and narrower than the corridor");
  util::require(window_bottom >= 0 && window_bottom < window_top && window_top <= height,
                "Hallway.window_bottom/window_top", "need 0 <= bottom < top <= height");
  if (door.present) {
    util::require(door.side == 1 || door.side == -1, "Hallway.door.side", "must be -1 or +1");
    check_positive(door.width, "Hallway.door.width");
    check_positive(door.height, "Hallway.door.height");
    util::require(std::isfinite(door.frame) && door.frame >= 0, "Hallway.door.frame",
                  "must not be negative");
    util::require(door.x - door.width / 2 - door.frame >= 0 &&
                      door.x + door.width / 2 + door.frame <= length &&
                      door.height + door.frame <= height,
                  "Hallway.door", "the door must lie inside its wall");
  }
  if (poster.present) {
    util::require(poster.side == 1 || poster.side == -1, "Hallway.poster.side",
                  "must be -1 or +1");
    util::require(poster.width > 0.2, "Hallway.poster.width", "must be more than 0.2 m");
    util::require(poster.bottom >= 0 && poster.top - poster.bottom > 0.2 && poster.top <= height,
                  "Hallway.poster.bottom/top", "need 0 <= bottom, top - bottom > 0.2, top <= height");
    util::require(poster.x - poster.width / 2 >= 0 && poster.x + poster.width / 2 <= length,
                  "Hallway.poster", "the poster must lie inside its wall");
  }
  if (door.present && poster.present && door.side == poster.side)
    util::require(std::fabs(door.x - poster.x) >= door.width / 2 + door.frame + poster.width / 2,
                  "Hallway.poster", "must not overlap the door");
  if (ball.present) {
    check_positive(ball.radius, "Hallway.ball.radius");
    util::require(ball.x - ball.radius >= 0 && ball.x + ball.radius <= length &&
                      std::fabs(ball.y) + ball.radius <= width / 2 && 2 * ball.radius <= height,
                  "Hallway.ball", "the ball must lie inside the corridor");
  }
}

Hallway::Hallway(Options options) : o_(std::move(options)) { o_.Check(); }

std::pair<double, double> Hallway::stripe_span(size_t i) const {
  util::require(i < o_.stripes.size(), "Hallway.stripes", "stripe index out of range");
  const double x0 = static_cast<double>(std::lround(o_.stripes[i] / o_.tile)) * o_.tile;
  return {x0, x0 + o_.stripe_rows * o_.tile};
}

Hallway Hallway::with_ball(const Ball& ball) const {
  Options o = o_;
  o.ball = ball;
  return Hallway(o);
}

void CameraPose::Check(const Hallway& hallway) const {
  const auto& o = hallway.options();
  util::require(std::isfinite(x) && x > 0.05 && x < o.length - 0.05, "CameraPose.x",
                "must be inside the corridor (0.05 .. length - 0.05)");
  util::require(std::isfinite(y) && std::fabs(y) < o.width / 2 - 0.05, "CameraPose.y",
                "must be inside the corridor (|y| < width / 2 - 0.05)");
  util::require(std::isfinite(height) && height > 0.05 && height < o.height - 0.05,
                "CameraPose.height", "must be between floor and ceiling");
  util::require(std::isfinite(heading_deg), "CameraPose.heading_deg", "must be finite");
  util::require(std::isfinite(pitch_deg) && std::fabs(pitch_deg) < 80, "CameraPose.pitch_deg",
                "must be within -80 .. 80 degrees");
}

void RenderOptions::Check() const {
  util::require(size.width >= 16 && size.height >= 16 && size.width <= 8192 &&
                    size.height <= 8192,
                "RenderOptions.size", "width and height must be 16 .. 8192");
  util::require(hfov_deg > 5 && hfov_deg < 170, "RenderOptions.hfov_deg", "must be 5 .. 170");
  util::require(supersample >= 1 && supersample <= 4, "RenderOptions.supersample",
                "must be 1 .. 4");
  check_positive(gain, "RenderOptions.gain");
  for (int i = 0; i < 3; ++i)
    util::require(std::isfinite(tint[i]) && tint[i] >= 0.2 && tint[i] <= 5.0,
                  "RenderOptions.tint", "each factor must be 0.2 .. 5");
  util::require(gain_jitter >= 0 && gain_jitter < 1, "RenderOptions.gain_jitter", "must be 0 .. 1");
  util::require(tint_jitter >= 0 && tint_jitter < 0.5, "RenderOptions.tint_jitter",
                "must be 0 .. 0.5");
  util::require(falloff >= 0, "RenderOptions.falloff", "must not be negative");
  util::require(vignette >= 0 && vignette < 1, "RenderOptions.vignette", "must be 0 .. 1");
  util::require(blur_sigma >= 0 && blur_sigma <= 10, "RenderOptions.blur_sigma", "must be 0 .. 10");
  util::require(noise_sigma >= 0 && noise_sigma <= 64, "RenderOptions.noise_sigma",
                "must be 0 .. 64");
}

// ---- rendering --------------------------------------------------------------------------

cv::Mat render_mask(const Hallway& hallway, const CameraPose& pose, const RenderOptions& options) {
  options.Check();
  pose.Check(hallway);
  const Scene scene(hallway);
  const Camera cam(pose, options);
  cv::Mat mask(options.size, CV_8UC1);
  cv::parallel_for_(cv::Range(0, mask.rows), [&](const cv::Range& rows) {
    for (int r = rows.start; r < rows.end; ++r) {
      auto* m = mask.ptr<uint8_t>(r);
      for (int c = 0; c < mask.cols; ++c) {
        const Hit h = scene.trace(cam.origin, cam.ray(float(c) + 0.5f, float(r) + 0.5f));
        m[c] = static_cast<uint8_t>(scene.classify(h));
      }
    }
  });
  return mask;
}

Frame render(const Hallway& hallway, const CameraPose& pose, const RenderOptions& options,
             uint64_t seed) {
  options.Check();
  pose.Check(hallway);
  const Scene scene(hallway);
  const Camera cam(pose, options);
  const int ss = options.supersample;
  const float inv_ss2 = 1.0f / float(ss * ss);
  const float pixel_angle = 1.0f / (cam.focal * float(ss));

  // Per-frame lighting change: exposure gain and colour balance.
  util::Rng frame_rng(seed);
  const float gain = float(options.gain * std::exp(options.gain_jitter * frame_rng.normal()));
  float tint[3];
  for (int i = 0; i < 3; ++i)
    tint[i] = float(options.tint[i] * (1.0 + options.tint_jitter * frame_rng.normal()));
  const uint64_t noise_seed = frame_rng.next();

  Frame out;
  out.mask.create(options.size, CV_8UC1);
  cv::Mat radiance(options.size, CV_32FC3);
  const float diag2 = cam.cx * cam.cx + cam.cy * cam.cy;
  const float falloff = float(options.falloff), vignette = float(options.vignette);
  cv::parallel_for_(cv::Range(0, radiance.rows), [&](const cv::Range& rows) {
    for (int r = rows.start; r < rows.end; ++r) {
      auto* m = out.mask.ptr<uint8_t>(r);
      auto* px = radiance.ptr<cv::Vec3f>(r);
      for (int c = 0; c < radiance.cols; ++c) {
        const Hit centre = scene.trace(cam.origin, cam.ray(float(c) + 0.5f, float(r) + 0.5f));
        m[c] = static_cast<uint8_t>(scene.classify(centre));
        // Edges are anti-aliased by shading every sub-sample; inside one surface and class the
        // centre is shaded alone (texture detail is already faded by its footprint).
        Hit subs[16];
        V3 dirs[16];
        bool uniform = true;
        const ClassId centre_class = static_cast<ClassId>(m[c]);
        for (int sy = 0, i = 0; sy < ss; ++sy)
          for (int sx = 0; sx < ss; ++sx, ++i) {
            dirs[i] = cam.ray(float(c) + (float(sx) + 0.5f) / float(ss),
                              float(r) + (float(sy) + 0.5f) / float(ss));
            subs[i] = ss == 1 ? centre : scene.trace(cam.origin, dirs[i]);
            uniform = uniform && subs[i].face == centre.face &&
                      scene.classify(subs[i]) == centre_class;
          }
        V3 sum{0, 0, 0};
        if (uniform) {
          const V3 d = cam.ray(float(c) + 0.5f, float(r) + 0.5f);
          sum = (float(ss * ss) / (1.0f + falloff * centre.t)) *
                scene.shade(centre, centre_class, d, centre.t * pixel_angle * float(ss));
        } else {
          for (int i = 0; i < ss * ss; ++i) {
            const Hit& h = subs[i];
            const V3 col = scene.shade(h, scene.classify(h), dirs[i], h.t * pixel_angle);
            sum = sum + (1.0f / (1.0f + falloff * h.t)) * col;
          }
        }
        const float dx = float(c) + 0.5f - cam.cx, dy = float(r) + 0.5f - cam.cy;
        const float k = gain * inv_ss2 * (1.0f - vignette * (dx * dx + dy * dy) / diag2);
        px[c] = cv::Vec3f(sum.x * k * tint[0], sum.y * k * tint[1], sum.z * k * tint[2]);
      }
    }
  });
  if (options.blur_sigma > 0)
    cv::GaussianBlur(radiance, radiance, cv::Size(0, 0), options.blur_sigma, options.blur_sigma,
                     cv::BORDER_REFLECT_101);

  // Sensor noise (one generator per row: the same bytes for any number of threads), then 8 bit.
  out.image.create(options.size, CV_8UC3);
  const float sigma = float(options.noise_sigma);
  cv::parallel_for_(cv::Range(0, radiance.rows), [&](const cv::Range& rows) {
    for (int r = rows.start; r < rows.end; ++r) {
      util::Rng rng(row_seed(noise_seed, r));
      const auto* px = radiance.ptr<cv::Vec3f>(r);
      auto* o = out.image.ptr<cv::Vec3b>(r);
      for (int c = 0; c < radiance.cols; ++c)
        for (int ch = 0; ch < 3; ++ch) {
          const float v = px[c][ch];
          const float n = sigma > 0 ? sigma * (0.5f + 0.5f * clamp01(v)) * sensor_normal(rng) : 0.f;
          const float level = 255.f * v + n;
          o[c][ch] = static_cast<uint8_t>(level <= 0.f ? 0 : (level >= 255.f ? 255 : int(level + 0.5f)));
        }
    }
  });
  return out;
}

MaskStats mask_stats(const cv::Mat& mask) {
  util::require(mask.type() == CV_8UC1 && !mask.empty(), "mask",
                "expected a non-empty 8-bit single-channel image");
  MaskStats s;
  for (int r = 0; r < mask.rows; ++r) {
    const auto* m = mask.ptr<uint8_t>(r);
    const bool lower = r >= mask.rows / 2;
    for (int c = 0; c < mask.cols; ++c) {
      const uint8_t v = m[c] < kNumClasses ? m[c] : 0;
      ++s.pixels[v];
      if (lower && v == static_cast<uint8_t>(ClassId::BlackStripe)) ++s.stripe_lower;
    }
  }
  s.total = int64_t(mask.rows) * mask.cols;
  return s;
}

FrameLabels frame_labels(const MaskStats& s) {
  FrameLabels l;
  l.stripe_visible = s.count(ClassId::BlackStripe) > 0;
  l.stripe_foreground = double(s.stripe_lower) >= kStripeForegroundFraction * double(s.total);
  l.window_visible = s.count(ClassId::LightWindow) > 0;
  l.ball_visible = s.count(ClassId::GreenBall) > 0;
  return l;
}

cv::Size parse_size(const std::string& text, const std::string& option) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  const int n = std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra);
  util::require(n == 3 && (x == 'x' || x == 'X'), option,
                "'" + text + "' is not WIDTHxHEIGHT (e.g. 720x480)");
  util::require(w >= 32 && h >= 32 && w <= 8192 && h <= 8192, option,
                "'" + text + "': width and height must be 32 .. 8192");
  return {w, h};
}

}  // namespace wmscene::sim

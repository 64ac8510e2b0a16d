// The renderer's internals, for hallway.cpp only: float vector maths, procedural texture
// (integer hashing and value noise), the corridor as a ray-traced scene with its surfaces'
// classes and shading, and the camera's rays.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "sim/classes.hpp"
#include "sim/hallway.hpp"

namespace wmscene::sim::raytrace {

constexpr double kPi = 3.14159265358979323846;

// ---- small vector maths (float: the corridor is tens of metres, millimetre detail) ----
struct V3 {
  float x, y, z;
};
inline V3 operator+(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 operator-(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 operator*(float s, V3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline float dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V3 normalized(V3 a) { return (1.0f / std::sqrt(dot(a, a))) * a; }
inline V3 cross(V3 a, V3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float clamp01(float v) { return v < 0.f ? 0.f : (v > 1.f ? 1.f : v); }
inline float fract(float v) { return v - std::floor(v); }

// ---- procedural texture: integer hashing (fixed, not random draws) and value noise ----
inline uint32_t mix32(uint32_t h) {
  h ^= h >> 16;
  h *= 0x7feb352dU;
  h ^= h >> 15;
  h *= 0x846ca68bU;
  h ^= h >> 16;
  return h;
}
inline float hash01(int x, int y, uint32_t seed) {
  const uint32_t h = mix32(static_cast<uint32_t>(x) * 0x9E3779B1U ^
                           mix32(static_cast<uint32_t>(y) + seed * 0x85EBCA77U));
  return static_cast<float>(h >> 8) * (1.0f / 16777216.0f);
}
// Smooth value noise in [0, 1].
inline float vnoise(float x, float y, uint32_t seed) {
  const float fx = std::floor(x), fy = std::floor(y);
  const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
  float ux = x - fx, uy = y - fy;
  ux = ux * ux * (3.f - 2.f * ux);
  uy = uy * uy * (3.f - 2.f * uy);
  const float a = hash01(ix, iy, seed), b = hash01(ix + 1, iy, seed);
  const float c = hash01(ix, iy + 1, seed), d = hash01(ix + 1, iy + 1, seed);
  return (a + (b - a) * ux) + ((c + (d - c) * ux) - (a + (b - a) * ux)) * uy;
}
// Detail of spatial frequency freq (cycles per metre) fades out once one sample covers a
// period: a cheap stand-in for texture filtering that keeps distant surfaces free of moire.
inline float detail(float footprint, float freq) { return clamp01(1.5f - 1.5f * footprint * freq); }

enum Face : uint8_t { kFloor, kCeiling, kLeftWall, kRightWall, kDarkEnd, kWindowEnd, kBallFace };

struct Hit {
  Face face;
  float t;
  V3 p, n;
};

struct Light {
  V3 pos;
  float intensity;
};

// The hallway in the renderer's terms (floats, precomputed tables).
struct Scene {
  float length, width, height, half_width, tile;
  std::vector<std::pair<int, int>> stripe_rows;  // [first, last) tile rows
  float panel_width, light_spacing, light_half_len, light_half_wid;
  float window_half, window_bottom, window_top;
  bool ball;
  V3 ball_c;
  float ball_r;
  // Optional wall landmarks: the face they are on, centre along the corridor, extents.
  bool door, poster;
  Face door_face, poster_face;
  float door_x, door_half, door_top, door_outer_half, door_outer_top;
  float poster_x, poster_half, poster_bottom, poster_top;
  uint32_t seed;
  std::vector<Light> lights;
  V3 window_centre;

  explicit Scene(const Hallway& h) {
    const auto& o = h.options();
    length = float(o.length), width = float(o.width), height = float(o.height);
    half_width = width / 2, tile = float(o.tile);
    for (size_t i = 0; i < h.stripe_count(); ++i) {
      const int r0 = static_cast<int>(std::lround(o.stripes[i] / o.tile));
      stripe_rows.emplace_back(r0, r0 + o.stripe_rows);
    }
    panel_width = float(o.panel_width), light_spacing = float(o.light_spacing);
    light_half_len = float(o.light_length / 2), light_half_wid = float(o.light_width / 2);
    window_half = float(o.window_width / 2), window_bottom = float(o.window_bottom);
    window_top = float(o.window_top);
    ball = o.ball.present;
    ball_r = float(o.ball.radius);
    ball_c = {float(o.ball.x), float(o.ball.y), ball_r};
    door = o.door.present;
    door_face = o.door.side > 0 ? kLeftWall : kRightWall;
    door_x = float(o.door.x), door_half = float(o.door.width / 2), door_top = float(o.door.height);
    door_outer_half = float(o.door.width / 2 + o.door.frame);
    door_outer_top = float(o.door.height + o.door.frame);
    poster = o.poster.present;
    poster_face = o.poster.side > 0 ? kLeftWall : kRightWall;
    poster_x = float(o.poster.x), poster_half = float(o.poster.width / 2);
    poster_bottom = float(o.poster.bottom), poster_top = float(o.poster.top);
    seed = static_cast<uint32_t>(o.texture_seed ^ (o.texture_seed >> 32));
    for (int k = 0;; ++k) {
      const float x = light_spacing * (float(k) + 0.5f);
      if (x + light_half_len > length) break;
      // The lights dim towards the dark end; one light in seven is weaker (an old tube).
      float intensity = 0.62f * (0.55f + 0.45f * x / length);
      if (hash01(k, 7, seed) < 0.15f) intensity *= 0.7f;
      lights.push_back({{x, 0.f, height - 0.02f}, intensity});
    }
    window_centre = {length, 0.f, (window_bottom + window_top) / 2};
  }

  bool in_stripe(float x) const {
    const int row = static_cast<int>(std::floor(x / tile));
    for (const auto& s : stripe_rows)
      if (row >= s.first && row < s.second) return true;
    return false;
  }

  Hit trace(V3 o, V3 d) const {
    Hit h{kFloor, 1e30f, {}, {}};
    if (d.z < 0.f) {
      h = {kFloor, -o.z / d.z, {}, {0, 0, 1}};
    } else if (d.z > 0.f) {
      h = {kCeiling, (height - o.z) / d.z, {}, {0, 0, -1}};
    }
    if (d.y > 0.f) {
      const float t = (half_width - o.y) / d.y;
      if (t < h.t) h = {kLeftWall, t, {}, {0, -1, 0}};
    } else if (d.y < 0.f) {
      const float t = (-half_width - o.y) / d.y;
      if (t < h.t) h = {kRightWall, t, {}, {0, 1, 0}};
    }
    if (d.x > 0.f) {
      const float t = (length - o.x) / d.x;
      if (t < h.t) h = {kWindowEnd, t, {}, {-1, 0, 0}};
    } else if (d.x < 0.f) {
      const float t = -o.x / d.x;
      if (t < h.t) h = {kDarkEnd, t, {}, {1, 0, 0}};
    }
    if (ball) {
      const V3 oc = o - ball_c;
      const float b = dot(oc, d);
      const float disc = b * b - (dot(oc, oc) - ball_r * ball_r);
      if (disc > 0.f) {
        const float t = -b - std::sqrt(disc);
        if (t > 0.f && t < h.t) {
          h.face = kBallFace;
          h.t = t;
          h.p = o + t * d;
          h.n = (1.0f / ball_r) * (h.p - ball_c);
          return h;
        }
      }
    }
    h.p = o + h.t * d;
    return h;
  }

  bool in_light(V3 p) const {
    const float k = std::floor(p.x / light_spacing);
    const float cx = light_spacing * (k + 0.5f);
    return std::fabs(p.x - cx) < light_half_len && std::fabs(p.y) < light_half_wid &&
           cx + light_half_len <= length;
  }

  bool in_window(V3 p) const {
    return std::fabs(p.y) < window_half && p.z > window_bottom && p.z < window_top;
  }

  bool in_door(const Hit& h) const {
    return door && h.face == door_face && std::fabs(h.p.x - door_x) < door_outer_half &&
           h.p.z < door_outer_top;
  }

  bool in_poster(const Hit& h) const {
    return poster && h.face == poster_face && std::fabs(h.p.x - poster_x) < poster_half &&
           h.p.z > poster_bottom && h.p.z < poster_top;
  }

  ClassId classify(const Hit& h) const {
    switch (h.face) {
      case kFloor: {
        if (in_stripe(h.p.x)) return ClassId::BlackStripe;
        const int ix = static_cast<int>(std::floor(h.p.x / tile));
        const int iy = static_cast<int>(std::floor((h.p.y + half_width) / tile));
        return ((ix + iy) & 1) ? ClassId::YellowFloor : ClassId::WhiteFloor;
      }
      case kCeiling:
        return in_light(h.p) ? ClassId::CeilingLight : ClassId::Ceiling;
      case kLeftWall:
      case kRightWall:
        if (in_door(h)) return ClassId::Door;
        if (in_poster(h)) return ClassId::Poster;
        return ClassId::WoodPanel;
      case kDarkEnd:
        return ClassId::EndWall;
      case kWindowEnd:
        return in_window(h.p) ? ClassId::LightWindow : ClassId::EndWall;
      case kBallFace:
        return ClassId::GreenBall;
    }
    return ClassId::Unknown;
  }

  // The door's paint, frame and fittings at wall point p (footprint f).
  V3 door_albedo(V3 p, float f) const {
    const float u = p.x - door_x, v = p.z, au = std::fabs(u);
    const float fine = 1.f - detail(f, 40.f);  // thin lines fade to a mid tone with distance
    if (au >= door_half || v >= door_top) {   // the frame: off-white paint
      const float edge = std::min(door_outer_half - au, door_outer_top - v);
      const float inner = std::max(au - door_half, v - door_top);
      float a = 0.93f + 0.05f * vnoise(p.x * 30.f, v * 3.f, seed + 20);
      if (edge < 0.012f || inner < 0.010f) a *= 0.55f + 0.45f * fine;  // shadow lines
      return a * V3{0.78f, 0.81f, 0.83f};
    }
    if (door_half - au < 0.006f || door_top - v < 0.006f)  // gap between leaf and frame
      return (0.25f + 0.6f * fine) * V3{0.10f, 0.11f, 0.50f};
    // Lever handle and rosette on the +x side, a keyhole under them.
    const float hu = door_half - 0.09f;
    const float du = u - hu, dv = v - 1.02f;
    if (du * du + dv * dv < 0.035f * 0.035f || (u > hu - 0.14f && u < hu && std::fabs(dv) < 0.016f))
      return (0.9f + 0.2f * vnoise(u * 80.f, v * 80.f, seed + 21)) * V3{0.70f, 0.71f, 0.73f};
    if (std::fabs(u - hu) < 0.008f && v > 0.90f && v < 0.94f) return V3{0.05f, 0.05f, 0.05f};
    if (v < 0.18f) {  // brushed steel kick plate
      const float a = 0.9f + detail(f, 100.f) * 0.15f * (vnoise(u * 100.f, v * 4.f, seed + 22) - 0.5f);
      return a * V3{0.52f, 0.53f, 0.55f};
    }
    float a = 0.95f + 0.06f * vnoise(u * 8.f, v * 1.5f, seed + 23) +
              detail(f, 60.f) * 0.05f * (vnoise(u * 60.f, v * 5.f, seed + 24) - 0.5f);
    // Two raised panels: a dark groove round each, lit from above (light top, dark bottom).
    const float pu = door_half - 0.13f;
    for (const auto& pv : {std::pair<float, float>{0.28f, 0.95f}, {1.12f, door_top - 0.17f}}) {
      const float d = std::min({pu - au, v - pv.first, pv.second - v});
      if (d > -0.02f && d < 0.0f) a *= 0.70f + 0.30f * fine;
      else if (d >= 0.f && d < 0.025f) a *= (pv.second - v < 0.025f ? 1.12f : 0.88f);
    }
    return a * V3{0.11f, 0.12f, 0.60f};
  }

  // The notice board at wall point p (footprint f): aluminium frame, blue board, sheets.
  V3 poster_albedo(V3 p, float f) const {
    const float u = p.x - poster_x, v = p.z;
    const float fine = 1.f - detail(f, 55.f);
    if (poster_half - std::fabs(u) < 0.035f || v - poster_bottom < 0.035f ||
        poster_top - v < 0.035f)
      return (0.9f + 0.1f * vnoise(u * 40.f, v * 40.f, seed + 30)) * V3{0.64f, 0.65f, 0.67f};
    // Board coordinates 0..1 inside the frame.
    const float bu = (u + poster_half - 0.035f) / (2.f * poster_half - 0.07f);
    const float bv = (v - poster_bottom - 0.035f) / (poster_top - poster_bottom - 0.07f);
    struct Sheet {
      float u0, v0, u1, v1;
      V3 paper;
      int kind;  // 0 text, 1 headline + text, 2 large disc
    };
    static const Sheet sheets[] = {
        {0.04f, 0.52f, 0.30f, 0.95f, {0.92f, 0.93f, 0.93f}, 1},
        {0.34f, 0.58f, 0.56f, 0.93f, {0.30f, 0.85f, 0.95f}, 0},
        {0.60f, 0.48f, 0.96f, 0.95f, {0.93f, 0.93f, 0.92f}, 2},
        {0.05f, 0.06f, 0.26f, 0.44f, {0.80f, 0.62f, 0.96f}, 0},
        {0.30f, 0.08f, 0.52f, 0.50f, {0.62f, 0.90f, 0.62f}, 1},
        {0.57f, 0.07f, 0.75f, 0.40f, {0.30f, 0.85f, 0.95f}, 0},
        {0.79f, 0.10f, 0.96f, 0.42f, {0.92f, 0.93f, 0.93f}, 0},
    };
    const float bw = 2.f * poster_half - 0.07f, bh = poster_top - poster_bottom - 0.07f;
    for (int i = 0; i < int(sizeof sheets / sizeof sheets[0]); ++i) {
      const Sheet& s = sheets[i];
      if (bu < s.u0 || bu > s.u1 || bv < s.v0 || bv > s.v1) continue;
      const float su = (bu - s.u0) * bw, sv = (s.v1 - bv) * bh;  // m from the top-left corner
      const float sw = (s.u1 - s.u0) * bw, sh = (s.v1 - s.v0) * bh;
      const V3 ink{0.16f, 0.16f, 0.18f};
      const float du = su - sw / 2, dv = sv - 0.012f;
      if (du * du + dv * dv < 0.008f * 0.008f) return V3{0.10f, 0.10f, 0.75f};  // pin
      float top = 0.035f;
      if (s.kind == 1 && sv > 0.03f && sv < 0.075f && su > 0.025f && su < sw - 0.025f) {
        // Headline: large dark-red letters (blocks), faded to their mean tone with distance.
        const bool inked = fract(su / 0.05f) < 0.78f && hash01(int(su / 0.05f), 7 + i, seed + 33) < 0.85f;
        const float d = detail(f, 20.f);
        const float k = d * (inked ? 1.f : 0.f) + (1.f - d) * 0.66f;
        return (1.f - k) * s.paper + k * V3{0.12f, 0.10f, 0.62f};
      }
      if (s.kind == 1) top = 0.095f;
      if (s.kind == 2) {
        const float cu = su - sw / 2, cv = sv - sh * 0.42f, r = 0.3f * std::min(sw, sh);
        if (cu * cu + cv * cv < r * r) return V3{0.10f, 0.45f, 0.95f};  // orange disc
        top = sh * 0.42f + r + 0.02f;
      }
      // Lines of text: 18 mm pitch, words of hashed length, faded to grey with distance.
      const float line = (sv - top) / 0.018f;
      if (line > 0.f && sv < sh - 0.02f && su > 0.02f && su < sw - 0.02f) {
        const int li = int(line);
        const float in_line = line - float(li);
        const int word = int(su / 0.03f);
        const bool inked = in_line > 0.3f && in_line < 0.7f &&
                           hash01(word, li + 100 * i, seed + 31) < 0.8f &&
                           fract(su / 0.03f) < 0.82f;
        const float k = 0.35f * fine + (inked ? 1.f - fine : 0.f);
        return (1.f - k) * s.paper + k * ink;
      }
      return s.paper;
    }
    const float felt = 0.92f + detail(f, 80.f) * 0.12f * (vnoise(u * 80.f, v * 80.f, seed + 32) - 0.5f);
    return felt * V3{0.50f, 0.27f, 0.10f};
  }

  // Irradiance at p with normal n: ambient (brighter towards the window end), the ceiling
  // lights with inverse-square falloff, and the window's daylight.
  float irradiance(V3 p, V3 n) const {
    float e = 0.38f + 0.15f * p.x / length;
    for (const auto& l : lights) {
      const V3 v = l.pos - p;
      const float d2 = dot(v, v);
      const float ndl = std::max(0.f, dot(n, v)) / std::sqrt(d2);
      e += l.intensity * (0.3f + 0.7f * ndl) / (1.f + d2 * 0.25f);
    }
    const V3 w = window_centre - p;
    const float d2 = dot(w, w) + 0.01f;
    const float ndl = std::max(0.f, dot(n, w)) / std::sqrt(d2);
    e += 0.55f * (0.3f + 0.7f * ndl) / (1.f + d2 / 6.f);
    return e;
  }

  // Radiance (BGR, 1 = full scale) seen along d at hit h; fp is the sample footprint (m).
  V3 shade(const Hit& h, ClassId cls, V3 d, float fp) const {
    const V3 p = h.p;
    const float cosi = std::max(0.05f, std::fabs(dot(d, h.n)));
    const float f = fp / cosi;  // footprint along the surface's stretched axis
    V3 albedo{0, 0, 0};
    switch (h.face) {
      case kFloor: {
        const float ux = p.x / tile, uy = (p.y + half_width) / tile;
        const int ix = static_cast<int>(std::floor(ux)), iy = static_cast<int>(std::floor(uy));
        const float tone = 0.93f + 0.09f * hash01(ix, iy, seed + 1);
        const float speck = 1.f + detail(f, 40.f) * 0.10f * (vnoise(p.x * 40.f, p.y * 40.f, seed + 2) - 0.5f) +
                            detail(f, 6.f) * 0.06f * (vnoise(p.x * 6.f, p.y * 6.f, seed + 3) - 0.5f);
        if (cls == ClassId::BlackStripe)
          albedo = {0.060f, 0.062f, 0.066f};
        else if (cls == ClassId::YellowFloor)
          albedo = {0.24f, 0.78f, 0.93f};
        else
          albedo = {0.90f, 0.91f, 0.90f};
        albedo = (tone * speck) * albedo;
        const float gx = std::min(fract(ux), 1.f - fract(ux)) * tile;
        const float gy = std::min(fract(uy), 1.f - fract(uy)) * tile;
        if (std::min(gx, gy) < 0.006f) {
          const float k = 0.55f + 0.45f * (1.f - detail(f, 60.f));
          albedo = k * albedo + (1.f - k) * V3{0.45f, 0.46f, 0.47f};
        }
        if (ball) {  // contact shadow under the ball
          const float dx = p.x - ball_c.x, dy = p.y - ball_c.y;
          albedo = (1.f - 0.6f * std::exp(-(dx * dx + dy * dy) / (1.4f * ball_r * ball_r))) * albedo;
        }
        // A faint gloss: the floor mirrors the lights a little.
        const V3 r{d.x, d.y, -d.z};
        float gloss = 0.f;
        if (r.z > 0.f) {
          const float tc = (height - p.z) / r.z;
          const V3 q = p + tc * r;
          if (in_light(q)) gloss = 0.10f * detail(f, 4.f);
        }
        return (irradiance(p, h.n)) * albedo + V3{gloss, gloss, gloss};
      }
      case kCeiling: {
        if (cls == ClassId::CeilingLight) {
          const float k = std::floor(p.x / light_spacing);
          const float cx = light_spacing * (k + 0.5f);
          const bool rim = std::fabs(p.x - cx) > light_half_len - 0.03f ||
                           std::fabs(p.y) > light_half_wid - 0.03f;
          const float e = rim ? 0.75f : 1.45f;
          return V3{e * 0.98f, e, e * 1.0f};
        }
        const float ux = p.x / 0.6f, uy = (p.y + half_width) / 0.6f;
        const int ix = static_cast<int>(std::floor(ux)), iy = static_cast<int>(std::floor(uy));
        float a = (0.95f + 0.06f * hash01(ix, iy, seed + 4)) *
                  (1.f + detail(f, 50.f) * 0.12f * (vnoise(p.x * 50.f, p.y * 50.f, seed + 5) - 0.5f));
        const float gx = std::min(fract(ux), 1.f - fract(ux)) * 0.6f;
        const float gy = std::min(fract(uy), 1.f - fract(uy)) * 0.6f;
        if (std::min(gx, gy) < 0.012f) a *= 0.72f + 0.28f * (1.f - detail(f, 30.f));
        albedo = a * V3{0.80f, 0.81f, 0.80f};
        return irradiance(p, h.n) * albedo;
      }
      case kLeftWall:
      case kRightWall: {
        if (cls == ClassId::Door) return irradiance(p, h.n) * door_albedo(p, f);
        if (cls == ClassId::Poster) return irradiance(p, h.n) * poster_albedo(p, f);
        const int side = h.face == kLeftWall ? 1 : 2;
        const float u = p.x, v = p.z;
        const int k = static_cast<int>(std::floor(u / panel_width));
        const float fu = u - float(k) * panel_width;
        const float tone = 0.82f + 0.30f * hash01(k, side, seed + 6);
        const float warp = 2.5f * vnoise(u * 2.0f, v * 0.35f, seed + 7 + uint32_t(k)) +
                           0.6f * vnoise(u * 9.f, v * 1.3f, seed + 8);
        const float g = 0.5f + 0.5f * std::sin(2.f * float(kPi) * (fu * 30.f + warp));
        const float grain = 1.f + detail(f, 30.f) * (0.26f * g * g - 0.13f) +
                            detail(f, 120.f) * 0.10f * (vnoise(u * 120.f, v * 4.f, seed + 9) - 0.5f);
        albedo = (tone * grain) * V3{0.15f, 0.31f, 0.52f};
        if (v < 0.12f) albedo = V3{0.08f, 0.14f, 0.24f};  // skirting board
        if (fu < 0.012f || fu > panel_width - 0.012f) {
          const float s = 0.35f + 0.65f * (1.f - detail(f, 40.f));
          albedo = s * albedo;
        }
        return irradiance(p, h.n) * albedo;
      }
      case kDarkEnd: {
        const float a = 0.94f + 0.06f * vnoise(p.y * 5.f, p.z * 5.f, seed + 10) +
                        detail(f, 60.f) * 0.06f * (vnoise(p.y * 60.f, p.z * 60.f, seed + 11) - 0.5f);
        albedo = a * V3{0.40f, 0.43f, 0.47f};
        return irradiance(p, h.n) * albedo;
      }
      case kWindowEnd: {
        if (cls == ClassId::LightWindow) {
          const float bottom = (p.z - window_bottom) / (window_top - window_bottom);
          const bool frame = std::fabs(p.y) > window_half - 0.05f || p.z < window_bottom + 0.05f ||
                             p.z > window_top - 0.05f || std::fabs(bottom - 0.62f) < 0.015f;
          if (frame) return V3{0.60f, 0.61f, 0.62f};
          const float e = 0.90f + 0.05f * bottom +
                          detail(f, 20.f) * 0.04f * (vnoise(p.y * 20.f, p.z * 20.f, seed + 12) - 0.5f);
          return V3{e * 1.0f, e * 0.99f, e * 0.97f};
        }
        const float a = 0.95f + 0.05f * vnoise(p.y * 5.f, p.z * 5.f, seed + 13) +
                        detail(f, 60.f) * 0.05f * (vnoise(p.y * 60.f, p.z * 60.f, seed + 14) - 0.5f);
        albedo = a * V3{0.55f, 0.57f, 0.58f};
        return irradiance(p, h.n) * albedo;
      }
      case kBallFace: {
        const float m = 0.92f + 0.10f * vnoise(h.n.x * 6.f + 9.f, h.n.y * 6.f + h.n.z * 3.f, seed + 15);
        albedo = m * V3{0.10f, 0.60f, 0.14f};
        V3 c = irradiance(p, h.n) * albedo;
        const V3 view = -1.f * d;
        float spec = 0.f;
        for (const auto& l : lights) {
          const V3 lv = normalized(l.pos - p);
          const float nh = std::max(0.f, dot(h.n, normalized(lv + view)));
          const float nh2 = nh * nh, nh4 = nh2 * nh2, nh8 = nh4 * nh4, nh16 = nh8 * nh8;
          spec += l.intensity * nh16 * nh16 * nh8;
        }
        return c + V3{0.5f * spec, 0.5f * spec, 0.5f * spec};
      }
    }
    return albedo;
  }
};

// Camera rays for a pose and frame size.
struct Camera {
  V3 origin, fwd, right, up;
  float focal, cx, cy;

  Camera(const CameraPose& pose, const RenderOptions& o) {
    const float h = float(pose.heading_deg * kPi / 180.0), p = float(pose.pitch_deg * kPi / 180.0);
    origin = {float(pose.x), float(pose.y), float(pose.height)};
    fwd = {std::cos(h) * std::cos(p), std::sin(h) * std::cos(p), std::sin(p)};
    right = {std::sin(h), -std::cos(h), 0.f};
    up = cross(right, fwd);
    cx = float(o.size.width) / 2, cy = float(o.size.height) / 2;
    focal = float(cx / std::tan(o.hfov_deg * kPi / 360.0));
  }
  // Unit direction through the continuous pixel position (px, py).
  V3 ray(float px, float py) const {
    return normalized(fwd + ((px - cx) / focal) * right + (-(py - cy) / focal) * up);
  }
};

}  // namespace wmscene::sim::raytrace

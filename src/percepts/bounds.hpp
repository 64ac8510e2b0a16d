// Exact DESIGN.md distances between rows of one FeatureSet, and the cheap lower bounds that
// let the MST, the core distances and the core join skip most exact computations.
//
// Lower bound (FINDINGS.md): the 10 000 histogram bins are hashed into G groups; for each
// row the L2 norm of its counts inside every group is kept. By the reverse triangle
// inequality per group, || |x_g| - |y_g| ||_2 over the groups <= ||x - y||_2. The T texture
// values are summed in Gt groups; sum_g |sum x_g - sum y_g| <= ||x - y||_1. The bound is
// computed in float and made safe by a small relative and absolute slack.
#pragma once
#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>
#if defined(__AVX512F__) || defined(__F16C__) || defined(__AVX2__)
#include <immintrin.h>
#endif

#include "features/distance.hpp"
#include "features/feature_set.hpp"

namespace wmscene::percepts {

// Per-row summaries for the lower bound, row-major (row r: hist_norm[r * hist_groups + g]).
struct BoundSummaries {
  int hist_groups = 0;             // G
  int texture_groups = 0;          // Gt (<= T)
  std::vector<float> hist_norm;    // rows x G: L2 norm of the counts in each group
  std::vector<float> texture_sum;  // rows x Gt: texture values summed per group
  std::vector<int64_t> sq_norm;    // rows: exact sum of squared counts
};

// The histogram group of a bin (a multiplicative hash, fixed so every run agrees).
int hist_group_of(int bin, int groups);

// Throws InputError naming the option when groups < 1.
BoundSummaries summarise(const features::FeatureSet& set, int hist_groups, int texture_groups);

// Slack that keeps the float bound below the exact distance: lb_safe = lb * (1 - rel) - abs.
constexpr float kBoundRelSlack = 1e-5f;
constexpr float kBoundAbsSlack = 1e-5f;

// Exact distance (features/distance.hpp) from one loaded row to other rows of the same set:
// the loaded row's counts in a features::HistScatter, the other rows' squared norms from
// sq_norm (BoundSummaries::sq_norm). One per thread.
class ExactDistance {
 public:
  ExactDistance(const features::FeatureSet& set, const std::vector<int64_t>& sq_norm);
  void load(size_t row);
  size_t loaded() const { return row_; }
  // Exact squared L2 of the count difference (pixels^2).
  int64_t hist_sq(size_t other) const;
  double hist(size_t other) const;     // ||hx - hy||_2 on count / N^2 values
  double texture(size_t other) const;  // ||tx - ty||_1 in double
  double distance(size_t other) const { return hist(other) + texture(other); }

 private:
  const features::FeatureSet& set_;
  const std::vector<int64_t>& sq_norm_;
  features::HistScatter scatter_;
  size_t row_ = static_cast<size_t>(-1);
};


// Internal helpers shared by the MST, the core distances and the core join.
namespace detail {

inline constexpr int kLanes = 16;
inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr float kInfF = std::numeric_limits<float>::infinity();
inline constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();

inline size_t round_up(size_t n) { return (n + kLanes - 1) / kLanes * kLanes; }

inline float float_above(double x) {
  if (!(x < kInf)) return kInfF;
  return std::nextafter(static_cast<float>(x), kInfF);
}

// 16 floats / 8 doubles as one value (GCC/Clang vector extensions: AVX-512, two AVX2 or
// four SSE registers, whatever the target has).
typedef float Lanes16 __attribute__((vector_size(64)));
typedef double Lanes8d __attribute__((vector_size(64)));
// Without AVX-512 (the sanitizer and fuzz builds) the compilers note that these helpers pass
// 64-byte vectors by another ABI than an AVX-512 build would. They are inline and every unit of
// the project is compiled with the same target flags, so no call crosses the two ABIs.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"
inline Lanes16 load16(const float* p) {
  Lanes16 v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}
inline void store16(float* p, Lanes16 v) { __builtin_memcpy(p, &v, sizeof v); }
inline Lanes16 abs16(Lanes16 v) { return v < 0 ? -v : v; }

#if defined(__AVX2__) && defined(__F16C__) && defined(__FMA__) && !defined(__AVX512F__)
#define WMSCENE_LANES_AVX2 1
// AVX2 CPUs: the 16 lanes as two 8-lane halves in registers. GCC lowers the 16-lane vector type
// through the stack there, which made the MST 27x slower (docs/performance.md). The arithmetic of
// the generic forms below, up to the order of rounding, which the bound's slack covers
// (HalfColumnBoundIsALowerBound, the MST tests against brute force).
inline __m256 load8(const float* p) { return _mm256_loadu_ps(p); }
inline __m256 load8(const uint16_t* p) { return _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))); }
// slack: per-lane slacks to subtract (nullptr: none).
template <class T>
inline void lane_bounds_avx2(const T* __restrict block, const float* __restrict slack, const float* __restrict uh,
                             const float* __restrict ut, int G, int Gt, float inv_pixels, float* __restrict lb,
                             float* __restrict tlb) {
  const __m256 sign = _mm256_set1_ps(-0.0f);
  const __m256 keep = _mm256_set1_ps(1.0f - kBoundRelSlack), abs_slack = _mm256_set1_ps(kBoundAbsSlack);
  const __m256 inv = _mm256_set1_ps(inv_pixels);
  const T* X = block + G * kLanes;
  for (int half = 0; half < kLanes; half += 8) {
    __m256 h2 = _mm256_setzero_ps(), t = _mm256_setzero_ps();
    for (int g = 0; g < G; ++g) {
      const __m256 d = _mm256_sub_ps(load8(block + g * kLanes + half), _mm256_set1_ps(uh[g]));
      h2 = _mm256_fmadd_ps(d, d, h2);
    }
    for (int g = 0; g < Gt; ++g)
      t = _mm256_add_ps(t, _mm256_andnot_ps(sign, _mm256_sub_ps(load8(X + g * kLanes + half), _mm256_set1_ps(ut[g]))));
    const __m256 sl = slack ? _mm256_loadu_ps(slack + half) : _mm256_setzero_ps();
    const __m256 h = _mm256_sqrt_ps(h2);
    _mm256_storeu_ps(tlb + half, _mm256_sub_ps(_mm256_sub_ps(_mm256_mul_ps(t, keep), abs_slack), sl));
    _mm256_storeu_ps(lb + half,
                     _mm256_sub_ps(_mm256_sub_ps(_mm256_mul_ps(_mm256_fmadd_ps(h, inv, t), keep), abs_slack), sl));
  }
}
#else
#define WMSCENE_LANES_AVX2 0
#endif

// Lower bounds of the 16 lanes of one block (block layout: G hist vectors of 16 lanes, then
// Gt texture vectors, contiguous). Writes the bound of the full distance to lb[] and the
// texture part (already with slack) to tlb[].
inline void lane_bounds(const float* __restrict block, const float* __restrict uh, const float* __restrict ut,
                        int G, int Gt, float inv_pixels, float* __restrict lb, float* __restrict tlb) {
#if WMSCENE_LANES_AVX2
  lane_bounds_avx2(block, nullptr, uh, ut, G, Gt, inv_pixels, lb, tlb);
#else
  Lanes16 h2 = {}, t = {};
  for (int g = 0; g < G; ++g) {
    const Lanes16 d = load16(block + g * kLanes) - uh[g];
    h2 += d * d;
  }
  const float* X = block + G * kLanes;
  for (int g = 0; g < Gt; ++g) t += abs16(load16(X + g * kLanes) - ut[g]);
  Lanes16 h;
#ifdef __AVX512F__
  {
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"  // GCC 12 false positive inside _mm512_sqrt_ps
    __m512 v;
    __builtin_memcpy(&v, &h2, sizeof v);
    v = _mm512_sqrt_ps(v);
    __builtin_memcpy(&h, &v, sizeof v);
#pragma GCC diagnostic pop
  }
#else
  for (int l = 0; l < kLanes; ++l) h[l] = std::sqrt(h2[l]);
#endif
  const float keep = 1.0f - kBoundRelSlack;
  store16(tlb, t * keep - kBoundAbsSlack);
  store16(lb, (h * inv_pixels + t) * keep - kBoundAbsSlack);
#endif
}

// The same bound for one pair of rows (a and b of the summaries), for scattered pairs that no
// block layout serves (the approximate MST's neighbour-of-neighbour candidates).
inline float pair_bound(const BoundSummaries& s, size_t a, size_t b, float inv_pixels) {
  const int G = s.hist_groups, Gt = s.texture_groups;
  const float* ha = &s.hist_norm[a * G];
  const float* hb = &s.hist_norm[b * G];
  const float* ta = &s.texture_sum[a * Gt];
  const float* tb = &s.texture_sum[b * Gt];
  float h2 = 0.0f, t = 0.0f;
  for (int g = 0; g < G; ++g) h2 += (ha[g] - hb[g]) * (ha[g] - hb[g]);
  for (int g = 0; g < Gt; ++g) t += std::fabs(ta[g] - tb[g]);
  return (std::sqrt(h2) * inv_pixels + t) * (1.0f - kBoundRelSlack) - kBoundAbsSlack;
}

// Bit l set when a[l] < b[l] (the lanes that need an exact distance).
inline uint32_t less_mask(const float* a, const float* b) {
#ifdef __AVX512F__
  return _mm512_cmp_ps_mask(_mm512_loadu_ps(a), _mm512_loadu_ps(b), _CMP_LT_OQ);
#elif defined(__AVX2__)
  const uint32_t lo = static_cast<uint32_t>(_mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(a), _mm256_loadu_ps(b), _CMP_LT_OQ)));
  const uint32_t hi =
      static_cast<uint32_t>(_mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(a + 8), _mm256_loadu_ps(b + 8), _CMP_LT_OQ)));
  return lo | (hi << 8);
#else
  uint32_t m = 0;
  for (int l = 0; l < kLanes; ++l) m |= static_cast<uint32_t>(a[l] < b[l]) << l;
  return m;
#endif
}

// The bound summaries of a list of rows in blocks of 16 lanes: block b holds, contiguous,
// G hist vectors then Gt texture vectors of 16 lanes (one stream through memory per scan).
struct Columns {
  size_t cap = 0;     // lanes (rows rounded up to 16)
  size_t stride = 0;  // floats per block
  int G = 0, Gt = 0;
  std::vector<float> data, core;
  const float* block(size_t base) const { return data.data() + (base / kLanes) * stride; }
  float& hist(size_t lane, int g) { return data[(lane / kLanes) * stride + g * kLanes + lane % kLanes]; }
  float& tex(size_t lane, int g) { return data[(lane / kLanes) * stride + (G + g) * kLanes + lane % kLanes]; }
  void fill(const BoundSummaries& s, const std::vector<uint32_t>& rows, const std::vector<double>* cores) {
    cap = round_up(std::max<size_t>(rows.size(), 1));
    G = s.hist_groups;
    Gt = s.texture_groups;
    stride = static_cast<size_t>(G + Gt) * kLanes;
    data.assign(cap / kLanes * stride, 0.0f);
    core.assign(cap, 0.0f);
    for (size_t i = 0; i < rows.size(); ++i) {
      const size_t r = rows[i];
      for (int g = 0; g < G; ++g) hist(i, g) = s.hist_norm[r * G + g];
      for (int g = 0; g < Gt; ++g) tex(i, g) = s.texture_sum[r * Gt + g];
      // Core distances enter the bound rounded down so it stays a lower bound.
      if (cores) core[i] = std::nextafter(static_cast<float>((*cores)[r]), -kInfF);
    }
  }
};


// Half-precision bound columns (half the bytes of Columns per lane; the Prim scan is bound by
// memory). Values are rounded to the nearest half; the rounding error of a lane is at most
// 2^-11 of each value (plus 2^-25 absolute for tiny ones), and slack[lane] holds a safe upper
// bound of what it can take off the bound (2^-11 ||counts|| / N^2 + 2^-11 sum|texture| +
// Gt 2^-24, widened by 1 %), subtracted so the bound stays a lower bound.
uint16_t float_to_half(float x);  // round to nearest even, finite inputs of a bound's range
float half_to_float(uint16_t h);

struct HalfColumns {
  size_t cap = 0;     // lanes (rows rounded up to 16)
  size_t stride = 0;  // halves per block
  int G = 0, Gt = 0;
  std::vector<uint16_t> data;
  std::vector<float> core, slack;
  const uint16_t* block(size_t base) const { return data.data() + (base / kLanes) * stride; }
  uint16_t& hist(size_t lane, int g) { return data[(lane / kLanes) * stride + g * kLanes + lane % kLanes]; }
  uint16_t& tex(size_t lane, int g) { return data[(lane / kLanes) * stride + (G + g) * kLanes + lane % kLanes]; }
  void fill(const BoundSummaries& s, const std::vector<uint32_t>& rows, const std::vector<double>* cores, int window_pixels);
  void move_lane(size_t to, size_t from) {
    for (int g = 0; g < G; ++g) hist(to, g) = hist(from, g);
    for (int g = 0; g < Gt; ++g) tex(to, g) = tex(from, g);
    core[to] = core[from];
    slack[to] = slack[from];
  }
};

#ifdef __AVX512F__
inline Lanes16 load16h(const uint16_t* p) {
  const __m512 v = _mm512_maskz_cvtph_ps(0xffff, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p)));
  Lanes16 r;
  __builtin_memcpy(&r, &v, sizeof r);
  return r;
}
#elif defined(__F16C__)
// AVX2-class CPUs without AVX-512 (F16C): two 8-lane conversions; exact, like the scalar one.
inline Lanes16 load16h(const uint16_t* p) {
  const __m256 lo = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  const __m256 hi = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 8)));
  Lanes16 r;
  __builtin_memcpy(&r, &lo, sizeof lo);
  __builtin_memcpy(reinterpret_cast<char*>(&r) + sizeof lo, &hi, sizeof hi);
  return r;
}
#else
inline Lanes16 load16h(const uint16_t* p) {
  Lanes16 r;
  for (int l = 0; l < kLanes; ++l) r[l] = half_to_float(p[l]);
  return r;
}
#endif

// lane_bounds on a HalfColumns block; slack: the block's 16 lane slacks.
inline void lane_bounds_half(const uint16_t* __restrict block, const float* __restrict slack, const float* __restrict uh,
                             const float* __restrict ut, int G, int Gt, float inv_pixels, float* __restrict lb,
                             float* __restrict tlb) {
#if WMSCENE_LANES_AVX2
  lane_bounds_avx2(block, slack, uh, ut, G, Gt, inv_pixels, lb, tlb);
#else
  Lanes16 h2 = {}, t = {};
  for (int g = 0; g < G; ++g) {
    const Lanes16 d = load16h(block + g * kLanes) - uh[g];
    h2 += d * d;
  }
  const uint16_t* X = block + G * kLanes;
  for (int g = 0; g < Gt; ++g) t += abs16(load16h(X + g * kLanes) - ut[g]);
  Lanes16 h;
#ifdef __AVX512F__
  {
    __m512 v;
    __builtin_memcpy(&v, &h2, sizeof v);
    v = _mm512_maskz_sqrt_ps(0xffff, v);
    __builtin_memcpy(&h, &v, sizeof v);
  }
#else
  for (int l = 0; l < kLanes; ++l) h[l] = std::sqrt(h2[l]);
#endif
  const float keep = 1.0f - kBoundRelSlack;
  const Lanes16 sl = load16(slack);
  store16(tlb, t * keep - kBoundAbsSlack - sl);
  store16(lb, (h * inv_pixels + t) * keep - kBoundAbsSlack - sl);
#endif
}

#pragma GCC diagnostic pop

}  // namespace detail

}  // namespace wmscene::percepts

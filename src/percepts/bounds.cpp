#include "percepts/bounds.hpp"

#include <cmath>
#include <string>

#include "util/error.hpp"

namespace wmscene::percepts {

int hist_group_of(int bin, int groups) {
  const uint32_t h = static_cast<uint32_t>(bin) * 2654435761u;
  return static_cast<int>((static_cast<uint64_t>(h) * static_cast<uint64_t>(groups)) >> 32);
}

BoundSummaries summarise(const features::FeatureSet& set, int hist_groups, int texture_groups) {
  util::require(hist_groups >= 1, "hist_groups", "must be at least 1");
  util::require(texture_groups >= 1, "texture_groups", "must be at least 1");
  BoundSummaries s;
  const size_t n = set.rows();
  const int T = set.texture_dims;
  s.hist_groups = hist_groups;
  s.texture_groups = T == 0 ? 1 : std::min(texture_groups, T);
  s.hist_norm.assign(n * hist_groups, 0.0f);
  s.texture_sum.assign(n * s.texture_groups, 0.0f);
  s.sq_norm.assign(n, 0);
  std::vector<int64_t> group_sq(hist_groups);
  std::vector<double> group_sum(s.texture_groups);
  for (size_t r = 0; r < n; ++r) {
    std::fill(group_sq.begin(), group_sq.end(), 0);
    int64_t total = 0;
    for (int64_t k = set.hist_indptr[r]; k < set.hist_indptr[r + 1]; ++k) {
      const int64_t c = set.hist_counts[k];
      group_sq[hist_group_of(set.hist_indices[k], hist_groups)] += c * c;
      total += c * c;
    }
    s.sq_norm[r] = total;
    for (int g = 0; g < hist_groups; ++g)
      s.hist_norm[r * hist_groups + g] = static_cast<float>(std::sqrt(static_cast<double>(group_sq[g])));
    std::fill(group_sum.begin(), group_sum.end(), 0.0);
    const float* t = set.texture_row(r);
    for (int k = 0; k < T; ++k) group_sum[static_cast<size_t>(k) * s.texture_groups / T] += t[k];
    for (int g = 0; g < s.texture_groups; ++g)
      s.texture_sum[r * s.texture_groups + g] = static_cast<float>(group_sum[g]);
  }
  return s;
}

ExactDistance::ExactDistance(const features::FeatureSet& set, const std::vector<int64_t>& sq_norm)
    : set_(set), sq_norm_(sq_norm) {}

void ExactDistance::load(size_t row) {
  row_ = row;
  scatter_.load(set_, row);
}

int64_t ExactDistance::hist_sq(size_t other) const { return scatter_.sq_diff(set_, other, sq_norm_[other]); }

double ExactDistance::hist(size_t other) const { return features::hist_term(hist_sq(other), set_.window_pixels); }

double ExactDistance::texture(size_t other) const {
  return features::texture_l1(set_.texture_row(row_), set_.texture_row(other), set_.texture_dims);
}

namespace detail {

uint16_t float_to_half(float x) {
  uint32_t f;
  __builtin_memcpy(&f, &x, sizeof f);
  const uint32_t sign = (f >> 16) & 0x8000u;
  const int exp = static_cast<int>((f >> 23) & 0xff) - 127 + 15;
  uint32_t mant = f & 0x7fffffu;
  if (((f >> 23) & 0xff) == 0xff) return static_cast<uint16_t>(sign | 0x7c00u | (mant ? 0x200u : 0u));
  if (exp >= 31) return static_cast<uint16_t>(sign | 0x7c00u);  // overflow: inf
  if (exp <= 0) {
    if (exp < -10) return static_cast<uint16_t>(sign);
    mant |= 0x800000u;
    const int shift = 14 - exp;
    uint32_t h = mant >> shift;
    const uint32_t rem = mant & ((1u << shift) - 1), half = 1u << (shift - 1);
    if (rem > half || (rem == half && (h & 1u))) ++h;
    return static_cast<uint16_t>(sign | h);
  }
  uint32_t h = (static_cast<uint32_t>(exp) << 10) | (mant >> 13);
  const uint32_t rem = mant & 0x1fffu;
  if (rem > 0x1000u || (rem == 0x1000u && (h & 1u))) ++h;  // may carry into the exponent: still right
  return static_cast<uint16_t>(sign | h);
}

float half_to_float(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exp = (h >> 10) & 0x1fu, mant = h & 0x3ffu;
  float out;
  if (exp == 0) {
    out = std::ldexp(static_cast<float>(mant), -24);
    if (sign) out = -out;
    return out;
  }
  const uint32_t f = exp == 31 ? (sign | 0x7f800000u | (mant << 13)) : (sign | ((exp + 112) << 23) | (mant << 13));
  __builtin_memcpy(&out, &f, sizeof out);
  return out;
}

void HalfColumns::fill(const BoundSummaries& s, const std::vector<uint32_t>& rows, const std::vector<double>* cores,
                       int window_pixels) {
  cap = round_up(std::max<size_t>(rows.size(), 1));
  G = s.hist_groups;
  Gt = s.texture_groups;
  stride = static_cast<size_t>(G + Gt) * kLanes;
  data.assign(cap / kLanes * stride, 0);
  core.assign(cap, 0.0f);
  slack.assign(cap, 0.0f);
  const double u = std::ldexp(1.0, -11);
  for (size_t i = 0; i < rows.size(); ++i) {
    const size_t r = rows[i];
    for (int g = 0; g < G; ++g) hist(i, g) = float_to_half(s.hist_norm[r * G + g]);
    double tsum = 0.0;
    for (int g = 0; g < Gt; ++g) {
      tex(i, g) = float_to_half(s.texture_sum[r * Gt + g]);
      tsum += std::fabs(s.texture_sum[r * Gt + g]);
    }
    const double e = u * std::sqrt(static_cast<double>(s.sq_norm[r])) / window_pixels + u * tsum + Gt * std::ldexp(1.0, -24);
    slack[i] = static_cast<float>(e * 1.01);
    if (cores) core[i] = std::nextafter(static_cast<float>((*cores)[r]), -kInfF);
  }
}

}  // namespace detail

}  // namespace wmscene::percepts

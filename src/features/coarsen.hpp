// A coarser or soft-binned colour histogram for the percept distance (FINDINGS.md: the
// 10 000-bin L2 gives no credit for neighbouring colour bins). Optional; the default feature
// definition stays the paper's. Counts stay integers so the exact MST arithmetic still holds:
//  * merge: bins (h, s, v) -> (h / h_merge, s / s_merge, v / v_merge); counts add up.
//  * soft: each count c in bin b goes 2c to b and c to each neighbour along every axis named in
//    soft_axes ("h", "s", "v", any subset; kernel (1, 2, 1) per axis, separable); hue wraps
//    around, at an S/V edge the missing neighbour's share stays in b. window_pixels is scaled by
//    4 per soft axis, so histogram values still sum to 1 per window.
// Merge is applied first, then soft. Texture is copied unchanged.
// Experiment support: built into wmscene_sim, not the core library (CMakeLists.txt).
#pragma once
#include <string>

#include "features/feature_set.hpp"
#include "features/params.hpp"

namespace wmscene::features {

struct CoarsenOptions {
  int h_merge = 1;            // hue bins merged into one (divides params.h_bins), >= 1
  int s_merge = 1;            // saturation bins merged into one (divides params.s_bins), >= 1
  int v_merge = 1;            // value bins merged into one (divides params.v_bins), >= 1
  std::string soft_axes;      // axes spread with the (1, 2, 1) kernel: subset of "hsv", "" none
  bool achromatic = false;    // after merging, counts of the lowest saturation bin go to hue bin 0
  bool identity() const {
    return h_merge == 1 && s_merge == 1 && v_merge == 1 && soft_axes.empty() && !achromatic;
  }
  std::string describe() const;  // "merge=1x1x2 soft=v"
  // Throws InputError naming the field (also against params: merge factors must divide bins).
  void Check(const FeatureParams& params) const;
};

// The coarsened copy of set (rows in the same order). set.hist_bins must equal params.hist_bins().
FeatureSet coarsen(const FeatureSet& set, const FeatureParams& params, const CoarsenOptions& options);

}  // namespace wmscene::features

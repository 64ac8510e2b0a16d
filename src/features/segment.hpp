// Graph-based over-segmentation of a frame (Felzenszwalb & Huttenlocher 2004, "Efficient
// graph-based image segmentation"), the segment-aware window features' first step
// (docs/features.md "Segment-aware windows"). It is itself a minimum-spanning-tree method:
// Kruskal over the pixel graph, two components merged while the edge joining them is no
// heavier than min(Int(A) + k / |A|, Int(B) + k / |B|), Int(C) the heaviest MST edge inside C.
//
// Our definition, so both the fast path and the reference below give the same labels:
//  * the frame is reduced by `scale` (8-bit area average, cv::INTER_AREA) and smoothed with a
//    Gaussian of `sigma` (cv::GaussianBlur, reflect-101 border), in float BGR;
//  * the graph is 8-connected; an edge's weight is the Euclidean BGR distance (float), rounded to
//    1/16 of a grey level (an integer w, real weight w / 16);
//  * edges are taken in ascending (w, index) order, index = 4 * pixel + direction (right,
//    down, down-right, down-left), so ties are deterministic;
//  * after the k pass, components smaller than min_size pixels (at the reduced scale) are
//    merged along the same edge order with either end too small;
//  * labels are numbered 0.. in raster order of their first pixel, then expanded to the full
//    frame (pixel (x, y) takes the label of (min(x / scale, w - 1), min(y / scale, h - 1))).
#pragma once
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "features/feature_set.hpp"
#include "features/params.hpp"

namespace wmscene::features {

// Segment labels (CV_32S, the frame's size) of an 8-bit BGR frame. Fast path: bucket sort of
// the integer weights and a union-find with union by size and path halving.
cv::Mat segment_graph(const cv::Mat& bgr8, const SegmentParams& params);

// segment_pool "segment": every window of f whose centre pixel (x + N/2, y + N/2) has the
// same label describes that segment by one pooled row, the same for all of them:
//  * histogram: the sum of those windows' counts, scaled to N^2 by the largest-remainder rule
//    (apportion; bins that round to 0 dropped);
//  * texture: the mean of their texture rows (double, in window order), the Gabor block
//    divided by its sum; the gradient block (if any) is the plain mean (each row's sums to at
//    most gradient.weight, so the mean does too).
// Windows are visited in grid order, so both paths give the same rows from the same input.
// labels: CV_32S, the frame's size (segment_graph's).
void pool_segments(FrameFeatures& f, const cv::Mat& labels);

// The 8-connected edges of a reduced, smoothed frame in the order above (for the reference
// implementation and the tests): per edge the two pixel indices and the integer weight.
struct PixelEdge {
  uint32_t a = 0, b = 0;
  uint32_t w = 0;  // weight * 16, rounded
};
cv::Mat segment_prepare(const cv::Mat& bgr8, const SegmentParams& params);  // reduced + smoothed, CV_32FC3
std::vector<PixelEdge> segment_edges(const cv::Mat& smoothed);              // ascending (w, index)

// Reference: the same definition with no union-find (every merge relabels the smaller
// component by a scan, Int(C) kept per label), quadratic in the worst case; labels of the
// reduced frame in raster order of first appearance. For tests on small frames.
std::vector<int32_t> segment_reference(const cv::Mat& smoothed, const SegmentParams& params);

}  // namespace wmscene::features

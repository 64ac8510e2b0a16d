// Gradient geometry of a window (FeatureParams::gradient, kind "hog"; docs/features.md
// "Gradient geometry"): where in the window the edges lie and which way they run, which the
// colour histogram and the Gabor energies (both pooled over the whole window) do not keep.
//
// Definition, on the grey image g in [0, 1] (the one the Gabor filters see):
//  * gx = (g(x+1, y) - g(x-1, y)) / 2, gy = (g(x, y+1) - g(x, y-1)) / 2, reflect-101 at the
//    frame border (so gx = 0 in the first and last column);
//  * magnitude m = sqrt(gx^2 + gy^2); unsigned orientation a = atan2(gy, gx) mod pi; with
//    u = a * B / pi - 1/2, the pixel gives m (1 - f) to bin floor(u) mod B and m f to bin
//    floor(u) + 1 mod B, f = u - floor(u) (linear interpolation between bin centres);
//  * the patch: P x P pixels (P = patch, or the window side N when patch is 0) with its
//    centre at the window's centre (x + N/2 - P/2, y + N/2 - P/2), clipped to the frame, split
//    into C x C cells (cell i of a clipped side of L pixels spans [i L / C, (i + 1) L / C));
//  * value (cy, cx, b), in that order, = weight * (sum of bin b over cell (cy, cx)) / max(S, floor * A),
//    S the sum over the patch of every bin, A the patch's pixel count. A patch with edges
//    sums to weight, whatever its contrast (a global gain of the light cancels); a flat patch
//    (mean magnitude below floor) is scaled down towards 0 instead of amplifying its noise.
// One host function computes it for both feature paths (scalar and OpenCL), in double, through
// one integral image per orientation bin.
#pragma once
#include <opencv2/core.hpp>

#include "features/feature_set.hpp"
#include "features/params.hpp"

namespace wmscene::features {

// The B orientation planes (CV_64F each, the frame's size) of a grey image (CV_64F).
std::vector<cv::Mat> gradient_planes(const cv::Mat& grey, int bins);

// Writes the C * C * B values of every window of grid into out[w * stride + offset ...].
void gradient_block(const cv::Mat& grey, const WindowGrid& grid, const GradientParams& params, int window,
                    float* out, int stride, int offset);

// Reference for tests: the definition above by direct sums over each cell's pixels (no
// integral images) for window w.
std::vector<double> gradient_reference(const cv::Mat& grey, const WindowGrid& grid, const GradientParams& params,
                                       int window, int w);

// The grey image of an 8-bit BGR frame as the feature paths define it ((0.299 R + 0.587 G +
// 0.114 B) / 255, CV_64F).
cv::Mat grey_of(const cv::Mat& bgr8);

// f's texture rows (the Gabor block of f.params.gabor_dims() values) widened to
// f.params.texture_dims() with the gradient block of grey (grey_of the frame the features
// describe; the scalar path passes the grey image it already has). No-op when the gradient is off.
void append_gradient(FrameFeatures& f, const cv::Mat& grey);

}  // namespace wmscene::features

// Feature kernels of wmscene (DESIGN.md "default feature definition").
// Build options (-D): H_BINS S_BINS V_BINS ACHROMATIC (0/1)  WIN (N)  SHIFT (M)  NN (= WIN * WIN)
//   SEGMENTS (0/1): segment-aware windows, only the pixels whose label equals the centre's
// Scalar twins: src/features/hsv.hpp (hsv_bin) and src/features/extract.cpp.

int reflect101(int p, int n) {
  if (n == 1) return 0;
  while (p < 0 || p >= n) p = p < 0 ? -p : 2 * n - 2 - p;
  return p;
}

// Exact integer HSV bin (see src/features/hsv.hpp for the derivation).
int hsv_bin(int b, int g, int r) {
  const int mx = max(r, max(g, b));
  const int mn = min(r, min(g, b));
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
    hb = min((H_BINS * x) / (6 * d), H_BINS - 1);
  }
  const int sb = mx == 0 ? 0 : min((S_BINS * d) / mx, S_BINS - 1);
  const int vb = min((V_BINS * mx) / 255, V_BINS - 1);
  if (ACHROMATIC && sb == 0) hb = 0;
  return (hb * S_BINS + sb) * V_BINS + vb;
}

// One work-item per pixel of the horizontally padded grey image (padded_width x height):
// grey = 0.299 R + 0.587 G + 0.114 B on [0, 1], reflect-101 beyond the left/right borders;
// inside the frame also the pixel's HSV bin.
__kernel void prepare(__global const uchar* bgr, const int width, const int height,
                      const int pad, const int padded_width, __global float* grey,
                      __global ushort* bins) {
  const int gx = get_global_id(0), y = get_global_id(1);
  if (gx >= padded_width || y >= height) return;
  const int x = reflect101(gx - pad, width);
  __global const uchar* p = bgr + 3 * (y * width + x);
  const int b = p[0], g = p[1], r = p[2];
  grey[y * padded_width + gx] = (0.299f * r + 0.587f * g + 0.114f * b) / 255.0f;
  const int inside = gx - pad;
  if (inside >= 0 && inside < width) bins[y * width + inside] = (ushort)hsv_bin(b, g, r);
}

#define LANES 16
#define ushortL ushort16
#define vloadL vload16
#define vstoreL vstore16

// One work-item per LANES (16) windows (the lanes of ushort16): the window's N x N bins are sorted by a
// bitonic network over NP (power of two >= NN) slots, padded with 0xFFFF, then run-length
// coded: the distinct bins with their counts, ascending, into slots [w * NN, w * NN + len).
// The network is branch-free across lanes, so it vectorises on CPUs.
// With SEGMENTS, a pixel outside the centre's segment enters as 0xFFFF (sorted last, not coded):
// the counts then sum to the kept pixels, which the host rescales to NN (rescale_counts).
__kernel void hist_windows(__global const ushort* bins, const int width, const int cols,
                           const int windows, __global ushort* out_bins,
                           __global ushort* out_counts, __global int* out_len,
                           __global const int* labels) {
  const int w0 = get_global_id(0) * LANES;
  if (w0 >= windows) return;
  ushort k[NP * LANES];
  for (int l = 0; l < LANES; ++l) {
    const int w = min(w0 + l, windows - 1);
    const int x0 = (w % cols) * SHIFT, y0 = (w / cols) * SHIFT;
    int i = 0;
#if SEGMENTS
    const int centre = labels[(y0 + WIN / 2) * width + x0 + WIN / 2];
#endif
    for (int dy = 0; dy < WIN; ++dy) {
      __global const ushort* row = bins + (y0 + dy) * width + x0;
#if SEGMENTS
      __global const int* lab = labels + (y0 + dy) * width + x0;
      for (int dx = 0; dx < WIN; ++dx, ++i) k[i * LANES + l] = lab[dx] == centre ? row[dx] : (ushort)0xFFFF;
#else
      for (int dx = 0; dx < WIN; ++dx, ++i) k[i * LANES + l] = row[dx];
#endif
    }
    for (; i < NP; ++i) k[i * LANES + l] = (ushort)0xFFFF;
  }
  for (int size = 2; size <= NP; size <<= 1) {
    for (int step = size >> 1; step > 0; step >>= 1) {
      for (int i = 0; i < NP; ++i) {
        const int j = i ^ step;
        if (j <= i) continue;
        const ushortL a = vloadL(i, k), b = vloadL(j, k);
        const ushortL lo = min(a, b), hi = max(a, b);
        if ((i & size) == 0) {
          vstoreL(lo, i, k);
          vstoreL(hi, j, k);
        } else {
          vstoreL(hi, i, k);
          vstoreL(lo, j, k);
        }
      }
    }
  }
  for (int l = 0; l < LANES && w0 + l < windows; ++l) {
    const int w = w0 + l;
    __global ushort* ob = out_bins + (size_t)w * NN;
    __global ushort* oc = out_counts + (size_t)w * NN;
    int n = 0;
    ushort cur = k[l], run = 0;
    for (int i = 0; i < NN; ++i) {
      const ushort v = k[i * LANES + l];
#if SEGMENTS
      if (v == (ushort)0xFFFF) break;  // the pixels of other segments, sorted last
#endif
      if (v != cur) {
        ob[n] = cur;
        oc[n] = run;
        ++n;
        cur = v;
        run = 0;
      }
      ++run;
    }
    ob[n] = cur;
    oc[n] = run;
    out_len[w] = n + 1;
  }
}

// Texture window means in two passes. First the vertical sums of every window row, 16
// columns per work-item (stride is a multiple of 16): global (stride / 16, window rows, T);
// sums[k][r][x] = sum over dy < WIN of mag[k][r*SHIFT + dy][x].
__kernel void window_column_sums(__global const float* mag, const int stride, const int height,
                                 const int grid_rows, __global float* sums) {
  const int x = get_global_id(0) * 16, r = get_global_id(1), k = get_global_id(2);
  if (x >= stride || r >= grid_rows) return;
  __global const float* m = mag + ((size_t)k * height + (size_t)r * SHIFT) * stride + x;
  float16 s = 0.0f;
  for (int dy = 0; dy < WIN; ++dy) s += vload16(0, m + (size_t)dy * stride);
  vstore16(s, 0, sums + ((size_t)k * grid_rows + r) * stride + x);
}

// Then per window: the horizontal sum of its column sums / (N * N) per plane, divided by the
// window's sum over the T planes (left as is when the sum is 0). out: windows x T.
__kernel void window_texture(__global const float* sums, const int stride, const int grid_rows,
                             const int cols, const int windows, const int planes,
                             __global float* out) {
  const int w = get_global_id(0);
  if (w >= windows) return;
  const int c = w % cols, r = w / cols;
  float total = 0.0f;
  for (int k = 0; k < planes; ++k) {
    __global const float* m = sums + ((size_t)k * grid_rows + r) * stride + c * SHIFT;
    float s = 0.0f;
    for (int dx = 0; dx < WIN; ++dx) s += m[dx];
    s *= 1.0f / NN;
    out[(size_t)w * planes + k] = s;
    total += s;
  }
  if (total > 0.0f) {
    const float inv = 1.0f / total;
    for (int k = 0; k < planes; ++k) out[(size_t)w * planes + k] *= inv;
  }
}

// Segment-aware texture: per window and plane the mean magnitude over the pixels whose label
// equals the centre's, then divided by the window's sum over the T planes (as window_texture).
// One work-item per window; out: windows x T. Runs after window_texture, which has written
// the windows that lie inside one segment: those return at once.
__kernel void window_texture_masked(__global const float* mag, const int stride, const int width,
                                    const int height, const int cols, const int windows,
                                    const int planes, __global const int* labels,
                                    __global float* out) {
  const int w = get_global_id(0);
  if (w >= windows) return;
  const int x0 = (w % cols) * SHIFT, y0 = (w / cols) * SHIFT;
  const int centre = labels[(y0 + WIN / 2) * width + x0 + WIN / 2];
  uchar keep[NN];  // the window's mask, read once for every plane
  int kept = 0;
  for (int dy = 0, i = 0; dy < WIN; ++dy)
    for (int dx = 0; dx < WIN; ++dx, ++i) {
      keep[i] = labels[(y0 + dy) * width + x0 + dx] == centre;
      kept += keep[i];
    }
  if (kept == NN) return;  // the whole window: window_texture's value, already in out
  const float inv_kept = 1.0f / (float)kept;
  float total = 0.0f;
  for (int k = 0; k < planes; ++k) {
    __global const float* m = mag + ((size_t)k * height + y0) * stride + x0;
    float s = 0.0f;
    for (int dy = 0, i = 0; dy < WIN; ++dy)
      for (int dx = 0; dx < WIN; ++dx, ++i) s += keep[i] ? m[(size_t)dy * stride + dx] : 0.0f;
    s *= inv_kept;
    out[(size_t)w * planes + k] = s;
    total += s;
  }
  if (total > 0.0f) {
    const float inv = 1.0f / total;
    for (int k = 0; k < planes; ++k) out[(size_t)w * planes + k] *= inv;
  }
}

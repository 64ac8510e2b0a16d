// Feature kernels of wmscene (DESIGN.md "default feature definition").
// Build options (-D): H_BINS S_BINS V_BINS ACHROMATIC (0/1)  WIN (N)  SHIFT (M)  NN (= WIN * WIN)
//   SEGMENTS (0/1): segment-aware windows, only the pixels whose label equals the centre's
//   GBLOCK: gcd(WIN, SHIFT), the rows of the column pass's block sums (GABOR_SUMS)
// Scalar twins: src/features/hsv.hpp (hsv_bin) and src/features/extract.cpp.
// Tunables (-D, legal values in src/features/tuning.cpp): PREPARE_WG_X PREPARE_WG_Y PREPARE_PIXELS HIST_MEM
//   HIST_LANES HIST_WG HIST_LOCAL_WG COLSUM_VEC COLSUM_WG_X TEXTURE_WG TEXTURE_ROWS (a work-group size of 0:
//   the runtime chooses, no reqd_work_group_size), GABOR_SUMS (shared with gabor.cl).

#if !defined(PREPARE_WG_X) || !defined(PREPARE_WG_Y) || !defined(PREPARE_PIXELS) || !defined(HIST_MEM) || !defined(HIST_LANES) || \
    !defined(HIST_WG) || !defined(HIST_LOCAL_WG) || !defined(COLSUM_VEC) || !defined(COLSUM_WG_X) || !defined(TEXTURE_WG) || \
    !defined(TEXTURE_ROWS) || !defined(GABOR_SUMS) || !defined(GBLOCK)
#error "a tunable is missing from the build options (src/features/tuning.hpp)"
#endif

// reqd_work_group_size when the tuning fixes the shape.
#define WG_ATTR(x, y) __attribute__((reqd_work_group_size(x, y, 1)))
#if PREPARE_WG_X > 0
#define PREPARE_ATTR WG_ATTR(PREPARE_WG_X, PREPARE_WG_Y)
#else
#define PREPARE_ATTR
#endif
#if HIST_MEM == 1
#define HIST_ATTR WG_ATTR(HIST_LOCAL_WG, 1)
#elif HIST_WG > 0
#define HIST_ATTR WG_ATTR(HIST_WG, 1)
#else
#define HIST_ATTR
#endif
#if COLSUM_WG_X > 0
#define COLSUM_ATTR WG_ATTR(COLSUM_WG_X, 1)
#else
#define COLSUM_ATTR
#endif
#if TEXTURE_WG > 0
#define TEXTURE_ATTR WG_ATTR(TEXTURE_WG, 1)
#else
#define TEXTURE_ATTR
#endif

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

// floor(a / b) for 0 <= a < 2^24 and 0 < b < 2^24, lane by lane and without an integer
// division (which CPUs do not vectorise): the float quotient is within 1 of it (OpenCL allows a
// float division 2.5 ulp, as GPUs use; a CPU's correctly rounded one needs no correction here),
// and the integer tests correct it (a true comparison of vectors is -1). hsv_bin16's numerators are at
// most 1000 x 1530 (FeatureParams: h_bins <= 1000, s_bins and v_bins <= 100).
int16 idiv16(const int16 a, const int16 b) {
  int16 q = convert_int16(convert_float16(a) / convert_float16(b));
  q += q * b > a;
  q -= (q + 1) * b <= a;
  return q;
}

// hsv_bin of 16 pixels at once, the same integers.
int16 hsv_bin16(const int16 b, const int16 g, const int16 r) {
  const int16 mx = max(r, max(g, b)), mn = min(r, min(g, b)), d = mx - mn;
  int16 xr = g - b;
  xr = select(xr, xr + 6 * d, xr < 0);
  const int16 x = select(select(4 * d + (r - g), 2 * d + (b - r), g == mx), xr, r == mx);
  int16 hb = select((int16)0, min(idiv16(H_BINS * x, max(6 * d, 1)), H_BINS - 1), d > 0);
  const int16 sb = select((int16)0, min(idiv16(S_BINS * d, max(mx, 1)), S_BINS - 1), mx > 0);
  const int16 vb = min(idiv16(V_BINS * mx, (int16)255), V_BINS - 1);
#if ACHROMATIC
  hb = select(hb, (int16)0, sb == 0);
#endif
  return (hb * S_BINS + sb) * V_BINS + vb;
}

// One pixel of prepare (below): gx a column of the padded grey image.
void prepare_pixel(__global const uchar* bgr, const int width, const int pad, const int padded_width,
                   const int gx, const int y, __global float* grey, __global ushort* bins) {
  const int x = reflect101(gx - pad, width);
  __global const uchar* p = bgr + 3 * (y * width + x);
  const int b = p[0], g = p[1], r = p[2];
  grey[y * padded_width + gx] = (0.299f * r + 0.587f * g + 0.114f * b) / 255.0f;
  const int inside = gx - pad;
  if (inside >= 0 && inside < width) bins[y * width + inside] = (ushort)hsv_bin(b, g, r);
}

// One work-item per PREPARE_PIXELS (1 or 16) pixels of the horizontally padded grey image
// (padded_width x height): grey = 0.299 R + 0.587 G + 0.114 B on [0, 1], reflect-101 beyond the
// left/right borders; inside the frame also the pixel's HSV bin. 16 pixels inside the frame go
// as vectors (the channels deinterleaved by swizzles), the others pixel by pixel; the same
// arithmetic, the same results.
__kernel PREPARE_ATTR void prepare(__global const uchar* bgr, const int width, const int height,
                      const int pad, const int padded_width, __global float* grey,
                      __global ushort* bins) {
#if PREPARE_PIXELS == 1
  const int gx = get_global_id(0), y = get_global_id(1);
  if (gx < padded_width && y < height) prepare_pixel(bgr, width, pad, padded_width, gx, y, grey, bins);
}
#elif PREPARE_PIXELS == 16
  const int gx0 = get_global_id(0) * 16, y = get_global_id(1);
  if (gx0 >= padded_width || y >= height) return;
  const int x0 = gx0 - pad;
  if (x0 < 0 || x0 + 16 > width || gx0 + 16 > padded_width) {
    for (int gx = gx0; gx < min(gx0 + 16, padded_width); ++gx) prepare_pixel(bgr, width, pad, padded_width, gx, y, grey, bins);
    return;
  }
  __global const uchar* p = bgr + 3 * (y * width + x0);
  const uchar16 u = vload16(0, p), v = vload16(1, p), w = vload16(2, p);
  const uchar16 B = (uchar16)(u.s0, u.s3, u.s6, u.s9, u.sc, u.sf, v.s2, v.s5, v.s8, v.sb, v.se, w.s1, w.s4, w.s7, w.sa, w.sd);
  const uchar16 G = (uchar16)(u.s1, u.s4, u.s7, u.sa, u.sd, v.s0, v.s3, v.s6, v.s9, v.sc, v.sf, w.s2, w.s5, w.s8, w.sb, w.se);
  const uchar16 R = (uchar16)(u.s2, u.s5, u.s8, u.sb, u.se, v.s1, v.s4, v.s7, v.sa, v.sd, w.s0, w.s3, w.s6, w.s9, w.sc, w.sf);
  const float16 bf = convert_float16(B), gf = convert_float16(G), rf = convert_float16(R);
  vstore16((0.299f * rf + 0.587f * gf + 0.114f * bf) / 255.0f, 0, grey + y * padded_width + gx0);
  vstore16(convert_ushort16(hsv_bin16(convert_int16(B), convert_int16(G), convert_int16(R))), 0, bins + y * width + x0);
}
#else
#error "PREPARE_PIXELS must be 1 or 16"
#endif

#define LANES HIST_LANES
#if LANES == 1
#define ushortL ushort
#elif LANES == 2
#define ushortL ushort2
#elif LANES == 4
#define ushortL ushort4
#elif LANES == 8
#define ushortL ushort8
#elif LANES == 16
#define ushortL ushort16
#else
#error "HIST_LANES must be 1, 2, 4, 8 or 16"
#endif

#if HIST_MEM == 0
// One work-item per LANES windows (the lanes of ushortN): the window's N x N bins are sorted by a
// bitonic network over NP (power of two >= NN) slots, padded with 0xFFFF, then run-length
// coded: the distinct bins with their counts, ascending, into slots [w * NN, w * NN + len).
// The network is branch-free across lanes, so it vectorises on CPUs. The slots are an array of
// vectors indexed directly: vloadN / vstoreN on a private ushort array cost PoCL about 30x more
// a compare-exchange (a 720x480 frame's histograms 7.7 ms -> 1.5 ms on the family-26 EPYC).
// With SEGMENTS, a pixel outside the centre's segment enters as 0xFFFF (sorted last, not coded):
// the counts then sum to the kept pixels, which the host rescales to NN (rescale_counts).
__kernel HIST_ATTR void hist_windows(__global const ushort* bins, const int width, const int cols,
                                     const int windows, __global ushort* out_bins,
                                     __global ushort* out_counts, __global int* out_len,
                                     __global const int* labels) {
  const int w0 = get_global_id(0) * LANES;
  if (w0 >= windows) return;
  ushortL kv[NP];                // slot i of lane l: k[i * LANES + l]
  ushort* k = (ushort*)kv;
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
      for (int q = 0; q < NP / 2; ++q) {
        const int i = ((q & ~(step - 1)) << 1) | (q & (step - 1)), j = i + step;  // i ^ step, i < j
        const ushortL a = kv[i], b = kv[j];
        const ushortL lo = min(a, b), hi = max(a, b);
        if ((i & size) == 0) {
          kv[i] = lo;
          kv[j] = hi;
        } else {
          kv[i] = hi;
          kv[j] = lo;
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

#elif HIST_MEM == 1
// The local-memory variant (HIST_MEM 1): one work-group of HIST_LOCAL_WG work-items a window
// (global = windows * HIST_LOCAL_WG). The same bitonic network over NP slots in local memory,
// a compare-exchange a work-item a step, then the run-length code in parallel: each work-item
// counts the run heads of its chunk, a prefix over the chunks places them, and a run's count
// is the distance to the next run's start. Output as hist_windows in private memory.
#define HWG HIST_LOCAL_WG
#define CHUNK ((NP + HWG - 1) / HWG)
__kernel HIST_ATTR void hist_windows(__global const ushort* bins, const int width, const int cols,
                                     const int windows, __global ushort* out_bins,
                                     __global ushort* out_counts, __global int* out_len,
                                     __global const int* labels) {
  __local ushort k[NP];
  __local int first[HWG + 1];  // run heads before each chunk; [HWG]: all runs
  __local int start[NP + 1];   // where run r starts; start[runs]: the end of the kept pixels
  const int w = get_group_id(0), lid = get_local_id(0);
  if (w >= windows) return;  // the whole group: no barrier is left waiting
  const int x0 = (w % cols) * SHIFT, y0 = (w / cols) * SHIFT;
#if SEGMENTS
  const int centre = labels[(y0 + WIN / 2) * width + x0 + WIN / 2];
#endif
  for (int i = lid; i < NP; i += HWG) {
    ushort v = (ushort)0xFFFF;
    if (i < NN) {
      const int p = (y0 + i / WIN) * width + x0 + i % WIN;
      v = bins[p];
#if SEGMENTS
      if (labels[p] != centre) v = (ushort)0xFFFF;
#endif
    }
    k[i] = v;
  }
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int size = 2; size <= NP; size <<= 1) {
    for (int step = size >> 1; step > 0; step >>= 1) {
      for (int q = lid; q < NP / 2; q += HWG) {
        const int i = ((q & ~(step - 1)) << 1) | (q & (step - 1)), j = i + step;  // i ^ step, i < j
        const ushort a = k[i], b = k[j];
        const ushort lo = min(a, b), hi = max(a, b);
        const bool up = (i & size) == 0;
        k[i] = up ? lo : hi;
        k[j] = up ? hi : lo;
      }
      barrier(CLK_LOCAL_MEM_FENCE);
    }
  }
  // The kept pixels are a prefix of the sorted slots (0xFFFF sorts last, and no bin is 0xFFFF);
  // slot 0 is kept (a window keeps at least its centre).
  const int c0 = min(lid * CHUNK, NP), c1 = min(c0 + CHUNK, NP);
  int heads = 0;
  for (int i = c0; i < c1; ++i) heads += k[i] != (ushort)0xFFFF && (i == 0 || k[i] != k[i - 1]);
  first[lid] = heads;
  barrier(CLK_LOCAL_MEM_FENCE);
  if (lid == 0) {
    int s = 0;
    for (int g = 0; g < HWG; ++g) {
      const int h = first[g];
      first[g] = s;
      s += h;
    }
    first[HWG] = s;
  }
  barrier(CLK_LOCAL_MEM_FENCE);
  const int runs = first[HWG];
  __global ushort* ob = out_bins + (size_t)w * NN;
  __global ushort* oc = out_counts + (size_t)w * NN;
  int r = first[lid];
  for (int i = c0; i < c1; ++i) {
    const ushort v = k[i];
    if (v == (ushort)0xFFFF) {
      if (k[i - 1] != (ushort)0xFFFF) start[runs] = i;
    } else if (i == 0 || v != k[i - 1]) {
      start[r] = i;
      ob[r] = v;
      ++r;
    }
  }
  if (lid == 0 && k[NP - 1] != (ushort)0xFFFF) start[runs] = NP;
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int q = lid; q < runs; q += HWG) oc[q] = (ushort)(start[q + 1] - start[q]);
  if (lid == 0) out_len[w] = runs;
}
#else
#error "HIST_MEM must be 0 (private) or 1 (local)"
#endif

// Texture window means in two passes. First the vertical sums of every window row,
// COLSUM_VEC columns per work-item (stride is a multiple of 16): global (stride / COLSUM_VEC,
// window rows, T); sums[k][r][x] = sum over dy < WIN of mag[k][r*SHIFT + dy][x] (with
// GABOR_SUMS, the sum of the window's WIN / GBLOCK block sums).
#if COLSUM_VEC == 4
#define floatC float4
#define vloadC vload4
#define vstoreC vstore4
#elif COLSUM_VEC == 8
#define floatC float8
#define vloadC vload8
#define vstoreC vstore8
#elif COLSUM_VEC == 16
#define floatC float16
#define vloadC vload16
#define vstoreC vstore16
#else
#error "COLSUM_VEC must be 4, 8 or 16"
#endif
__kernel COLSUM_ATTR void window_column_sums(__global const float* mag, const int stride, const int height,
                                             const int grid_rows, __global float* sums) {
  const int x = get_global_id(0) * COLSUM_VEC, r = get_global_id(1), k = get_global_id(2);
  if (x >= stride || r >= grid_rows) return;
  floatC s = 0.0f;
#if GABOR_SUMS
  // mag holds the column pass's sums of GBLOCK rows, `height` blocks a plane: a window's rows
  // are WIN / GBLOCK whole blocks.
  __global const float* m = mag + ((size_t)k * height + (size_t)r * (SHIFT / GBLOCK)) * stride + x;
  for (int j = 0; j < WIN / GBLOCK; ++j) s += vloadC(0, m + (size_t)j * stride);
#else
  __global const float* m = mag + ((size_t)k * height + (size_t)r * SHIFT) * stride + x;
  for (int dy = 0; dy < WIN; ++dy) s += vloadC(0, m + (size_t)dy * stride);
#endif
  vstoreC(s, 0, sums + ((size_t)k * grid_rows + r) * stride + x);
}

// Then per window: the horizontal sum of its column sums / (N * N) per plane, divided by the
// window's sum over the T planes (left as is when the sum is 0). out: windows x T.
__kernel TEXTURE_ATTR void window_texture(__global const float* sums, const int stride, const int grid_rows,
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

// The two passes above in one kernel (TEXTURE_ROWS > 0): a work-item computes TEXTURE_ROWS
// window rows over every plane, so the column sums never go through memory (on a CPU they were
// written and read again cold: 2 -> 1 ms at 720x480). Per plane and window row: the column sums
// (as window_column_sums, in its order) into the work-item's scratch row cs, then the sums of
// GBLOCK consecutive columns hg[x] = cs[x] + ... + cs[x + GBLOCK - 1] (16 at a time), and a
// window's sum is its WIN / GBLOCK column blocks' hg: the window's own pixels, added in another
// order than window_texture's (the same floats to about 1e-7). The window's values are written
// scaled by 1 / NN; at the end each is divided by its sum over the planes, read back in plane
// order as window_texture adds them. global (ceil(grid_rows / TEXTURE_ROWS)); scratch: a work-item's
// 2 * stride + GBLOCK + 32 floats.
#if TEXTURE_ROWS > 0
__kernel void window_texture_rows(__global const float* mag, const int stride, const int height,
                                  const int grid_rows, const int cols, const int planes,
                                  __global float* out, __global float* scratch) {
  const int r0 = get_global_id(0) * TEXTURE_ROWS;
  if (r0 >= grid_rows) return;
  const int r1 = min(r0 + TEXTURE_ROWS, grid_rows);
  __global float* cs = scratch + (size_t)get_global_id(0) * (2 * stride + GBLOCK + 32);
  __global float* hg = cs + stride + GBLOCK + 16;
  // Beyond the row: zeros for the 16-wide block sums of its last columns (never a window's).
  for (int i = 0; i < GBLOCK + 16; ++i) cs[stride + i] = 0.0f;
  const int hend = (cols - 1) * SHIFT + WIN - GBLOCK + 1;  // the block sums some window uses
  for (int k = 0; k < planes; ++k)
    for (int r = r0; r < r1; ++r) {
#if GABOR_SUMS
      __global const float* m = mag + ((size_t)k * height + (size_t)r * (SHIFT / GBLOCK)) * stride;
      for (int x = 0; x < stride; x += 16) {
        float16 s = 0.0f;
        for (int j = 0; j < WIN / GBLOCK; ++j) s += vload16(0, m + (size_t)j * stride + x);
        vstore16(s, 0, cs + x);
      }
#else
      __global const float* m = mag + ((size_t)k * height + (size_t)r * SHIFT) * stride;
      for (int x = 0; x < stride; x += 16) {
        float16 s = 0.0f;
        for (int dy = 0; dy < WIN; ++dy) s += vload16(0, m + (size_t)dy * stride + x);
        vstore16(s, 0, cs + x);
      }
#endif
      for (int x = 0; x < hend; x += 16) {
        float16 s = vload16(0, cs + x);
        for (int i = 1; i < GBLOCK; ++i) s += vload16(0, cs + x + i);
        vstore16(s, 0, hg + x);
      }
      __global float* o = out + (size_t)r * cols * planes + k;
      for (int c = 0; c < cols; ++c) {
        float s = hg[c * SHIFT];
        for (int i = 1; i < WIN / GBLOCK; ++i) s += hg[c * SHIFT + i * GBLOCK];
        o[(size_t)c * planes] = s * (1.0f / NN);
      }
    }
  for (int w = r0 * cols; w < r1 * cols; ++w) {
    __global float* o = out + (size_t)w * planes;
    float total = 0.0f;
    for (int k = 0; k < planes; ++k) total += o[k];
    if (total > 0.0f) {
      const float inv = 1.0f / total;
      for (int k = 0; k < planes; ++k) o[k] *= inv;
    }
  }
}
#endif

// Segment-aware texture: per window and plane the mean magnitude over the pixels whose label
// equals the centre's, then divided by the window's sum over the T planes (as window_texture).
// One work-item per window; out: windows x T. Runs after window_texture, which has written
// the windows that lie inside one segment: those return at once.
__kernel TEXTURE_ATTR void window_texture_masked(__global const float* mag, const int stride, const int width,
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

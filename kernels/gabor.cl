// Separable complex Gabor bank for one wavelength (see src/features/gabor.hpp).
// Build options (-D): R (radius), TAPS (= 2R + 1), NPAIR (theta pairs (t, pi - t)),
// HAS0 (theta = 0 present), HAS90 (theta = pi/2 present).
// Row outputs ("planes"), each width x (height + 2R), rows reflected 101 at the borders:
//   HAS0:  2 planes (re, im) of a0 * g
//   pairs: 2 planes each (re, im) of a_j * g; the partner pi - t is its conjugate
//   HAS90: 1 plane (the row filter is a real Gaussian)
// Row taps per t: [a0r a0i] [ajr aji]*NPAIR [g90]; column taps per t: [G0] [bjr bji]*NPAIR
// [b90r b90i].

#define NPLANES (2 * HAS0 + 2 * NPAIR + HAS90)
#define ROWTAP (2 * HAS0 + 2 * NPAIR + HAS90)
#define COLTAP (HAS0 + 2 * NPAIR + 2 * HAS90)

int reflect101(int p, int n) {
  if (n == 1) return 0;
  while (p < 0 || p >= n) p = p < 0 ? -p : 2 * n - 2 - p;
  return p;
}

// Each work-item computes VEC = 8 consecutive pixels of a row (explicit float8, so the
// vector width does not depend on the implementation's work-group vectoriser).
// Planes and magnitudes use the row stride `stride` (a multiple of 8, >= width).

// Global (stride / 8, height + 2R). grey: stride + 2 pad wide, reflected 101 beyond the frame.
__kernel void gabor_rows(__global const float* grey, const int stride, const int height,
                         const int pad, const int padded_width, __constant float* taps,
                         __global float* rows) {
  const int x = get_global_id(0) * 8, yy = get_global_id(1);
  const int prow = height + 2 * R;
  if (x >= stride || yy >= prow) return;
  const int ys = reflect101(yy - R, height);
  __global const float* g = grey + (size_t)ys * padded_width + pad + x - R;
  float8 acc[NPLANES];
  for (int p = 0; p < NPLANES; ++p) acc[p] = (float8)(0.0f);
  for (int t = 0; t < TAPS; ++t) {
    const float8 v = vload8(0, g + t);
    __constant float* c = taps + t * ROWTAP;
    for (int p = 0; p < NPLANES; ++p) acc[p] = fma((float8)(c[p]), v, acc[p]);
  }
  const size_t plane = (size_t)stride * prow;
  for (int p = 0; p < NPLANES; ++p) vstore8(acc[p], 0, rows + p * plane + (size_t)yy * stride + x);
}

// Global (stride / 8, height). Writes |C| of each filter into mag plane out_index[slot]
// (slots: theta 0, then pairs (t, pi - t), then theta pi/2).
__kernel void gabor_cols(__global const float* rows, const int stride, const int height,
                         __constant float* taps, __constant int* out_index,
                         __global float* mag) {
  const int x = get_global_id(0) * 8, y = get_global_id(1);
  if (x >= stride || y >= height) return;
  const int prow = height + 2 * R;
  const size_t plane = (size_t)stride * prow;
  __global const float* base = rows + (size_t)y * stride + x;
  float8 a0r = 0.0f, a0i = 0.0f, a9r = 0.0f, a9i = 0.0f;
  float8 P[NPAIR + 1], Q[NPAIR + 1], U[NPAIR + 1], V[NPAIR + 1];
  for (int j = 0; j < NPAIR; ++j) P[j] = Q[j] = U[j] = V[j] = (float8)(0.0f);
  for (int t = 0; t < TAPS; ++t) {
    __global const float* r = base + (size_t)t * stride;
    __constant float* c = taps + t * COLTAP;
    int p = 0, q = 0;
#if HAS0
    a0r = fma((float8)(c[0]), vload8(0, r), a0r);
    a0i = fma((float8)(c[0]), vload8(0, r + plane), a0i);
    p = 2;
    q = 1;
#endif
    for (int j = 0; j < NPAIR; ++j) {
      const float8 rr = vload8(0, r + (p + 2 * j) * plane), ri = vload8(0, r + (p + 2 * j + 1) * plane);
      const float8 br = (float8)(c[q + 2 * j]), bi = (float8)(c[q + 2 * j + 1]);
      P[j] = fma(br, rr, P[j]);
      Q[j] = fma(bi, ri, Q[j]);
      U[j] = fma(br, ri, U[j]);
      V[j] = fma(bi, rr, V[j]);
    }
#if HAS90
    const float8 r9 = vload8(0, r + (p + 2 * NPAIR) * plane);
    a9r = fma((float8)(c[q + 2 * NPAIR]), r9, a9r);
    a9i = fma((float8)(c[q + 2 * NPAIR + 1]), r9, a9i);
#endif
  }
  const size_t out_plane = (size_t)stride * height;
  __global float* o = mag + (size_t)y * stride + x;
  int slot = 0;
#if HAS0
  vstore8(sqrt(a0r * a0r + a0i * a0i), 0, o + out_index[slot++] * out_plane);
#endif
  for (int j = 0; j < NPAIR; ++j) {
    const float8 cr = P[j] - Q[j], ci = U[j] + V[j];   // theta
    const float8 dr = P[j] + Q[j], di = V[j] - U[j];   // pi - theta
    vstore8(sqrt(cr * cr + ci * ci), 0, o + out_index[slot++] * out_plane);
    vstore8(sqrt(dr * dr + di * di), 0, o + out_index[slot++] * out_plane);
  }
#if HAS90
  vstore8(sqrt(a9r * a9r + a9i * a9i), 0, o + out_index[slot++] * out_plane);
#endif
}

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

// Global (width, height + 2R). grey: horizontally padded by pad >= R on each side.
__kernel void gabor_rows(__global const float* grey, const int width, const int height,
                         const int pad, const int padded_width, __constant float* taps,
                         __global float* rows) {
  const int x = get_global_id(0), yy = get_global_id(1);
  const int prow = height + 2 * R;
  if (x >= width || yy >= prow) return;
  const int ys = reflect101(yy - R, height);
  __global const float* g = grey + (size_t)ys * padded_width + pad + x - R;
  float acc[NPLANES];
  for (int p = 0; p < NPLANES; ++p) acc[p] = 0.0f;
  for (int t = 0; t < TAPS; ++t) {
    const float v = g[t];
    __constant float* c = taps + t * ROWTAP;
    for (int p = 0; p < NPLANES; ++p) acc[p] = fma(c[p], v, acc[p]);
  }
  const size_t plane = (size_t)width * prow;
  for (int p = 0; p < NPLANES; ++p) rows[p * plane + (size_t)yy * width + x] = acc[p];
}

// Global (width, height). Writes |C| of each filter into mag plane out_index[slot]
// (slots: theta 0, then pairs (t, pi - t), then theta pi/2).
__kernel void gabor_cols(__global const float* rows, const int width, const int height,
                         __constant float* taps, __constant int* out_index,
                         __global float* mag) {
  const int x = get_global_id(0), y = get_global_id(1);
  if (x >= width || y >= height) return;
  const int prow = height + 2 * R;
  const size_t plane = (size_t)width * prow;
  __global const float* base = rows + (size_t)y * width + x;
  float a0r = 0.0f, a0i = 0.0f, a9r = 0.0f, a9i = 0.0f;
  float P[NPAIR + 1], Q[NPAIR + 1], U[NPAIR + 1], V[NPAIR + 1];
  for (int j = 0; j < NPAIR; ++j) P[j] = Q[j] = U[j] = V[j] = 0.0f;
  for (int t = 0; t < TAPS; ++t) {
    __global const float* r = base + (size_t)t * width;
    __constant float* c = taps + t * COLTAP;
    int p = 0, q = 0;
#if HAS0
    a0r = fma(c[q], r[0], a0r);
    a0i = fma(c[q], r[plane], a0i);
    p = 2;
    q = 1;
#endif
    for (int j = 0; j < NPAIR; ++j) {
      const float rr = r[(p + 2 * j) * plane], ri = r[(p + 2 * j + 1) * plane];
      const float br = c[q + 2 * j], bi = c[q + 2 * j + 1];
      P[j] = fma(br, rr, P[j]);
      Q[j] = fma(bi, ri, Q[j]);
      U[j] = fma(br, ri, U[j]);
      V[j] = fma(bi, rr, V[j]);
    }
#if HAS90
    const float r9 = r[(p + 2 * NPAIR) * plane];
    a9r = fma(c[q + 2 * NPAIR], r9, a9r);
    a9i = fma(c[q + 2 * NPAIR + 1], r9, a9i);
#endif
  }
  const size_t out_plane = (size_t)width * height;
  const size_t o = (size_t)y * width + x;
  int slot = 0;
#if HAS0
  mag[out_index[slot++] * out_plane + o] = sqrt(a0r * a0r + a0i * a0i);
#endif
  for (int j = 0; j < NPAIR; ++j) {
    const float cr = P[j] - Q[j], ci = U[j] + V[j];   // theta
    const float dr = P[j] + Q[j], di = V[j] - U[j];   // pi - theta
    mag[out_index[slot++] * out_plane + o] = sqrt(cr * cr + ci * ci);
    mag[out_index[slot++] * out_plane + o] = sqrt(dr * dr + di * di);
  }
#if HAS90
  mag[out_index[slot++] * out_plane + o] = sqrt(a9r * a9r + a9i * a9i);
#endif
}

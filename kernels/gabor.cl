// Separable complex Gabor bank for one wavelength (see src/features/gabor.hpp).
// Build options (-D): R (radius), TAPS (= 2R + 1), NPAIR (theta pairs (t, pi - t)),
// HAS0 (theta = 0 present), HAS90 (theta = pi/2 present).
// Row outputs ("planes"), each width x (height + 2R), rows reflected 101 at the borders:
//   HAS0:  2 planes (re, im) of a0 * g
//   pairs: 2 planes each (re, im) of a_j * g; the partner pi - t is its conjugate
//   HAS90: 1 plane (the row filter is a real Gaussian)
// Row taps per offset t = 0..R: [a0r a0i] [ajr aji]*NPAIR [g90]; column taps per t = 0..2R
// (offset t - R): [G0] [bjr bji]*NPAIR [b90r b90i].

// Tunables (-D, legal values in src/features/tuning.cpp): GABOR_VEC (4, 8, 16 pixels a
// work-item), GABOR_ROWS_WG_X/Y and GABOR_COLS_WG_X/Y (work-group shapes; 0: the runtime
// chooses), GABOR_COLS_ROWS (1, 2, 4 output rows a column-pass work-item), GABOR_SUMS (1: the
// column pass writes the sums of blocks of GBLOCK rows instead of every row's magnitude).
// GBLOCK (not a tunable): gcd(window, shift), so that every window's rows are whole blocks. The host runs the frame in bands of rows (tunable gabor_band): a band's row pass,
// then its column pass; row0 / nrows / plane_rows below.
#if !defined(GABOR_VEC) || !defined(GABOR_ROWS_WG_X) || !defined(GABOR_ROWS_WG_Y) || !defined(GABOR_COLS_WG_X) || \
    !defined(GABOR_COLS_WG_Y) || !defined(GABOR_COLS_ROWS) || !defined(GABOR_SUMS) || !defined(GBLOCK)
#error "a tunable is missing from the build options (src/features/tuning.hpp)"
#endif
#define VEC GABOR_VEC
#if VEC == 16
#define floatV float16
#define vloadV vload16
#define vstoreV vstore16
#elif VEC == 8
#define floatV float8
#define vloadV vload8
#define vstoreV vstore8
#elif VEC == 4
#define floatV float4
#define vloadV vload4
#define vstoreV vstore4
#else
#error "GABOR_VEC must be 4, 8 or 16"
#endif
#if GABOR_ROWS_WG_X > 0
#define ROWS_ATTR __attribute__((reqd_work_group_size(GABOR_ROWS_WG_X, GABOR_ROWS_WG_Y, 1)))
#else
#define ROWS_ATTR
#endif
#if GABOR_COLS_WG_X > 0
#define COLS_ATTR __attribute__((reqd_work_group_size(GABOR_COLS_WG_X, GABOR_COLS_WG_Y, 1)))
#else
#define COLS_ATTR
#endif

#define NPLANES (2 * HAS0 + 2 * NPAIR + HAS90)
#define ROWTAP (2 * HAS0 + 2 * NPAIR + HAS90)
#define COLTAP (HAS0 + 2 * NPAIR + 2 * HAS90)

int reflect101(int p, int n) {
  if (n == 1) return 0;
  while (p < 0 || p >= n) p = p < 0 ? -p : 2 * n - 2 - p;
  return p;
}

// Each work-item computes VEC (4, 8 or 16) consecutive pixels of a row (explicit vectors, so the
// vector width does not depend on the implementation's work-group vectoriser).
// Planes and magnitudes use the row stride `stride` (a multiple of VEC, >= width).

// One band: global (stride / VEC, nrows); band row b is row yy = row0 + b of the padded
// column (height + 2R rows, yy - R reflected 101 into the frame), written to row b of the
// band's planes (plane_rows rows each). grey: stride + 2 pad wide, reflected 101 beyond the frame.
__kernel ROWS_ATTR void gabor_rows(__global const float* grey, const int stride, const int height,
                                   const int pad, const int padded_width, __constant float* taps,
                                   __global float* rows, const int row0, const int nrows,
                                   const int plane_rows) {
  const int x = get_global_id(0) * VEC, b = get_global_id(1);
  const int yy = row0 + b;
  if (x >= stride || b >= nrows) return;
  const int ys = reflect101(yy - R, height);
  // g points at the centre tap. Row filters are Hermitian (a(-t) = conj a(t)), so each tap
  // pair (t, -t) costs one sum and one difference shared by every plane: real parts take the
  // sum, imaginary parts the difference. taps hold offsets t = 0..R.
  __global const float* g = grey + (size_t)ys * padded_width + pad + x;
  floatV acc[NPLANES];
  const floatV v0 = vloadV(0, g);
#pragma unroll
  for (int p = 0; p < NPLANES; ++p) acc[p] = (floatV)(taps[p]) * v0;
  for (int t = 1; t <= R; ++t) {
    const floatV hi = vloadV(0, g + t), lo = vloadV(0, g - t);
    const floatV sum = hi + lo, diff = hi - lo;
    __constant float* c = taps + t * ROWTAP;
#pragma unroll
    for (int p = 0; p < NPLANES; ++p) {
      const bool odd = p < 2 * (HAS0 + NPAIR) && (p & 1);
      acc[p] = fma((floatV)(c[p]), odd ? diff : sum, acc[p]);
    }
  }
  const size_t plane = (size_t)stride * plane_rows;
#pragma unroll
  for (int p = 0; p < NPLANES; ++p) vstoreV(acc[p], 0, rows + p * plane + (size_t)b * stride + x);
}

// The column pass of cr consecutive output rows (cr <= KR = GABOR_COLS_ROWS; a literal at every
// call, so each call compiles to its own unrolled code): each row of a plane is loaded once and
// serves the cr outputs whose taps cover it, so a work-item loads TAPS + cr - 1 rows a plane
// instead of cr x TAPS. The filters run one group at a time (theta 0 and pi/2 together, then
// each pair) to keep the accumulators in registers. Every output sums its taps in the same
// order as the one-row kernel (t = 0..TAPS-1, fma from 0), so the magnitudes are the same
// floats. With GABOR_SUMS each output's magnitude is added to sum[slot] (rows in order)
// instead of stored, and a block of GBLOCK rows runs as chunks of KR rows and then single rows.
#define KR GABOR_COLS_ROWS
#define NOUT (HAS0 + 2 * NPAIR + HAS90)
#if KR > 1 || GABOR_SUMS
#if GABOR_SUMS
#define PUT(v, k, slot) sum[slot] += (v)
#else
#define PUT(v, k, slot) vstoreV((v), 0, o + (k) * stride + out_index[slot] * out_plane)
#endif
void gabor_cols_block(__global const float* base, const int stride, const size_t plane, __constant float* taps,
                      __constant int* out_index, __global float* o, const size_t out_plane, floatV* sum, const int cr) {
#if HAS0
  __global const float* q0r = base;
  __global const float* q0i = base + plane;
  __global const float* qp = base + 2 * plane;
#else
  __global const float* qp = base;
#endif
#if HAS0 || HAS90
  {
    floatV a0r[KR], a0i[KR], a9r[KR], a9i[KR];
#pragma unroll
    for (int k = 0; k < KR; ++k) a0r[k] = a0i[k] = a9r[k] = a9i[k] = (floatV)(0.0f);
#pragma unroll
    for (int i = 0; i < TAPS + cr - 1; ++i) {
      const int off = i * stride;
#if HAS0
      const floatV v0r = vloadV(0, q0r + off), v0i = vloadV(0, q0i + off);
#endif
#if HAS90
      const floatV v9 = vloadV(0, qp + (2 * NPAIR) * plane + off);
#endif
#pragma unroll
      for (int k = 0; k < KR; ++k) {
        const int t = i - k;
        if (k < cr && t >= 0 && t < TAPS) {
          __constant float* c = taps + t * COLTAP;
#if HAS0
          a0r[k] = fma((floatV)(c[0]), v0r, a0r[k]);
          a0i[k] = fma((floatV)(c[0]), v0i, a0i[k]);
#endif
#if HAS90
          a9r[k] = fma((floatV)(c[HAS0 + 2 * NPAIR]), v9, a9r[k]);
          a9i[k] = fma((floatV)(c[HAS0 + 2 * NPAIR + 1]), v9, a9i[k]);
#endif
        }
      }
    }
#pragma unroll
    for (int k = 0; k < KR; ++k) {
      if (k >= cr) break;
#if HAS0
      PUT(sqrt(a0r[k] * a0r[k] + a0i[k] * a0i[k]), k, 0);
#endif
#if HAS90
      PUT(sqrt(a9r[k] * a9r[k] + a9i[k] * a9i[k]), k, HAS0 + 2 * NPAIR);
#endif
    }
  }
#endif
#pragma unroll
  for (int j = 0; j < NPAIR; ++j) {
    __global const float* qr = qp + (2 * j) * plane;
    __global const float* qi = qp + (2 * j + 1) * plane;
    floatV P[KR], Q[KR], U[KR], V[KR];
#pragma unroll
    for (int k = 0; k < KR; ++k) P[k] = Q[k] = U[k] = V[k] = (floatV)(0.0f);
#pragma unroll
    for (int i = 0; i < TAPS + cr - 1; ++i) {
      const floatV rr = vloadV(0, qr + i * stride), ri = vloadV(0, qi + i * stride);
#pragma unroll
      for (int k = 0; k < KR; ++k) {
        const int t = i - k;
        if (k < cr && t >= 0 && t < TAPS) {
          __constant float* c = taps + t * COLTAP + HAS0 + 2 * j;
          const floatV br = (floatV)(c[0]), bi = (floatV)(c[1]);
          P[k] = fma(br, rr, P[k]);
          Q[k] = fma(bi, ri, Q[k]);
          U[k] = fma(br, ri, U[k]);
          V[k] = fma(bi, rr, V[k]);
        }
      }
    }
#pragma unroll
    for (int k = 0; k < KR; ++k) {
      if (k >= cr) break;
      const floatV tr = P[k] - Q[k], ti = U[k] + V[k];   // theta
      const floatV dr = P[k] + Q[k], di = V[k] - U[k];   // pi - theta
      PUT(sqrt(tr * tr + ti * ti), k, HAS0 + 2 * j);
      PUT(sqrt(dr * dr + di * di), k, HAS0 + 2 * j + 1);
    }
  }
}
#endif

// One band: global (stride / VEC, ceil(nrows / KR)) for the output rows y = row0 + b, from the band's
// row planes (their row b is padded row row0 + b). Writes |C| of each filter into mag plane
// out_index[slot] (slots: theta 0, then pairs (t, pi - t), then theta pi/2).
__kernel COLS_ATTR void gabor_cols(__global const float* rows, const int stride, const int height,
                                   __constant float* taps, __constant int* out_index,
                                   __global float* mag, const int row0, const int nrows,
                                   const int plane_rows) {
#if GABOR_SUMS
  // global (stride / VEC, nrows / GBLOCK): block m of the band; mag holds `height` blocks a plane.
  {
    const int m = get_global_id(1), x = get_global_id(0) * VEC;
    if (x >= stride || (m + 1) * GBLOCK > nrows) return;
    const size_t pl = (size_t)stride * plane_rows;
    floatV sum[NOUT];
#pragma unroll
    for (int s = 0; s < NOUT; ++s) sum[s] = (floatV)(0.0f);
    int c = 0;
    for (; c + KR <= GBLOCK; c += KR)
      gabor_cols_block(rows + (size_t)(m * GBLOCK + c) * stride + x, stride, pl, taps, out_index, 0, 0, sum, KR);
    for (; c < GBLOCK; ++c)
      gabor_cols_block(rows + (size_t)(m * GBLOCK + c) * stride + x, stride, pl, taps, out_index, 0, 0, sum, 1);
    const int blk = row0 / GBLOCK + m;
#pragma unroll
    for (int s = 0; s < NOUT; ++s) vstoreV(sum[s], 0, mag + ((size_t)out_index[s] * height + blk) * stride + x);
    return;
  }
#else
#if KR > 1
  const int bk = get_global_id(1) * KR;
  if (get_global_id(0) * VEC >= stride || bk >= nrows) return;
  if (bk + KR <= nrows) {
    const size_t pl = (size_t)stride * plane_rows;
    gabor_cols_block(rows + (size_t)bk * stride + get_global_id(0) * VEC, stride, pl, taps, out_index,
                     mag + (size_t)(row0 + bk) * stride + get_global_id(0) * VEC, (size_t)stride * height, 0, KR);
    return;
  }
  // The last rows of a band that does not divide by KR: one at a time, as below.
  for (int b = bk; b < nrows; ++b) {
#else
  {
    const int b = get_global_id(1);
    if (get_global_id(0) * VEC >= stride || b >= nrows) return;
#endif
  const int x = get_global_id(0) * VEC;
  const int y = row0 + b;
  const size_t plane = (size_t)stride * plane_rows;
  __global const float* base = rows + (size_t)b * stride + x;
  // Plane pointers, fixed for the whole tap loop.
#if HAS0
  __global const float* q0r = base;
  __global const float* q0i = base + plane;
  __global const float* qp = base + 2 * plane;
#else
  __global const float* qp = base;
#endif
  __global const float* qr[NPAIR + 1];
  __global const float* qi[NPAIR + 1];
#pragma unroll
  for (int j = 0; j < NPAIR; ++j) {
    qr[j] = qp + (2 * j) * plane;
    qi[j] = qp + (2 * j + 1) * plane;
  }
#if HAS90
  __global const float* q9 = qp + (2 * NPAIR) * plane;
#endif
  floatV a0r = 0.0f, a0i = 0.0f, a9r = 0.0f, a9i = 0.0f;
  floatV P[NPAIR + 1], Q[NPAIR + 1], U[NPAIR + 1], V[NPAIR + 1];
#pragma unroll
  for (int j = 0; j < NPAIR; ++j) P[j] = Q[j] = U[j] = V[j] = (floatV)(0.0f);
  for (int t = 0; t < TAPS; ++t) {
    const int off = t * stride;
    __constant float* c = taps + t * COLTAP;
#if HAS0
    const float g0 = c[0];
    a0r = fma((floatV)(g0), vloadV(0, q0r + off), a0r);
    a0i = fma((floatV)(g0), vloadV(0, q0i + off), a0i);
#define QB 1
#else
#define QB 0
#endif
#pragma unroll
    for (int j = 0; j < NPAIR; ++j) {
      const floatV rr = vloadV(0, qr[j] + off), ri = vloadV(0, qi[j] + off);
      const floatV br = (floatV)(c[QB + 2 * j]), bi = (floatV)(c[QB + 2 * j + 1]);
      P[j] = fma(br, rr, P[j]);
      Q[j] = fma(bi, ri, Q[j]);
      U[j] = fma(br, ri, U[j]);
      V[j] = fma(bi, rr, V[j]);
    }
#if HAS90
    const floatV r9 = vloadV(0, q9 + off);
    a9r = fma((floatV)(c[QB + 2 * NPAIR]), r9, a9r);
    a9i = fma((floatV)(c[QB + 2 * NPAIR + 1]), r9, a9i);
#endif
  }
  const size_t out_plane = (size_t)stride * height;
  __global float* o = mag + (size_t)y * stride + x;
  int slot = 0;
#if HAS0
  vstoreV(sqrt(a0r * a0r + a0i * a0i), 0, o + out_index[slot++] * out_plane);
#endif
#pragma unroll
  for (int j = 0; j < NPAIR; ++j) {
    const floatV cr = P[j] - Q[j], ci = U[j] + V[j];   // theta
    const floatV dr = P[j] + Q[j], di = V[j] - U[j];   // pi - theta
    vstoreV(sqrt(cr * cr + ci * ci), 0, o + out_index[slot++] * out_plane);
    vstoreV(sqrt(dr * dr + di * di), 0, o + out_index[slot++] * out_plane);
  }
#if HAS90
  vstoreV(sqrt(a9r * a9r + a9i * a9i), 0, o + out_index[slot++] * out_plane);
#endif
  }
#endif  // GABOR_SUMS
}

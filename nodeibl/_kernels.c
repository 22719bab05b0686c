/* nodeibl._kernels: the compiled inner loops of the probe-size-bound resamplings (issue 10).
 *
 * Why C: CrossToCube on a real probe is one pass over every source pixel (`area`) or one gather per
 * texel (`bilinear`); numpy spends most of that time on temporaries and index arrays, not on the
 * arithmetic. Each function here does one row block or one face, releases the GIL, and is called
 * from a small thread pool by nodeibl/algo/kernels.py, which keeps the numpy implementations as the
 * references and the fallback when this module was not built.
 *
 * Conventions are not decided here: the face table (major axis, sign, s axis, s sign, t axis, t sign
 * per face) and the per-column / per-row index tables come from Python (cube_conventions.py,
 * pyramid._IndexTables), and every float32 operation that picks a texel is the same operation, in the
 * same order, as the numpy path (compile with -ffp-contract=off), so both put a pixel in the same texel.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <fenv.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

/* The hot loops are compiled twice on x86-64, for the baseline and for AVX2 (x86-64-v3), and the
 * loader picks one for the CPU it runs on (GNU ifunc): 1.4x on the area splat, same results
 * (-ffp-contract=off: no fused multiply-add in either). */
#if defined(__x86_64__) && defined(__GNUC__) && defined(__linux__)
#define HOT __attribute__((target_clones("default", "arch=x86-64-v3")))
#else
#define HOT
#endif

/* ------------------------------------------------------------------------------------------ atan2 */

/* atan(a) for a in [0, 1]: minimax-fitted odd polynomial, max error 1.0e-7 rad (float32 rounding). */
static inline float atan_unit(float a)
{
    const float s = a * a;
    float p = 0.002456716960296035f;
    p = p * s - 0.0144013287499547f;
    p = p * s + 0.039781179279088974f;
    p = p * s - 0.07234854251146317f;
    p = p * s + 0.1049894466996193f;
    p = p * s - 0.14161229133605957f;
    p = p * s + 0.19985906779766083f;
    p = p * s - 0.33332598209381104f;
    p = p * s + 0.9999998807907104f;
    return p * a;
}

/* atan2(y, x) with IEEE signed-zero semantics (atan2(+0, -0) = pi, as numpy's), branch-free so that
 * a loop of them vectorises. */
static inline float atan2_fast(float y, float x)
{
    const float ax = fabsf(x), ay = fabsf(y);
    const float hi = ax > ay ? ax : ay;
    const float lo = ax > ay ? ay : ax;
    const float a = lo / (hi > 0.0f ? hi : 1.0f); /* 0 / 0 is 0 here, and no branch */
    float r = atan_unit(a);
    r = ay > ax ? 1.57079632679489662f - r : r;
    r = signbit(x) ? 3.14159265358979324f - r : r;
    return copysignf(r, y);
}

/* --------------------------------------------------------------------------------- buffer helpers */

static int check_len(const Py_buffer *b, Py_ssize_t want, const char *what)
{
    if (b->len != want) {
        PyErr_Format(PyExc_ValueError, "%s: buffer has %zd bytes, expected %zd", what, b->len, want);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------------------- bilinear gather */

/* floor for |x| < 2^31 without a libm call (baseline x86-64 has no rounding instruction). */
static inline float floor_fast(float x)
{
    const float t = (float)(int)x;
    return t > x ? t - 1.0f : t;
}

/* Texel centres in [-1, 1], exactly antisymmetric about the face centre, as cube_conventions'. */
static inline float centre(Py_ssize_t i, Py_ssize_t n)
{
    const double step = 2.0 / (double)n;
    return (float)(0.5 * (((double)i + 0.5) * step - ((double)(n - 1 - i) + 0.5) * step));
}

/* Lat-long pixel coordinates (u w - 1/2, v h - 1/2) of the directions (x, y, z)[k], k < count. */
HOT static void latlong_coords(const float *restrict x, const float *restrict y, const float *restrict z,
                           Py_ssize_t count, float xscale, float xoff, float yscale,
                           float *restrict xs, float *restrict ys)
{
    for (Py_ssize_t k = 0; k < count; k++) {
        xs[k] = atan2_fast(x[k], -z[k]) * xscale + xoff;
        ys[k] = atan2_fast(sqrtf(x[k] * x[k] + z[k] * z[k]), y[k]) * yscale - 0.5f;
    }
}

/* Texels k0..k1 of a row at lat-long coordinates (xs, ys)[k]: GL's bilinear filter, u wrapping, v
 * clamped. Two loops: the taps' offsets and weights (vectorised), then the blends (with SSE2 all
 * channels at once: 4-float loads, so the last pixel of the image and the row's last texel, whose 4th
 * float belongs to a texel another thread writes, take the scalar path). The blend is the numpy
 * path's, operation for operation: top = a + (b - a) fx, bottom likewise, top + (bottom - top) fy. */
HOT static void gather_span(const float *restrict px, Py_ssize_t h, Py_ssize_t w, Py_ssize_t c,
                        const float *restrict xs, const float *restrict ys, Py_ssize_t k0, Py_ssize_t k1,
                        Py_ssize_t n, float *restrict o, int32_t *restrict off, float *restrict wt)
{
    const int32_t W = (int32_t)w, H = (int32_t)h, C = (int32_t)c;
    const Py_ssize_t m = k1 - k0;
    int32_t *oa = off, *ob = off + m, *oc = off + 2 * m, *od = off + 3 * m;
    float *fx = wt, *fy = wt + m;
    int32_t top_row = 0;
    for (Py_ssize_t i = 0; i < m; i++) {
        const float x = xs[k0 + i], y = ys[k0 + i];
        const float x0 = floor_fast(x), y0 = floor_fast(y);
        fx[i] = x - x0;
        const float v = y - y0;
        fy[i] = v < 0.0f ? 0.0f : (v > 1.0f ? 1.0f : v);
        int32_t ca = (int32_t)x0;
        ca = (ca < 0) | (ca > W - 1) ? W - 1 : ca;
        const int32_t cb = ca + 1 == W ? 0 : ca + 1;
        int32_t ra = (int32_t)y0, rb = ra + 1;
        ra = ra < 0 ? 0 : (ra > H - 1 ? H - 1 : ra);
        rb = rb < 0 ? 0 : (rb > H - 1 ? H - 1 : rb);
        oa[i] = (ra * W + ca) * C;
        ob[i] = (ra * W + cb) * C;
        oc[i] = (rb * W + ca) * C;
        od[i] = (rb * W + cb) * C;
        top_row = rb > top_row ? rb : top_row;
    }
    /* 4-float loads stay inside the image unless a tap is in its last row; the row's last texel's
     * 4th float belongs to a texel another thread writes */
    const Py_ssize_t fast = (c == 3 || c == 4) && top_row < H - 1 ? (k1 == n ? m - 1 : m) : 0;
    Py_ssize_t i = 0;
#ifdef __SSE2__
    for (; i < fast; i++) {
        float *q = o + (k0 + i) * c;
        const __m128 va = _mm_loadu_ps(px + oa[i]), vb = _mm_loadu_ps(px + ob[i]);
        const __m128 vc = _mm_loadu_ps(px + oc[i]), vd = _mm_loadu_ps(px + od[i]);
        const __m128 vx = _mm_set1_ps(fx[i]), vy = _mm_set1_ps(fy[i]);
        const __m128 top = _mm_add_ps(va, _mm_mul_ps(_mm_sub_ps(vb, va), vx));
        const __m128 bottom = _mm_add_ps(vc, _mm_mul_ps(_mm_sub_ps(vd, vc), vx));
        _mm_storeu_ps(q, _mm_add_ps(top, _mm_mul_ps(_mm_sub_ps(bottom, top), vy)));
    }
#endif
    for (; i < m; i++) {
        float *q = o + (k0 + i) * c;
        const float *pa = px + oa[i], *pb = px + ob[i], *pc = px + oc[i], *pd = px + od[i];
        for (Py_ssize_t ch = 0; ch < c; ch++) {
            const float top = pa[ch] + (pb[ch] - pa[ch]) * fx[i];
            const float bottom = pc[ch] + (pd[ch] - pc[ch]) * fx[i];
            q[ch] = top + (bottom - top) * fy[i];
        }
    }
}

/* Texels 0..n of a side-face row: the taps are a row part (rA, rB: row offsets, fy) shared by the
 * four side faces and a column part (cA, cB: column offsets, fx) fixed per face, so a texel costs
 * four adds, four loads and the blend (same operations as gather_span's); texels below `fast` take
 * the 4-float path. */
HOT static void blend_separable(const float *restrict px, Py_ssize_t c, const int32_t *restrict rA,
                                const int32_t *restrict rB, const float *restrict fy, const int32_t *restrict cA,
                                const int32_t *restrict cB, const float *restrict fx, Py_ssize_t n,
                                Py_ssize_t fast, float *restrict o)
{
    Py_ssize_t k = 0;
#ifdef __SSE2__
    for (; k < fast; k++) { /* 4-float loads and stores: see gather_span */
        const int32_t oa = rA[k] + cA[k], ob = rA[k] + cB[k], oc = rB[k] + cA[k], od = rB[k] + cB[k];
        const __m128 va = _mm_loadu_ps(px + oa), vb = _mm_loadu_ps(px + ob);
        const __m128 vc = _mm_loadu_ps(px + oc), vd = _mm_loadu_ps(px + od);
        const __m128 vx = _mm_set1_ps(fx[k]), vy = _mm_set1_ps(fy[k]);
        const __m128 top = _mm_add_ps(va, _mm_mul_ps(_mm_sub_ps(vb, va), vx));
        const __m128 bottom = _mm_add_ps(vc, _mm_mul_ps(_mm_sub_ps(vd, vc), vx));
        _mm_storeu_ps(o + k * c, _mm_add_ps(top, _mm_mul_ps(_mm_sub_ps(bottom, top), vy)));
    }
#endif
    for (; k < n; k++) {
        const int32_t oa = rA[k] + cA[k], ob = rA[k] + cB[k], oc = rB[k] + cA[k], od = rB[k] + cB[k];
        float *q = o + k * c;
        for (Py_ssize_t ch = 0; ch < c; ch++) {
            const float top = px[oa + ch] + (px[ob + ch] - px[oa + ch]) * fx[k];
            const float bottom = px[oc + ch] + (px[od + ch] - px[oc + ch]) * fx[k];
            q[ch] = top + (bottom - top) * fy[k];
        }
    }
}

#define SPAN 32    /* texels per span: the scratch of one span stays in L1 */
#define CAP_ROWS 8 /* cap rows gathered together, span by span: their taps share cache lines */

/* The row part of a side-face row's taps (blend_separable): v = atan2(sqrt(1 + sc^2), y), the two
 * rows' offsets (clamped at the poles) and the weight between them. */
HOT static int32_t side_row_taps(const float *restrict sc, Py_ssize_t n, float y, float yscale, int32_t H,
                                 int32_t stride, float *restrict fy, int32_t *restrict rA, int32_t *restrict rB)
{
    int32_t top_row = 0;
    for (Py_ssize_t k = 0; k < n; k++) {
        const float v = atan2_fast(sqrtf(1.0f + sc[k] * sc[k]), y) * yscale - 0.5f;
        const float v0 = floor_fast(v), t = v - v0;
        fy[k] = t < 0.0f ? 0.0f : (t > 1.0f ? 1.0f : t);
        int32_t ra = (int32_t)v0, rb = ra + 1;
        ra = ra < 0 ? 0 : (ra > H - 1 ? H - 1 : ra);
        rb = rb < 0 ? 0 : (rb > H - 1 ? H - 1 : rb);
        rA[k] = ra * stride;
        rB[k] = rb * stride;
        top_row = rb > top_row ? rb : top_row;
    }
    return top_row;
}

/* latlong_to_cube_bilinear(src, h, w, c, out, n, r0, r1, table)
 *
 * Rows r0..r1 of all six faces of `out` (6, n, n, c) float32 from the lat-long `src` (h, w, c)
 * float32: the direction through each texel centre, u = 1/2 + atan2(x, -z) / (2 pi),
 * v = atan2(sqrt(x^2 + z^2), y) / pi, then GL's bilinear filter at (u w - 1/2, v h - 1/2) with u
 * wrapping and v clamped: the same taps and weights as latlong_to_cube._latlong_to_cube_bilinear.
 * `table`: 36 ints, per face (major, sign, s axis, s sign, t axis, t sign). A face whose t axis is y
 * (the four sides) is separable: u depends on the column only and v is one row shared by all of them. */
static PyObject *latlong_to_cube_bilinear(PyObject *self, PyObject *args)
{
    Py_buffer src, out, table;
    Py_ssize_t h, w, c, n, r0, r1;
    if (!PyArg_ParseTuple(args, "y*nnnw*nnny*", &src, &h, &w, &c, &out, &n, &r0, &r1, &table))
        return NULL;
    PyObject *ret = NULL;
    float *buf = NULL;
    if (h < 1 || w < 1 || c < 1 || n < 1 || r0 < 0 || r1 > n || r0 > r1) {
        PyErr_SetString(PyExc_ValueError, "latlong_to_cube_bilinear: bad sizes");
        goto done;
    }
    if (check_len(&src, h * w * c * 4, "src") || check_len(&out, 6 * n * n * c * 4, "out") ||
        check_len(&table, 36 * sizeof(int32_t), "table"))
        goto done;
    const int32_t *ft = table.buf;
    for (int f = 0; f < 6; f++) {
        const int32_t *e = ft + 6 * f;
        if (e[0] < 0 || e[0] > 2 || e[2] < 0 || e[2] > 2 || e[4] < 0 || e[4] > 2 || e[0] == e[2] || e[0] == e[4] ||
            e[2] == e[4]) {
            PyErr_SetString(PyExc_ValueError, "latlong_to_cube_bilinear: bad face table");
            goto done;
        }
    }
    buf = malloc(sizeof(float) * (n * (22 + 2 * CAP_ROWS) + 6 * SPAN));
    if (!buf) {
        PyErr_NoMemory();
        goto done;
    }
    const float *px = src.buf;
    float *dst = out.buf;
    Py_BEGIN_ALLOW_THREADS
    float *sc = buf, *d[3] = {buf + n, buf + 2 * n, buf + 3 * n};
    float *cx = buf + 4 * n, *cy = cx + CAP_ROWS * n, *wt = cy + CAP_ROWS * n;
    int32_t *off = (int32_t *)(wt + 2 * SPAN); /* 4 * SPAN int32 (the size of float) */
    /* the side faces: per column of each (cA, cB, fx) x 4; per row (rA, rB, fy) */
    int32_t *cA = (int32_t *)(off + 4 * SPAN), *cB = cA + 4 * n, *rA = cB + 4 * n, *rB = rA + n;
    float *fxs = (float *)(rB + n), *fy = fxs + 4 * n;
    const int32_t W = (int32_t)w, H = (int32_t)h, C = (int32_t)c;
    const float xscale = (float)(w / (2.0 * 3.14159265358979323846)), xoff = (float)(w / 2.0 - 0.5);
    const float yscale = (float)(h / 3.14159265358979323846);
    /* Where neighbouring texels share the source's cache lines (up to ~1.5 source pixels a texel;
     * 2K -> 512 is 1), the taps walk short curved spans of many rows, which the hardware prefetchers
     * miss, so the loops ask for the next row's (sides) or span's (caps) lines ahead: 2K -> 512 1.3-1.4x
     * faster, the same texels; sparser taps (4K, 8K -> 512) gained nothing or lost ~5 %. */
    const int ahead = w <= 6 * n;
    for (Py_ssize_t k = 0; k < n; k++)
        sc[k] = centre(k, n);
    /* faces whose t axis is y (the sides): x and z depend on the column only, so u does (float64, as
     * the numpy side plan's), and v is one row for all of them */
    int slot[6], nsides = 0, tsign = 0;
    for (int f = 0; f < 6; f++) {
        const int32_t *e = ft + 6 * f;
        slot[f] = -1;
        if (e[4] != 1 || nsides == 4 || (tsign && e[5] != tsign))
            continue;
        tsign = e[5];
        const Py_ssize_t s0 = nsides * n;
        for (Py_ssize_t k = 0; k < n; k++) {
            const double step = 2.0 / (double)n;
            const double cs = 0.5 * (((double)k + 0.5) * step - ((double)(n - 1 - k) + 0.5) * step);
            double dd[3] = {0.0, 0.0, 0.0};
            dd[e[0]] = (double)e[1];
            dd[e[2]] = (double)e[3] * cs;
            const double x = atan2(dd[0], -dd[2]) * (w / (2.0 * 3.14159265358979323846)) + (w / 2.0 - 0.5);
            const double x0 = floor(x);
            int32_t ca = (int32_t)x0;
            if (ca < 0 || ca > W - 1) ca = W - 1;
            cA[s0 + k] = ca * C;
            cB[s0 + k] = (ca + 1 == W ? 0 : ca + 1) * C;
            fxs[s0 + k] = (float)(x - x0);
        }
        slot[f] = nsides++;
    }
    for (Py_ssize_t r = r0; r < r1 && nsides; r++) { /* the side faces, row by row */
        const float y = (float)tsign * centre(r, n); /* v = atan2(sqrt(1 + sc^2), t sign * tc) */
        const int32_t top_row = side_row_taps(sc, n, y, yscale, H, W * C, fy, rA, rB);
        if (ahead && r + 1 < r1) {
            /* the next face row reads one new source row per texel (above rA or below rB): asked for
             * now, a whole face row ahead, one hint per ~cache line (see `ahead`) */
            const int32_t last = (H - 1) * W * C;
            for (int f = 0; f < 6; f++)
                if (slot[f] >= 0) {
                    const Py_ssize_t s0 = slot[f] * n;
                    for (Py_ssize_t k = 0; k < n; k += 4) {
                        const int32_t up = rA[k] - W * C, down = rB[k] + W * C;
                        __builtin_prefetch(px + (up < 0 ? 0 : up) + cA[s0 + k]);
                        __builtin_prefetch(px + (down > last ? last : down) + cA[s0 + k]);
                    }
                }
        }
        const Py_ssize_t fast = (c == 3 || c == 4) && top_row < H - 1 ? n - 1 : 0;
        for (int f = 0; f < 6; f++)
            if (slot[f] >= 0) {
                const Py_ssize_t s0 = slot[f] * n;
                blend_separable(px, c, rA, rB, fy, cA + s0, cB + s0, fxs + s0, n, fast,
                                dst + ((f * n + r) * n) * c);
            }
    }
    for (int f = 0; f < 6; f++) { /* the others (the caps): CAP_ROWS rows at a time, span by span */
        const int32_t *e = ft + 6 * f;
        if (slot[f] >= 0)
            continue;
        for (Py_ssize_t rb = r0; rb < r1; rb += CAP_ROWS) {
            const Py_ssize_t re = rb + CAP_ROWS < r1 ? rb + CAP_ROWS : r1;
            for (Py_ssize_t r = rb; r < re; r++) {
                const float tc = centre(r, n);
                for (Py_ssize_t k = 0; k < n; k++) {
                    d[e[0]][k] = (float)e[1];
                    d[e[2]][k] = (float)e[3] * sc[k];
                    d[e[4]][k] = (float)e[5] * tc;
                }
                latlong_coords(d[0], d[1], d[2], n, xscale, xoff, yscale, cx + (r - rb) * n, cy + (r - rb) * n);
            }
            for (Py_ssize_t k = 0; k < n; k += SPAN)
                for (Py_ssize_t r = rb; r < re; r++) {
                    if (ahead) { /* the top-left taps of the next span's every second texel, and the row below */
                        const float *xs = cx + (r - rb) * n, *ys = cy + (r - rb) * n;
                        const Py_ssize_t e = k + 2 * SPAN < n ? k + 2 * SPAN : n;
                        for (Py_ssize_t i = k + SPAN; i < e; i += 2) {
                            int32_t col = (int32_t)xs[i], row = (int32_t)ys[i];
                            col = col < 0 ? 0 : (col > W - 1 ? W - 1 : col);
                            row = row < 0 ? 0 : (row > H - 2 ? H - 2 : row);
                            __builtin_prefetch(px + ((Py_ssize_t)row * W + col) * C);
                            __builtin_prefetch(px + ((Py_ssize_t)(row + 1) * W + col) * C);
                        }
                    }
                    gather_span(px, h, w, c, cx + (r - rb) * n, cy + (r - rb) * n, k, k + SPAN < n ? k + SPAN : n,
                                n, dst + ((f * n + r) * n) * c, off, wt);
                }
        }
    }
    feclearexcept(FE_ALL_EXCEPT); /* our loops' flags are not Python's (numpy reads them later) */
    Py_END_ALLOW_THREADS
    ret = Py_None;
    Py_INCREF(ret);
done:
    free(buf);
    PyBuffer_Release(&src);
    PyBuffer_Release(&out);
    PyBuffer_Release(&table);
    return ret;
}

/* ------------------------------------------------------------------------------------- area splat */

/* Adds pixels j0..j1 of one lat-long row (weight rw each) to the texels idx[j] (-1: not this face's):
 * runs of consecutive pixels in one texel are summed in float32 first, then added in float64.
 * simd_ok: a 4-float load at the row's last pixel stays inside the image (not the image's last row). */
static inline void accumulate_row(const float *restrict row, const int32_t *restrict idx, Py_ssize_t j0,
                                  Py_ssize_t j1, Py_ssize_t c, double rw, double *restrict tot, int simd_ok)
{
    Py_ssize_t j = j0;
    while (j < j1) {
        const int32_t t = idx[j];
        if (t < 0) {
            j++;
            continue;
        }
        const Py_ssize_t start = j;
        double *q = tot + (Py_ssize_t)t * (c + 1);
        if (c == 3 && simd_ok) {
#ifdef __SSE2__
            /* RGB plus the next pixel's R in one 4-float load; two sums so that adds overlap */
            __m128 a0 = _mm_setzero_ps(), a1 = _mm_setzero_ps();
            for (; j + 1 < j1 && idx[j] == t && idx[j + 1] == t; j += 2) {
                a0 = _mm_add_ps(a0, _mm_loadu_ps(row + j * 3));
                a1 = _mm_add_ps(a1, _mm_loadu_ps(row + j * 3 + 3));
            }
            if (j < j1 && idx[j] == t) {
                a0 = _mm_add_ps(a0, _mm_loadu_ps(row + j * 3));
                j++;
            }
            float s[4];
            _mm_storeu_ps(s, _mm_add_ps(a0, a1));
            q[1] += rw * (double)s[0];
            q[2] += rw * (double)s[1];
            q[3] += rw * (double)s[2];
#endif
        } else if (c == 3) {
            float s0 = 0.0f, s1 = 0.0f, s2 = 0.0f;
            for (; j < j1 && idx[j] == t; j++) {
                const float *p = row + j * 3;
                s0 += p[0];
                s1 += p[1];
                s2 += p[2];
            }
            q[1] += rw * (double)s0;
            q[2] += rw * (double)s1;
            q[3] += rw * (double)s2;
        } else {
            float sums[16] = {0.0f};
            for (; j < j1 && idx[j] == t; j++)
                for (Py_ssize_t ch = 0; ch < c; ch++)
                    sums[ch] += row[j * c + ch];
            for (Py_ssize_t ch = 0; ch < c; ch++)
                q[ch + 1] += rw * (double)sums[ch];
        }
        q[0] += rw * (double)(j - start);
    }
}

/* Everything splat_face's loop reads and writes (one face of one image). */
typedef struct {
    const float *px;
    Py_ssize_t h, w, c, n, face;
    const int32_t *rg;
    Py_ssize_t nranges;
    const int32_t *sb;
    const float *gg;
    const double *mm;
    const float *nna, *nnb;
    const double *ct, *tn, *rw;
    double m_min, m_max;
    double *tot;
    int32_t *idx;
    float *dst;
} SplatJob;

/* The splat of one face (see splat_face): returns the count of texels that got no pixel. */
HOT static Py_ssize_t splat_rows(const SplatJob *job)
{
    const float *px = job->px;
    const Py_ssize_t h = job->h, w = job->w, c = job->c, n = job->n, face = job->face, nranges = job->nranges;
    const int32_t *rg = job->rg, *sb = job->sb;
    const float *gg = job->gg, *nna = job->nna, *nnb = job->nnb;
    const double *mm = job->mm, *ct = job->ct, *tn = job->tn, *rw = job->rw;
    const double m_min = job->m_min, m_max = job->m_max;
    double *tot = job->tot;
    int32_t *idx = job->idx;
    float *dst = job->dst;
    Py_ssize_t empty = 0;
    const float half = (float)(n / 2.0), top = (float)(n - 1);
    const Py_ssize_t nn = n * n;
    const int32_t N = (int32_t)n, base = (int32_t)(face * nn);
    const int cap = face == 2 || face == 3;
    for (Py_ssize_t i = 0; i < h; i++) { /* row by row: the image is read as it lies in memory */
        const double cv = ct[i], acot = fabs(cv);
        const float *row = px + i * w * c;
        if (cap) {
            const int up = cv > 0;
            if (!(acot > m_min) || up != (face == 2))
                continue;
            const int all = acot >= m_max;
            const float t32 = (float)tn[i], tr = up ? t32 : -t32;
            for (Py_ssize_t j = 0; j < w; j++) {
                float cs = floor_fast(nna[j] * t32 + half), rs = floor_fast(nnb[j] * tr + half);
                cs = cs < 0.0f ? 0.0f : (cs > top ? top : cs);
                rs = rs < 0.0f ? 0.0f : (rs > top ? top : rs);
                const int32_t t = (int32_t)rs * N + (int32_t)cs;
                idx[j] = all || acot > mm[j] ? t : -1;
            }
            accumulate_row(row, idx, 0, w, c, rw[i], tot, i < h - 1);
        } else {
            if (!(acot < m_max))
                continue;
            const float negcot = (float)(-cv);
            for (Py_ssize_t k = 0; k < nranges; k++) {
                const Py_ssize_t j0 = rg[2 * k], j1 = rg[2 * k + 1];
                for (Py_ssize_t j = j0; j < j1; j++) {
                    float tv = gg[j] * negcot;
                    tv = tv + half;
                    tv = tv < 0.0f ? 0.0f : tv;
                    int32_t r = (int32_t)tv;
                    r = r > N - 1 ? N - 1 : r;
                    idx[j] = acot > mm[j] ? -1 : r * N + (sb[j] - base);
                }
                accumulate_row(row, idx, j0, j1, c, rw[i], tot, i < h - 1);
            }
        }
    }
    for (Py_ssize_t t = 0; t < nn; t++) {
        const double *q = tot + t * (c + 1);
        float *o = dst + t * c;
        if (q[0] > 0.0) {
            for (Py_ssize_t ch = 0; ch < c; ch++)
                o[ch] = (float)(q[ch + 1] / q[0]);
        } else {
            empty++;
            for (Py_ssize_t ch = 0; ch < c; ch++)
                o[ch] = NAN;
        }
    }
    return empty;
}

/* splat_face(src, h, w, c, n, face, out, col_ranges, side_base, g, m, na, nb, cot, tan, roww,
 *            m_min, m_max) -> number of texels that got no pixel (set to NaN in `out`)
 *
 * The exact `area` splat (pyramid.splat_latlong) into one face `out` (n, n, c) float32: every
 * lat-long pixel whose centre falls in this face, weighted by its row's solid angle `roww` (h,
 * float64), averaged per texel. Faces 0, 1, 4, 5 (sides) read the columns of `col_ranges` (int32
 * pairs [start, end): where the side face of a column is `face`); 2 (+Y) and 3 (-Y) read every column
 * of the rows that reach them. The texel of a pixel is pyramid._texel_index's, with its float32
 * operations in its order: side row = min(n-1, trunc(max(0, g[j] * (float)-cot[i] + n/2))), cap
 * (col, row) = floor(na[j] * tan + n/2), floor(nb[j] * (+-tan) + n/2) clipped; a pixel is on a cap
 * where |cot| > m[j], or everywhere in rows with |cot| >= m_max. A row's texel indices are computed
 * first (a loop that vectorises), then its runs are summed (accumulate_row). */
static PyObject *splat_face(PyObject *self, PyObject *args)
{
    Py_buffer src, out, ranges, side_base, g, m, na, nb, cot, tan_, roww;
    Py_ssize_t h, w, c, n, face;
    double m_min, m_max;
    if (!PyArg_ParseTuple(args, "y*nnnnnw*y*y*y*y*y*y*y*y*y*dd", &src, &h, &w, &c, &n, &face, &out, &ranges,
                          &side_base, &g, &m, &na, &nb, &cot, &tan_, &roww, &m_min, &m_max))
        return NULL;
    PyObject *ret = NULL;
    double *tot = NULL;
    int32_t *idx = NULL;
    Py_ssize_t empty = 0;
    if (h < 1 || w < 1 || c < 1 || c > 16 || n < 1 || face < 0 || face > 5) {
        PyErr_SetString(PyExc_ValueError, "splat_face: bad sizes or face");
        goto done;
    }
    if (check_len(&src, h * w * c * 4, "src") || check_len(&out, n * n * c * 4, "out") ||
        check_len(&side_base, w * 4, "side_base") || check_len(&g, w * 4, "g") || check_len(&m, w * 8, "m") ||
        check_len(&na, w * 4, "na") || check_len(&nb, w * 4, "nb") || check_len(&cot, h * 8, "cot") ||
        check_len(&tan_, h * 8, "tan") || check_len(&roww, h * 8, "roww") || ranges.len % 8)
        goto done;
    const Py_ssize_t nranges = ranges.len / 8;
    const int32_t *rg = ranges.buf;
    for (Py_ssize_t k = 0; k < nranges; k++) {
        if (rg[2 * k] < 0 || rg[2 * k + 1] > w || rg[2 * k] > rg[2 * k + 1]) {
            PyErr_SetString(PyExc_ValueError, "splat_face: column range outside the image");
            goto done;
        }
    }
    tot = calloc((size_t)(n * n * (c + 1)), sizeof(double));
    idx = malloc(sizeof(int32_t) * w);
    if (!tot || !idx) {
        PyErr_NoMemory();
        goto done;
    }
    const float *px = src.buf;
    const int32_t *sb = side_base.buf;
    const float *gg = g.buf, *nna = na.buf, *nnb = nb.buf;
    const double *mm = m.buf, *ct = cot.buf, *tn = tan_.buf, *rw = roww.buf;
    float *dst = out.buf;
    const SplatJob job = {px, h, w, c, n, face, rg, nranges, sb, gg, mm, nna, nnb, ct, tn, rw, m_min, m_max, tot, idx, dst};
    Py_BEGIN_ALLOW_THREADS
    empty = splat_rows(&job);
    feclearexcept(FE_ALL_EXCEPT); /* our loops' flags are not Python's (numpy reads them later) */
    Py_END_ALLOW_THREADS
    ret = PyLong_FromSsize_t(empty);
done:
    free(tot);
    free(idx);
    PyBuffer_Release(&src);
    PyBuffer_Release(&out);
    PyBuffer_Release(&ranges);
    PyBuffer_Release(&side_base);
    PyBuffer_Release(&g);
    PyBuffer_Release(&m);
    PyBuffer_Release(&na);
    PyBuffer_Release(&nb);
    PyBuffer_Release(&cot);
    PyBuffer_Release(&tan_);
    PyBuffer_Release(&roww);
    return ret;
}

/* --------------------------------------------------------------------------- median cut, pyramid */

HOT static void profile_rows(const float *restrict map, Py_ssize_t w, Py_ssize_t x0, Py_ssize_t y0, Py_ssize_t x1,
                             Py_ssize_t y1, int axis, double *restrict out)
{
    const Py_ssize_t nx = x1 - x0;
    if (axis == 0) {
        for (Py_ssize_t k = 0; k < nx; k++)
            out[k] = 0.0;
        for (Py_ssize_t y = y0; y < y1; y++) { /* row by row, in float64: numpy's order for axis 0 */
            const float *row = map + y * w + x0;
            for (Py_ssize_t k = 0; k < nx; k++)
                out[k] += (double)row[k];
        }
    } else {
        for (Py_ssize_t y = y0; y < y1; y++) {
            const float *row = map + y * w + x0;
            double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
            Py_ssize_t k = 0;
            for (; k + 3 < nx; k += 4) {
                a0 += (double)row[k];
                a1 += (double)row[k + 1];
                a2 += (double)row[k + 2];
                a3 += (double)row[k + 3];
            }
            for (; k < nx; k++)
                a0 += (double)row[k];
            out[y - y0] = (a0 + a1) + (a2 + a3);
        }
    }
}

/* region_profile(map, h, w, x0, y0, x1, y1, axis, out)
 *
 * MedianCut's profile of a region of the float32 energy map (h, w): per column sums over its rows
 * (axis 0, len x1 - x0) or per row sums over its columns (axis 1, len y1 - y0), in float64, into
 * `out` (float64). numpy's `map[y0:y1, x0:x1].sum(axis, dtype=float64)` without its casting buffers. */
static PyObject *region_profile(PyObject *self, PyObject *args)
{
    Py_buffer map, out;
    Py_ssize_t h, w, x0, y0, x1, y1, axis;
    if (!PyArg_ParseTuple(args, "y*nnnnnnnw*", &map, &h, &w, &x0, &y0, &x1, &y1, &axis, &out))
        return NULL;
    PyObject *ret = NULL;
    if (h < 1 || w < 1 || x0 < 0 || y0 < 0 || x1 > w || y1 > h || x0 >= x1 || y0 >= y1 || (axis != 0 && axis != 1)) {
        PyErr_SetString(PyExc_ValueError, "region_profile: bad region or axis");
        goto done;
    }
    if (check_len(&map, h * w * 4, "map") || check_len(&out, (axis == 0 ? x1 - x0 : y1 - y0) * 8, "out"))
        goto done;
    const float *m = map.buf;
    double *o = out.buf;
    Py_BEGIN_ALLOW_THREADS
    profile_rows(m, w, x0, y0, x1, y1, (int)axis, o);
    feclearexcept(FE_ALL_EXCEPT); /* our loops' flags are not Python's (numpy reads them later) */
    Py_END_ALLOW_THREADS
    ret = Py_None;
    Py_INCREF(ret);
done:
    PyBuffer_Release(&map);
    PyBuffer_Release(&out);
    return ret;
}

static inline __attribute__((always_inline)) void reduce_block_rows_(
    const float *restrict src, Py_ssize_t w, Py_ssize_t c, Py_ssize_t k, const float *restrict rw, Py_ssize_t r0,
    Py_ssize_t r1, float *restrict out, float *restrict acc)
{
    const Py_ssize_t wo = w / k, line = w * c;
    for (Py_ssize_t r = r0; r < r1; r++) {
        for (Py_ssize_t t = 0; t < line; t++)
            acc[t] = 0.0f;
        for (Py_ssize_t i = r * k; i < (r + 1) * k; i++) { /* weighted sum of the block's rows */
            const float *row = src + i * line;
            const float wi = rw[i];
            for (Py_ssize_t t = 0; t < line; t++)
                acc[t] += wi * row[t];
        }
        float *o = out + r * wo * c;
        for (Py_ssize_t q = 0; q < wo; q++) /* then the plain sum of the block's columns */
            for (Py_ssize_t ch = 0; ch < c; ch++) {
                float v = 0.0f;
                for (Py_ssize_t jj = 0; jj < k; jj++)
                    v += acc[(q * k + jj) * c + ch];
                o[q * c + ch] = v;
            }
    }
}

HOT static void reduce_block_rows(const float *restrict src, Py_ssize_t w, Py_ssize_t c, Py_ssize_t k,
                                  const float *restrict rw, Py_ssize_t r0, Py_ssize_t r1, float *restrict out,
                                  float *restrict acc)
{
    /* the overlay's usual factors with RGB, known to the compiler: its column sums unrolled (same order) */
    if (c == 3 && k == 4)
        reduce_block_rows_(src, w, 3, 4, rw, r0, r1, out, acc);
    else if (c == 3 && k == 8)
        reduce_block_rows_(src, w, 3, 8, rw, r0, r1, out, acc);
    else
        reduce_block_rows_(src, w, c, k, rw, r0, r1, out, acc);
}

/* reduce_latlong(src, h, w, c, k, rw, out, r0, r1)
 *
 * Rows r0..r1 of pyramid.reduce_latlong's level: out (h/k, w/k, c) float32 block means of src
 * (h, w, c) float32 with per-row weights rw (h, float32: a block's row solid angles normalised to
 * sum 1/k, so they include the 1/k column mean); one pass over the rows, float32 sums as numpy's
 * matmul path. */
static PyObject *reduce_latlong(PyObject *self, PyObject *args)
{
    Py_buffer src, rw, out;
    Py_ssize_t h, w, c, k, r0, r1;
    if (!PyArg_ParseTuple(args, "y*nnnny*w*nn", &src, &h, &w, &c, &k, &rw, &out, &r0, &r1))
        return NULL;
    PyObject *ret = NULL;
    float *acc = NULL;
    if (h < 1 || w < 1 || c < 1 || k < 1 || h % k || w % k || r0 < 0 || r1 > h / k || r0 > r1) {
        PyErr_SetString(PyExc_ValueError, "reduce_latlong: bad sizes");
        goto done;
    }
    if (check_len(&src, h * w * c * 4, "src") || check_len(&rw, h * 4, "rw") ||
        check_len(&out, (h / k) * (w / k) * c * 4, "out"))
        goto done;
    acc = malloc(sizeof(float) * w * c);
    if (!acc) {
        PyErr_NoMemory();
        goto done;
    }
    const float *sp = src.buf, *wp = rw.buf;
    float *op = out.buf;
    Py_BEGIN_ALLOW_THREADS
    reduce_block_rows(sp, w, c, k, wp, r0, r1, op, acc);
    feclearexcept(FE_ALL_EXCEPT); /* our loops' flags are not Python's (numpy reads them later) */
    Py_END_ALLOW_THREADS
    ret = Py_None;
    Py_INCREF(ret);
done:
    free(acc);
    PyBuffer_Release(&src);
    PyBuffer_Release(&rw);
    PyBuffer_Release(&out);
    return ret;
}

/* Whether every sample of a row is finite: x * 0 is NaN for a NaN or an infinity, and 0 otherwise. Sixteen
 * independent sums, so the loop vectorises (one running sum was a chain of dependent adds: half the
 * energy pass's time at 8K); any NaN reaches one of them and stays. */
static inline int row_finite(const float *restrict p, Py_ssize_t n)
{
    float acc[16] = {0.0f};
    Py_ssize_t t = 0;
    for (; t + 16 <= n; t += 16)
        for (int l = 0; l < 16; l++)
            acc[l] += p[t + l] * 0.0f;
    for (; t < n; t++)
        acc[0] += p[t] * 0.0f;
    float probe = 0.0f;
    for (int l = 0; l < 16; l++)
        probe += acc[l];
    return probe == probe;
}

HOT static Py_ssize_t energy_rows(const float *restrict src, Py_ssize_t w, Py_ssize_t c, const float *restrict dw,
                                  Py_ssize_t r0, Py_ssize_t r1, float *restrict out)
{
    Py_ssize_t bad = 0;
    for (Py_ssize_t i = r0; i < r1; i++) {
        const float *p = src + i * w * c;
        float *o = out + i * w;
        const float wi = dw[i];
        if (c == 3) { /* the same float ops as below, with a stride the compiler knows */
            for (Py_ssize_t j = 0; j < w; j++) {
                const float y = (p[j * 3] * 0.2125f + p[j * 3 + 1] * 0.7154f) + p[j * 3 + 2] * 0.0721f;
                o[j] = (y > 0.0f ? y : 0.0f) * wi;
            }
        } else if (c == 4) {
            for (Py_ssize_t j = 0; j < w; j++) {
                const float y = (p[j * 4] * 0.2125f + p[j * 4 + 1] * 0.7154f) + p[j * 4 + 2] * 0.0721f;
                o[j] = (y > 0.0f ? y : 0.0f) * wi;
            }
        } else {
            for (Py_ssize_t j = 0; j < w; j++) {
                const float y = (p[j * c] * 0.2125f + p[j * c + 1] * 0.7154f) + p[j * c + 2] * 0.0721f;
                o[j] = (y > 0.0f ? y : 0.0f) * wi;
            }
        }
        bad += !row_finite(p, w * c);
    }
    return bad;
}

/* energy_map(src, h, w, c, dw, out, r0, r1) -> the count of rows holding a NaN or infinite sample
 *
 * Rows r0..r1 of MedianCut's energy map: out (h, w) float32 = max(Y, 0) * dw[row], Y the Debevec 2005
 * luminance (0.2125 R + 0.7154 G + 0.0721 B, float32) of src (h, w, c >= 3) float32, dw (h) float32
 * the rows' solid angles: one pass instead of a product, a clamp, a scale and a finiteness check. */
static PyObject *energy_map(PyObject *self, PyObject *args)
{
    Py_buffer src, dw, out;
    Py_ssize_t h, w, c, r0, r1;
    if (!PyArg_ParseTuple(args, "y*nnny*w*nn", &src, &h, &w, &c, &dw, &out, &r0, &r1))
        return NULL;
    PyObject *ret = NULL;
    if (h < 1 || w < 1 || c < 3 || r0 < 0 || r1 > h || r0 > r1) {
        PyErr_SetString(PyExc_ValueError, "energy_map: bad sizes");
        goto done;
    }
    if (check_len(&src, h * w * c * 4, "src") || check_len(&dw, h * 4, "dw") || check_len(&out, h * w * 4, "out"))
        goto done;
    const float *sp = src.buf, *wp = dw.buf;
    float *op = out.buf;
    Py_ssize_t bad;
    Py_BEGIN_ALLOW_THREADS
    bad = energy_rows(sp, w, c, wp, r0, r1, op);
    feclearexcept(FE_ALL_EXCEPT); /* our loops' flags are not Python's (numpy reads them later) */
    Py_END_ALLOW_THREADS
    ret = PyLong_FromSsize_t(bad);
done:
    PyBuffer_Release(&src);
    PyBuffer_Release(&dw);
    PyBuffer_Release(&out);
    return ret;
}

/* region_sums_image's sums: each row's energies are made from its pixels into scratch (w floats) by
 * energy_rows' formula and dw32 (the same float32 values the map holds), so the pass reads the image only. */
HOT static void region_rows(const float *restrict img, Py_ssize_t w, Py_ssize_t c,
                            Py_ssize_t x0, Py_ssize_t y0, Py_ssize_t x1, Py_ssize_t y1, const float *restrict cols,
                            const double *restrict dw, const double *restrict sin_t, const double *restrict cos_t,
                            double *restrict out, const float *restrict dw32, float *scratch)
{
    double v0 = 0.0, v1 = 0.0, v2 = 0.0, tot = 0.0, col[16] = {0.0};
    float rowc[16];
    for (Py_ssize_t y = y0; y < y1; y++) {
        const float *p = img + y * w * c, *e = scratch;
        const float wi = dw32[y];
        for (Py_ssize_t x = x0; x < x1; x++) {
            const float l = (p[x * c] * 0.2125f + p[x * c + 1] * 0.7154f) + p[x * c + 2] * 0.0721f;
            scratch[x] = (l > 0.0f ? l : 0.0f) * wi;
        }
        float a0 = 0.0f, a1 = 0.0f, b0 = 0.0f, b1 = 0.0f, t0 = 0.0f, t1 = 0.0f;
        Py_ssize_t x = x0;
        for (; x + 1 < x1; x += 2) { /* sum E (sin phi, -cos phi, 1) along the row, two pixels a step */
            a0 += e[x] * cols[3 * x];
            b0 += e[x] * cols[3 * x + 1];
            t0 += e[x];
            a1 += e[x + 1] * cols[3 * x + 3];
            b1 += e[x + 1] * cols[3 * x + 4];
            t1 += e[x + 1];
        }
        if (x < x1) {
            a0 += e[x] * cols[3 * x];
            b0 += e[x] * cols[3 * x + 1];
            t0 += e[x];
        }
        const float a = a0 + a1, b = b0 + b1, t = t0 + t1;
        if (c == 3) {
            float r0 = 0.0f, g0 = 0.0f, q0 = 0.0f, r1 = 0.0f, g1 = 0.0f, q1 = 0.0f;
            for (x = x0; x + 1 < x1; x += 2) {
                r0 += p[3 * x];
                g0 += p[3 * x + 1];
                q0 += p[3 * x + 2];
                r1 += p[3 * x + 3];
                g1 += p[3 * x + 4];
                q1 += p[3 * x + 5];
            }
            if (x < x1) {
                r0 += p[3 * x];
                g0 += p[3 * x + 1];
                q0 += p[3 * x + 2];
            }
            rowc[0] = r0 + r1;
            rowc[1] = g0 + g1;
            rowc[2] = q0 + q1;
        } else {
            for (Py_ssize_t ch = 0; ch < c; ch++)
                rowc[ch] = 0.0f;
            for (x = x0; x < x1; x++)
                for (Py_ssize_t ch = 0; ch < c; ch++)
                    rowc[ch] += p[x * c + ch];
        }
        v0 += sin_t[y] * (double)a;
        v1 += cos_t[y] * (double)t;
        v2 += sin_t[y] * (double)b;
        tot += (double)t;
        for (Py_ssize_t ch = 0; ch < c; ch++)
            col[ch] += dw[y] * (double)rowc[ch];
    }
    out[0] = v0;
    out[1] = v1;
    out[2] = v2;
    out[3] = tot;
    for (Py_ssize_t ch = 0; ch < c; ch++)
        out[4 + ch] = col[ch];
}

/* region_sums_image(img, h, w, c, x0, y0, x1, y1, cols, dw32, dw, sin_t, cos_t, out)
 *
 * MedianCut's light of one region (x0, y0, x1, y1) in one pass over its pixels: out (4 + c, float64)
 * = the unnormalised direction (sum E sin(theta) sin(phi), sum E cos(theta), sum E sin(theta)
 * (-cos(phi))), the energy sum E, and the colour sum L dw per channel. Each row's energies E are made
 * from its pixels with energy_rows' formula (dw32 (h) float32: the rows' solid angles as energy_map
 * takes them), so the sums are those over the energy map bit for bit, reading the image only. */
static PyObject *region_sums_image(PyObject *self, PyObject *args)
{
    Py_buffer img, cols, dw32, dw, st, ct, out;
    Py_ssize_t h, w, c, x0, y0, x1, y1;
    if (!PyArg_ParseTuple(args, "y*nnnnnnny*y*y*y*y*w*", &img, &h, &w, &c, &x0, &y0, &x1, &y1, &cols, &dw32, &dw,
                          &st, &ct, &out))
        return NULL;
    PyObject *ret = NULL;
    float *scratch = NULL;
    if (h < 1 || w < 1 || c < 3 || c > 16 || x0 < 0 || y0 < 0 || x1 > w || y1 > h || x0 >= x1 || y0 >= y1) {
        PyErr_SetString(PyExc_ValueError, "region_sums_image: bad sizes or region");
        goto done;
    }
    if (check_len(&img, h * w * c * 4, "img") || check_len(&cols, w * 3 * 4, "cols") ||
        check_len(&dw32, h * 4, "dw32") || check_len(&dw, h * 8, "dw") || check_len(&st, h * 8, "sin_t") ||
        check_len(&ct, h * 8, "cos_t") || check_len(&out, (4 + c) * 8, "out"))
        goto done;
    scratch = malloc(sizeof(float) * w);
    if (!scratch) {
        PyErr_NoMemory();
        goto done;
    }
    const float *ip = img.buf, *cp = cols.buf, *fp = dw32.buf;
    const double *dp = dw.buf, *sp = st.buf, *tp = ct.buf;
    double *op = out.buf;
    Py_BEGIN_ALLOW_THREADS
    region_rows(ip, w, c, x0, y0, x1, y1, cp, dp, sp, tp, op, fp, scratch);
    feclearexcept(FE_ALL_EXCEPT); /* our loops' flags are not Python's (numpy reads them later) */
    Py_END_ALLOW_THREADS
    ret = Py_None;
    Py_INCREF(ret);
done:
    free(scratch);
    PyBuffer_Release(&img);
    PyBuffer_Release(&cols);
    PyBuffer_Release(&dw32);
    PyBuffer_Release(&dw);
    PyBuffer_Release(&st);
    PyBuffer_Release(&ct);
    PyBuffer_Release(&out);
    return ret;
}

/* One row of blocks of MedianCut's lights table: for each b x b block of the map rows y0..y0 + b, per column x
 * of the block the float32 sums over its rows of sin(theta) E, cos(theta) E, E and dw L per channel
 * (elementwise along a block's row: they vectorise, and a block's accumulators stay in L1; float32 as the
 * row sums of region_rows), then in float64 the block's region_rows sums: sum sin(phi) A, sum C,
 * sum -cos(phi) A, sum T and sum L, i.e. (sum E sin t sin p, sum E cos t, sum E sin t (-cos p), sum E,
 * sum L dw). acc holds (3 + c) * b floats (or more). */
static inline __attribute__((always_inline)) void block_rows_(
    const float *restrict src, const float *restrict energy, Py_ssize_t w, Py_ssize_t c, Py_ssize_t b, Py_ssize_t y0,
    const double *restrict sphi, const double *restrict mcphi, const double *restrict st, const double *restrict ct,
    const double *restrict dw, double *restrict acc, double *restrict table)
{
    float *restrict a = (float *)acc, *restrict cc = a + b, *restrict t = a + 2 * b, *restrict l = a + 3 * b;
    const Py_ssize_t bc = b * c;
    for (Py_ssize_t q = 0; q < w / b; q++) {
        const Py_ssize_t x0 = q * b;
        for (Py_ssize_t x = 0; x < 3 * b + bc; x++)
            a[x] = 0.0f;
        for (Py_ssize_t y = y0; y < y0 + b; y++) {
            const float *e = energy + y * w + x0, *p = src + (y * w + x0) * c;
            const float s = (float)st[y], co = (float)ct[y], d = (float)dw[y];
            for (Py_ssize_t x = 0; x < b; x++) {
                const float ev = e[x];
                a[x] += s * ev;
                cc[x] += co * ev;
                t[x] += ev;
            }
            for (Py_ssize_t k = 0; k < bc; k++)
                l[k] += d * p[k];
        }
        double v0 = 0.0, v1 = 0.0, v2 = 0.0, tot = 0.0, col[16] = {0.0};
        for (Py_ssize_t x = 0; x < b; x++) {
            v0 += sphi[x0 + x] * (double)a[x];
            v1 += (double)cc[x];
            v2 += mcphi[x0 + x] * (double)a[x];
            tot += (double)t[x];
            for (Py_ssize_t ch = 0; ch < c; ch++)
                col[ch] += (double)l[x * c + ch];
        }
        double *o = table + q * (4 + c);
        o[0] = v0;
        o[1] = v1;
        o[2] = v2;
        o[3] = tot;
        for (Py_ssize_t ch = 0; ch < c; ch++)
            o[4 + ch] = col[ch];
    }
}

HOT static void block_rows(const float *restrict src, const float *restrict energy, Py_ssize_t w, Py_ssize_t c,
                           Py_ssize_t b, Py_ssize_t y0, const double *restrict sphi, const double *restrict mcphi,
                           const double *restrict st, const double *restrict ct, const double *restrict dw,
                           double *restrict acc, double *restrict table)
{
    if (b == 16 && c == 3) /* the sizes MedianCut uses, known to the compiler: its loops unrolled */
        block_rows_(src, energy, w, 3, 16, y0, sphi, mcphi, st, ct, dw, acc, table);
    else
        block_rows_(src, energy, w, c, b, y0, sphi, mcphi, st, ct, dw, acc, table);
}

/* energy_pass(src, h, w, c, dw, out, k, rw, level, b, colgeo, rowgeo, table, r0, r1)
 *     -> the count of rows holding a NaN or infinite sample
 *
 * MedianCut's one read of the probe, a band of rows r0..r1 at a time, in chunks of lcm(k, b) rows while they
 * are in cache: energy_map's rows into out (h, w) float32; with k > 0, reduce_latlong's k-level (the overlay's
 * display copy) into level (h/k, w/k, c) with row weights rw (h, float32); with b > 0, the lights table
 * (h/b, w/b, 4 + c) float64 of block_rows, colgeo (2, w) = sin(phi), -cos(phi) and rowgeo (3, h) = sin(theta),
 * cos(theta), the row solid angle, all float64 (rows and columns past the last whole block are left out).
 * r0 and r1 are multiples of the chunk (or r1 = h). The energies and the level are those of energy_map and
 * reduce_latlong bit for bit (the same functions). */
static PyObject *energy_pass(PyObject *self, PyObject *args)
{
    Py_buffer src, dw, out, rw, level, colgeo, rowgeo, table;
    Py_ssize_t h, w, c, k, b, r0, r1;
    if (!PyArg_ParseTuple(args, "y*nnny*w*ny*w*ny*y*w*nn", &src, &h, &w, &c, &dw, &out, &k, &rw, &level, &b, &colgeo,
                          &rowgeo, &table, &r0, &r1))
        return NULL;
    PyObject *ret = NULL;
    float *racc = NULL;
    double *bacc = NULL;
    const Py_ssize_t kk = k > 0 ? k : 1, bb = b > 0 ? b : 1;
    Py_ssize_t g = kk, m = bb; /* chunk = lcm(k, b) */
    while (m) {
        const Py_ssize_t r = g % m;
        g = m;
        m = r;
    }
    const Py_ssize_t chunk = kk / g * bb;
    if (h < 1 || w < 1 || c < 3 || c > 16 || k < 0 || b < 0 || (k && (h % k || w % k)) || r0 < 0 || r1 > h ||
        r0 > r1 || r0 % chunk || (r1 % chunk && r1 != h)) {
        PyErr_SetString(PyExc_ValueError, "energy_pass: bad sizes");
        goto done;
    }
    if (check_len(&src, h * w * c * 4, "src") || check_len(&dw, h * 4, "dw") || check_len(&out, h * w * 4, "out") ||
        (k && (check_len(&rw, h * 4, "rw") || check_len(&level, (h / kk) * (w / kk) * c * 4, "level"))) ||
        (b && (check_len(&colgeo, 2 * w * 8, "colgeo") || check_len(&rowgeo, 3 * h * 8, "rowgeo") ||
               check_len(&table, (h / bb) * (w / bb) * (4 + c) * 8, "table"))))
        goto done;
    racc = k ? malloc(sizeof(float) * w * c) : NULL;
    bacc = b ? malloc(sizeof(double) * (3 + c) * b) : NULL;
    if ((k && !racc) || (b && !bacc)) {
        PyErr_NoMemory();
        goto done;
    }
    const float *sp = src.buf, *wp = dw.buf, *rp = k ? rw.buf : NULL;
    const double *cg = b ? colgeo.buf : NULL, *rg = b ? rowgeo.buf : NULL;
    float *op = out.buf, *lp = k ? level.buf : NULL;
    double *tp = b ? table.buf : NULL;
    Py_ssize_t bad = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t y = r0; y < r1; y += chunk) {
        const Py_ssize_t y1 = y + chunk < r1 ? y + chunk : r1;
        bad += energy_rows(sp, w, c, wp, y, y1, op);
        for (Py_ssize_t q = y / bb; b && (q + 1) * b <= y1; q++) /* while the energies are in cache */
            block_rows(sp, op, w, c, b, q * b, cg, cg + w, rg, rg + h, rg + 2 * h, bacc, tp + q * (w / b) * (4 + c));
        if (k)
            reduce_block_rows(sp, w, c, k, rp, y / k, y1 / k, lp, racc);
    }
    feclearexcept(FE_ALL_EXCEPT); /* our loops' flags are not Python's (numpy reads them later) */
    Py_END_ALLOW_THREADS
    ret = PyLong_FromSsize_t(bad);
done:
    free(racc);
    free(bacc);
    PyBuffer_Release(&src);
    PyBuffer_Release(&dw);
    PyBuffer_Release(&out);
    PyBuffer_Release(&rw);
    PyBuffer_Release(&level);
    PyBuffer_Release(&colgeo);
    PyBuffer_Release(&rowgeo);
    PyBuffer_Release(&table);
    return ret;
}

static PyMethodDef methods[] = {
    {"latlong_to_cube_bilinear", latlong_to_cube_bilinear, METH_VARARGS,
     "Rows r0..r1 of all six faces: bilinear lat-long lookups at the texel centres."},
    {"splat_face", splat_face, METH_VARARGS,
     "One face of the exact area splat of a lat-long; returns the count of texels that got no pixel."},
    {"region_profile", region_profile, METH_VARARGS, "Per column or per row float64 sums of a region of a map."},
    {"reduce_latlong", reduce_latlong, METH_VARARGS, "Rows of a solid-angle-weighted k x k block reduction."},
    {"energy_map", energy_map, METH_VARARGS, "Rows of MedianCut's energy map: max(luminance, 0) x solid angle."},
    {"region_sums_image", region_sums_image, METH_VARARGS,
     "One MedianCut region's direction, energy and colour sums, its energies made from the pixels."},
    {"energy_pass", energy_pass, METH_VARARGS,
     "Rows of MedianCut's energy map, of a block-reduced level and of its lights table, one read of the probe."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels",
                                    "Compiled inner loops of CrossToCube (see nodeibl/algo/kernels.py).", -1,
                                    methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }

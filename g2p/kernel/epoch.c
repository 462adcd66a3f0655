/* One training epoch of K inverse maps (g2p.training): every minibatch of every map, gathered
 * from the map's pool by its shuffle, forward, backward and its Adam step, fused in one pass.
 *
 * The arithmetic is defined by this source alone: every multiply-add is an explicit fma, no
 * contraction or reassociation is allowed (-ffp-contract=off, no fast-math), sums over samples
 * run in LANES interleaved partial sums added in a fixed tree, and exp is the polynomial below.
 * The results are therefore the same whichever instructions the compiler picks, on any CPU.
 * Compiled once per source and flags by g2p.kernel, with REAL float (this file) or double
 * (-DG2P_DOUBLE). */
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#if defined(__FMA__) && defined(__AVX__)
#include <immintrin.h>
#endif

/* the map's inputs and outputs, given by the build (g2p.inverse_map.N_IN, N_OUT) */
#ifndef N_IN
#error "build with -DN_IN=<inputs> -DN_OUT=<outputs>"
#endif
#define LANES 8
#define UNROLL _Pragma("GCC unroll 16") /* the loops over inputs, outputs, lanes and coefficients */
#define ROWS (N_IN + N_OUT)

#ifdef G2P_DOUBLE
typedef double real;
typedef int64_t bits_t;
#define FMA fma
#define SQRT sqrt
#define EXP_HI 709.0
#define EXP_LO -708.0
#define LOG2E 1.4426950408889634
#define LN2_HI 6.93147180369123816490e-01
#define LN2_LO 1.90821492927058770002e-10
#define ROUNDER 6755399441055744.0 /* 1.5 * 2^52: adding and subtracting it rounds to an integer */
#define MANT 52
#define BIAS 1023
#else
typedef float real;
typedef int32_t bits_t;
#define FMA fmaf
#define SQRT sqrtf
#define EXP_HI 88.3f
#define EXP_LO -87.3f
#define LOG2E 1.44269504088896341f
#define LN2_HI 0.693359375f
#define LN2_LO -2.12194440e-4f
#define ROUNDER 12582912.0f /* 1.5 * 2^23 */
#define MANT 23
#define BIAS 127
#endif

typedef real vec __attribute__((vector_size(LANES * sizeof(real))));
typedef bits_t ivec __attribute__((vector_size(LANES * sizeof(real))));

static inline vec splat(real w) {
    vec r;
    UNROLL
    for (int l = 0; l < LANES; l++) r[l] = w;
    return r;
}

/* A lane's fma is the same correctly rounded value whether the vector instruction or the C function
 * computes it. GCC 12 compiled some of the per-lane loops below into scalar fma instructions (117
 * of them in the float build, the training 1.1-1.3 x slower), so with AVX2 and FMA each vector
 * multiply-add is the vector instruction itself. */
#if defined(__FMA__) && defined(__AVX__)
#ifdef G2P_DOUBLE /* LANES doubles: two 4-lane registers (the __m256 types may alias any data) */
static inline vec vfma(vec a, vec b, vec c) {
    __m256d r[2];
    for (int h = 0; h < 2; h++)
        r[h] = _mm256_fmadd_pd(((__m256d *)&a)[h], ((__m256d *)&b)[h], ((__m256d *)&c)[h]);
    return *(vec *)r;
}
#else
static inline vec vfma(vec a, vec b, vec c) { return (vec)_mm256_fmadd_ps((__m256)a, (__m256)b, (__m256)c); }
#endif
#else
static inline vec vfma(vec a, vec b, vec c) { /* each lane's fused multiply-add */
    vec r;
    UNROLL
    for (int l = 0; l < LANES; l++) r[l] = FMA(a[l], b[l], c[l]);
    return r;
}
#endif

static inline vec vselect(ivec mask, vec a, vec b) { return (vec)(((ivec)a & mask) | ((ivec)b & ~mask)); }

static inline real lane_sum(vec a) {
    return ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
}

/* e^x: x = n ln2 + r with |r| <= ln2 / 2, e^r by its polynomial, 2^n by the exponent bits. */
static inline vec vexp(vec x) {
    x = vselect(x > splat(EXP_HI), splat(EXP_HI), x);
    x = vselect(x < splat(EXP_LO), splat(EXP_LO), x); /* NaN passes through both */
    vec n = (x * LOG2E + ROUNDER) - ROUNDER;
    vec r = vfma(n, splat(-LN2_HI), x);
    r = vfma(n, splat(-LN2_LO), r);
#ifdef G2P_DOUBLE
    /* Taylor to degree 13: the truncation is below 1e-17 on |r| <= ln2 / 2 */
    static const real c[] = {1.0 / 6227020800.0, 1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0,
                             1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0,
                             1.0 / 6.0, 0.5, 1.0, 1.0};
    vec p = splat(c[0]);
    UNROLL
    for (int k = 1; k < 14; k++) p = vfma(p, r, splat(c[k]));
#else
    /* Cephes' expf polynomial */
    static const real c[] = {1.9875691500e-4f, 1.3981999507e-3f, 8.3334519073e-3f, 4.1665795894e-2f,
                             1.6666665459e-1f, 5.0000001201e-1f};
    vec p = splat(c[0]);
    UNROLL
    for (int k = 1; k < 6; k++) p = vfma(p, r, splat(c[k]));
    p = vfma(p * r, r, r) + 1;
#endif
    ivec e = (__builtin_convertvector(n, ivec) + BIAS) << MANT;
    return p * (vec)e;
}

/* One Adam step of one map on the minibatch X (N_IN rows), Y (N_OUT rows) of `size` samples in
 * nv vectors of LANES columns (past `size`, X and Y are 0). P: the map's weights as one row
 * W1 | b1 | W2 | b2, i.e. layer 1 (N_IN + 1, H) with the bias last, layer 2 (H + 1, N_OUT).
 * c: 1 / batch size, Adam's (1 - beta1), (1 - beta2), -lr_t. */
static void step(int H, int nv, int size, const vec *X, const vec *Y, vec *Hd, vec *R, real *g,
                 real *P, real *m, real *v, const real *decay, int D, const real c[4], real eps,
                 real *acc_sq, real *acc_l2) {
    const real *W1 = P, *W2 = P + (N_IN + 1) * H;
    vec lane;
    UNROLL
    for (int l = 0; l < LANES; l++) lane[l] = l;
    /* forward, LANES samples at a time: layer 1, the logistic units, layer 2, the residuals
     * (prediction - target; 0 past the batch's samples) */
    for (int j = 0; j < H; j++) {
        vec w[N_IN], u[N_OUT];
        UNROLL
        for (int i = 0; i < N_IN; i++) w[i] = splat(W1[i * H + j]);
        UNROLL
        for (int k = 0; k < N_OUT; k++) u[k] = splat(W2[j * N_OUT + k]);
        const vec bj = splat(W1[N_IN * H + j]);
        for (int q = 0; q < nv; q++) {
            vec z = X[q] * w[0];
            UNROLL
            for (int i = 1; i < N_IN; i++) z = vfma(w[i], X[i * nv + q], z);
            vec h = 1 / (1 + vexp(-(z + bj)));
            Hd[j * nv + q] = h;
            UNROLL
            for (int k = 0; k < N_OUT; k++) R[k * nv + q] = j ? vfma(u[k], h, R[k * nv + q]) : h * u[k];
        }
    }
    vec sq = splat(0);
    for (int q = 0; q < nv; q++) {
        ivec in = lane < splat((real)(size - q * LANES));
        UNROLL
        for (int k = 0; k < N_OUT; k++) {
            vec r = vselect(in, (R[k * nv + q] + W2[H * N_OUT + k]) - Y[k * nv + q], splat(0));
            R[k * nv + q] = r;
            sq = vfma(r, r, sq);
        }
    }
    *acc_sq += lane_sum(sq);
    /* backward: each hidden unit's delta and its gradient rows in one pass over the samples;
     * the bias rows of the gradients are the plain sums (their input is 1) */
    vec rs[N_OUT];
    UNROLL
    for (int k = 0; k < N_OUT; k++) rs[k] = splat(0);
    for (int q = 0; q < nv; q++)
        UNROLL
        for (int k = 0; k < N_OUT; k++) rs[k] += R[k * nv + q];
    UNROLL
    for (int k = 0; k < N_OUT; k++) g[(N_IN + 1) * H + H * N_OUT + k] = lane_sum(rs[k]);
    for (int j = 0; j < H; j++) {
        const vec *h = Hd + j * nv;
        vec u[N_OUT], a[N_IN + 1], b[N_OUT];
        UNROLL
        for (int k = 0; k < N_OUT; k++) u[k] = splat(W2[j * N_OUT + k]), b[k] = splat(0);
        UNROLL
        for (int i = 0; i <= N_IN; i++) a[i] = splat(0);
        for (int q = 0; q < nv; q++) {
            const vec hs = h[q];
            vec t = u[0] * R[q];
            UNROLL
            for (int k = 1; k < N_OUT; k++) t = vfma(u[k], R[k * nv + q], t);
            vec d = t * hs;
            d = vfma(-d, hs, d); /* delta * h * (1 - h) */
            UNROLL
            for (int i = 0; i < N_IN; i++) a[i] = vfma(X[i * nv + q], d, a[i]);
            a[N_IN] += d;
            UNROLL
            for (int k = 0; k < N_OUT; k++) b[k] = vfma(hs, R[k * nv + q], b[k]);
        }
        UNROLL
        for (int i = 0; i <= N_IN; i++) g[i * H + j] = lane_sum(a[i]);
        UNROLL
        for (int k = 0; k < N_OUT; k++) g[(N_IN + 1) * H + j * N_OUT + k] = lane_sum(b[k]);
    }
    /* L2 on the weights (decay is 0 on biases), scikit-learn's mean over the batch, Adam */
    real l2 = 0;
    for (int q = 0; q < D; q++) {
        const real wa = P[q] * decay[q];
        l2 = FMA(P[q], wa, l2);
        g[q] = (g[q] + wa) * c[0];
    }
    *acc_l2 += l2;
    for (int q = 0; q < D; q++) {
        m[q] = FMA(c[1], g[q] - m[q], m[q]);
        v[q] = FMA(c[2], g[q] * g[q] - v[q], v[q]);
        P[q] = FMA(c[3], m[q] / (SQRT(v[q]) + eps), P[q]);
    }
}

/* One epoch of the maps rows[a] (a < ka), their weight rows P[act[a]] (and m, v) of width D.
 * Map a has n[a] samples in ROWS rows (N_IN inputs, N_OUT targets), each contiguous, at rows[ROWS a..];
 * perm[a] (n[a] indices) is its epoch's order; its minibatches of b samples run in order, the
 * last one short. coef (steps, 4, ka): step j's coefficients of map a. acc_sq, acc_l2 (ka): the
 * epoch's sums of squared residuals and of the L2 terms. Returns 0, -1 without memory, -2 for a
 * batch too large for int indices (the caller passes min(b, max n)). */
int g2p_epoch(int64_t ka, int64_t b, int64_t H, int64_t D, const int64_t *n,
              const int64_t *const *perm, const real *const *rows, const int64_t *act,
              real *P, real *m, real *v, const real *decay, const real *coef, real eps,
              real *acc_sq, real *acc_l2) {
    if (b < 1 || H < 1 || (b + LANES - 1) / LANES > INT_MAX / (H + ROWS + N_OUT + 1)) return -2; /* int indices */
    const int nv = (int)((b + LANES - 1) / LANES);
    /* X, Y, the hidden units and the residuals in vectors, then the gradient's D values (whole vectors) */
    vec *work = aligned_alloc(sizeof(vec), sizeof(vec) * ((size_t)nv * (N_IN + N_OUT + H + N_OUT) + (D + LANES - 1) / LANES));
    if (!work) return -1;
    vec *X = work, *Y = X + N_IN * nv, *Hd = Y + N_OUT * nv, *R = Hd + H * nv;
    real *g = (real *)(R + N_OUT * nv);
    for (int64_t a = 0; a < ka; a++) {
        const int64_t row = act[a];
        real *Pa = P + row * D, *ma = m + row * D, *va = v + row * D;
        const int64_t *order = perm[a];
        const real *const *src = rows + ROWS * a;
        acc_sq[a] = 0;
        acc_l2[a] = 0;
        for (int64_t j = 0; j * b < n[a]; j++) {
            const int size = (int)(n[a] - j * b < b ? n[a] - j * b : b);
            const int64_t *idx = order + j * b;
            for (int i = 0; i < ROWS; i++) {
                real *dst = (real *)(i < N_IN ? X + i * nv : Y + (i - N_IN) * nv);
                const real *col = src[i];
                for (int s = 0; s < size; s++) dst[s] = col[idx[s]];
                for (int s = size; s < nv * LANES; s++) dst[s] = 0;
            }
            real c[4];
            for (int q = 0; q < 4; q++) c[q] = coef[(j * 4 + q) * ka + a];
            step((int)H, nv, size, X, Y, Hd, R, g, Pa, ma, va, decay, (int)D, c, eps, acc_sq + a, acc_l2 + a);
        }
    }
    free(work);
    return 0;
}

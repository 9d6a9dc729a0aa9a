/* A small float32 matrix product for the encoder: C = init + A B, row-major, any leading
 * dimensions, the column count a multiple of VW.
 *
 * Why not BLAS: the encoder's products are small (tens to a few hundred rows, 4 to 192 inner
 * terms) and come in the hundreds per scene; called from C with a register-blocked tile
 * (4 rows by up to TV vectors of accumulators) they need no dispatch, no packing and no
 * temporary, and stay within a few tens of percent of the machine's peak.
 */
#ifndef PREDGUARD_GEMM_H
#define PREDGUARD_GEMM_H

#include "vec.h"

/* A tile is R rows by V vectors of accumulators, R x V <= 16 (the registers): 4 x TV for wide
 * products, 8 x 2 for narrow ones (every B vector loaded is used by more rows). */
#if VW >= 16
#define TV 4
#else
#define TV 2
#endif

enum gemm_init { GEMM_ZERO, GEMM_BIAS, GEMM_ACCUMULATE };

/* One tile: R rows, V vectors of columns (both compile-time after inlining). */
static inline __attribute__((always_inline)) void gemm_tile(
    const int R, const int V, int kd, const float *a, int64_t lda, const float *b, int64_t ldb,
    float *c, int64_t ldc, enum gemm_init init, const float *bias)
{
    vf acc[8][TV];
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r)
#pragma GCC unroll 4
        for (int v = 0; v < V; ++v)
            acc[r][v] = init == GEMM_ACCUMULATE ? ld(c + r * ldc + v * VW)
                        : init == GEMM_BIAS     ? ld(bias + v * VW)
                                                : splat(0.0f);
    for (int k = 0; k < kd; ++k) {
        vf bv[TV];
#pragma GCC unroll 4
        for (int v = 0; v < V; ++v) bv[v] = ld(b + k * ldb + v * VW);
#pragma GCC unroll 8
        for (int r = 0; r < R; ++r) {
            const vf av = splat(a[r * lda + k]);
#pragma GCC unroll 4
            for (int v = 0; v < V; ++v) acc[r][v] += av * bv[v];
        }
    }
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r)
#pragma GCC unroll 4
        for (int v = 0; v < V; ++v) st(c + r * ldc + v * VW, acc[r][v]);
}

/* R rows by nv (1 .. TV) vectors of columns. */
static inline __attribute__((always_inline)) void gemm_panel(
    const int R, int nv, int kd, const float *a, int64_t lda, const float *b, int64_t ldb,
    float *c, int64_t ldc, enum gemm_init init, const float *bias)
{
    switch (nv) {
    case 1: gemm_tile(R, 1, kd, a, lda, b, ldb, c, ldc, init, bias); break;
    case 2: gemm_tile(R, 2, kd, a, lda, b, ldb, c, ldc, init, bias); break;
#if TV >= 4
    case 3: gemm_tile(R, 3, kd, a, lda, b, ldb, c, ldc, init, bias); break;
    case 4: gemm_tile(R, 4, kd, a, lda, b, ldb, c, ldc, init, bias); break;
#endif
    }
}

/* c (m x nc) = init + a (m x kd) b (kd x nc); init: zero, bias (nc values) or c itself. */
static inline void gemm(int m, int nc, int kd, const float *a, int64_t lda, const float *b,
                        int64_t ldb, float *c, int64_t ldc, enum gemm_init init,
                        const float *bias)
{
    for (int j = 0, nv; j < nc; j += nv * VW) {
        nv = (nc - j) / VW < TV ? (nc - j) / VW : TV;
        const float *bj = b + j, *biasj = bias ? bias + j : 0;
        int i = 0;
        if (nv <= 2 && TV >= 4) /* narrow: 8-row tiles */
            for (; i + 8 <= m; i += 8)
                gemm_panel(8, nv, kd, a + i * lda, lda, bj, ldb, c + i * ldc + j, ldc, init, biasj);
        for (; i + 4 <= m; i += 4)
            gemm_panel(4, nv, kd, a + i * lda, lda, bj, ldb, c + i * ldc + j, ldc, init, biasj);
        for (; i < m; ++i)
            gemm_panel(1, nv, kd, a + i * lda, lda, bj, ldb, c + i * ldc + j, ldc, init, biasj);
    }
}

#endif

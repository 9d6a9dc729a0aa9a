/* Vector helpers of predguard's native kernels: GCC vector extensions of VW floats.
 *
 * VW (floats per vector) is a compile-time constant chosen by predictors/grip/fast/native.py:
 * with -march=native 16 with AVX-512, else the widest of 8, 4, 2, 1 that divides the decoder's
 * hidden size; the portable build caps it at 4. Built with -std=gnu11, which contracts
 * a * b + c into fused multiply-adds where the ISA has them (the portable build turns that
 * off with -ffp-contract=off).
 */
#ifndef PREDGUARD_VEC_H
#define PREDGUARD_VEC_H

#include <stdint.h>
#include <string.h>
#if defined(__AVX__)
#include <immintrin.h>
#endif

#ifndef VW
#error "compile with -DVW=<floats per vector>"
#endif

typedef float vf __attribute__((vector_size(VW * 4)));
typedef int32_t vi __attribute__((vector_size(VW * 4)));

static inline vf ld(const float *p) { vf v; memcpy(&v, p, sizeof v); return v; }
static inline void st(float *p, vf v) { memcpy(p, &v, sizeof v); }
/* x in every lane: one broadcast (the portable 0 + x would cost an add, for -0.0) */
#if VW == 16 && defined(__AVX512F__)
static inline vf splat(float x) { return (vf)_mm512_set1_ps(x); }
#elif VW == 8 && defined(__AVX__)
static inline vf splat(float x) { return (vf)_mm256_set1_ps(x); }
#else
static inline vf splat(float x) { return (vf){0} + x; }
#endif
/* The first m (0 < m < VW) lanes from p, the rest 0; and their store: one masked instruction
 * where the ISA has it (a variable-size memcpy is a library call, costly in inner loops). */
#if VW == 16 && defined(__AVX512F__)
static inline vf ld_part(const float *p, int m)
{
    return (vf)_mm512_maskz_loadu_ps((__mmask16)((1u << m) - 1u), p);
}
static inline void st_part(float *p, vf v, int m)
{
    _mm512_mask_storeu_ps(p, (__mmask16)((1u << m) - 1u), (__m512)v);
}
#else
static inline vf ld_part(const float *p, int m)
{
    vf v = {0};
    for (int q = 0; q < m; ++q) v[q] = p[q];
    return v;
}
static inline void st_part(float *p, vf v, int m)
{
    for (int q = 0; q < m; ++q) p[q] = v[q];
}
#endif
/* min and max that keep a NaN in x: one instruction each where the ISA has it */
#if VW == 16 && defined(__AVX512F__)
static inline vf vmin(vf bound, vf x) { return (vf)_mm512_min_ps((__m512)bound, (__m512)x); }
static inline vf vmax(vf bound, vf x) { return (vf)_mm512_max_ps((__m512)bound, (__m512)x); }
#elif VW == 8 && defined(__AVX__)
static inline vf vmin(vf bound, vf x) { return (vf)_mm256_min_ps((__m256)bound, (__m256)x); }
static inline vf vmax(vf bound, vf x) { return (vf)_mm256_max_ps((__m256)bound, (__m256)x); }
#else /* lane by lane: mask ? a : b (C has no vector ?:) */
static inline vf pick(vi mask, vf a, vf b) { return (vf)(((vi)a & mask) | ((vi)b & ~mask)); }
static inline vf vmin(vf bound, vf x) { return pick(x > bound, bound, x); }
static inline vf vmax(vf bound, vf x) { return pick(x < bound, bound, x); }
#endif

/* exp(x) to about 2 ulp (Cephes expf: x = n ln2 + r, |r| <= ln2 / 2, degree-5 polynomial in r,
 * times 2^n); NaN stays NaN. */
static inline vf vexp_poly(vf r)
{
    vf p = splat(1.9875691500e-4f);
    p = p * r + splat(1.3981999507e-3f);
    p = p * r + splat(8.3334519073e-3f);
    p = p * r + splat(4.1665795894e-2f);
    p = p * r + splat(1.6666665459e-1f);
    p = p * r + splat(5.0000001201e-1f);
    return p * (r * r) + r + splat(1.0f);
}
#if VW == 16 && defined(__AVX512F__)
/* n by one rounding instruction and 2^n by vscalefps, which also takes over- and underflow
 * (to inf and 0): no clamps, no exponent-bit arithmetic. The same n, r and polynomial as the
 * portable version, so the same results wherever that one does not clamp. */
static inline vf vexp(vf x)
{
    const vf n = (vf)_mm512_roundscale_ps((__m512)(x * splat(1.44269504088896341f)),
                                          _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    vf r = x - n * splat(0.693359375f);
    r = r - n * splat(-2.12194440e-4f);
    return (vf)_mm512_scalef_ps((__m512)vexp_poly(r), (__m512)n);
}
#else
/* arguments clamped to [-87.3, 88.3] (no overflow, no denormals) */
static inline vf vexp(vf x)
{
    const vf hi = splat(88.3762626647949f), lo = splat(-87.3365447504019f);
    x = vmin(hi, x);
    x = vmax(lo, x);
    const vf magic = splat(12582912.0f); /* 1.5 * 2^23: adding it rounds to an integer */
    vf t = x * splat(1.44269504088896341f) + magic;
    vf n = t - magic;
    vi ni = (vi)t - (vi)magic; /* the integer n, from the low mantissa bits */
    vf r = x - n * splat(0.693359375f);
    r = r - n * splat(-2.12194440e-4f);
    vi e = (ni + 127) << 23; /* 2^n, n in [-126, 127] after the clamp */
    vf scale;
    memcpy(&scale, &e, sizeof scale);
    return vexp_poly(r) * scale;
}
#endif

static inline vf vsigmoid(vf x) { return splat(1.0f) / (splat(1.0f) + vexp(-x)); }


#endif

/* GRIP+++ maneuver-conditioned GRU decoder of every member, agent and maneuver in one call.
 *
 * The same function as the decoder loop of predictors/stacked.py (StackedForward._heads), in
 * its "q-space" form: the state q = (h + 1) / 2, so tanh(x) = 2 sigmoid(2x) - 1 and every gate
 * is a sigmoid; the weights arrive already re-laid out (prepare_weights):
 *
 *   q_0      = sigmoid(pre_h0[a] + z_h0[z])                           (H)
 *   gi       = pre_gi[a] + z_gi[z]                                    (3H: r | u | n)
 *   g        = [q_t, 1] W                                             (3H, W is (H + 1, 3H))
 *   r, u     = sigmoid(g_r + gi_r), sigmoid(g_u + gi_u)
 *   s        = sigmoid(gi_n + r * g_n)
 *   q_{t+1}  = s + u (q_t - s)
 *   d_{t+1}  = [q_{t+1}, 1] wo^T                                      (2, summed over t)
 *
 * Why by hand: torch runs this as six ATen calls per step over (K, rows, 3H) tensors in memory;
 * here one row's state and gate products stay in registers for all TF steps and W (13 kB at
 * H = 32) stays in L1, so the decoder is one pass of fused multiply-adds.
 *
 * Sizes known at compile time (predictors/native.py builds one library per size):
 *   HID  decoder hidden size H;  TFS  future steps TF;  VW  floats per vector (divides H).
 * Build: cc -O3 -march=native -std=gnu11 (gnu: contracts a * b + c into FMA) -shared -fPIC.
 */
#include <stdint.h>
#include <string.h>
#if defined(__AVX__)
#include <immintrin.h>
#endif

#if !defined(HID) || !defined(TFS) || !defined(VW)
#error "compile with -DHID=<hidden> -DTFS=<future steps> -DVW=<floats per vector>"
#endif
#if HID % VW
#error "VW must divide HID"
#endif

#define H HID
#define G (3 * H)
#define NH (H / VW) /* vectors per gate */
#define NG (G / VW) /* vectors per gate product row */
/* rows per block: they share every load of W; the accumulators must fit the registers */
#if VW >= 16
#define RB 2
#else
#define RB 1
#endif

typedef float vf __attribute__((vector_size(VW * 4)));
typedef int32_t vi __attribute__((vector_size(VW * 4)));

static inline vf ld(const float *p) { vf v; memcpy(&v, p, sizeof v); return v; }
static inline void st(float *p, vf v) { memcpy(p, &v, sizeof v); }
static inline vf splat(float x) { return (vf){0} + x; }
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

/* exp(x) to about 2 ulp (Cephes expf: x = n ln2 + r, |r| <= ln2 / 2, degree-5 polynomial);
 * arguments are clamped to [-87.3, 88.3] (no overflow, no denormals); NaN stays NaN. */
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
    vf p = splat(1.9875691500e-4f);
    p = p * r + splat(1.3981999507e-3f);
    p = p * r + splat(8.3334519073e-3f);
    p = p * r + splat(4.1665795894e-2f);
    p = p * r + splat(1.6666665459e-1f);
    p = p * r + splat(5.0000001201e-1f);
    p = p * (r * r) + r + splat(1.0f);
    vi e = (ni + 127) << 23; /* 2^n, n in [-126, 127] after the clamp */
    vf scale;
    memcpy(&scale, &e, sizeof scale);
    return p * scale;
}

static inline vf vsigmoid(vf x) { return splat(1.0f) / (splat(1.0f) + vexp(-x)); }

/* One block of RB rows over all TF steps. q[RB][H] in: the initial states; gi[RB][G]. */
static void decode_block(const float *w, const float *wo, float q[RB][H], const float gi[RB][G],
                         float *dx[RB], float *dy[RB], int64_t step_stride)
{
    const float *bias = w + (int64_t)H * G;
    float cx[RB], cy[RB];
    for (int b = 0; b < RB; ++b) cx[b] = cy[b] = 0.0f;
    for (int t = 0; t < TFS; ++t) {
        vf acc[RB][NG];
#pragma GCC unroll 64
        for (int v = 0; v < NG; ++v) {
            vf bv = ld(bias + v * VW);
#pragma GCC unroll 4
            for (int b = 0; b < RB; ++b) acc[b][v] = bv;
        }
        for (int i = 0; i < H; ++i) {
            const float *wr = w + (int64_t)i * G;
            vf qi[RB];
#pragma GCC unroll 4
            for (int b = 0; b < RB; ++b) qi[b] = splat(q[b][i]);
#pragma GCC unroll 64
            for (int v = 0; v < NG; ++v) {
                vf wv = ld(wr + v * VW);
#pragma GCC unroll 4
                for (int b = 0; b < RB; ++b) acc[b][v] += qi[b] * wv;
            }
        }
        for (int b = 0; b < RB; ++b) {
            vf sx = splat(0.0f), sy = splat(0.0f);
#pragma GCC unroll 16
            for (int v = 0; v < NH; ++v) {
                vf r = vsigmoid(acc[b][v] + ld(gi[b] + v * VW));
                vf u = vsigmoid(acc[b][NH + v] + ld(gi[b] + H + v * VW));
                vf s = vsigmoid(ld(gi[b] + 2 * H + v * VW) + r * acc[b][2 * NH + v]);
                vf qn = s + u * (ld(q[b] + v * VW) - s);
                st(q[b] + v * VW, qn);
                sx += qn * ld(wo + v * VW);
                sy += qn * ld(wo + (H + 1) + v * VW);
            }
            float ex = wo[H], ey = wo[2 * H + 1];
            for (int j = 0; j < VW; ++j) {
                ex += sx[j];
                ey += sy[j];
            }
            cx[b] += ex;
            cy[b] += ey;
            dx[b][t * step_stride] = cx[b];
            dy[b][t * step_stride] = cy[b];
        }
    }
}

/* The decoder of K members for A agents and Z maneuvers.
 *
 * pre_gi: (K, A, row_stride) at the GRU-input columns (3H), pre_h0: the same rows at the initial-state
 * columns (H); z_gi (K, Z, 3H), z_h0 (K, Z, H); w (K, H + 1, 3H); wo (K, 2, H + 1).
 * delta out: (K, 2, TF, A * Z), row a * Z + z: the displacement summed over steps 1..t.
 * Returns 0, or -1 if A * Z is not a multiple of the row block. */
int grip_gru_decode(int K, int A, int Z, int row_stride, const float *pre_gi, const float *pre_h0,
                    const float *z_gi, const float *z_h0, const float *w, const float *wo,
                    float *delta)
{
    const int64_t rows = (int64_t)A * Z;
    if (rows % RB) return -1;
    for (int k = 0; k < K; ++k) {
        const float *wk = w + (int64_t)k * (H + 1) * G;
        const float *wok = wo + (int64_t)k * 2 * (H + 1);
        float *dk = delta + (int64_t)k * 2 * TFS * rows;
        for (int64_t row0 = 0; row0 < rows; row0 += RB) {
            float q[RB][H], gi[RB][G];
            float *dx[RB], *dy[RB];
            for (int b = 0; b < RB; ++b) {
                const int64_t row = row0 + b, a = row / Z, z = row % Z;
                const float *pg = pre_gi + ((int64_t)k * A + a) * row_stride;
                const float *ph = pre_h0 + ((int64_t)k * A + a) * row_stride;
                const float *zg = z_gi + ((int64_t)k * Z + z) * G;
                const float *zh = z_h0 + ((int64_t)k * Z + z) * H;
                for (int v = 0; v < NG; ++v) st(gi[b] + v * VW, ld(pg + v * VW) + ld(zg + v * VW));
                for (int v = 0; v < NH; ++v)
                    st(q[b] + v * VW, vsigmoid(ld(ph + v * VW) + ld(zh + v * VW)));
                dx[b] = dk + row;
                dy[b] = dk + TFS * rows + row;
            }
            decode_block(wk, wok, q, (const float(*)[G])gi, dx, dy, rows);
        }
    }
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * An encoder step of the same pass (predictors/stacked.py, StackedForward._encode), a chain of
 * five ATen calls there; sizes are run-time arguments. (The trainable graphs' weights were
 * tried here too and were slower than torch's addmm + sigmoid: left to torch.)
 */

/* The temporal convolution's residual update of one block, in place:
 *   h[k, b, t, i] = (h + relu(y_t[C:2C] + bias[k] + y_{t-1}[:C] + y_{t+1}[2C:])) * fv[b, t, i]
 * (taps outside the window are zero). y (K, B, T, N, 3C): the products of u with the taps;
 * h (K, B, T, N, C) with h_stride floats from one agent's row to the next; bias (K, C); fv
 * (B, T, N) frame mask, or NULL when every frame is seen. */
void grip_tconv_residual(int K, int B, int T, int n, int C, int h_stride, const float *y,
                         const float *bias, float *h, const float *fv)
{
    for (int k = 0; k < K; ++k)
        for (int b = 0; b < B; ++b)
            for (int t = 0; t < T; ++t)
                for (int i = 0; i < n; ++i) {
                    const int64_t row = ((int64_t)b * T + t) * n + i, at = (int64_t)k * B * T * n;
                    const float *ym = y + (at + row) * 3 * C + C;
                    const float *yp = t > 0 ? y + (at + row - n) * 3 * C : NULL;
                    const float *yn = t < T - 1 ? y + (at + row + n) * 3 * C + 2 * C : NULL;
                    const float *bk = bias + (int64_t)k * C;
                    const float f = fv ? fv[row] : 1.0f;
                    float *hr = h + (at + row) * h_stride;
                    for (int c = 0; c < C; ++c) {
                        float v = ym[c] + bk[c];
                        if (yp) v += yp[c];
                        if (yn) v += yn[c];
                        hr[c] = (hr[c] + (v > 0.0f ? v : 0.0f)) * f;
                    }
                }
}

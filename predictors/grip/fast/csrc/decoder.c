/* GRIP+++ maneuver-conditioned GRU decoder of every member, agent and maneuver in one call.
 *
 * The same function as GripNet.decode (predictors/grip/model.py) for every maneuver, in
 * its "q-space" form: the state q = (h + 1) / 2, so tanh(x) = 2 sigmoid(2x) - 1 and every gate
 * is a sigmoid; the weights arrive already re-laid out (prepare_weights in
 * predictors/grip/fast/stacked.py):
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
 * Sizes known at compile time (predictors/grip/fast/native.py builds one library per size and
 * layout.c reports them): HID decoder hidden size H; TFS future steps TF; VW floats per vector
 * (divides H).
 */
#include "kernels.h"
#include "vec.h"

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

/* One block of RB rows over all TF steps. q[RB][H] in: the initial states; gi[RB][G]. */
static void decode_block(const float *w, const float *wo, float q[RB][H], const float gi[RB][G],
                         const float frame[RB][5], float dt, float *out[RB])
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
            /* residual on the constant-velocity prior, into the world frame */
            const float *f = frame[b]; /* speed, cos, sin, origin x, origin y */
            const float lx = cx[b] + f[0] * ((float)(t + 1) * dt), ly = cy[b];
            out[b][2 * t] = (lx * f[1] - ly * f[2]) + f[3];
            out[b][2 * t + 1] = (lx * f[2] + ly * f[1]) + f[4];
        }
    }
}

/* The decoder of K members for A agents and Z maneuvers, with the world-frame output.
 *
 * pre_gi: (K, A, row_stride) at the GRU-input columns (3H), pre_h0: the same rows at the
 * initial-state columns (H); z_gi (K, Z, 3H), z_h0 (K, Z, H); w (K, H + 1, 3H); wo (K, 2,
 * H + 1); speed (A) m/s, rot (A, 2) cos, sin of the heading, origin (A, 2) metres of each
 * agent's frame; dt seconds per future step.
 * Out: traj (K, A, Z, TF, 2) world positions, metres: the displacements summed over steps 1..t
 * plus speed * t * dt along x, rotated by the heading and shifted to the origin.
 * Returns 0, or -1 if A * Z is not a multiple of the row block. */
int grip_gru_decode(int K, int A, int Z, int row_stride, const float *pre_gi, const float *pre_h0,
                    const float *z_gi, const float *z_h0, const float *w, const float *wo,
                    const float *speed, const float *rot, const float *origin, float dt,
                    float *traj)
{
    const int64_t rows = (int64_t)A * Z;
    if (rows % RB) return -1;
    for (int k = 0; k < K; ++k) {
        const float *wk = w + (int64_t)k * (H + 1) * G;
        const float *wok = wo + (int64_t)k * 2 * (H + 1);
        for (int64_t row0 = 0; row0 < rows; row0 += RB) {
            float q[RB][H], gi[RB][G], frame[RB][5];
            float *out[RB];
            for (int b = 0; b < RB; ++b) {
                const int64_t row = row0 + b, a = row / Z, z = row % Z;
                const float *pg = pre_gi + ((int64_t)k * A + a) * row_stride;
                const float *ph = pre_h0 + ((int64_t)k * A + a) * row_stride;
                const float *zg = z_gi + ((int64_t)k * Z + z) * G;
                const float *zh = z_h0 + ((int64_t)k * Z + z) * H;
                for (int v = 0; v < NG; ++v) st(gi[b] + v * VW, ld(pg + v * VW) + ld(zg + v * VW));
                for (int v = 0; v < NH; ++v)
                    st(q[b] + v * VW, vsigmoid(ld(ph + v * VW) + ld(zh + v * VW)));
                const float f[5] = {speed[a], rot[2 * a], rot[2 * a + 1], origin[2 * a],
                                    origin[2 * a + 1]};
                memcpy(frame[b], f, sizeof f);
                out[b] = traj + ((int64_t)k * rows + row) * TFS * 2;
            }
            decode_block(wk, wok, q, (const float(*)[G])gi, (const float(*)[5])frame, dt, out);
        }
    }
    return 0;
}

/* Floats per vector this library was built with (the encoder needs its widths divisible). */
int grip_vector_width(void) { return VW; }

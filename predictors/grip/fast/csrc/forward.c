/* The whole inference pass of GRIP+++ in one call: encoder, maneuver head, decoder.
 *
 * StackedForward._forward_native (predictors/stacked.py) calls this once per scene batch, so
 * the pass costs one ctypes call instead of a few dozen Python-level steps (about 50-90 us
 * per call at ten agents, a fifth of the pass). The steps are those of the torch path:
 *
 *   G      = encoder (encoder.c)                                  (K, A, D), A = B * n agents
 *   pre    = G W_head + b_head = [m | gru input | initial state]  (K, A, M + 4H)
 *   logits = relu(m) W_man2 + b_man2                              (K, A, Z)
 *   traj   = GRU decoder on pre (decoder.c), world frame          (K, A, Z, TF, 2)
 *   finite = 1 where all of an agent's outputs are finite           (A)
 */
#include <math.h>
#include <stdlib.h>

#include "gemm.h"
#include "kernels.h"
#include "vec.h"

/* size[]: K, B, T, n, C, D, nb, c_in, ce, M, H, Z (see grip_encode and grip_gru_decode).
 * w[]: edge_w, edge_b, in_w, in_b, geo_w, geo_b, g_w, g_b, head_w (K, D, M + 4H),
 *   head_b (K, M + 4H), man2_w (K, M, Z), man2_b (K, Z), z_gi, z_h0, gru_w, out_wt, then 6 per
 *   block (w_h, w_f, w_t, w_gt, tconv_w, tconv_b).
 * in[]: node, xv, frame_valid (B, T, n) bytes, pair_valid, dist, edge, rot, speed, origin
 *   (the batch of predictors/features.py).
 * Out: logits (K, A, Z); traj (K, A, Z, TF, 2) metres, world frame; finite (A) 1 where every
 *   output of the agent is finite, else 0.
 * Returns 0, -1 when out of memory, -2 when a width is not a multiple of the vector width,
 * or the decoder's status. */
int grip_forward(const int *size, float radius, float dt, const float *const *w,
                 const void *const *in, float *logits, float *traj, uint8_t *finite)
{
    const int K = size[0], B = size[1], T = size[2], n = size[3], C = size[4], D = size[5];
    const int nb = size[6], c_in = size[7], ce = size[8], M = size[9], H = size[10];
    const int Z = size[11], P = M + 4 * H;
    const int64_t A = (int64_t)B * n;
    if (P % VW) return -2;
    const int64_t rows = A * T;
    float *G = malloc(sizeof(float) * (size_t)(K * A * (D + P) + rows));
    if (!G) return -1;
    float *pre = G + K * A * D, *fv = pre + K * A * P;
    /* the frame mask as floats, or NULL when every frame is observed (the same results) */
    const uint8_t *frame_valid = in[2];
    int all_observed = 1;
    for (int64_t r = 0; r < rows; ++r) all_observed &= frame_valid[r] != 0;
    for (int64_t r = 0; r < rows && !all_observed; ++r) fv[r] = frame_valid[r] ? 1.0f : 0.0f;
    int status = grip_encode(K, B, T, n, C, D, nb, c_in, ce, radius, in[0], in[1],
                             all_observed ? NULL : fv, in[3],
                             in[4], in[5], w[0], w[1], in[6], w[2], w[3], w[4], w[5], w + 16,
                             w[6], w[7], G);
    for (int k = 0; status == 0 && k < K; ++k) {
        float *pk = pre + k * A * P;
        gemm(A, P, D, G + k * A * D, D, w[8] + (int64_t)k * D * P, P, pk, P, GEMM_BIAS,
             w[9] + (int64_t)k * P);
        const float *wm = w[10] + (int64_t)k * M * Z, *bm = w[11] + (int64_t)k * Z;
        for (int64_t a = 0; a < A; ++a) {
            float *out = logits + (k * A + a) * Z;
            for (int z = 0; z < Z; ++z) out[z] = bm[z];
            for (int m = 0; m < M; ++m) {
                const float x = pk[a * P + m] > 0.0f ? pk[a * P + m] : 0.0f;
                for (int z = 0; z < Z; ++z) out[z] += x * wm[m * Z + z];
            }
        }
    }
    if (status == 0)
        status = grip_gru_decode(K, A, Z, P, pre + M, pre + M + 3 * H, w[12], w[13], w[14],
                                 w[15], in[7], in[6], in[8], dt, traj);
    free(G);
    if (status != 0) return status;
    const int64_t per_agent = (int64_t)Z * TFS * 2; /* trajectory floats of one agent */
    for (int64_t a = 0; a < A; ++a) {
        int ok = 1;
        for (int k = 0; k < K; ++k) {
            const float *lo = logits + (k * A + a) * Z, *tr = traj + (k * A + a) * per_agent;
            for (int z = 0; z < Z; ++z) ok &= isfinite(lo[z]) != 0;
            for (int64_t q = 0; q < per_agent; ++q) ok &= isfinite(tr[q]) != 0;
        }
        finite[a] = (uint8_t)ok;
    }
    return 0;
}

/* Probabilities, validity and finite placeholders (predictors.ensemble.finalize, which
 * documents them) from grip_forward's outputs, for A agents of K members and Z maneuvers:
 *   probs = softmax(logits), or with evidential != 0 the Dirichlet mean of
 *   alpha = softplus(logits) + 1 (alpha written too; softplus as torch: x above 20);
 *   valid = agent_ok and finite; an invalid agent gets probs 1 / Z, alpha 1 and its
 *   trajectory (TF points, in place in traj) at its origin (non-finite coordinates as 0). */
void grip_finalize(int K, int A, int Z, int evidential, const float *logits,
                   const uint8_t *finite, const uint8_t *agent_ok, const float *origin,
                   float *traj, float *probs, float *alpha, uint8_t *valid)
{
    const int64_t per_agent = (int64_t)Z * TFS; /* trajectory points of one agent */
    for (int64_t a = 0; a < A; ++a) {
        const int ok = finite[a] && agent_ok[a];
        valid[a] = (uint8_t)ok;
        float ox = origin[2 * a], oy = origin[2 * a + 1];
        ox = isfinite(ox) ? ox : 0.0f;
        oy = isfinite(oy) ? oy : 0.0f;
        for (int k = 0; k < K; ++k) {
            const float *lo = logits + ((int64_t)k * A + a) * Z;
            float *p = probs + ((int64_t)k * A + a) * Z;
            float *al = evidential ? alpha + ((int64_t)k * A + a) * Z : NULL;
            if (!ok) {
                float *tr = traj + ((int64_t)k * A + a) * per_agent * 2;
                for (int z = 0; z < Z; ++z) p[z] = 1.0f / (float)Z;
                for (int z = 0; z < Z && al; ++z) al[z] = 1.0f;
                for (int64_t q = 0; q < per_agent; ++q) {
                    tr[2 * q] = ox;
                    tr[2 * q + 1] = oy;
                }
                continue;
            }
            float total = 0.0f;
            if (evidential) {
                for (int z = 0; z < Z; ++z) {
                    al[z] = (lo[z] > 20.0f ? lo[z] : log1pf(expf(lo[z]))) + 1.0f;
                    total += al[z];
                }
                for (int z = 0; z < Z; ++z) p[z] = al[z] / total;
            } else {
                float top = lo[0];
                for (int z = 1; z < Z; ++z) top = lo[z] > top ? lo[z] : top;
                for (int z = 0; z < Z; ++z) total += (p[z] = expf(lo[z] - top));
                for (int z = 0; z < Z; ++z) p[z] /= total;
            }
        }
    }
}

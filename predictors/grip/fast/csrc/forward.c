/* The whole inference pass of GRIP+++ in one call: encoder, maneuver head, decoder.
 *
 * NativePass (predictors/grip/fast/stacked.py) calls this once per scene batch: one ctypes
 * call for the whole network. The steps compute GripNet.forward (predictors/grip/model.py)
 * followed by to_world, to float32 rounding:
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
#include "layout.h"
#include "vec.h"

/* size[] (S_COUNT ints, enum grip_size of layout.h): K members, B scenes, T history frames,
 *   n agents, C hidden, D graph feature, nb blocks, c_in node features, ce pair features,
 *   M maneuver hidden, H decoder hidden, Z maneuvers.
 * w[] (W_COUNT + BW_COUNT * nb pointers, enum grip_weight, then enum grip_block_weight per
 *   block): the re-laid-out weights of predictors/grip/fast/stacked.py prepare_weights, among
 *   them head_w (K, D, M + 4H), head_b (K, M + 4H), man2_w (K, M, Z), man2_b (K, Z).
 * in[] (IN_COUNT pointers, enum grip_input): SceneBatch fields (predictors/grip/features.py);
 *   frame_valid (B, T, n) and pair_valid bytes, the rest float32.
 * Out: logits (K, A, Z); traj (K, A, Z, TF, 2) metres, world frame; finite (A) 1 where every
 *   output of the agent is finite, else 0.
 * Returns 0, -1 when out of memory, -2 when a width is not a multiple of the vector width,
 * or the decoder's status. */
int grip_forward(const int *size, float radius, float dt, const float *const *w,
                 const void *const *in, float *logits, float *traj, uint8_t *finite)
{
    const int K = size[S_K], B = size[S_B], T = size[S_T], n = size[S_N], C = size[S_C];
    const int D = size[S_D], nb = size[S_NB], c_in = size[S_C_IN], ce = size[S_CE];
    const int M = size[S_M], H = size[S_H], Z = size[S_Z], P = M + 4 * H;
    const int64_t A = (int64_t)B * n;
    if (P % VW) return -2;
    const int64_t rows = A * T;
    float *G = malloc(sizeof(float) * (size_t)(K * A * (D + P) + rows));
    if (!G) return -1;
    float *pre = G + K * A * D, *fv = pre + K * A * P;
    /* the frame mask as floats, or NULL when every frame is observed (the same results) */
    const uint8_t *frame_valid = in[IN_FRAME_VALID];
    int all_observed = 1;
    for (int64_t r = 0; r < rows; ++r) all_observed &= frame_valid[r] != 0;
    for (int64_t r = 0; r < rows && !all_observed; ++r) fv[r] = frame_valid[r] ? 1.0f : 0.0f;
    int status = grip_encode(K, B, T, n, C, D, nb, c_in, ce, radius, in[IN_NODE], in[IN_XV],
                             all_observed ? NULL : fv, in[IN_PAIR_VALID], in[IN_DIST],
                             in[IN_EDGE], w[W_EDGE_W], w[W_EDGE_B], in[IN_ROT], w[W_IN_W],
                             w[W_IN_B], w[W_GEO_W], w[W_GEO_B], w + W_COUNT, w[W_G_W],
                             w[W_G_B], G);
    for (int k = 0; status == 0 && k < K; ++k) {
        float *pk = pre + k * A * P;
        gemm(A, P, D, G + k * A * D, D, w[W_HEAD_W] + (int64_t)k * D * P, P, pk, P, GEMM_BIAS,
             w[W_HEAD_B] + (int64_t)k * P);
        const float *wm = w[W_MAN2_W] + (int64_t)k * M * Z, *bm = w[W_MAN2_B] + (int64_t)k * Z;
        for (int64_t a = 0; a < A; ++a) {
            float *out = logits + (k * A + a) * Z;
            for (int z = 0; z < Z; ++z) out[z] = bm[z];
            for (int m = 0; m < M; ++m) {
                const float x = pk[a * P + m] > 0.0f ? pk[a * P + m] : 0.0f;
                for (int z = 0; z < Z; ++z) out[z] += x * wm[m * Z + z];
            }
        }
    }
    /* pre's columns: man1 (M) | GRU input (3H) | initial state (H), GRIP_HEAD_COLUMNS */
    if (status == 0)
        status = grip_gru_decode(K, A, Z, P, pre + M, pre + M + 3 * H, w[W_Z_GI], w[W_Z_H0],
                                 w[W_GRU_W], w[W_OUT_WT], in[IN_SPEED], in[IN_ROT],
                                 in[IN_ORIGIN], dt, traj);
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

/* Probabilities, validity and finite placeholders (predictors.grip.predictor.finalize, which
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

/* GRIP+++ graph encoder of every member in one call: the graph feature G of every agent.
 *
 * The same function as GripNet.encode (predictors/grip/model.py), which documents the model,
 * on the weights re-laid out by predictors/grip/fast/stacked.py. Per member k, with h_k
 * (rows, C) the hidden state of every (scene, frame, agent) row and xv the agents' positions
 * and velocities:
 *
 *   h_k   = relu(node W_in + b_in) * fv
 *   per block:
 *     f_k = A_fix [h_k | xv]                 fixed graph (row-normalised neighbourhood)
 *     t_k = (A_tr [h_k | xv]) * inv_deg      trainable graph, weights from pair features
 *     u_k = relu(const_b + h_k W_h + f_k W_f + t_k W_t + rot(t_k,xv - own) W_gt) * fv
 *     h_k = (h_k + relu(tconv(u_k))) * fv    temporal convolution, taps t-1, t, t+1
 *   G_k   = relu(flatten_t(h_k) W_g + b_g)
 *
 * where const_b = rot(f_k,xv - own) W_geo + b (block 0's fixed-graph geometry, the same for
 * every block and member). The hidden states of all members live side by side in one matrix
 * H = [h_1 .. h_K | xv | 0], so one product per frame gives the fixed-graph aggregate of every
 * member at once.
 */
#include <stdlib.h>

#include "gemm.h"
#include "kernels.h"
#include "layout.h"
#include "vec.h"

#define GEO GRIP_GEO
#define XP (VW >= 4 ? VW : 4) /* x, y, vx, vy padded with zeros to a multiple of VW */

/* (x, y) and (vx, vy) of v - own, rotated into the frame of heading (cos, sin) = cs. */
static inline void rotate_pairs(const float *v, const float *own, const float *cs, float *out)
{
    const float c = cs[0], s = cs[1];
    for (int p = 0; p < 2; ++p) {
        const float x = v[2 * p] - own[2 * p], y = v[2 * p + 1] - own[2 * p + 1];
        out[2 * p] = x * c + y * s;
        out[2 * p + 1] = y * c - x * s;
    }
}

/* One trainable graph (weights ew (C_EDGE), bias eb) over rows agents and their n neighbours:
 * w[row, j] = sigmoid(eb + ew . edge[:, row, j]) * near[row, j] and inv[row] = 1 / max(sum_j
 * w[row, j], 1e-6). edge (ce, rows, n) channel first; the tail vector's unused lanes are 0. */
static void trainable_graph(int ce, int64_t rows, int n, const float *ew, float eb,
                            const float *edge, const float *near, float *w, float *inv)
{
    const int64_t pairs = rows * n;
    for (int64_t row = 0; row < rows; ++row) {
        const int64_t p0 = row * n;
        vf sum = splat(0.0f);
        for (int j = 0; j < n; j += VW) {
            vf x = splat(eb), v;
            if (j + VW <= n) {
                for (int c = 0; c < ce; ++c) x += splat(ew[c]) * ld(edge + c * pairs + p0 + j);
                v = vsigmoid(x) * ld(near + p0 + j);
                st(w + p0 + j, v);
            } else { /* the tail: lanes past n are 0 (near is 0 there) */
                const int m = n - j;
                for (int c = 0; c < ce; ++c)
                    x += splat(ew[c]) * ld_part(edge + c * pairs + p0 + j, m);
                v = vsigmoid(x) * ld_part(near + p0 + j, m);
                st_part(w + p0 + j, v, m);
            }
            sum += v;
        }
        float total = 0.0f;
        for (int q = 0; q < VW; ++q) total += sum[q];
        inv[row] = 1.0f / (total > 1e-6f ? total : 1e-6f);
    }
}

/* The temporal convolution's residual update of one member, in place:
 *   h[b, t, i] = (h + relu(y_t[C:2C] + bias + y_{t-1}[:C] + y_{t+1}[2C:])) * fv[b, t, i]
 * (taps outside the window are zero). y (B, T, n, 3C): the products of u with the taps; h
 * with ldh floats from one row to the next; bias (C); fv (B, T, n) or NULL (all observed). */
static void tconv_residual(int B, int T, int n, int C, int64_t ldh, const float *y,
                           const float *bias, float *h, const float *fv)
{
    for (int b = 0; b < B; ++b)
        for (int t = 0; t < T; ++t)
            for (int i = 0; i < n; ++i) {
                const int64_t row = ((int64_t)b * T + t) * n + i;
                const float *ym = y + row * 3 * C + C;
                const float *yp = t > 0 ? y + (row - n) * 3 * C : NULL;
                const float *yn = t < T - 1 ? y + (row + n) * 3 * C + 2 * C : NULL;
                const float f = fv ? fv[row] : 1.0f;
                float *hr = h + row * ldh;
                for (int c = 0; c < C; ++c) {
                    float v = ym[c] + bias[c];
                    if (yp) v += yp[c];
                    if (yn) v += yn[c];
                    hr[c] = (hr[c] + (v > 0.0f ? v : 0.0f)) * f;
                }
            }
}

static inline void relu_mask(float *x, int64_t rows, int cols, int64_t ld, const float *fv)
{
    for (int64_t r = 0; r < rows; ++r) {
        const float f = fv ? fv[r] : 1.0f;
        float *xr = x + r * ld;
        for (int c = 0; c < cols; ++c) xr[c] = (xr[c] > 0.0f ? xr[c] : 0.0f) * f;
    }
}

/* Sizes: K members, B scenes, T frames, n agents, C hidden, D graph feature, nb blocks,
 * c_in node features; rows = B * T * n in (scene, frame, agent) order.
 *   node (rows, c_in), xv (rows, 4), fv (rows) frame mask or NULL; pair_valid (rows, n)
 *   bytes and dist (rows, n) metres (the fixed graph: valid pairs closer than radius);
 *   edge (ce, rows, n) pair features, edge_w (nb * K, ce), edge_b (nb * K) (the trainable
 *   graphs); rot (B, n, 2) cos, sin of each agent's heading;
 *   in_w (K, c_in, C), in_b (K, C); geo_w (4, nb * K * C), geo_b (nb * K * C);
 *   blk: per block BW_COUNT pointers (enum grip_block_weight of layout.h): w_h (K, C, C),
 *   w_f (K, C, C), w_t (K, C, C), w_gt (K, 4, C), tconv_w (K, C, 3C), tconv_b (K, C);
 *   g_w (K, T * C, D), g_b (K, D).
 * Out: G (K, B * n, D). Returns 0, -1 when out of memory, -2 when C or D is not a multiple
 * of grip_vector_width(). */
int grip_encode(int K, int B, int T, int n, int C, int D, int nb, int c_in, int ce,
                float radius, const float *node, const float *xv, const float *fv,
                const uint8_t *pair_valid, const float *dist, const float *edge,
                const float *edge_w, const float *edge_b, const float *rot,
                const float *in_w, const float *in_b,
                const float *geo_w, const float *geo_b, const float *const *blk,
                const float *g_w, const float *g_b, float *G)
{
    if (C % VW || D % VW) return -2;
    const int64_t frames = (int64_t)B * T, rows = frames * n, nn = (int64_t)n * n;
    const int64_t ldh = (int64_t)K * C + XP, ncst = (int64_t)nb * K * C;
    const size_t floats = (size_t)(2 * rows * ldh + 3 * frames * nn + 2 * rows * 4 +
                                   rows * (C + XP + GEO + C + 3 * C + 1));
    float *ws = malloc(floats * sizeof(float));
    if (!ws) return -1;
    float *H = ws, *agg = H + rows * ldh, *afix = agg + rows * ldh, *own = afix + frames * nn;
    float *geo = own + rows * 4, *at_h = geo + rows * 4;
    float *at_x = at_h + rows * C, *geo_t = at_x + rows * XP, *u = geo_t + rows * GEO;
    float *y = u + rows * C, *near = y + rows * 3 * C, *wt = near + frames * nn;
    float *iv = wt + frames * nn;

    /* fixed graph and own = xv where the agent has neighbours (sum_j a_ij = 1 there) */
    for (int64_t p = 0; p < frames * nn; ++p) near[p] = pair_valid[p] && dist[p] < radius;
    for (int64_t r = 0; r < rows; ++r) {
        const float *nr = near + r * n;
        float deg = 0.0f;
        for (int j = 0; j < n; ++j) deg += nr[j];
        const float d = deg > 1e-6f ? deg : 1e-6f;
        for (int j = 0; j < n; ++j) afix[r * n + j] = nr[j] / d;
        for (int q = 0; q < 4; ++q) own[r * 4 + q] = (deg > 0.0f ? 1.0f : 0.0f) * xv[r * 4 + q];
    }
    /* H = [h_1 .. h_K | xv | 0] with the input layer's h */
    for (int64_t r = 0; r < rows; ++r) {
        float *hr = H + r * ldh + (int64_t)K * C;
        memcpy(hr, xv + r * 4, 4 * sizeof(float));
        memset(hr + 4, 0, (XP - 4) * sizeof(float));
    }
    for (int k = 0; k < K; ++k) {
        gemm(rows, C, c_in, node, c_in, in_w + (int64_t)k * c_in * C, C, H + k * C, ldh,
             GEMM_BIAS, in_b + (int64_t)k * C);
        relu_mask(H + k * C, rows, C, ldh, fv);
    }

    for (int b = 0; b < nb; ++b) {
        const float *const *wb = blk + BW_COUNT * b; /* enum grip_block_weight */
        for (int64_t f = 0; f < frames; ++f) /* every member's fixed-graph aggregate */
            gemm(n, ldh, n, afix + f * nn, n, H + f * n * ldh, ldh, agg + f * n * ldh, ldh,
                 GEMM_ZERO, 0);
        if (b == 0) /* the fixed graph's geometry, the same for every block and member */
            for (int64_t r = 0; r < rows; ++r) {
                const int64_t agent = (r / ((int64_t)T * n)) * n + r % n;
                rotate_pairs(agg + r * ldh + (int64_t)K * C, own + r * 4, rot + agent * 2,
                             geo + r * 4);
            }
        for (int k = 0; k < K; ++k) {
            const int64_t l = (int64_t)b * K + k;
            trainable_graph(ce, rows, n, edge_w + l * ce, edge_b[l], edge, near, wt, iv);
            for (int64_t f = 0; f < frames; ++f) {
                const float *hf = H + f * n * ldh;
                gemm(n, C, n, wt + f * nn, n, hf + k * C, ldh, at_h + f * n * C, C, GEMM_ZERO, 0);
                gemm(n, XP, n, wt + f * nn, n, hf + (int64_t)K * C, ldh, at_x + f * n * XP, XP,
                     GEMM_ZERO, 0);
            }
            for (int64_t r = 0; r < rows; ++r) {
                const int64_t agent = (r / ((int64_t)T * n)) * n + r % n;
                for (int c = 0; c < C; ++c) at_h[r * C + c] *= iv[r];
                for (int q = 0; q < 4; ++q) at_x[r * XP + q] *= iv[r];
                rotate_pairs(at_x + r * XP, own + r * 4, rot + agent * 2, geo_t + r * GEO);
            }
            const int64_t cc = (int64_t)C * C;
            /* const_b = geo W_geo + b for this block and member, computed where it is used */
            gemm(rows, C, GEO, geo, GEO, geo_w + l * C, ncst, u, C, GEMM_BIAS, geo_b + l * C);
            gemm(rows, C, C, H + k * C, ldh, wb[BW_W_H] + k * cc, C, u, C, GEMM_ACCUMULATE, 0);
            gemm(rows, C, C, agg + k * C, ldh, wb[BW_W_F] + k * cc, C, u, C, GEMM_ACCUMULATE, 0);
            gemm(rows, C, C, at_h, C, wb[BW_W_T] + k * cc, C, u, C, GEMM_ACCUMULATE, 0);
            gemm(rows, C, GEO, geo_t, GEO, wb[BW_W_GT] + (int64_t)k * GEO * C, C, u, C,
                 GEMM_ACCUMULATE, 0);
            relu_mask(u, rows, C, C, fv);
            gemm(rows, 3 * C, C, u, C, wb[BW_TCONV_W] + 3 * k * cc, 3 * C, y, 3 * C, GEMM_ZERO, 0);
            tconv_residual(B, T, n, C, ldh, y, wb[BW_TCONV_B] + (int64_t)k * C, H + k * C, fv);
        }
    }

    /* G_k = relu(sum_t h_k(t) W_g[t] + b_g) */
    for (int k = 0; k < K; ++k)
        for (int s = 0; s < B; ++s) {
            float *gk = G + ((int64_t)k * B + s) * n * D;
            for (int t = 0; t < T; ++t)
                gemm(n, D, C, H + ((int64_t)s * T + t) * n * ldh + k * C, ldh,
                     g_w + ((int64_t)k * T + t) * C * D, D, gk, D,
                     t == 0 ? GEMM_BIAS : GEMM_ACCUMULATE, g_b + (int64_t)k * D);
            relu_mask(gk, n, D, D, NULL);
        }
    free(ws);
    return 0;
}

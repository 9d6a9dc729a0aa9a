/* Scene features of GRIP+++: the same function as build_batch (predictors/grip/features.py),
 * which documents the frames and scales; this is one pass over each scene instead of some forty
 * numpy calls. Float32 throughout; cos, sin and sqrt from the C library. */
#include <math.h>

#include "kernels.h"
#include "layout.h"

#define F GRIP_HIST_FEATURES /* history features: x, y, heading, speed */
_Static_assert(GRIP_NODE_BASE == 8, "the node features written below");
_Static_assert(GRIP_EDGE_CHANNELS == 5, "the pair features written below");

/* Sizes: B scenes, n agents, T history frames, nk kinds; node features GRIP_NODE_BASE + nk.
 *   hist (B, n, T, 4) world frame, valid (B, n, T) bytes, kind (B, n), mask (B, n) or NULL.
 * out[] (FO_COUNT pointers, enum grip_feature of layout.h; layouts of SceneBatch):
 *   node (B, T, n, 8 + nk), frame_valid (B, T, n), xv (B, T, n, 4), rot (B, n, 2),
 *   edge (5, B, T, n, n), dist_m (B, T, n, n) metres, pair_valid (B, T, n, n), speed (B, n),
 *   origin (B, n, 2), heading (B, n), agent_ok (B, n); bytes are 0 or 1.
 * An agent is ok when real, observed now and finite in every observed frame; frames of other
 * agents count as unobserved (zero features), so a bad input never reaches a neighbour. */
void grip_features(int B, int n, int T, int nk, float pos_scale, float speed_scale,
                   const float *hist, const uint8_t *valid, const int64_t *kind,
                   const uint8_t *mask, void *const *out)
{
    float *node = out[FO_NODE], *xv = out[FO_XV], *rot = out[FO_ROT], *edge = out[FO_EDGE];
    float *dist = out[FO_DIST], *speed = out[FO_SPEED], *origin = out[FO_ORIGIN];
    float *heading = out[FO_HEADING];
    uint8_t *fv = out[FO_FRAME_VALID], *pair = out[FO_PAIR_VALID], *ok = out[FO_AGENT_OK];
    const int cin = GRIP_NODE_BASE + nk;
    const int64_t pairs = (int64_t)B * T * n * n; /* one edge channel */
    for (int s = 0; s < B; ++s) {
        /* sanitize: ok agents, their observed frames; the scene centre of their positions */
        float cx = 0.0f, cy = 0.0f;
        int count = 0;
        for (int a = 0; a < n; ++a) {
            const int64_t sa = (int64_t)s * n + a;
            const float *h = hist + sa * T * F;
            int good = valid[sa * T + T - 1] && (!mask || mask[sa]);
            for (int t = 0; t < T && good; ++t)
                if (valid[sa * T + t])
                    for (int q = 0; q < F; ++q) good &= isfinite(h[t * F + q]);
            ok[sa] = (uint8_t)good;
            const float *now = h + (T - 1) * F;
            origin[2 * sa] = good ? now[0] : 0.0f;
            origin[2 * sa + 1] = good ? now[1] : 0.0f;
            speed[sa] = good ? now[3] : 0.0f;
            heading[sa] = good ? now[2] : 0.0f;
            if (good) {
                cx += now[0];
                cy += now[1];
                ++count;
            }
        }
        const float div = count > 1 ? (float)count : 1.0f;
        cx /= div;
        cy /= div;
        for (int a = 0; a < n; ++a) {
            const int64_t sa = (int64_t)s * n + a;
            const float c = cosf(heading[sa]), sn = sinf(heading[sa]);
            rot[2 * sa] = c;
            rot[2 * sa + 1] = sn;
            const int64_t kd = kind[sa] < 0 ? 0 : kind[sa] >= nk ? nk - 1 : kind[sa];
            for (int t = 0; t < T; ++t) {
                const int64_t st = ((int64_t)s * T + t) * n + a; /* (s, t, a) row */
                const int obs = ok[sa] && valid[sa * T + t];
                const float *h = hist + (sa * T + t) * F;
                const float x = obs ? h[0] : 0.0f, y = obs ? h[1] : 0.0f;
                const float yaw = obs ? h[2] : 0.0f, v = obs ? h[3] : 0.0f;
                const float cyw = cosf(yaw), syw = sinf(yaw), f = obs ? 1.0f : 0.0f;
                fv[st] = (uint8_t)obs;
                float *xr = xv + st * 4;
                xr[0] = (x - cx) / pos_scale * f;
                xr[1] = (y - cy) / pos_scale * f;
                xr[2] = v * cyw / speed_scale * f;
                xr[3] = v * syw / speed_scale * f;
                const float dx = x - origin[2 * sa], dy = y - origin[2 * sa + 1];
                const float rel_cos = cyw * c + syw * sn, rel_sin = syw * c - cyw * sn;
                const float vs = v / speed_scale;
                float *nd = node + st * cin;
                nd[0] = (c * dx + sn * dy) / pos_scale * f;
                nd[1] = (c * dy - sn * dx) / pos_scale * f;
                nd[2] = vs * rel_cos * f;
                nd[3] = vs * rel_sin * f;
                nd[4] = rel_sin * f;
                nd[5] = rel_cos * f;
                nd[6] = vs * f;
                nd[7] = f;
                for (int k = 0; k < nk; ++k) nd[8 + k] = (k == kd) * f;
            }
        }
        /* pair geometry: j's offset and relative velocity in i's current frame */
        for (int t = 0; t < T; ++t) {
            const int64_t f0 = ((int64_t)s * T + t) * n;
            for (int i = 0; i < n; ++i) {
                const float *xi = xv + (f0 + i) * 4;
                const float *ri = rot + 2 * ((int64_t)s * n + i);
                const float ci = ri[0], si = ri[1];
                const int64_t p0 = (f0 + i) * n;
                for (int j = 0; j < n; ++j) {
                    const float *xj = xv + (f0 + j) * 4;
                    const float d0 = xj[0] - xi[0], d1 = xj[1] - xi[1];
                    const float d2 = xj[2] - xi[2], d3 = xj[3] - xi[3];
                    const float dm = sqrtf(d0 * d0 + d1 * d1) * pos_scale;
                    const uint8_t pv = fv[f0 + i] && fv[f0 + j] && i != j;
                    const float m = pv ? 1.0f : 0.0f;
                    dist[p0 + j] = dm;
                    pair[p0 + j] = pv;
                    edge[p0 + j] = (d0 * ci + d1 * si) * m;
                    edge[pairs + p0 + j] = (d1 * ci - d0 * si) * m;
                    edge[2 * pairs + p0 + j] = (d2 * ci + d3 * si) * m;
                    edge[3 * pairs + p0 + j] = (d3 * ci - d2 * si) * m;
                    edge[4 * pairs + p0 + j] = dm / pos_scale * m;
                }
            }
        }
    }
}

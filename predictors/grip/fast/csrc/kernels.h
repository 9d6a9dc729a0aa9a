/* The functions of predguard's native library (predictors/grip/fast/native.py loads them by
 * ctypes and names their argument types in SIGNATURES; the order of their pointer tables is
 * in layout.h). Arrays are float32, C-contiguous unless a stride is given; sizes in the
 * comments of each definition. */
#ifndef PREDGUARD_KERNELS_H
#define PREDGUARD_KERNELS_H

#include <stdint.h>

int grip_vector_width(void);
int grip_forward(const int *size, float radius, float dt, const float *const *w,
                 const void *const *in, float *logits, float *traj, uint8_t *finite);
void grip_finalize(int K, int A, int Z, int evidential, const float *logits,
                   const uint8_t *finite, const uint8_t *agent_ok, const float *origin,
                   float *traj, float *probs, float *alpha, uint8_t *valid);
int grip_gru_decode(int K, int A, int Z, int row_stride, const float *pre_gi, const float *pre_h0,
                    const float *z_gi, const float *z_h0, const float *w, const float *wo,
                    const float *speed, const float *rot, const float *origin, float dt,
                    float *traj);
int grip_encode(int K, int B, int T, int n, int C, int D, int nb, int c_in, int ce,
                float radius, const float *node, const float *xv, const float *fv,
                const uint8_t *pair_valid, const float *dist, const float *edge,
                const float *edge_w, const float *edge_b, const float *rot,
                const float *in_w, const float *in_b,
                const float *geo_w, const float *geo_b, const float *const *blk,
                const float *g_w, const float *g_b, float *G);
void grip_features(int B, int n, int T, int nk, float pos_scale, float speed_scale,
                   const float *hist, const uint8_t *valid, const int64_t *kind,
                   const uint8_t *mask, void *const *out);
const char *grip_layout(void);
const char *grip_build_info(void);

#endif

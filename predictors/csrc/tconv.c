#include "kernels.h"
#include "vec.h"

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

/* The library's interface with Python in one place: the order of every pointer table and size
 * array the kernels read, and the constants they assume.
 *
 * Each list is an X-macro: the C code indexes its tables with the enums below, and
 * grip_layout() (forward.c) exports the same lists as text, so the order the code uses is the
 * order it reports. predictors/grip/fast/layout.py compares that text with the Python model's
 * definitions when the library is loaded and refuses a library that differs.
 */
#ifndef PREDGUARD_LAYOUT_H
#define PREDGUARD_LAYOUT_H

/* grip_forward's size[] */
#define GRIP_SIZES(X)                                                                         \
    X(K, "members") X(B, "scenes") X(T, "history_frames") X(N, "agents") X(C, "hidden")     \
    X(D, "graph_feature") X(NB, "blocks") X(C_IN, "node_features") X(CE, "edge_features")   \
    X(M, "maneuver_hidden") X(H, "decoder_hidden") X(Z, "maneuvers")

/* grip_forward's w[]: the re-laid-out weights (prepare_weights in stacked.py), then
 * GRIP_BLOCK_WEIGHTS for every block */
#define GRIP_WEIGHTS(X)                                                                       \
    X(EDGE_W, "edge.w") X(EDGE_B, "edge.b") X(IN_W, "in.w") X(IN_B, "in.b")                 \
    X(GEO_W, "geo_f.w") X(GEO_B, "geo_f.b") X(G_W, "g.w") X(G_B, "g.b") X(HEAD_W, "head.w") \
    X(HEAD_B, "head.b") X(MAN2_W, "man2.w") X(MAN2_B, "man2.b") X(Z_GI, "z.gi")             \
    X(Z_H0, "z.h0") X(GRU_W, "gru.w") X(OUT_WT, "out.wt")

#define GRIP_BLOCK_WEIGHTS(X)                                                                 \
    X(W_H, "w_h") X(W_F, "w_f") X(W_T, "w_t") X(W_GT, "w_gt") X(TCONV_W, "tconv.w")         \
    X(TCONV_B, "tconv.b")

/* grip_forward's in[]: SceneBatch fields (predictors/grip/features.py) */
#define GRIP_INPUTS(X)                                                                        \
    X(NODE, "node") X(XV, "xv") X(FRAME_VALID, "frame_valid") X(PAIR_VALID, "pair_valid")   \
    X(DIST, "dist_m") X(EDGE, "edge") X(ROT, "rot") X(SPEED, "speed") X(ORIGIN, "origin")

/* grip_features's out[]: the SceneBatch fields it writes */
#define GRIP_FEATURES(X)                                                                      \
    X(NODE, "node") X(FRAME_VALID, "frame_valid") X(XV, "xv") X(ROT, "rot") X(EDGE, "edge") \
    X(DIST, "dist_m") X(PAIR_VALID, "pair_valid") X(SPEED, "speed") X(ORIGIN, "origin")     \
    X(HEADING, "heading") X(AGENT_OK, "agent_ok")

#define GRIP_ENUM_SIZE(id, name) S_##id,
#define GRIP_ENUM_WEIGHT(id, name) W_##id,
#define GRIP_ENUM_BLOCK(id, name) BW_##id,
#define GRIP_ENUM_INPUT(id, name) IN_##id,
#define GRIP_ENUM_FEATURE(id, name) FO_##id,
enum grip_size { GRIP_SIZES(GRIP_ENUM_SIZE) S_COUNT };
enum grip_weight { GRIP_WEIGHTS(GRIP_ENUM_WEIGHT) W_COUNT };
enum grip_block_weight { GRIP_BLOCK_WEIGHTS(GRIP_ENUM_BLOCK) BW_COUNT };
enum grip_input { GRIP_INPUTS(GRIP_ENUM_INPUT) IN_COUNT };
enum grip_feature { GRIP_FEATURES(GRIP_ENUM_FEATURE) FO_COUNT };

/* Constants of the model the C code is written for (the Python values are checked against
 * them): history features x, y, heading, speed; node features before the kind one-hot;
 * pair-feature channels; neighbour-geometry columns per graph (offset x, y, relative
 * velocity x, y), which is also the width of xv. */
#define GRIP_HIST_FEATURES 4
#define GRIP_NODE_BASE 8
#define GRIP_EDGE_CHANNELS 5
#define GRIP_GEO 4

#endif

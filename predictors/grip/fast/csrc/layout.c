/* What this library was built as, for predictors/grip/fast/native.py and layout.py to check and
 * record: no computation. */
#include "kernels.h"
#include "layout.h"

#if !defined(HID) || !defined(TFS) || !defined(VW)
#error "compile with -DHID=<hidden> -DTFS=<future steps> -DVW=<floats per vector>"
#endif

#define GRIP_STR(x) #x
#define GRIP_XSTR(x) GRIP_STR(x)
#define GRIP_NAME(id, name) " " name

/* One line per table (its name, then its entries in index order) and per constant (its name,
 * then its value), as layout.py parses them. */
static const char layout[] =
    "sizes" GRIP_SIZES(GRIP_NAME) "\n"
    "weights" GRIP_WEIGHTS(GRIP_NAME) "\n"
    "block_weights" GRIP_BLOCK_WEIGHTS(GRIP_NAME) "\n"
    "inputs" GRIP_INPUTS(GRIP_NAME) "\n"
    "features" GRIP_FEATURES(GRIP_NAME) "\n"
    "decoder_hidden " GRIP_XSTR(HID) "\n"
    "future_steps " GRIP_XSTR(TFS) "\n"
    "vector_width " GRIP_XSTR(VW) "\n"
    "history_features " GRIP_XSTR(GRIP_HIST_FEATURES) "\n"
    "node_base_features " GRIP_XSTR(GRIP_NODE_BASE) "\n"
    "edge_features " GRIP_XSTR(GRIP_EDGE_CHANNELS) "\n"
    "geometry_columns " GRIP_XSTR(GRIP_GEO) "\n";

/* The layout above: the order of every pointer table and size array, and the constants. */
const char *grip_layout(void) { return layout; }

/* The vector instruction set the compiler generated code for (its predefined macros, so what
 * was compiled, not what the CPU offers), and the compiler's name and version. */
#if defined(__AVX512F__)
#define GRIP_ISA "avx512"
#elif defined(__AVX2__) && defined(__FMA__)
#define GRIP_ISA "avx2-fma"
#elif defined(__AVX2__)
#define GRIP_ISA "avx2"
#elif defined(__AVX__)
#define GRIP_ISA "avx"
#elif defined(__SSE4_2__)
#define GRIP_ISA "sse4.2"
#elif defined(__SSE2__)
#define GRIP_ISA "sse2"
#elif defined(__aarch64__)
#define GRIP_ISA "aarch64"
#else
#define GRIP_ISA "generic"
#endif
#if defined(__clang__)
#define GRIP_CC "clang-" GRIP_XSTR(__clang_major__) "." GRIP_XSTR(__clang_minor__)
#elif defined(__GNUC__)
#define GRIP_CC "gcc-" GRIP_XSTR(__GNUC__) "." GRIP_XSTR(__GNUC_MINOR__)
#else
#define GRIP_CC "cc"
#endif

/* "<isa> <compiler>", e.g. "avx512 gcc-12.2". */
const char *grip_build_info(void) { return GRIP_ISA " " GRIP_CC; }

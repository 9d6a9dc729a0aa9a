"""Keep the C allocator from returning the inference buffers to the kernel after every call.

One ensemble pass allocates and frees a few dozen buffers of 0.1-3 MB. glibc's defaults hand
blocks above its mmap threshold (128 kB, adapted upwards only when such a block is freed) to
``mmap`` and trim the heap top above 128 kB, so the next pass would map the same memory again
and fault it in page by page. :func:`keep_inference_buffers` raises the thresholds so that
those blocks stay in the heap: after warm-up a pass faults in almost no pages
(``tests/predictors/grip/fast/test_allocator.py``), and the process keeps at most
``TRIM_BYTES`` of free heap.

This is process-wide and only ever raises limits (it never lowers memory usage below what
the process used), so it is safe to call from any entry point; it does nothing where the C
library is not glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util

MMAP_THRESHOLD_BYTES = 16 << 20  # blocks below this come from the heap, not fresh mmaps
TRIM_BYTES = 64 << 20  # free heap kept at the top instead of returned to the kernel
TOP_PAD_BYTES = 16 << 20  # grow the heap in steps of this size

# mallopt parameter numbers from glibc's malloc.h
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3

_done: bool | None = None


def keep_inference_buffers() -> bool:
    """Raise glibc's mmap and trim thresholds once per process.

    Returns:
        True if the thresholds are set (now or by an earlier call), False where the C
        library has no ``mallopt`` (not glibc) or refused a value.
    """
    global _done
    if _done is None:
        _done = _set_thresholds()
    return _done


def _set_thresholds() -> bool:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl, macOS, Windows: keep their defaults
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    settings = (
        (_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES),
        (_M_TRIM_THRESHOLD, TRIM_BYTES),
        (_M_TOP_PAD, TOP_PAD_BYTES),
    )
    return all(mallopt(param, value) == 1 for param, value in settings)

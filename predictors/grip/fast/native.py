"""Native kernels of the inference pass (``predictors/grip/fast/csrc/*.c``), loaded by ctypes.

Three calls carry the whole inference pass, on numpy buffers (no torch op):

- ``features.c``: the scene features (``predictors.grip.features.build_batch``, some forty numpy
  calls) in one pass per scene;
- ``forward.c``: the network, with
  - ``encoder.c``: the graph-temporal encoder of every member (input layer, fixed and
    trainable graph aggregation, graph convolution, temporal convolution, graph feature G)
    on a small register-blocked matrix product (``gemm.h``), the trainable graphs' weights
    computed per block and member just before their use (never all at once in memory);
  - the maneuver head's products on G;
  - ``decoder.c``: the maneuver-conditioned GRU decoder, each row's state in registers for
    all ``TF`` steps (six ATen calls per step over tensors in memory on torch), writing
    world-frame trajectories;
- ``forward.c`` ``grip_finalize``: probabilities, validity and finite placeholders
  (``predictors.grip.predictor.finalize``).

Run as torch ops the pass is about a hundred ATen calls, each a dispatch and a pass over
memory; in C it is a few loops, 1.6-3.2x faster depending on the scene size (``make bench``:
``native_speedup``), with results equal to the torch path to float32 rounding
(``tests/predictors/test_native.py``).

Building needs nothing but a C compiler (``$CC``, else ``cc`` or ``gcc``): the kernels are
plain C with GCC vector extensions, compiled for this machine (``-march=native``) with the
decoder's sizes as constants, into the cache directory ``$PREDGUARD_CACHE`` (default
``~/.cache/predguard``) under a name that hashes the source, the flags, the compiler and the
CPU, so a changed source or another machine never picks up a stale library. The build writes
to a temporary file and renames it, so parallel workers can build at the same time.

Without a compiler, when the build fails, or with ``PREDGUARD_NATIVE=0``, the pass runs on
torch ops: same results to float32 rounding, slower; a failed build says why once on stderr.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

CSRC = Path(__file__).parent / "csrc"
SOURCES = tuple(CSRC / f"{name}.c" for name in ("features", "forward", "encoder", "decoder"))
HEADERS = (CSRC / "vec.h", CSRC / "gemm.h", CSRC / "kernels.h")
FLAGS = ("-O3", "-march=native", "-std=gnu11", "-shared", "-fPIC", f"-I{CSRC}")

_ptr, _int, _float = ctypes.c_void_p, ctypes.c_int, ctypes.c_float
# (argument types) of every kernel of the library: see the C source for their meaning
SIGNATURES = {
    "grip_vector_width": [],
    "grip_forward": [ctypes.POINTER(_int), _float, _float]
    + [ctypes.POINTER(_ptr)] * 2
    + [_ptr] * 3,
    "grip_finalize": [_int] * 4 + [_ptr] * 8,
    "grip_features": [_int] * 4 + [_float] * 2 + [_ptr] * 15,
}


@dataclass(frozen=True)
class Kernels:
    """The library's functions (ctypes; arguments as in ``csrc/kernels.h``)."""

    vector_width: int  # floats per vector the library was built with
    forward: Callable
    finalize: Callable
    features: Callable


_loaded: dict[tuple[int, int], Kernels | None] = {}


def enabled() -> bool:
    """False when ``PREDGUARD_NATIVE=0`` asks for the torch decoder."""
    return os.environ.get("PREDGUARD_NATIVE", "1") != "0"


def kernels(hidden: int, steps: int) -> Kernels | None:
    """The kernels built for decoder size ``hidden`` and ``steps`` future steps.

    Returns:
        the library's functions, or ``None`` when native code is disabled or cannot be built
        here (the caller then uses torch ops).
    """
    if not enabled():
        return None
    key = (hidden, steps)
    if key not in _loaded:
        _loaded[key] = _load(hidden, steps)
    return _loaded[key]


def vector_width(hidden: int, cpu_flags: str) -> int:
    """Floats per vector: the widest of 16 (with AVX-512), 8, 4, 2, 1 that divides ``hidden``."""
    widths = (16, 8, 4, 2, 1) if "avx512f" in cpu_flags.split() else (8, 4, 2, 1)
    return next(w for w in widths if hidden % w == 0)


def _load(hidden: int, steps: int) -> Kernels | None:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        _say("no C compiler (cc, gcc or $CC) found")
        return None
    cpu = _cpu_flags()
    defines = (f"-DHID={hidden}", f"-DTFS={steps}", f"-DVW={vector_width(hidden, cpu)}")
    args = (*FLAGS, *defines)
    path = _cache_dir() / f"grip_kernels_{_digest(cc, args, cpu)}.so"
    if not path.exists() and not _build(cc, args, path):
        return None
    try:
        lib = ctypes.CDLL(str(path))
        fns = [getattr(lib, name) for name in SIGNATURES]
    except (OSError, AttributeError) as exc:
        _say(f"cannot load {path}: {exc}")
        return None
    for fn, argtypes in zip(fns, SIGNATURES.values(), strict=True):
        fn.argtypes = argtypes
        fn.restype = ctypes.c_int
    width, forward, finalize, features = fns
    finalize.restype = features.restype = None
    return Kernels(width(), forward, finalize, features)


def _build(cc: str, args: tuple[str, ...], path: Path) -> bool:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=path.parent)
        os.close(fd)
    except OSError as exc:
        _say(f"cannot write to {path.parent}: {exc}")
        return False
    try:
        proc = subprocess.run(
            [cc, *args, *map(str, SOURCES), "-o", tmp, "-lm"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["no message"])[0]
            _say(f"building the kernels failed: {first}")
            return False
        os.replace(tmp, path)  # atomic: a parallel build of the same file is harmless
        return True
    except (OSError, subprocess.SubprocessError) as exc:
        _say(f"building the kernels failed: {exc}")
        return False
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _digest(cc: str, args: tuple[str, ...], cpu: str) -> str:
    try:
        version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    except OSError:
        version = cc
    h = hashlib.sha256()
    for path in (*SOURCES, *HEADERS):
        h.update(path.read_bytes())
    flags = " ".join(a for a in args if not a.startswith("-I"))  # not the checkout's path
    for part in (version, flags, platform.machine(), cpu):
        h.update(part.encode())
    return h.hexdigest()[:16]


def _cpu_flags() -> str:
    """The CPU's feature flags (Linux), which ``-march=native`` compiles for."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("flags", "Features")):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _cache_dir() -> Path:
    root = os.environ.get("PREDGUARD_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "predguard"


def _say(msg: str) -> None:
    print(f"predguard: native kernels unavailable ({msg}); using torch ops", file=sys.stderr)

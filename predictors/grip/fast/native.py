"""Build and load the C accelerator of the GRIP+++ inference pass (``csrc/*.c``) by ctypes.

The library computes :meth:`predictors.grip.model.GripNet.forward` followed by
:func:`~predictors.grip.features.to_world` (and the scene features of
:func:`~predictors.grip.features.build_batch`) to float32 rounding on numpy buffers, in three
calls and no torch op:

- ``features.c`` ``grip_features``: the scene features, one pass per scene, into one buffer;
- ``forward.c`` ``grip_forward``: the network, on the weights re-laid out by
  :mod:`predictors.grip.fast.stacked` (``encoder.c``: the graph-temporal encoder on the
  register-blocked product of ``gemm.h``; the maneuver head; ``decoder.c``: the GRU decoder
  writing world-frame trajectories); it flags each agent's outputs finite;
- ``forward.c`` ``grip_finalize``: probabilities, validity and placeholders, as
  :func:`predictors.grip.predictor.finalize`.

``layout.c`` reports what the library was built as: the order of its pointer tables and its
constants (``grip_layout``, checked against the Python model by
:mod:`predictors.grip.fast.layout` before the library is used; a mismatch is a
:class:`~predictors.base.PredictorError`), and the instruction set and compiler
(``grip_build_info``, recorded in :attr:`Kernels.inference`).

Building needs a C compiler (``$CC``, else ``cc`` or ``gcc``): plain C with GCC vector
extensions, with the decoder's sizes and the vector width as ``-D`` constants, into
``$PREDGUARD_CACHE`` (default ``~/.cache/predguard``) under a name that hashes the sources,
the flags, the compiler's version and (for ``-march=native``) the CPU's feature flags, so a
changed source or another machine never picks up a stale library. The build writes to a
temporary file and renames it, so parallel workers can build at the same time.

``PREDGUARD_NATIVE_ARCH`` selects the target: ``native`` (default) compiles for this CPU
(``-march=native``, vectors up to 16 floats with AVX-512, fused multiply-adds);
``portable`` compiles for a baseline of the architecture (x86-64: ``-march=x86-64-v2``,
vectors of 4 floats) without contraction into fused multiply-adds (``-ffp-contract=off``), so
the same compiler and C library give the same bits on every CPU of that baseline.

Without a compiler, when the build fails, or with ``PREDGUARD_NATIVE=0``, :func:`kernels`
returns None (a failed build says why once on stderr) and the caller runs the torch path.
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

from predictors.base import PredictorError
from predictors.grip.fast import layout

CSRC = Path(__file__).parent / "csrc"
SOURCES = tuple(CSRC / f"{n}.c" for n in ("features", "forward", "encoder", "decoder", "layout"))
HEADERS = tuple(CSRC / f"{n}.h" for n in ("vec", "gemm", "kernels", "layout"))
FLAGS = ("-O3", "-std=gnu11", "-shared", "-fPIC")
ARCH_ENV = "PREDGUARD_NATIVE_ARCH"
ARCHES = ("native", "portable")
PORTABLE_WIDTH = 4  # floats per vector of the portable build (128-bit vectors)

_ptr, _int, _float = ctypes.c_void_p, ctypes.c_int, ctypes.c_float
# (argument types, result type) of every function of the library: see csrc/kernels.h
SIGNATURES: dict[str, tuple[list, type | None]] = {
    "grip_vector_width": ([], _int),
    "grip_layout": ([], ctypes.c_char_p),
    "grip_build_info": ([], ctypes.c_char_p),
    "grip_forward": (
        [ctypes.POINTER(_int), _float, _float] + [ctypes.POINTER(_ptr)] * 2 + [_ptr] * 3,
        _int,
    ),
    "grip_finalize": ([_int] * 4 + [_ptr] * 8, None),
    "grip_features": ([_int] * 4 + [_float] * 2 + [_ptr] * 4 + [ctypes.POINTER(_ptr)], None),
}


@dataclass(frozen=True)
class Kernels:
    """A loaded library: its functions (ctypes; arguments as in ``csrc/kernels.h``) and what
    it was built as.

    Attributes:
        vector_width: floats per vector it was compiled with.
        isa: the vector instruction set compiled for (``avx512``, ``avx2-fma``, ``sse4.2``,
            ...), from the compiler's predefined macros.
        compiler: name and version of the compiler that built it (``gcc-12.2``).
        arch: ``native`` or ``portable`` (``PREDGUARD_NATIVE_ARCH``).
        path: the shared library file.
    """

    vector_width: int
    isa: str
    compiler: str
    arch: str
    path: Path
    forward: Callable
    finalize: Callable
    features: Callable

    @property
    def inference(self) -> str:
        """What a prediction on this library ran, e.g. ``native/avx512-vw16/gcc-12.2``."""
        return f"native/{self.isa}-vw{self.vector_width}/{self.compiler}"


_loaded: dict[tuple[int, int, str], Kernels | None] = {}


def enabled() -> bool:
    """False when ``PREDGUARD_NATIVE=0`` asks for the torch path."""
    return os.environ.get("PREDGUARD_NATIVE", "1") != "0"


def arch() -> str:
    """The build target from ``PREDGUARD_NATIVE_ARCH`` (default ``native``).

    Raises:
        PredictorError: any other value than those of :data:`ARCHES`.
    """
    value = os.environ.get(ARCH_ENV, "native") or "native"
    if value not in ARCHES:
        raise PredictorError(f"{ARCH_ENV} must be one of {', '.join(ARCHES)}, got {value!r}")
    return value


def kernels(hidden: int, steps: int) -> Kernels | None:
    """The library built for decoder size ``hidden`` and ``steps`` future steps (built on
    first use, then loaded from the cache; one per size and target per process).

    Returns:
        the library, or ``None`` when native code is disabled or cannot be built here.

    Raises:
        PredictorError: ``PREDGUARD_NATIVE_ARCH`` is invalid, or the library's tables or
            constants differ from the Python model's (:func:`layout.check`).
    """
    if not enabled():
        return None
    key = (hidden, steps, arch())
    if key not in _loaded:
        lib = _load(hidden, steps, key[2])
        if lib is not None:  # refused before it is kept: every later call refuses it too
            want = layout.expected(hidden, steps, lib.requested_width)
            layout.check(lib.layout, want, lib.kernels.path)
        _loaded[key] = None if lib is None else lib.kernels
    return _loaded[key]


def vector_width(hidden: int, cpu_flags: str, target: str = "native") -> int:
    """Floats per vector: the widest of 16 (``native`` with AVX-512), 8, 4 (the cap of the
    ``portable`` build), 2, 1 that divides ``hidden``."""
    if target == "portable":
        widths: tuple[int, ...] = (PORTABLE_WIDTH, 2, 1)
    elif "avx512f" in cpu_flags.split():
        widths = (16, 8, 4, 2, 1)
    else:
        widths = (8, 4, 2, 1)
    return next(w for w in widths if hidden % w == 0)


def arch_flags(target: str, machine: str | None = None) -> tuple[str, ...]:
    """Compiler flags of a build target on ``machine`` (default: this one's)."""
    if target == "native":
        return ("-march=native",)
    machine = (machine or platform.machine()).lower()
    if machine in ("x86_64", "amd64"):
        return ("-march=x86-64-v2", "-mtune=generic", "-ffp-contract=off")
    if machine in ("aarch64", "arm64"):
        return ("-march=armv8-a", "-ffp-contract=off")
    return ("-ffp-contract=off",)


@dataclass(frozen=True)
class _Loaded:
    """A library before its check: the functions, its ``grip_layout`` text and the vector
    width it was compiled to have."""

    kernels: Kernels
    layout: str
    requested_width: int


def _load(hidden: int, steps: int, target: str) -> _Loaded | None:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        _say("no C compiler (cc, gcc or $CC) found")
        return None
    cpu = _cpu_flags() if target == "native" else ""  # a portable build is the same anywhere
    width = vector_width(hidden, cpu, target)
    defines = (f"-DHID={hidden}", f"-DTFS={steps}", f"-DVW={width}")
    args = (*FLAGS, *arch_flags(target), *defines)
    path = _cache_dir() / f"grip_kernels_{_digest(cc, args, cpu)}.so"
    if not path.exists() and not _build(cc, args, path):
        return None
    try:
        lib = ctypes.CDLL(str(path))
        fns = {name: getattr(lib, name) for name in SIGNATURES}
    except (OSError, AttributeError) as exc:
        _say(f"cannot load {path}: {exc}")
        return None
    for name, (argtypes, restype) in SIGNATURES.items():
        fns[name].argtypes, fns[name].restype = argtypes, restype
    isa, compiler = fns["grip_build_info"]().decode().split()
    found = Kernels(
        vector_width=fns["grip_vector_width"](),
        isa=isa,
        compiler=compiler,
        arch=target,
        path=path,
        forward=fns["grip_forward"],
        finalize=fns["grip_finalize"],
        features=fns["grip_features"],
    )
    return _Loaded(found, fns["grip_layout"]().decode(), width)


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
            [cc, *args, f"-I{CSRC}", *map(str, SOURCES), "-o", tmp, "-lm"],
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
    for part in (version, " ".join(args), platform.machine(), cpu):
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
    print(f"predguard: native kernels unavailable ({msg}); using the torch path", file=sys.stderr)

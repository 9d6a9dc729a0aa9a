"""The Python side of the C library's interface: the order of its tables and its constants.

The C code indexes its pointer tables and size array with enums generated from the lists of
``csrc/layout.h`` and exports those lists and its compile-time constants as text
(``grip_layout``). The tables here are the only order in which Python fills them
(:mod:`predictors.grip.fast.stacked`, :mod:`predictors.grip.fast.scene`), and the constants
come from the Python model; :func:`check` compares both before a library is used, so a
library that reads its inputs in another order, or was written for another model, is refused
with a :class:`~predictors.base.PredictorError` instead of giving a wrong answer.
"""

from __future__ import annotations

from pathlib import Path

from predictors.base import HIST_FEATURES, NUM_KINDS, PredictorError
from predictors.grip.features import C_EDGE, C_IN
from predictors.grip.model import GEO

# grip_forward's size[] (values: predictors.grip.fast.stacked.NativePass.run)
SIZES = ("members", "scenes", "history_frames", "agents", "hidden", "graph_feature", "blocks")
SIZES += ("node_features", "edge_features", "maneuver_hidden", "decoder_hidden", "maneuvers")
# grip_forward's w[]: keys of stacked.prepare_weights, then BLOCK_WEIGHTS of every block b
# (keys f"blk{b}.{name}")
WEIGHTS = ("edge.w", "edge.b", "in.w", "in.b", "geo_f.w", "geo_f.b", "g.w", "g.b", "head.w")
WEIGHTS += ("head.b", "man2.w", "man2.b", "z.gi", "z.h0", "gru.w", "out.wt")
BLOCK_WEIGHTS = ("w_h", "w_f", "w_t", "w_gt", "tconv.w", "tconv.b")
# grip_forward's in[]: SceneBatch fields
INPUTS = ("node", "xv", "frame_valid", "pair_valid", "dist_m", "edge", "rot", "speed", "origin")
# grip_features's out[]: the SceneBatch fields it writes
FEATURES = ("node", "frame_valid", "xv", "rot", "edge", "dist_m", "pair_valid", "speed")
FEATURES += ("origin", "heading", "agent_ok")


def expected(decoder_hidden: int, steps: int, vector_width: int) -> dict[str, tuple[str, ...]]:
    """What ``grip_layout`` must report for a library built for this decoder size, number of
    future steps and vector width (the values :mod:`~predictors.grip.fast.native` compiled it
    with), as :func:`parse` returns it."""
    return {
        "sizes": SIZES,
        "weights": WEIGHTS,
        "block_weights": BLOCK_WEIGHTS,
        "inputs": INPUTS,
        "features": FEATURES,
        "decoder_hidden": (str(decoder_hidden),),
        "future_steps": (str(steps),),
        "vector_width": (str(vector_width),),
        "history_features": (str(len(HIST_FEATURES)),),
        "node_base_features": (str(C_IN - NUM_KINDS),),
        "edge_features": (str(C_EDGE),),
        "geometry_columns": (str(GEO),),
    }


def parse(text: str) -> dict[str, tuple[str, ...]]:
    """``grip_layout``'s text (one line per table or constant: its name, then its entries)
    as name -> entries."""
    out: dict[str, tuple[str, ...]] = {}
    for line in text.splitlines():
        if line.strip():
            name, *entries = line.split()
            out[name] = tuple(entries)
    return out


def check(text: str, want: dict[str, tuple[str, ...]], library: Path | str) -> None:
    """Refuse a library whose reported layout ``text`` differs from ``want``.

    Raises:
        PredictorError: one line naming the first table or constant that differs, and where.
    """
    got = parse(text)
    for name in [*want, *(n for n in got if n not in want)]:
        have, need = got.get(name), want.get(name)
        if have == need:
            continue
        if have is None or need is None:
            side = "the Python model" if have is not None else f"the C library {library}"
            raise PredictorError(
                f"native kernels {library}: {name!r} is missing from {side}; rebuild from "
                "matching sources (or PREDGUARD_NATIVE=0)"
            )
        pos = next(
            (i for i, (a, b) in enumerate(zip(have, need, strict=False)) if a != b),
            min(len(have), len(need)),
        )
        c_entry = have[pos] if pos < len(have) else "<end>"
        py_entry = need[pos] if pos < len(need) else "<end>"
        raise PredictorError(
            f"native kernels {library}: {name}[{pos}] is {c_entry!r} in the C library but "
            f"{py_entry!r} in the Python model (predictors/grip/fast/layout.py); rebuild from "
            "matching sources (or PREDGUARD_NATIVE=0)"
        )

"""Signal programs of a ``file`` network: what the net (and its additional files) define, the
one the studied junction runs, and the shift dial's signal knobs.

- :func:`read_programs` reads every ``<tlLogic>`` of the net and the additional files (in load
  order; SUMO makes the last program loaded for a signal its active one) with its cycle
  length (sum of phase durations, seconds).
- :func:`check_program`: the junction's chosen program (``network.signal_program``, or the
  active one) must exist (SUMO's ``"off"`` always does) and, scaled by
  ``network.signal_cycle_scale``, no phase of it may outlast ``episode.duration_s``: a program
  meant for interactive use (phases of hours) would hold the ego at a red for the whole
  episode. Either is a one-line SimError listing the programs and their cycles. A cycle
  longer than the episode whose phases are shorter is said once on stderr (a warning): the
  episode sees only part of the program.
- :func:`apply_program` (after each ``libsumo.load``): switches to the chosen program, scales
  every phase's duration (and min/max duration) by ``signal_cycle_scale`` and shifts the
  program by ``signal_offset_s``: the phase shown at time ``t`` is the one the unshifted
  (scaled) program shows at ``t - signal_offset_s``.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from sim.errors import SimError

OFF = "off"


@dataclass(frozen=True)
class Program:
    cycle_s: float
    longest_phase_s: float


def read_programs(files: Iterable[Path]) -> dict[str, dict[str, Program]]:
    """``tls id -> {program id: Program}`` in load order (last = active)."""
    out: dict[str, dict[str, Program]] = {}
    for path in files:
        try:
            root = ET.parse(path).getroot()
        except (ET.ParseError, OSError) as exc:
            raise SimError(f"cannot read {path}: {exc}") from None
        for logic in root.iter("tlLogic"):
            durations = [float(p.get("duration", "0")) for p in logic.iter("phase")]
            progs = out.setdefault(logic.get("id", ""), {})
            progs.pop(logic.get("programID", "0"), None)  # re-insert: it is now the last
            progs[logic.get("programID", "0")] = Program(sum(durations), max(durations, default=0))
    return out


def describe(programs: dict[str, Program]) -> str:
    listed = [f"{pid} ({p.cycle_s:g} s)" for pid, p in programs.items()]
    return ", ".join([*listed, f"{OFF} (signals off)"])


def check_program(
    programs: dict[str, dict[str, Program]],
    tls_ids: list[str],
    chosen: str | None,
    cycle_scale: float,
    duration_s: float,
) -> None:
    """Refuse a missing program or one whose cycle outlasts the episode (module docstring)."""
    for tls in tls_ids:
        progs = programs.get(tls, {})
        pid = chosen if chosen is not None else (list(progs)[-1] if progs else None)
        if pid is None or pid == OFF:
            continue
        if pid not in progs:
            raise SimError(
                f"network.signal_program = {pid!r}: signal {tls!r} has no such program "
                f"(programs: {describe(progs)})"
            )
        cycle = progs[pid].cycle_s * cycle_scale
        longest = progs[pid].longest_phase_s * cycle_scale
        if longest > duration_s:
            raise SimError(
                f"signal {tls!r} runs program {pid!r} with a {longest:g} s phase (cycle "
                f"{cycle:g} s), longer than the episode ({duration_s:g} s): the ego could wait "
                f"at a red throughout; pick another with network.signal_program (programs: "
                f"{describe(progs)}) or set episode.duration_s >= {longest:g}"
            )
        if cycle > duration_s:
            warnings.warn(
                f"signal {tls!r}: program {pid!r} has a {cycle:g} s cycle, longer than the "
                f"episode ({duration_s:g} s)",
                stacklevel=2,
            )


def apply_program(tls_ids: list[str], chosen: str | None, cycle_scale: float, offset_s: float):
    """Switch, scale and shift the programs of ``tls_ids`` in the loaded simulation."""
    import libsumo

    tl = libsumo.trafficlight
    now = libsumo.simulation.getTime()
    for tls in tls_ids:
        if chosen is not None:
            tl.setProgram(tls, chosen)
        if tl.getProgram(tls) == OFF or (cycle_scale == 1.0 and offset_s == 0.0):
            continue
        current = tl.getProgram(tls)
        logic = next(lg for lg in tl.getAllProgramLogics(tls) if lg.programID == current)
        index = tl.getPhase(tls)
        old = [p.duration for p in logic.phases]
        # where in its cycle the program is now, in the scaled program's seconds
        pos = (sum(old[:index]) + old[index] - (tl.getNextSwitch(tls) - now)) * cycle_scale
        for p in logic.phases:
            p.duration *= cycle_scale
            p.minDur *= cycle_scale
            p.maxDur *= cycle_scale
        tl.setProgramLogic(tls, logic)
        durations = [p.duration for p in logic.phases]
        cycle = sum(durations)
        if cycle <= 0.0:
            continue
        pos = (pos - offset_s) % cycle
        start = 0.0
        for i, d in enumerate(durations):
            if pos < start + d or i == len(durations) - 1:
                tl.setPhase(tls, i)
                tl.setPhaseDuration(tls, max(start + d - pos, 0.1))
                break
            start += d

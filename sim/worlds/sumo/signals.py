"""The fixed-time signal program of a generated junction, from ``network.signals``.

Two axes: ``A`` is the south(-north) road, ``B`` the east-west road. One cycle is

- permissive left: ``A green, A yellow, B green, B yellow``; left turns get ``g`` (yield to the
  opposing through traffic), through movements ``G``, right turns ``g`` (yield to the
  pedestrians on the crossing they cut);
- protected left: ``A left, A left yellow, A through, A yellow, B left, B left yellow,
  B through, B yellow``; during the left phase only the axis' left turns have ``G``, during the
  through phase left turns have ``r`` -- unless nothing opposes them: on an axis with a single
  approach (a tee's stem) its left turns keep ``G`` through the left yellow and get ``g`` in
  the through phase (yielding to the pedestrians, as right turns do), amber only at its end.
  Why: the stem's one lane carries left and right turners; with its lefts red there, a left
  turner at the head held the rights behind it and the lane discharged ~4 vehicles per 75 s
  cycle against ~8 arriving (sumo_tee_skewed spilled back over its whole approach,
  docs/results/tee_insertion.md). Equal consecutive phases are merged (netconvert does).

Green time: ``cycle - yellows - left phases`` is split ``green_split : 1 - green_split`` between
A and B; each green is at least :data:`MIN_GREEN_S` (so a too-short cycle is lengthened).
A crossing is green with the axis that runs parallel to it (the crossing over an A arm is
walked during B's through phase) and red during yellows and left phases.

Link indices come from the net netconvert built (connections with ``tl``), so the program is
written after a first netconvert pass and merged in a second one.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from scenarios.spec import LeftTurn, Signals

MIN_GREEN_S = 4.0
AXIS_OF_ARM = {"S": "A", "N": "A", "E": "B", "W": "B"}


def _arm(edge_id: str) -> str:
    return edge_id.split("_", 1)[0]


def link_table(net_file: Path, tls_id: str = "C") -> tuple[int, dict[int, tuple[str, str]]]:
    """Number of links of ``tls_id`` and, per link index, ``(role, arm)``.

    ``role`` is ``"left"``, ``"straight"``, ``"right"`` for vehicle links (arm = approach) and
    ``"crossing"`` for pedestrian links (arm = the arm the crossing cuts).
    """
    root = ET.parse(net_file).getroot()
    crossing_arm = {
        e.get("id"): _arm(e.get("crossingEdges", "").split()[0])
        for e in root.iter("edge")
        if e.get("function") == "crossing"
    }
    table: dict[int, tuple[str, str]] = {}
    for con in root.iter("connection"):
        if con.get("tl") != tls_id:
            continue
        src, dst = con.get("from", ""), con.get("to", "")
        for key in ("linkIndex", "linkIndex2"):
            if con.get(key) is None:
                continue
            index = int(con.get(key))
            if dst in crossing_arm or src in crossing_arm:
                table[index] = ("crossing", crossing_arm.get(dst) or crossing_arm[src])
            else:
                direction = con.get("dir", "s").lower()
                role = {"l": "left", "r": "right", "t": "left"}.get(direction, "straight")
                table[index] = (role, _arm(src))
    count = max(table) + 1 if table else 0
    return count, table


def _state(table: dict[int, tuple[str, str]], count: int, rule) -> str:
    return "".join(rule(*table[i]) if i in table else "r" for i in range(count))


def phases(
    signals: Signals, table: dict[int, tuple[str, str]], count: int
) -> list[tuple[float, str]]:
    """The cycle as ``[(duration_s, state), ...]``, consecutive equal states merged."""
    protected = signals.left is LeftTurn.PROTECTED
    yellows = (4 if protected else 2) * signals.yellow_s
    lefts = 2 * signals.left_phase_s if protected else 0.0
    green_total = max(signals.cycle_s - yellows - lefts, 2 * MIN_GREEN_S)
    greens = {
        "A": max(green_total * signals.green_split, MIN_GREEN_S),
        "B": max(green_total * (1.0 - signals.green_split), MIN_GREEN_S),
    }
    approaches = {AXIS_OF_ARM[arm] + arm for role, arm in table.values() if role != "crossing"}
    opposed = {axis: sum(a[0] == axis for a in approaches) > 1 for axis in ("A", "B")}
    out: list[tuple[float, str]] = []
    for axis in ("A", "B"):
        if protected:

            def left_green(role: str, arm: str, axis: str = axis) -> str:
                return "G" if role == "left" and AXIS_OF_ARM[arm] == axis else "r"

            def left_yellow(role: str, arm: str, axis: str = axis) -> str:
                if role != "left" or AXIS_OF_ARM[arm] != axis:
                    return "r"
                return "y" if opposed[axis] else "G"  # unopposed: it goes on in the through phase

            out.append((signals.left_phase_s, _state(table, count, left_green)))
            out.append((signals.yellow_s, _state(table, count, left_yellow)))

        def through(role: str, arm: str, axis: str = axis) -> str:
            if role == "crossing":
                return "G" if AXIS_OF_ARM[arm] != axis else "r"
            if AXIS_OF_ARM[arm] != axis:
                return "r"
            if role == "straight":
                return "G"
            if role == "left" and protected and opposed[axis]:
                return "r"
            return "g"

        def yellow(role: str, arm: str, axis: str = axis) -> str:
            return "y" if through(role, arm) in "Gg" and role != "crossing" else "r"

        out.append((greens[axis], _state(table, count, through)))
        out.append((signals.yellow_s, _state(table, count, yellow)))
    merged: list[tuple[float, str]] = []  # as netconvert merges them (an unopposed left yellow)
    for duration, state in out:
        if merged and merged[-1][1] == state:
            merged[-1] = (merged[-1][0] + duration, state)
        else:
            merged.append((duration, state))
    return merged


def write_signal_program(net_file: Path, signals: Signals, out: Path, tls_id: str = "C") -> Path:
    """Write the tlLogic of ``signals`` for the net's links into ``out``; returns ``out``."""
    count, table = link_table(net_file, tls_id)
    lines = [f'<tlLogics>\n  <tlLogic id="{tls_id}" type="static" programID="0" offset="0">']
    for duration, state in phases(signals, table, count):
        lines.append(f'    <phase duration="{duration:.2f}" state="{state}"/>')
    lines.append("  </tlLogic>\n</tlLogics>\n")
    out.write_text("\n".join(lines))
    return out

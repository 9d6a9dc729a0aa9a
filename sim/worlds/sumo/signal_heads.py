"""The signals of the studied junction as a snapshot shows them: where each controlled link's
signal head stands and the state it shows (``Snapshot.signal_xy``, ``Snapshot.signal_state``),
and how long the ego's own head still lets it go (``Snapshot.ego_signal_red_in_s``: the SPaT
message a connected vehicle receives)."""

from __future__ import annotations

import math

import libsumo
import numpy as np

from sim.worlds.sumo.topology import JunctionTopology


def junction_tls_ids(topo: JunctionTopology, junction_id: str) -> list[str]:
    """The traffic lights controlling any connection into ``junction_id``, sorted."""
    return sorted(
        {
            c.getTLSID()
            for e in topo.net.getNode(junction_id).getIncoming()
            for conns in e.getOutgoing().values()
            for c in conns
            if c.getTLSID()
        }
    )


def signal_heads(
    topo: JunctionTopology, tls_ids: list[str]
) -> tuple[list[tuple[str, int]], np.ndarray]:
    """``(tls, link index)`` of each controlled link of ``tls_ids`` (of the loaded simulation)
    and ``(L, 2)`` its signal head's position, metres: the end of its incoming lane (for a
    pedestrian link: the start of the crossing)."""
    heads, xy = [], []
    net = topo.net
    for tls in tls_ids:
        for index, links in enumerate(libsumo.trafficlight.getControlledLinks(tls)):
            if not links:
                continue
            in_lane, out_lane, _ = links[0]
            if net.getLane(in_lane).getEdge().getFunction() == "walkingarea":
                pt = net.getLane(out_lane).getShape()[0]
            else:
                pt = net.getLane(in_lane).getShape()[-1]
            heads.append((tls, index))
            xy.append(pt[:2])
    return heads, np.asarray(xy, dtype=float).reshape(-1, 2)


def signal_states(tls_ids: list[str], heads: list[tuple[str, int]] | None) -> np.ndarray:
    """``(L,)`` the state character (``G``, ``g``, ``y``, ``r`` ...) each head of ``heads``
    shows now (empty without heads)."""
    states = {tls: libsumo.trafficlight.getRedYellowGreenState(tls) for tls in tls_ids}
    return np.array([states[t][i] for t, i in heads or ()], dtype="<U1")


STOP_LETTERS = "rRu"
"""Link states in which the ego may not enter (red, red-yellow); SPaT counts the time until
its link shows one of them."""


def red_in_s(tls: str, link_index: int, dt_s: float, phases: tuple | None = None) -> float:
    """Seconds from now until the first step at which link ``link_index`` of ``tls`` shows a
    stop state (red or red-yellow): what is left of its current phase, plus the phases of
    the running program that follow while they let the link go (green, amber). 0 when it
    shows one now; ``inf`` when the program never stops it. A state read at time t holds for
    the step to t + ``dt_s`` (SUMO's next switch is the last step of the phase), hence the
    one step added. ``phases`` are the program's phases (as
    ``getAllProgramLogics(...)[k].phases``) if the caller keeps them; looked up otherwise.

    Exact for fixed-time programs (the presets'); for actuated ones it counts each phase at
    the switch time SUMO has scheduled now and its later phases at their durations.
    """
    if phases is None:
        phases = program_phases(tls)
    k = libsumo.trafficlight.getPhase(tls)
    if not phases or not 0 <= k < len(phases):
        return math.inf
    if phases[k].state[link_index] in STOP_LETTERS:
        return 0.0
    left = libsumo.trafficlight.getNextSwitch(tls) - libsumo.simulation.getTime() + dt_s
    for j in range(1, len(phases)):
        phase = phases[(k + j) % len(phases)]
        if phase.state[link_index] in STOP_LETTERS:
            return max(0.0, float(left))
        left += phase.duration
    return math.inf


def program_phases(tls: str) -> tuple:
    """The phases of the program ``tls`` runs now (libsumo's ``Phase`` objects)."""
    program = libsumo.trafficlight.getProgram(tls)
    for logic in libsumo.trafficlight.getAllProgramLogics(tls):
        if logic.programID == program:
            return tuple(logic.phases)
    return ()

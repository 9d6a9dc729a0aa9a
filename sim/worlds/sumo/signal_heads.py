"""The signals of the studied junction as a snapshot shows them: where each controlled link's
signal head stands and the state it shows (``Snapshot.signal_xy``, ``Snapshot.signal_state``)."""

from __future__ import annotations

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

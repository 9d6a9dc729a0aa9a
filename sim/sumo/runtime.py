"""Process-wide libsumo state and the fixed pieces of a SUMO run (options, the ego's vType).

libsumo holds one simulation per process: :class:`Runtime` records whether it was started
and which ``SumoWorld`` owns it; :func:`close_libsumo` runs at exit (SUMO writes its outputs,
e.g. the SSM file, when a simulation ends).
"""

from __future__ import annotations

import contextlib
import xml.etree.ElementTree as ET
from pathlib import Path

import libsumo

from sim.state import SimError
from sim.sumo.demand import KIND_TYPES

SUMO_ERRORS = (libsumo.TraCIException, libsumo.FatalTraCIError)
EGO_TYPE = "predguard_ego"
EGO_ROUTE = "predguard_ego_route"
SSM_ARGS = (
    "--device.ssm.measures",
    "TTC DRAC PET",
    "--device.ssm.thresholds",
    "3.0 3.0 2.0",
    "--device.ssm.range",
    "50",
    "--device.ssm.extratime",
    "5",
    "--device.ssm.trajectories",
    "false",
)


class Runtime:
    """The process-wide libsumo state."""

    started = False
    open_world: object | None = None
    """The open SumoWorld of this process, if any."""


def close_libsumo() -> None:
    """Close libsumo if this process started it (idempotent)."""
    if Runtime.started:
        Runtime.started = False
        with contextlib.suppress(SUMO_ERRORS):
            libsumo.close()


def net_of_sumocfg(cfg: Path) -> Path:
    """The net file a ``.sumocfg`` names (``<input><net-file>``, relative to the cfg)."""
    try:
        root = ET.parse(cfg).getroot()
    except (ET.ParseError, OSError) as exc:
        raise SimError(f"cannot read network.sumocfg {cfg}: {exc}") from None
    node = root.find("./input/net-file")
    if node is None or not node.get("value"):
        raise SimError(f"network.sumocfg {cfg} names no <input><net-file>")
    net = Path(node.get("value").split(",")[0])
    return net if net.is_absolute() else cfg.parent / net


def define_ego_type() -> None:
    """The ego's vType (once per loaded simulation): a car with no driver imperfection that
    may exceed the limit; its speed is set by the caller every step."""
    if EGO_TYPE in libsumo.vehicletype.getIDList():
        return
    kt = KIND_TYPES["car"]
    libsumo.vehicletype.copy("DEFAULT_VEHTYPE", EGO_TYPE)
    libsumo.vehicletype.setVehicleClass(EGO_TYPE, "passenger")
    libsumo.vehicletype.setLength(EGO_TYPE, kt.length_m)
    libsumo.vehicletype.setWidth(EGO_TYPE, kt.width_m)
    libsumo.vehicletype.setMaxSpeed(EGO_TYPE, 40.0)
    libsumo.vehicletype.setAccel(EGO_TYPE, 4.0)
    libsumo.vehicletype.setDecel(EGO_TYPE, 8.0)
    libsumo.vehicletype.setEmergencyDecel(EGO_TYPE, 9.0)
    libsumo.vehicletype.setMinGap(EGO_TYPE, 1.0)
    libsumo.vehicletype.setImperfection(EGO_TYPE, 0.0)
    libsumo.vehicletype.setColor(EGO_TYPE, (255, 0, 0, 255))

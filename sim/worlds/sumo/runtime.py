"""Process-wide libsumo state and the fixed pieces of a SUMO run (the command line, the ego's
vType and its insertion).

libsumo holds one simulation per process: :class:`Runtime` records whether it was started
and which ``SumoWorld`` owns it; :func:`close_libsumo` runs at exit (SUMO writes its outputs,
e.g. the SSM file, when a simulation ends).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from pathlib import Path

import libsumo
import numpy as np
from sumolib.geomhelper import positionAtShapeOffset

from sim.worlds.sumo.demand import KIND_TYPES
from sim.worlds.sumo.snapshot import EGO_ID

SUMO_ERRORS = (libsumo.TraCIException, libsumo.FatalTraCIError)
EGO_TYPE = "predguard_ego"
EGO_ROUTE = "predguard_ego_route"
# Ego insertion (see ``clear_front_position``)
EGO_INSERT_GAP_M = 1.0  # bumper gap kept to the vehicles ahead of and behind the ego, m
EGO_INSERT_MAX_SHIFT_M = 60.0  # how far upstream of its nominal start the ego may appear, m
# (60 m: at high demand the queue can cover the nominal start for a whole episode)
EGO_INSERT_STEP_M = 0.5  # spacing of the candidate start positions, m
# spacing of the slower start speeds tried when no spot is clear at the ego's own speed, m/s
# (a stem queued over its start all episode long: sumo_tee_skewed, docs/results/tee_insertion.md)
EGO_INSERT_SPEED_STEP_MPS = 0.5
EGO_INSERT_BRAKE_MPS2 = 4.0  # braking the ego is assumed to use to match a slower leader
EGO_INSERT_REACTION_S = 0.5  # time before the closing vehicle starts braking, s
# time to collision kept at insertion where the two close in: an ego dropped 5 m behind a car
# 4 m/s slower (the braking rule alone allows that) starts at TTC 1.25 s, a TTC breach the
# episode's metrics would charge to the planner
EGO_INSERT_TTC_S = 3.0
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


def sumo_command(
    inputs: Sequence[str],
    seed: int,
    dt_s: float,
    ssm_output: Path | None,
    extra: Sequence[str] = (),
) -> list[str]:
    """The SUMO command line (without the binary) of an episode: the network and demand
    ``inputs`` (``-n``/``-r`` or ``-c``), ``seed``, the step ``dt_s`` (s), collisions checked on
    junctions with action ``warn`` and only physical overlaps counting, the ego's SSM device
    writing to ``ssm_output`` (its folder is created; ``None``: no device), then ``extra``."""
    args = [
        *inputs,
        "--seed",
        str(int(seed)),
        "--step-length",
        f"{dt_s:g}",
        "--no-step-log",
        "true",
        "--no-warnings",
        "true",
        "--duration-log.disable",
        "true",
        "--collision.check-junctions",
        "true",
        "--collision.action",
        "warn",
        "--intermodal-collision.action",
        "warn",
        "--collision.mingap-factor",
        "0",
    ]
    if ssm_output is not None:
        ssm_output.parent.mkdir(parents=True, exist_ok=True)
        args += ["--device.ssm.explicit", EGO_ID, "--device.ssm.file", str(ssm_output)]
        args += list(SSM_ARGS)
    return args + list(extra)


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


def clear_front_position(
    candidates: Sequence[float],
    ego_length_m: float,
    ego_speed_mps: float,
    fronts_m: np.ndarray,
    lengths_m: np.ndarray,
    speeds_mps: np.ndarray,
    decels_mps2: np.ndarray,
    gap_m: float = EGO_INSERT_GAP_M,
) -> float | None:
    """The first of ``candidates`` (front-bumper lane positions, m) where the ego fits.

    The ego's footprint ``[front - ego_length, front]`` must keep ``gap_m`` to every other
    vehicle on its lane (fronts ``fronts_m (M,)``, lengths, speeds, decelerations), plus,
    where the two close in at ``dv > 0`` (a slower leader, a faster follower), the relative
    distance covered in a reaction time ``EGO_INSERT_REACTION_S`` and while the closing
    one brakes to the other's speed: ``dv * 0.5 s + dv^2 / (2 b)``, ``b`` =
    ``EGO_INSERT_BRAKE_MPS2`` for the ego, the follower's own deceleration behind, and at least
    ``dv * EGO_INSERT_TTC_S`` (the time to collision at insertion). ``None`` when no
    candidate fits.
    """
    fronts = np.asarray(fronts_m, dtype=float)
    rears = fronts - np.asarray(lengths_m, dtype=float)
    v, v0 = np.asarray(speeds_mps, dtype=float), float(ego_speed_mps)
    close_ahead, close_behind = np.maximum(0.0, v0 - v), np.maximum(0.0, v - v0)
    decel = np.maximum(np.asarray(decels_mps2, dtype=float), 0.5)
    react = EGO_INSERT_REACTION_S
    need_ahead = gap_m + close_ahead * react + close_ahead**2 / (2.0 * EGO_INSERT_BRAKE_MPS2)
    need_behind = gap_m + close_behind * react + close_behind**2 / (2.0 * decel)
    need_ahead = np.maximum(need_ahead, close_ahead * EGO_INSERT_TTC_S)
    need_behind = np.maximum(need_behind, close_behind * EGO_INSERT_TTC_S)
    x = np.asarray(candidates, dtype=float)[:, None]  # (C, 1) against (M,)
    ego_rear = x - ego_length_m
    ahead = rears >= x  # wholly ahead of the ego's front
    behind = fronts <= ego_rear  # wholly behind its rear
    ok = np.where(
        ahead,
        rears - x >= need_ahead,
        np.where(behind, ego_rear - fronts >= need_behind, False),
    ).all(axis=1)
    first = np.flatnonzero(ok)
    return float(x[first[0], 0]) if first.size else None


def lane_occupants(lane_id: str, exclude: str) -> tuple[np.ndarray, ...]:
    """``(fronts, lengths, speeds, decels)`` ``(M,)`` of the vehicles on ``lane_id`` at the
    last step (lane positions of the front bumpers, m), ``exclude`` left out."""
    ids = [v for v in libsumo.lane.getLastStepVehicleIDs(lane_id) if v != exclude]
    veh = libsumo.vehicle
    return (
        np.array([veh.getLanePosition(v) for v in ids], dtype=float),
        np.array([veh.getLength(v) for v in ids], dtype=float),
        np.array([veh.getSpeed(v) for v in ids], dtype=float),
        np.array([veh.getDecel(v) for v in ids], dtype=float),
    )


def max_insert_shift_m(
    lane_shape: Sequence[tuple[float, ...]], front_m: float, centre: np.ndarray, radius_m: float
) -> float:
    """How far upstream of lane position ``front_m`` the ego's front may start and still be
    within ``radius_m`` of the junction ``centre`` (metres; at most ``EGO_INSERT_MAX_SHIFT_M``):
    the snapshot holds only agents inside the radius, so an ego started outside it would not
    see the vehicles just ahead of it (a car entering the radius 3.5 m ahead of such an ego was
    its first sight of it)."""
    shifts = np.arange(0.0, EGO_INSERT_MAX_SHIFT_M + 1e-9, EGO_INSERT_STEP_M)
    ok = 0.0
    for shift in shifts:
        pos = max(0.0, front_m - shift)
        xy = np.asarray(positionAtShapeOffset(lane_shape, pos)[:2], dtype=float)
        if np.hypot(*(xy - centre[:2])) > radius_m:
            break
        ok = float(shift)
    return ok


def ego_insert_spot(
    front_m: float,
    speed_mps: float,
    dt_s: float,
    ego_length_m: float,
    max_shift_m: float,
    occupants: tuple[np.ndarray, ...],
) -> tuple[float, float] | None:
    """Where and how fast the ego can be added to its lane this step: ``(x, v)``, its front
    lane position ``x`` (m) before the step and its speed ``v`` (m/s); ``None`` when nothing
    fits. ``occupants``: the lane's ``(fronts, lengths, speeds, decels)`` (:func:`lane_occupants`).

    First at ``speed_mps``, at the clear spot (:func:`clear_front_position`) nearest upstream of
    ``front_m - v * dt`` within ``max_shift_m``; only if none is clear at that speed, at the
    highest lower speed on the ``EGO_INSERT_SPEED_STEP_MPS`` grid (down to standing) at which a
    spot there is clear, as a driver who reached the tail of a queue would be (SUMO's
    ``departSpeed="max"``). A spot clear at ``speed_mps`` is never traded for a slower start.
    """
    shifts = np.arange(0.0, max(0.0, max_shift_m) + 1e-9, EGO_INSERT_STEP_M)
    n_slower = math.ceil(speed_mps / EGO_INSERT_SPEED_STEP_MPS - 1e-9)
    slower = [max(0.0, speed_mps - k * EGO_INSERT_SPEED_STEP_MPS) for k in range(1, n_slower + 1)]
    for v in [speed_mps, *slower]:  # the last one is 0 (standing)
        cands = [x for x in (front_m - v * dt_s - shifts) if x >= ego_length_m]
        x = clear_front_position(cands, ego_length_m, v, *occupants)
        if x is not None:
            return x, v
    return None


def insert_ego(
    edges: Sequence[str],
    lane_id: str,
    lane_index: int,
    front_m: float,
    speed_mps: float,
    dt_s: float,
    max_shift_m: float = EGO_INSERT_MAX_SHIFT_M,
) -> tuple[float, float] | None:
    """Add the ego at the spot and speed of :func:`ego_insert_spot` (``front_m``: its nominal
    front after this step, lane position in m; ``speed_mps`` its nominal speed); ``None``
    (nothing added) when no spot within ``max_shift_m`` upstream is clear even standing.

    The ego is forced onto its lane with ``moveTo`` ``v * dt`` behind the chosen spot, so
    it reaches the spot at the end of the step; speed mode and lane-change mode 0.

    Returns:
        ``(front, v)``: the ego's front lane position after the step (m) and its speed (m/s).
    """
    define_ego_type()
    length = libsumo.vehicletype.getLength(EGO_TYPE)
    occupants = lane_occupants(lane_id, EGO_ID)
    spot = ego_insert_spot(front_m, speed_mps, dt_s, length, max_shift_m, occupants)
    if spot is None:
        return None
    x, v = spot
    travel = v * dt_s
    if EGO_ROUTE not in libsumo.route.getIDList():
        libsumo.route.add(EGO_ROUTE, list(edges))
    libsumo.vehicle.add(
        EGO_ID,
        EGO_ROUTE,
        typeID=EGO_TYPE,
        depart="now",
        departLane=str(lane_index),
        departPos=f"{x + travel:.2f}",
        departSpeed=f"{v:.2f}",
    )
    libsumo.vehicle.setSpeedMode(EGO_ID, 0)
    libsumo.vehicle.setLaneChangeMode(EGO_ID, 0)
    libsumo.vehicle.moveTo(EGO_ID, lane_id, x)
    libsumo.vehicle.setSpeed(EGO_ID, v)
    return x + travel, v

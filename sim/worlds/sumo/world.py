"""``SumoWorld``: the SUMO backend of :class:`sim.worlds.base.World`, through libsumo.

Design:

- One libsumo simulation per process (libsumo's rule). The first ``reset`` of the process calls
  ``libsumo.start``; every later ``reset`` (of this or a later world) calls ``libsumo.load``
  with the episode's arguments, so the process is never restarted. Only one ``SumoWorld`` may
  be open at a time in a process (a second one raises :class:`SimError`); ``close`` frees the
  slot. ``close`` leaves libsumo loaded (the next world reloads it) unless ``ssm_output`` is
  set, in which case it closes libsumo so SUMO writes the SSM file.
- Episode timing: ``t0 = begin + episode.warmup_s`` (at least one step); ``reset`` runs the
  warm-up and returns the snapshot at ``t0``; ``done`` once ``t >= t0 + episode.duration_s``
  or SUMO expects no more road users. Deterministic: ``--seed <seed>``, no random time.
  ``warm_up(seed)`` runs only the start-up and warm-up (to ``t0 - dt``, before the step that
  inserts the ego) and the next ``reset(seed)`` goes on from there: a process forked after
  ``warm_up`` carries the warmed-up simulation, so every fork starts its episode from the
  same traffic (:mod:`sim.experiments.cell_group`; SUMO's own ``saveState``/``loadState``
  does not restore it: pedestrians jump, see that module).
- The ego (``ego.enabled``): vehicle ``"ego"`` (int id 0) of vType ``predguard_ego`` on the
  movement from ``ego.approach`` with ``ego.turn``, on the leftmost lane that makes a left
  turn (rightmost otherwise), its front ``ego.start_offset_m`` before the stop line, appearing
  at ``t0 + ego.depart_s`` at ``min(target speed, lane limit)``. It is forced in with
  ``moveTo`` only where its footprint is clear (:func:`sim.worlds.sumo.runtime.insert_ego`): 1 m
  bumper gaps to the vehicles ahead and behind on its lane, plus room to slow to a slower
  leader at 4 m/s^2 or for a faster follower to slow to its speed. If the nominal spot is
  taken it appears at the nearest clear spot up to ``EGO_INSERT_MAX_SHIFT_M`` (60 m) upstream
  where its front is still within ``episode.radius_m`` of the junction centre (outside it the
  snapshot would not show it the vehicles just ahead; ``EGO_INSERT_STEP_M``, 0.5 m grid;
  :mod:`sim.worlds.sumo.runtime`), at least 3 s of closing speed from the vehicles ahead and
  behind (``EGO_INSERT_TTC_S``); if none is
  clear it waits, stepping the world without the ego, and retries every step
  (:attr:`ego_depart_t_s`, :attr:`ego_start_pos_m` say when and where it appeared); a lane
  that stays blocked until the episode ends is a SimError. Deterministic (SUMO state only).
  Speed mode 0 and lane-change mode 0: no safety checks, so a bad command really collides.
  ``step(a)``
  sets its speed to ``max(0, v + a * dt)``; ``None`` holds the current speed. The ego is
  always in the snapshot while it is in the network, even outside the radius. It leaves the
  simulation on its exit, ``EXIT_INSIDE_RADIUS_M`` inside the radius
  (:func:`sim.worlds.sumo.egoplan.exit_point`), on every network. On ``file``
  networks the ego's route comes from :mod:`sim.worlds.sumo.egoplan` (compass approach, the
  movement's car lane, a start up to several edges upstream, an exit beyond the junction; a
  movement that does not exist is a SimError listing those that do), SUMO runs sanitised
  copies of the scenario's files (:mod:`sim.worlds.sumo.sumocfg`: it writes only into this
  world's temporary folder), with the shift applied to its vTypes and demand
  (:mod:`sim.worlds.sumo.filedemand`) and its signal program checked, picked, scaled and
  shifted (:mod:`sim.worlds.sumo.programs`); speeds and lane positions are in drawn metres
  where lanes declare other lengths (:mod:`sim.worlds.sumo.snapshot`).
- Collisions: ``--collision.check-junctions``, action ``warn`` (vehicles and pedestrians keep
  going, so an overlap is reported on every step it lasts), ``--collision.mingap-factor 0``
  (only physical overlaps count).
- ``ssm_output``: the ego gets SUMO's SSM device: measures TTC, DRAC and PET with thresholds
  3.0 s, 3.0 m/s^2 and 2.0 s, range 50 m, extra time 5 s, no trajectories; SUMO writes the
  XML file when the episode ends (next ``reset`` overwrites it, ``close`` flushes it).
- Any libsumo error during ``reset``/``step`` becomes ``SimError("SUMO: <message>")``.
"""

from __future__ import annotations

import atexit
import contextlib
import math
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

import libsumo
import numpy as np

from scenarios.spec import NetworkType, Scenario
from sim.errors import SimError
from sim.types import RoadMap, Snapshot
from sim.worlds.sumo.demand import write_routes
from sim.worlds.sumo.egoplan import exit_point, plan_ego
from sim.worlds.sumo.filedemand import VTypeShift
from sim.worlds.sumo.netgen import ARM_OF_APPROACH, JUNCTION_ID, build_network
from sim.worlds.sumo.programs import apply_program, check_program, read_programs
from sim.worlds.sumo.roadmap import build_road_map
from sim.worlds.sumo.runtime import (
    SSM_ARGS,
    SUMO_ERRORS,
    Runtime,
    close_libsumo,
    insert_ego,
    max_insert_shift_m,
)
from sim.worlds.sumo.snapshot import (
    EGO_ID,
    PERSON_VARS,
    VEHICLE_VARS,
    SnapshotBuilder,
    lane_factors,
)
from sim.worlds.sumo.sumocfg import prepare_inputs
from sim.worlds.sumo.topology import JunctionTopology, read_net

tc = libsumo.constants


class SumoWorld:
    """A SUMO simulation of one scenario (see the module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        ssm_output: Path | None = None,
        extra_args: Sequence[str] = (),
    ) -> None:
        if Runtime.open_world is not None:
            raise SimError(
                "another SumoWorld is open in this process; close it first "
                "(libsumo runs one simulation per process)"
            )
        self.scenario = scenario
        self.dt_s = scenario.episode.step_s
        self.ssm_output = Path(ssm_output) if ssm_output is not None else None
        self._extra = list(extra_args)
        self._workdir = Path(tempfile.mkdtemp(prefix="predguard_sumo_"))
        self._closed = False
        self._started_episode = False
        self._warm_seed: int | None = None  # the seed of a warm_up() not yet used by reset()
        try:
            self._prepare()
        except BaseException:
            shutil.rmtree(self._workdir, ignore_errors=True)
            raise
        Runtime.open_world = self

    # -- set-up -------------------------------------------------------------------------

    def _prepare(self) -> None:
        sc = self.scenario
        net = sc.network
        self.generated = net.type is not NetworkType.FILE
        if self.generated:
            net_file = build_network(net)
            self.net_file = Path(net_file)
            self.junction_id = JUNCTION_ID
            self.topo = JunctionTopology.of(read_net(str(net_file)), JUNCTION_ID)
            routes = write_routes(sc, self.topo, self._workdir / "demand.rou.xml")
            self._inputs = ["-n", str(net_file), "-r", str(routes)]
        else:
            cfg = Path(net.sumocfg)
            if not cfg.is_absolute() and sc.source:
                cfg = Path(sc.source).parent / cfg
            if not cfg.exists():
                raise SimError(f"network.sumocfg not found: {cfg}")
            shift = VTypeShift(sc)
            types_file = self._workdir / "predguard_types.add.xml"

            def ours() -> list[Path]:
                made = shift.default_types_file(shift.seen, types_file)
                return [made] if made is not None else []

            inputs = prepare_inputs(cfg, self._workdir, vtype_edit=shift, first_additional=ours)
            self.file_inputs = inputs
            self.net_file = Path(inputs.net_file)
            self.junction_id = str(net.junction_id)
            self.topo = JunctionTopology.of(
                read_net(str(inputs.net_file)), self.junction_id, geometric=True
            )
            self._inputs = ["-c", str(inputs.config)]
        self._ego_lanes: tuple[str, ...] | None = None
        self._ego_path: tuple[str, ...] | None = None
        self._ego_exit_lane: str | None = None
        self._ego_arrival_pos: float | None = None
        self._ego_stop_s: float | None = None
        if sc.ego.enabled:
            if self.generated:
                self._plan_ego()
            else:
                self._plan_file_ego()
        self._ego_max_shift = 0.0
        if sc.ego.enabled:
            start = self.topo.net.getLane(self._ego_start_lane)
            self._ego_max_shift = max_insert_shift_m(
                start.getShape(), self._ego_depart_pos, self.topo.centre, sc.episode.radius_m
            )
        self._road_map = build_road_map(
            self.topo,
            self._ego_lanes,
            sc.episode.radius_m,
            speed_limit_mps=None,
            generated=self.generated,
            ego_path=self._ego_path,
            ego_stop_s_m=self._ego_stop_s,
        )
        self._tls_ids = sorted(
            {
                c.getTLSID()
                for e in self.topo.net.getNode(self.junction_id).getIncoming()
                for conns in e.getOutgoing().values()
                for c in conns
                if c.getTLSID()
            }
        )
        if not self.generated:
            files = [self.file_inputs.net_file, *self.file_inputs.additional_files]
            self.programs = read_programs(files)
            check_program(
                self.programs,
                self._tls_ids,
                net.signal_program,
                net.signal_cycle_scale,
                sc.episode.duration_s,
            )
        self._lane_factors = {} if self.generated else lane_factors(self.topo.net)
        self._builder = SnapshotBuilder(self.topo, self.dt_s, self._lane_factors)
        self._ego_factor = 1.0
        self._heads: list[tuple[str, int]] | None = None
        self._head_xy = np.zeros((0, 2))

    def _plan_ego(self) -> None:
        ego = self.scenario.ego
        if self.generated:
            in_edge = f"{ARM_OF_APPROACH[ego.approach.value]}_in"
        else:
            in_edge = self.topo.edge_for_approach(ego.approach.value)
        out_edge = self.topo.out_edge_for(in_edge, ego.turn.value)
        if out_edge is None:
            have = ", ".join(sorted(self.topo.maneuvers_from(in_edge))) or "none"
            raise SimError(
                f"ego.turn = {ego.turn.value!r} does not exist from approach "
                f"{ego.approach.value!r} (edge {in_edge}); available: {have}"
            )
        self._ego_lanes = self.topo.movement_lanes(in_edge, out_edge, ego.turn.value)
        lane = self.topo.net.getLane(self._ego_lanes[0])
        if ego.start_offset_m > lane.getLength():
            raise SimError(
                f"ego.start_offset_m = {ego.start_offset_m} exceeds the approach lane length "
                f"{lane.getLength():.1f} m"
            )
        self._ego_edges = [in_edge, out_edge]
        self._ego_start_lane = self._ego_lanes[0]
        # the ego leaves inside the radius of interest, as on file networks: further on it
        # drives towards road users the snapshot does not show (seed 5001 of sumo_cross,
        # going straight, rear-ended a bicycle 40 m outside the radius at 10 m/s)
        _, down, self._ego_arrival_pos = exit_point(
            self.topo, self._ego_lanes[-1], self.scenario.episode.radius_m
        )
        self._ego_exit_lane = down[-1] if down else self._ego_lanes[-1]
        self._ego_lane_index = lane.getIndex()
        self._ego_depart_pos = lane.getLength() - ego.start_offset_m
        self._ego_depart_speed = min(ego.target_speed_mps, lane.getSpeed())

    def _plan_file_ego(self) -> None:
        ego = self.scenario.ego
        plan = plan_ego(
            self.topo,
            ego.approach.value,
            ego.turn.value,
            ego.start_offset_m,
            offset_explicit="start_offset_m" in ego.model_fields_set,
            radius_m=self.scenario.episode.radius_m,
        )
        self.ego_plan = plan
        self._ego_lanes = plan.movement.lane_ids
        self._ego_path = plan.lane_path
        self._ego_exit_lane = plan.lane_path[-1]
        self._ego_stop_s = plan.stop_s_m
        self._ego_edges = list(plan.edges)
        self._ego_start_lane = plan.start_lane
        self._ego_arrival_pos = plan.arrival_pos_m
        self._ego_lane_index = plan.start_lane_index
        self._ego_depart_pos = plan.depart_pos_m
        speed = self.topo.net.getLane(plan.start_lane).getSpeed()
        self._ego_depart_speed = min(ego.target_speed_mps, speed)

    def sumo_args(self, seed: int) -> list[str]:
        """The SUMO command line (without the binary) of an episode with ``seed``."""
        args = [
            *self._inputs,
            "--seed",
            str(int(seed)),
            "--step-length",
            f"{self.dt_s:g}",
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
        if self.ssm_output is not None and self.scenario.ego.enabled:
            self.ssm_output.parent.mkdir(parents=True, exist_ok=True)
            args += ["--device.ssm.explicit", EGO_ID, "--device.ssm.file", str(self.ssm_output)]
            args += list(SSM_ARGS)
        return args + self._extra

    # -- World protocol -----------------------------------------------------------------

    @property
    def road_map(self) -> RoadMap:
        return self._road_map

    @property
    def done(self) -> bool:
        return self._started_episode and (self._t >= self._t_end - 1e-6 or self._expected_none)

    def reset(self, seed: int) -> Snapshot:
        if self._closed:
            raise SimError("this SumoWorld is closed")
        try:
            return self._reset(seed)
        except SUMO_ERRORS as exc:
            raise SimError(f"SUMO: {_one_line(exc)}") from None

    def warm_up(self, seed: int) -> None:
        """Start the episode of ``seed`` and run its warm-up, stopping before the step that
        inserts the ego; the next :meth:`reset` with the same ``seed`` goes on from here
        (once), and gives the same episode as a ``reset(seed)`` alone.

        Raises:
            SimError: a closed world, or any SUMO error (one line).
        """
        if self._closed:
            raise SimError("this SumoWorld is closed")
        try:
            self._warm(seed)
        except SUMO_ERRORS as exc:
            raise SimError(f"SUMO: {_one_line(exc)}") from None
        self._warm_seed = int(seed)

    def _reset(self, seed: int) -> Snapshot:
        if self._warm_seed != int(seed):
            self._warm(seed)
        self._warm_seed = None
        self._advance()
        if self._heads is None:
            self._find_signal_heads()
        self._started_episode = True
        return self._snapshot()

    def _warm(self, seed: int) -> None:
        """(Re)load SUMO for ``seed`` and run the warm-up up to ``t0 - dt``."""
        self._warm_seed = None
        self._started_episode = False
        args = self.sumo_args(seed)
        if not Runtime.started:
            libsumo.start(["sumo", *args])
            Runtime.started = True
            atexit.register(close_libsumo)
        else:
            libsumo.load(args)
        begin = libsumo.simulation.getTime()
        ep = self.scenario.episode
        warm_steps = max(1, round(ep.warmup_s / self.dt_s))
        self._t0 = begin + warm_steps * self.dt_s
        self._t_end = self._t0 + ep.duration_s
        self._builder.reset()
        self._ego_state = "absent"
        self._ego_speed = 0.0
        self._ego_factor = 1.0
        radius = ep.radius_m
        libsumo.junction.subscribeContext(
            self.junction_id, tc.CMD_GET_VEHICLE_VARIABLE, radius, list(VEHICLE_VARS)
        )
        libsumo.junction.subscribeContext(
            self.junction_id, tc.CMD_GET_PERSON_VARIABLE, radius, list(PERSON_VARS)
        )
        self.ego_depart_t_s, self.ego_start_pos_m = math.nan, math.nan
        if self.scenario.ego.enabled:
            self._ego_state = "scheduled"
            self._ego_depart_t = self._t0 + self.scenario.ego.depart_s
        if not self.generated:
            net = self.scenario.network
            apply_program(
                self._tls_ids, net.signal_program, net.signal_cycle_scale, net.signal_offset_s
            )
        if warm_steps > 1:
            libsumo.simulationStep(self._t0 - self.dt_s)

    def _advance(self) -> None:
        """One SUMO step; inserts the ego in the step that ends at its departure time, or in
        a later one once its lane is clear (see the module docstring)."""
        t_next = libsumo.simulation.getTime() + self.dt_s
        if self._ego_state == "scheduled" and t_next >= self._ego_depart_t - 1e-6:
            v0 = self._ego_depart_speed
            front = insert_ego(
                self._ego_edges,
                self._ego_start_lane,
                self._ego_lane_index,
                self._ego_depart_pos,
                v0,
                self.dt_s,
                self._ego_max_shift,
            )
            if front is not None:
                self._ego_speed, self._ego_state = v0, "pending"
                self.ego_depart_t_s, self.ego_start_pos_m = t_next, front
            elif t_next >= self._t_end - 1e-6:
                raise SimError(
                    f"cannot insert the ego: its lane {self._ego_start_lane} stayed occupied "
                    f"near its start (lane position {self._ego_depart_pos:.1f} m) until the end"
                )
        libsumo.simulationStep()

    def _find_signal_heads(self) -> None:
        """Position of each controlled link's signal head: end of its incoming lane (for a
        pedestrian link: the start of the crossing)."""
        heads, xy = [], []
        net = self.topo.net
        for tls in self._tls_ids:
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
        self._heads = heads
        self._head_xy = np.asarray(xy, dtype=float).reshape(-1, 2)

    def step(self, ego_accel_mps2: float | None = None) -> Snapshot:
        if self._closed or not self._started_episode:
            raise SimError("call reset(seed) on an open SumoWorld before step()")
        if self.done:
            raise SimError(f"the episode is over (t = {self._t:.1f} s); call reset(seed)")
        if ego_accel_mps2 is not None and not math.isfinite(ego_accel_mps2):
            raise SimError(f"ego_accel_mps2 must be finite, got {ego_accel_mps2}")
        try:
            if self._ego_state == "active":
                a = 0.0 if ego_accel_mps2 is None else float(ego_accel_mps2)
                if self._ego_factor != 1.0:  # ``a`` is in drawn metres (see snapshot.py)
                    a = a / self._ego_factor
                libsumo.vehicle.setSpeed(EGO_ID, max(0.0, self._ego_speed + a * self.dt_s))
            self._advance()
            return self._snapshot()
        except SUMO_ERRORS as exc:
            raise SimError(f"SUMO: {_one_line(exc)}") from None

    def _track_ego(self) -> None:
        if self._ego_state == "pending" and EGO_ID in libsumo.vehicle.getIDList():
            libsumo.vehicle.subscribe(EGO_ID, list(VEHICLE_VARS))
            self._ego_state = "active"
        elif self._ego_state == "active" and (
            EGO_ID in libsumo.simulation.getArrivedIDList()
            or EGO_ID in libsumo.simulation.getStartingTeleportIDList()
        ):
            self._ego_state = "gone"

    def _ego_at_exit(self, ego_vals: dict) -> bool:
        """Whether the ego reached its exit inside the radius of interest (SUMO's ``arrivalPos``
        is not honoured for a vehicle placed with ``moveTo``)."""
        if self._ego_arrival_pos is None or self._ego_exit_lane is None:
            return False
        lane = ego_vals.get(tc.VAR_LANE_ID, "")
        at_end = ego_vals[tc.VAR_LANEPOSITION] >= self._ego_arrival_pos
        return lane == self._ego_exit_lane and at_end

    def _snapshot(self) -> Snapshot:
        self._t = libsumo.simulation.getTime()
        self._expected_none = libsumo.simulation.getMinExpectedNumber() <= 0
        self._track_ego()
        results = libsumo.junction.getContextSubscriptionResults(self.junction_id)
        ego_signal = ""
        if self._ego_state == "active":
            ego_vals = libsumo.vehicle.getSubscriptionResults(EGO_ID)
            if ego_vals and self._ego_at_exit(ego_vals):
                # its exit inside the radius: gone, as if it had arrived in this step (its
                # subscription first: SUMO's next step would still look the ego up for it)
                libsumo.vehicle.unsubscribe(EGO_ID)
                libsumo.vehicle.remove(EGO_ID, tc.REMOVE_ARRIVED)
                results = {k: v for k, v in results.items() if k != EGO_ID}
                ego_vals = None
            if ego_vals:
                results = dict(results)
                results[EGO_ID] = ego_vals
                self._ego_speed = ego_vals[tc.VAR_SPEED]
                if self._lane_factors:
                    lane = ego_vals.get(tc.VAR_LANE_ID, "")
                    self._ego_factor = self._lane_factors.get(lane, 1.0)
                nxt = libsumo.vehicle.getNextTLS(EGO_ID)
                ego_signal = nxt[0][3] if nxt else ""
            else:
                self._ego_state = "gone"
        arr = self._builder.arrays(results)
        collisions = self._builder.collisions()
        states = {tls: libsumo.trafficlight.getRedYellowGreenState(tls) for tls in self._tls_ids}
        signal_state = np.array([states[t][i] for t, i in self._heads or ()], dtype="<U1")
        return Snapshot(
            t_s=float(self._t),
            ids=arr["ids"],
            kind=arr["kind"],
            xy=arr["xy"],
            heading=arr["heading"],
            speed=arr["speed"],
            accel=arr["accel"],
            size=arr["size"],
            ego=arr["ego"],
            route_maneuver=arr["route_maneuver"],
            collisions=collisions,
            ego_signal=ego_signal,
            signal_xy=self._head_xy,
            signal_state=signal_state,
            lane_of=arr["lane_of"],
        )

    @property
    def sumo_ids(self) -> dict[str, int]:
        """SUMO id -> int id of the current episode (a copy)."""
        return dict(self._builder.int_ids)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if Runtime.open_world is self:
            Runtime.open_world = None
            if self.ssm_output is not None:
                close_libsumo()  # SUMO writes device outputs when the simulation ends
        shutil.rmtree(self._workdir, ignore_errors=True)

    def __enter__(self) -> SumoWorld:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:  # a forgotten world must not block the process' slot
        with contextlib.suppress(Exception):
            self.close()


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__

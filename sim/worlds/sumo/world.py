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
- The ego (``ego.enabled``): vehicle ``"ego"`` (int id 0) of vType ``predguard_ego``, on the
  route and start of :mod:`sim.worlds.sumo.ego_spawn`, appearing at ``t0 + ego.depart_s`` at
  ``min(target speed, lane limit)`` where its footprint is clear, else at the nearest clear spot
  upstream within the radius, else there at the highest lower speed that fits (joining a
  queue), else a step later (:mod:`sim.worlds.sumo.ego_control`; :attr:`ego_start` records
  where, when and how fast it appeared against what was asked); a lane that stays blocked
  until the episode ends is a SimError. Speed mode and lane-change mode 0: no
  safety checks, so a bad command really collides. ``step(a)`` sets its speed to
  ``max(0, v + a * dt)``; ``None`` holds the current speed. The ego is always in the snapshot
  while it is in the network, even outside the radius. It leaves the simulation on its exit,
  ``EXIT_INSIDE_RADIUS_M`` inside the radius (:func:`sim.worlds.sumo.egoplan.exit_point`), on
  every network.
- File networks: SUMO runs sanitised copies of the scenario's files
  (:mod:`sim.worlds.sumo.sumocfg`: it writes only into this world's temporary folder), with the
  shift applied to its vTypes and demand (:mod:`sim.worlds.sumo.filedemand`) and its signal
  program checked, picked, scaled and shifted (:mod:`sim.worlds.sumo.programs`); speeds and lane
  positions are in drawn metres where lanes declare other lengths
  (:mod:`sim.worlds.sumo.snapshot`).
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
from sim.worlds.sumo.ego_control import EgoControl
from sim.worlds.sumo.ego_spawn import EgoSpawn, file_ego_spawn, generated_ego_spawn
from sim.worlds.sumo.filedemand import VTypeShift
from sim.worlds.sumo.netgen import JUNCTION_ID, build_network
from sim.worlds.sumo.programs import apply_program, check_program, read_programs
from sim.worlds.sumo.roadmap import build_road_map
from sim.worlds.sumo.runtime import SUMO_ERRORS, Runtime, close_libsumo, sumo_command
from sim.worlds.sumo.signal_heads import junction_tls_ids, signal_heads, signal_states
from sim.worlds.sumo.snapshot import PERSON_VARS, VEHICLE_VARS, SnapshotBuilder, lane_factors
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
        radius = sc.episode.radius_m
        spawn: EgoSpawn | None = None  # no ego
        if sc.ego.enabled and self.generated:
            spawn = generated_ego_spawn(self.topo, sc.ego, radius)
        elif sc.ego.enabled:
            spawn, self.ego_plan = file_ego_spawn(self.topo, sc.ego, radius)
        self._road_map = build_road_map(
            self.topo,
            spawn.lanes if spawn is not None else None,
            radius,
            speed_limit_mps=None,
            generated=self.generated,
            ego_path=spawn.path if spawn is not None else None,
            ego_stop_s_m=spawn.stop_s_m if spawn is not None else None,
        )
        self._tls_ids = junction_tls_ids(self.topo, self.junction_id)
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
        self._ego = EgoControl(spawn, self.dt_s, self._lane_factors)
        self._heads: list[tuple[str, int]] | None = None
        self._head_xy = np.zeros((0, 2))

    def sumo_args(self, seed: int) -> list[str]:
        """The SUMO command line (without the binary) of an episode with ``seed``."""
        ssm = self.ssm_output if self.scenario.ego.enabled else None
        return sumo_command(self._inputs, seed, self.dt_s, ssm, self._extra)

    # -- World protocol -----------------------------------------------------------------

    @property
    def ego_depart_t_s(self) -> float:
        """When the ego appeared in the current episode (the end of its insertion step), s;
        NaN before (or without an ego)."""
        return self._ego.depart_t_s

    @property
    def ego_start_pos_m(self) -> float:
        """Its front's lane position when it appeared, m; NaN before (or without an ego)."""
        return self._ego.start_pos_m

    @property
    def ego_start(self) -> dict | None:
        """Where, when and how fast the ego appeared against what the scenario asked
        (:meth:`sim.worlds.sumo.ego_control.EgoControl.start_record`); ``None`` before."""
        return self._ego.start_record()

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
            self._heads, self._head_xy = signal_heads(self.topo, self._tls_ids)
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
        self._ego.start_episode(self._t0, self.scenario.ego.depart_s)
        radius = ep.radius_m
        libsumo.junction.subscribeContext(
            self.junction_id, tc.CMD_GET_VEHICLE_VARIABLE, radius, list(VEHICLE_VARS)
        )
        libsumo.junction.subscribeContext(
            self.junction_id, tc.CMD_GET_PERSON_VARIABLE, radius, list(PERSON_VARS)
        )
        if not self.generated:
            net = self.scenario.network
            apply_program(
                self._tls_ids, net.signal_program, net.signal_cycle_scale, net.signal_offset_s
            )
        if warm_steps > 1:
            libsumo.simulationStep(self._t0 - self.dt_s)

    def _advance(self) -> None:
        """One SUMO step; inserts the ego in the step that ends at its departure time, or in
        a later one once its lane is clear (:mod:`sim.worlds.sumo.ego_control`)."""
        self._ego.insert_if_due(libsumo.simulation.getTime() + self.dt_s, self._t_end)
        libsumo.simulationStep()

    def step(self, ego_accel_mps2: float | None = None) -> Snapshot:
        if self._closed or not self._started_episode:
            raise SimError("call reset(seed) on an open SumoWorld before step()")
        if self.done:
            raise SimError(f"the episode is over (t = {self._t:.1f} s); call reset(seed)")
        if ego_accel_mps2 is not None and not math.isfinite(ego_accel_mps2):
            raise SimError(f"ego_accel_mps2 must be finite, got {ego_accel_mps2}")
        try:
            self._ego.command(ego_accel_mps2)
            self._advance()
            return self._snapshot()
        except SUMO_ERRORS as exc:
            raise SimError(f"SUMO: {_one_line(exc)}") from None

    def _snapshot(self) -> Snapshot:
        self._t = libsumo.simulation.getTime()
        self._expected_none = libsumo.simulation.getMinExpectedNumber() <= 0
        self._ego.track()
        results = libsumo.junction.getContextSubscriptionResults(self.junction_id)
        results, ego_signal, red_in = self._ego.observe(results)
        arr = self._builder.arrays(results)
        collisions = self._builder.collisions()
        signal_state = signal_states(self._tls_ids, self._heads)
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
            ego_signal_red_in_s=red_in,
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

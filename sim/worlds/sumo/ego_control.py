"""The ego vehicle of a SUMO world during one episode: inserted when due, commanded, tracked,
removed at its exit.

Its state goes ``absent`` (no ego in the scenario) or ``scheduled`` (before its departure) ->
``pending`` (added to SUMO this step) -> ``active`` (subscribed, commanded) -> ``gone`` (arrived,
teleported or removed at its exit).

- Insertion: in the step that ends at its departure time, or in a later one once a spot is
  clear, with ``moveTo`` only where its footprint is clear
  (:func:`sim.worlds.sumo.runtime.insert_ego`): 1 m bumper gaps to the vehicles ahead and behind
  on its lane, room to slow to a slower leader at 4 m/s^2 or for a faster follower to slow to
  its speed, at least 3 s of closing speed (``EGO_INSERT_TTC_S``). If the nominal spot is taken
  it appears at the nearest clear spot up to ``EgoSpawn.max_shift_m`` upstream (the 0.5 m grid
  ``EGO_INSERT_STEP_M``, its front inside the radius); if none is clear at its speed, at the
  highest lower speed (0.5 m/s grid, down to standing) at which one is, as a driver reaching a
  queue's tail would be; if none is clear even standing it waits and retries every step. A
  lane that stays blocked until the episode ends is a one-line SimError. Where, when and how
  fast it appeared against what was asked: :meth:`EgoControl.start_record` (the cells'
  ``ego_start``). Deterministic (SUMO state only).
- Commands: speed mode and lane-change mode 0 (no safety checks: a bad command really
  collides); :meth:`command` sets its speed to ``max(0, v + a * dt)``, ``None`` holds it.
  On file networks ``a`` is in drawn metres and converted to its lane's metres
  (:mod:`sim.worlds.sumo.snapshot`).
- Exit: SUMO does not honour ``arrivalPos`` for a vehicle placed with ``moveTo``, so the ego is
  removed once it reaches ``EgoSpawn.arrival_pos_m`` on its exit lane, as if it had arrived.
"""

from __future__ import annotations

import math

import libsumo

from sim.errors import SimError
from sim.worlds.sumo.ego_spawn import EgoSpawn
from sim.worlds.sumo.runtime import insert_ego
from sim.worlds.sumo.signal_heads import program_phases, red_in_s
from sim.worlds.sumo.snapshot import EGO_ID, VEHICLE_VARS

tc = libsumo.constants


class EgoControl:
    """The ego's state in the current episode (see the module docstring).

    Args:
        spawn: where it starts and leaves; ``None``: the scenario has no ego.
        dt_s: the simulation step, seconds.
        lane_factors: drawn / declared length per lane id (file networks; empty otherwise).
    """

    def __init__(self, spawn: EgoSpawn | None, dt_s: float, lane_factors: dict[str, float]) -> None:
        self.spawn = spawn
        self.dt_s = dt_s
        self._lane_factors = lane_factors
        self.state = "absent"
        self._speed = 0.0  # m/s, SUMO's (lane metres)
        self._factor = 1.0  # the lane factor under the ego
        self._due_t = math.nan
        self.depart_t_s = math.nan
        """When the ego appeared (the end of its insertion step), s; NaN before."""
        self.start_pos_m = math.nan
        """Its front's lane position when it appeared, m; NaN before."""
        self.start_speed_mps = math.nan
        """Its speed when it appeared (SUMO's lane metres per second); NaN before."""
        self._phases: dict[str, tuple] = {}  # tls id -> its program's phases (this episode)

    def start_episode(self, t0: float, depart_s: float) -> None:
        """A new episode that starts at ``t0`` (s, after the warm-up): the ego (if any) is due
        at ``t0 + depart_s``."""
        self.state = "absent"
        self._speed = 0.0
        self._factor = 1.0
        self.depart_t_s, self.start_pos_m, self.start_speed_mps = math.nan, math.nan, math.nan
        self._phases = {}
        if self.spawn is not None:
            self.state = "scheduled"
            self._due_t = t0 + depart_s

    def insert_if_due(self, t_next: float, t_end: float) -> None:
        """Before the SUMO step that ends at ``t_next`` (s): insert the ego if it is due and
        its lane is clear.

        Raises:
            SimError: the ego is still waiting for a clear spot at the episode's end ``t_end``.
        """
        if self.state != "scheduled" or t_next < self._due_t - 1e-6:
            return
        spawn = self.spawn
        assert spawn is not None
        spot = insert_ego(
            spawn.edges,
            spawn.start_lane,
            spawn.lane_index,
            spawn.depart_pos_m,
            spawn.depart_speed_mps,
            self.dt_s,
            spawn.max_shift_m,
        )
        if spot is not None:
            front, v0 = spot
            self._speed, self.state = v0, "pending"
            self.depart_t_s, self.start_pos_m, self.start_speed_mps = t_next, front, v0
        elif t_next >= t_end - 1e-6:
            raise SimError(
                f"cannot insert the ego: its lane {spawn.start_lane} had no clear spot from "
                f"{spawn.depart_pos_m:.1f} m to {spawn.max_shift_m:.1f} m upstream (inside "
                "the radius), even standing, until the episode's end"
            )

    def start_record(self) -> dict | None:
        """Where, when and how fast the ego appeared against what the scenario asked
        (``None``: no ego, or not inserted yet); drawn metres on file networks:

        ``due_t_s``/``depart_t_s`` (s, simulation time) and ``delay_s``; ``nominal_offset_m``
        and ``start_offset_m``, its front's distance before the stop line asked and at its
        appearance, and ``shift_m`` their difference (m); ``nominal_speed_mps`` and
        ``start_speed_mps`` (m/s).
        """
        spawn = self.spawn
        if spawn is None or math.isnan(self.depart_t_s):
            return None
        factor = self._lane_factors.get(spawn.start_lane, 1.0)
        shift = (spawn.depart_pos_m - self.start_pos_m) * factor
        return {
            "due_t_s": round(self._due_t, 6),
            "depart_t_s": round(self.depart_t_s, 6),
            "delay_s": round(self.depart_t_s - self._due_t, 6),
            "nominal_offset_m": round(spawn.start_offset_m, 6),
            "start_offset_m": round(spawn.start_offset_m + shift, 6),
            "shift_m": round(shift, 6),
            "nominal_speed_mps": round(spawn.depart_speed_mps * factor, 6),
            "start_speed_mps": round(self.start_speed_mps * factor, 6),
        }

    def command(self, accel_mps2: float | None) -> None:
        """Set the active ego's speed for the next step (``None``: hold it)."""
        if self.state != "active":
            return
        a = 0.0 if accel_mps2 is None else float(accel_mps2)
        if self._factor != 1.0:  # ``a`` is in drawn metres (see snapshot.py)
            a = a / self._factor
        libsumo.vehicle.setSpeed(EGO_ID, max(0.0, self._speed + a * self.dt_s))

    def track(self) -> None:
        """After a SUMO step: subscribe to an ego that has just appeared; note one that left."""
        if self.state == "pending" and EGO_ID in libsumo.vehicle.getIDList():
            libsumo.vehicle.subscribe(EGO_ID, list(VEHICLE_VARS))
            self.state = "active"
        elif self.state == "active" and (
            EGO_ID in libsumo.simulation.getArrivedIDList()
            or EGO_ID in libsumo.simulation.getStartingTeleportIDList()
        ):
            self.state = "gone"

    def observe(self, results: dict) -> tuple[dict, str, float]:
        """The junction's context-subscription ``results`` with the active ego's values in
        them (it is always in the snapshot while in the network, even outside the radius), the
        state of its next signal (``""``: none, or no ego) and the seconds until that signal
        stops it (SPaT, :func:`sim.worlds.sumo.signal_heads.red_in_s`; ``inf`` without one).
        An ego at its exit is removed here, and left out."""
        if self.state != "active":
            return results, "", math.inf
        ego_signal, red_in = "", math.inf
        ego_vals = libsumo.vehicle.getSubscriptionResults(EGO_ID)
        if ego_vals and self._at_exit(ego_vals):
            # its exit inside the radius: gone, as if it had arrived in this step (its
            # subscription first: SUMO's next step would still look the ego up for it)
            libsumo.vehicle.unsubscribe(EGO_ID)
            libsumo.vehicle.remove(EGO_ID, tc.REMOVE_ARRIVED)
            results = {k: v for k, v in results.items() if k != EGO_ID}
            ego_vals = None
        if ego_vals:
            results = dict(results)
            results[EGO_ID] = ego_vals
            self._speed = ego_vals[tc.VAR_SPEED]
            if self._lane_factors:
                lane = ego_vals.get(tc.VAR_LANE_ID, "")
                self._factor = self._lane_factors.get(lane, 1.0)
            nxt = libsumo.vehicle.getNextTLS(EGO_ID)
            if nxt:
                tls, link, _, ego_signal = nxt[0]
                if tls not in self._phases:  # the program is set at the reset, then fixed
                    self._phases[tls] = program_phases(tls)
                red_in = red_in_s(tls, link, self.dt_s, self._phases[tls])
        else:
            self.state = "gone"
        return results, ego_signal, red_in

    def _at_exit(self, ego_vals: dict) -> bool:
        """Whether the ego reached its exit inside the radius of interest."""
        spawn = self.spawn
        assert spawn is not None
        lane = ego_vals.get(tc.VAR_LANE_ID, "")
        at_end = ego_vals[tc.VAR_LANEPOSITION] >= spawn.arrival_pos_m
        return lane == spawn.exit_lane and at_end

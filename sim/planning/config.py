"""The planners' numbers, in one frozen config (metres, seconds, m/s, m/s^2, m/s^3)."""

from __future__ import annotations

from dataclasses import dataclass

from sim.geometry.route import JUNCTION_RADIUS_M


@dataclass(frozen=True)
class PlannerConfig:
    """Every number the planners use (defaults are documented comfort and safety values)."""

    horizon_s: float = 3.0  # matches the prediction horizon TF * FRAME_DT_S
    dt_s: float = 0.1  # plan grid, finer than the 2 Hz predictions
    target_speed_mps: float = 10.0  # desired cruise speed (scenario.ego.target_speed_mps)
    accel_max_mps2: float = 2.0  # comfortable acceleration
    comfort_decel_mps2: float = 3.0  # comfortable braking (stop lines, speed caps)
    emergency_decel_mps2: float = 6.0  # strongest braking
    jerk_max_mps3: float = 8.0  # ramp rate between commands (emergency ignores it)
    candidate_accels_mps2: tuple[float, ...] = (
        *(2.0, 1.5, 1.0, 0.5, 0.0),
        *(-0.5, -1.0, -2.0, -3.0, -4.5),
    )  # highest first: ties in progress go to the first
    stop_margin_m: float = 1.0  # the front bumper stops this far before a stop wall
    long_margin_m: float = 2.0  # clear distance kept to an agent along the route
    headway_s: float = 0.5  # ... plus this many seconds of the ego's speed
    lat_margin_m: float = 0.4  # clearance added to the half widths across the route
    ttc_keep_s: float = 2.0  # ... or this many seconds of the closing speed if more (TTC kept)
    # fallback only
    prob_eps: float = 0.05  # keep every (member, maneuver) above this probability
    fallback_margin_m: float = 0.5  # extra clearance to every agent, along the route
    spread_gain: float = 1.5  # margin added per metre of member spread ...
    max_spread_margin_m: float = 2.0  # ... up to this much (along the route)
    max_lateral_margin_m: float = 0.5  # ... and across it: the next lane is ~1.4 m away
    fallback_headway_s: float = 1.0  # time headway kept to agents (nominal: headway_s)
    invalid_margin_m: float = 2.0  # extra margin for agents whose prediction is invalid
    junction_speed_mps: float = 5.0  # speed cap inside the junction (the creep speed)
    yield_margin_m: float = 0.5  # along-route clearance an agent keeps from a zone
    zone_buffer_s: float = 1.0  # time kept between an agent's claim of a zone and the ego's
    junction_radius_m: float = JUNCTION_RADIUS_M  # junction extent when no zones exist
    waiting_speed_mps: float = 0.5  # in the junction, vehicles slower than this wait for the ego
    # issue 16's crossing rules: gap acceptance over the whole crossing
    # (sim.planning.crossing) and keep-clear before the stop line, and the minimal-risk
    # fallback (inside the junction it clears it: no forced slow-down, the nominal margins).
    # Without them an ego could stop inside the junction behind a blocked exit, where it was
    # hit (docs/results/credible_ego/)
    crossing_rules: bool = True
    gap_horizon_s: float = 10.0  # hypotheses extended at constant velocity up to this
    gap_accel_mps2: float = 1.5  # the ego's go profile: this acceleration ...
    gap_buffer_s: float = 1.0  # ... time kept between an agent and the ego in a zone
    fallback_gap_buffer_s: float = 1.5  # the fallback's buffer (it crosses at junction speed)
    # SPaT (part of the crossing rules): the ego knows how long its signal still lets it go
    # (Snapshot.ego_signal_red_in_s, a connected vehicle's signal message) and passes the
    # stop line only when its go profile gets its rear out of the junction that long before
    # the signal stops it; standing at the line it waits for the next green instead of
    # entering at the end of this one (it was hit standing just past the line: seed 37)
    spat: bool = True
    spat_margin_s: float = 1.0  # ... seconds kept before the red

"""Step-level fingerprint of episodes: sha256 over every step's truth, observation, prediction,
scores, relevance, gate decision and plan (bit-exact), and the metrics, for 6 episodes (GRIP,
Trajectron++, PGP; SUMO and highway-env; the fallback, oracle and gated policies at level 1
with the tracker, where the planner's crossing rules and fallback act). Run it on two trees
and compare the files: a change meant to keep every output must leave them equal.

Usage (from the repository root)::

    OMP_NUM_THREADS=1 PYTHONPATH=. nice -n 10 python docs/results/loop_speed/step_trace.py OUT.json

(The 20 s episodes of the presets; the copy in /work/tasks/s9/trace/ read the same scenarios
from 20 s copies of the preset files. Works before the loop's split into a package, too.)
"""

import hashlib
import json
import sys

import numpy as np

try:
    from sim.loop.closed_loop import ClosedLoop
    from sim.loop.config import LoopConfig
except ImportError:
    from sim.loop import ClosedLoop, LoopConfig
from sim.experiments.spec import RunSpec, build_components
from sim.gating.policies import needs_calibration


def feed(h, x):
    if x is None:
        h.update(b"N")
    elif isinstance(x, np.ndarray):
        h.update(str(x.dtype).encode() + str(x.shape).encode())
        h.update(np.ascontiguousarray(x).tobytes())
    elif isinstance(x, dict):
        for k in sorted(x):
            h.update(str(k).encode())
            feed(h, x[k])
    elif isinstance(x, (list, tuple)):
        for v in x:
            feed(h, v)
    elif hasattr(x, "__dataclass_fields__"):
        for k in x.__dataclass_fields__:
            h.update(k.encode())
            feed(h, getattr(x, k))
    else:
        h.update(repr(x).encode())


P = "scenarios/presets/"
DURATION_S = 20.0
CASES = [  # (scenario, shift level, policy, predictor, seed, tracker)
    (P + "sumo_cross.toml", 0.0, "gated:TE", "grip", 11, True),
    (P + "sumo_cross.toml", 1.0, "fallback", "trajectron", 12, True),
    (P + "highway_intersection.toml", 1.0, "gated:TE", "grip", 13, False),
    (P + "sumo_tee_skewed.toml", 0.0, "ungated", "pgp", 3, True),
    (P + "sumo_cross.toml", 1.0, "gated:TE", "grip", 21, True),
    (P + "sumo_cross.toml", 1.0, "oracle", "grip", 22, True),
]
out = {}
for path, level, policy, pred, seed, tracking in CASES:
    spec = RunSpec(path, None, pred, None, None, 1)
    sc = spec.scenario_at(level)
    sc = sc.model_copy(update={"episode": sc.episode.model_copy(update={"duration_s": DURATION_S})})
    parts = build_components(spec, need_calibration=needs_calibration(policy))
    loop = ClosedLoop(
        sc,
        seed,
        policy,
        parts.predictor,
        parts.detector,
        parts.calibration,
        config=LoopConfig(tracking=tracking),
    )
    h = hashlib.sha256()
    view = loop.reset()
    while True:
        for name in (
            "truth",
            "observed",
            "prediction",
            "scores",
            "relevant",
            "gate",
            "plan",
            "truth_ids",
        ):
            feed(h, getattr(view, name))
        if loop.done:
            break
        view = loop.step()
    res = loop.finish()
    m = dict(res.metrics)
    dec = hashlib.sha256()
    feed(dec, list(res.decisions))
    key = f"{path.split('/')[-1]}:{level}:{policy}:{pred}:{seed}"
    out[key] = {
        "steps": res.steps,
        "trace": h.hexdigest(),
        "metrics": json.dumps(m, sort_keys=True, default=str),
        "events": repr(res.events),
        "decisions": dec.hexdigest(),
    }
    print(key, out[key]["trace"][:16], res.steps, file=sys.stderr)
with open(sys.argv[1], "w") as f:
    json.dump(out, f, indent=1)

"""Bad inputs and faults, as a new user meets them (issue 14): the table of its closing note.

For each kind of input: how many were tried, refused cleanly (exit 2 / ``PredictorError``
with one line), accepted (exit 0 or loaded; for artefacts ``wrong`` counts those that loaded
as something other than what was written), crashed (traceback, other exception) or hung
(over the time limit). The generators are the test suite's (``tests/scenarios/mutations.py``,
``tests/sim/cli/cases.py``, ``tests/predictors/data/corruptions.py``).

``python -m bench.bench_bad_inputs`` prints the table; ``run(quick)`` returns it as a dict.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HANG_S = 20.0
"""An in-process command slower than this counts as a hang (they are refused in ms)."""
RUN_TIMEOUT_S = 90.0


class _Hang(Exception):
    pass


def _cli(args: list[str]) -> tuple[str, str]:
    """``(outcome, stderr)`` of ``predguard ARGS`` in this process."""
    from sim.cli.app import main

    def on_alarm(signum, frame):
        raise _Hang

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, HANG_S)
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
    except _Hang:
        return "hang", err.getvalue()
    except BaseException:  # noqa: BLE001 - anything escaping main is a crash
        return "crash", err.getvalue()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    text = err.getvalue()
    rows = [r for r in text.splitlines() if r.strip()]
    if code == 2 and len(rows) == 1 and "Traceback" not in text:
        return "clean", text
    if code == 0:
        return "accepted", text
    return "crash", text


def _row(outcomes: list[str]) -> dict:
    return {
        "tried": len(outcomes),
        **{k: outcomes.count(k) for k in ("clean", "accepted", "wrong", "crash", "hang")},
    }


def scenario_rows(tmp: Path, count: int, run_sample: int) -> tuple[dict, dict]:
    from tests.scenarios.mutations import mutations

    cases = mutations(count, seed=14)
    shows = []
    paths = []
    for i, case in enumerate(cases):
        path = tmp / f"m{i}.toml"
        path.write_bytes(case.text.encode("utf-8", "surrogateescape"))
        paths.append(path)
        shows.append(_cli(["scenario", "show", str(path), "--shift", ("0", "0.5", "1")[i % 3]])[0])
    runs = []
    step = max(1, len(paths) // max(1, run_sample))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for path in paths[::step][:run_sample]:
        argv = [sys.executable, "-m", "sim", "run", str(path), "--predictor", "kinematic"]
        try:
            done = subprocess.run(
                argv, capture_output=True, text=True, timeout=RUN_TIMEOUT_S, env=env, cwd=ROOT
            )
        except subprocess.TimeoutExpired:
            runs.append("hang")
            continue
        rows = [r for r in done.stderr.splitlines() if r.strip()]
        if done.returncode == 2 and len(rows) == 1:
            runs.append("clean")
        else:
            runs.append("accepted" if done.returncode == 0 else "crash")
    return _row(shows), _row(runs)


def cli_row(tmp: Path) -> dict:
    from tests.sim.cli.cases import bad_command_lines

    outcomes = []
    for line in bad_command_lines(tmp):
        outcome, text = _cli(list(line.args))
        if outcome == "clean" and line.culprit is not None and line.culprit not in text:
            outcome = "accepted"  # refused, but for another reason: the bad value got through
        outcomes.append(outcome)
    return _row(outcomes)


def _mutated_outcomes(good: Path, prefix: Path, corruptions, outcome, original) -> list[str]:
    """``outcome(copy, original)`` of a copy of the folder ``good`` per ``(why, mutate)`` of
    ``corruptions``, each copy at ``prefix`` + its index, mutated first."""
    outcomes = []
    for i, (_why, mutate) in enumerate(corruptions):
        folder = prefix.with_name(f"{prefix.name}{i}")
        shutil.copytree(good, folder)
        mutate(folder)
        outcomes.append(outcome(folder, original))
    return outcomes


def pgp_weights_row(tmp: Path, count: int) -> dict:
    """The checkpoint corruptions on a small PGP-style checkpoint, loaded by its family's
    ``load_net`` (the shared format's checks, as GRIP+++'s)."""
    from functools import partial

    from predictors.pgp.checkpoint import load_net, save_checkpoint
    from predictors.pgp.model import PGPConfig, PGPNet
    from tests.predictors.data.corruptions import checkpoint_corruptions, checkpoint_outcome

    good = tmp / "pgp"
    arch = PGPConfig(
        hidden=8, decoder_hidden=8, latent=3, max_nodes=8, max_hops=2, samples=10, clusters=3
    )
    save_checkpoint(PGPNet(arch, 2, seeds=[1, 2]), good)
    state = {k: v.clone() for k, v in load_net(good)[0].state().items()}
    outcome = partial(checkpoint_outcome, load=load_net)
    outcomes = _mutated_outcomes(
        good, tmp / "p", checkpoint_corruptions(count, seed=5), outcome, state
    )
    return {**_row(outcomes), "accepted": outcomes.count("same") + outcomes.count("wrong")}


def artefact_rows(tmp: Path, count: int) -> tuple[dict, dict]:
    from predictors.checkpoint import load_net, save_checkpoint
    from predictors.data.dataset import load_dataset
    from predictors.data.synthetic import make_windows, write_dataset
    from predictors.grip.model import GripConfig, GripNet
    from tests.predictors.data.corruptions import (
        checkpoint_corruptions,
        checkpoint_outcome,
        dataset_corruptions,
        dataset_outcome,
    )

    good_ckpt = tmp / "ckpt"
    net = GripNet(GripConfig(hidden=8, graph_feature=8, decoder_hidden=8, maneuver_hidden=8), 2)
    save_checkpoint(net, good_ckpt)
    state = {k: v.clone() for k, v in load_net(good_ckpt)[0].state().items()}
    weights = _mutated_outcomes(
        good_ckpt, tmp / "w", checkpoint_corruptions(count, seed=5), checkpoint_outcome, state
    )
    good_data = tmp / "data"
    write_dataset(good_data, make_windows(episodes=2, scenes_per_episode=4, agents=(2, 5), seed=1))
    original, _ = load_dataset(good_data)
    data = _mutated_outcomes(
        good_data, tmp / "d", dataset_corruptions(count, seed=5), dataset_outcome, original
    )
    # "same": loaded and equal to what was written (a harmless flip): accepted, not wrong
    return (
        {**_row(weights), "accepted": weights.count("same") + weights.count("wrong")},
        {**_row(data), "accepted": data.count("same") + data.count("wrong")},
    )


def run(quick: bool = False) -> dict:
    """The table as ``{row name: {tried, clean, accepted, wrong, crash, hang}}`` and its time."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        for sub in ("s", "c", "a"):
            (tmp / sub).mkdir()
        show, run_row = scenario_rows(tmp / "s", 320 if not quick else 60, 12 if not quick else 3)
        cli = cli_row(tmp / "c")
        weights, data = artefact_rows(tmp / "a", 160 if not quick else 40)
        pgp = pgp_weights_row(tmp / "a", 80 if not quick else 20)
    return {
        "rows": {
            "mutated scenario TOMLs, scenario show": show,
            "the same through run (sample)": run_row,
            "bad CLI arguments, all commands": cli,
            "corrupted weights": weights,
            "corrupted PGP weights": pgp,
            "corrupted data sets": data,
        },
        "seconds": time.perf_counter() - t0,
    }


def table(result: dict) -> str:
    lines = [
        "| inputs | tried | clean | accepted (wrong) | crash | hang |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in result["rows"].items():
        lines.append(
            f"| {name} | {r['tried']} | {r['clean']} | {r['accepted']} ({r['wrong']}) | "
            f"{r['crash']} | {r['hang']} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    result = run(quick="--quick" in sys.argv)
    print(table(result))
    print(f"({result['seconds']:.0f} s)")

"""``predguard collect``: roll out episodes in worker processes and write a data set.

One episode -> one shard ``episode_00012.npz`` (:func:`predictors.data.dataset.write_shard`,
atomic) plus a sidecar ``episode_00012.json`` (seed, counts, labeler-vs-route agreement); a
failed episode (a :class:`~sim.errors.SimError` mid-episode, say) leaves
``episode_00012.failed.json`` with its message and the collection goes on. ``manifest.json``
is rebuilt from the files present after every episode and at the end, so a killed collection
stays loadable, and rerunning the same command resumes it (episodes whose shard and sidecar
exist are skipped; failed ones are retried).

Every episode runs in its own worker process with its own world
(:mod:`sim.experiments.episode_pool`:
libsumo allows one instance per process, and SUMO's results depend on the episodes a process
ran before). Episode ``i`` uses seed ``seed + i``.
What one episode does is in :mod:`sim.experiments.collect_episode`: the closed loop
(:func:`sim.loop.closed_loop.run_episode`) with the data-collection ego driver and a
window-cutting sink.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict
from datetime import UTC, datetime
from multiprocessing import util as mp_util
from pathlib import Path

from tqdm import tqdm

from predictors.base import KINDS, MANEUVERS
from predictors.data.dataset import MANIFEST, write_shard
from scenarios.spec import Scenario
from sim.errors import SimError
from sim.experiments.collect_episode import collect_windows, window_counts
from sim.experiments.episode_pool import episode_pool
from sim.experiments.provenance import provenance
from sim.metrics.maneuver_labels import DEFAULT_THRESHOLDS
from sim.perception.tracker import TrackerConfig
from sim.worlds.base import World, make_world

WorldFactory = Callable[[Scenario], World]
_SHARD_RE = re.compile(r"^episode_(\d{5,})\.npz$")
_WORLD: World | None = None  # the world of this worker process (one per process)


def shard_name(episode: int) -> str:
    return f"episode_{episode:05d}.npz"


def _sidecar(out_dir: Path, episode: int, suffix: str) -> Path:
    return out_dir / f"episode_{episode:05d}{suffix}"


def _finished(out_dir: Path, episode: int) -> bool:
    """A shard and its sidecar (written after the shard) both exist."""
    shard, side = out_dir / shard_name(episode), _sidecar(out_dir, episode, ".json")
    return shard.is_file() and side.is_file()


def _write_json(path: Path, obj: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True))
    os.replace(tmp, path)


# ---------------------------------------------------------------- worker side


def _worker_episode(args: tuple) -> dict:
    """Run one episode in a worker; write its shard and sidecar. Never raises."""
    global _WORLD
    scenario, factory, out_dir, episode, seed, stride_s, tracking = args
    started = time.perf_counter()
    record: dict = {"episode": episode, "seed": seed}
    try:
        if _WORLD is None:
            _WORLD = factory(scenario)
            mp_util.Finalize(None, _WORLD.close, exitpriority=10)
        windows, stats = collect_windows(_WORLD, episode, seed, stride_s, tracking)
    except SimError as exc:
        return _record_failure(out_dir, record, str(exc))
    except Exception as exc:  # a backend fault not (yet) wrapped in SimError: same treatment
        return _record_failure(out_dir, record, f"{type(exc).__name__}: {exc}")
    if windows is None:
        return _record_failure(out_dir, record, "no scene window could be cut: episode too short")
    record.update(stats)
    record.update(window_counts(windows))
    record["wall_s"] = round(time.perf_counter() - started, 3)
    record["shard"] = write_shard(out_dir / shard_name(episode), windows)
    _write_json(_sidecar(out_dir, episode, ".json"), record)
    _sidecar(out_dir, episode, ".failed.json").unlink(missing_ok=True)
    return record


def _record_failure(out_dir: Path, record: dict, message: str) -> dict:
    """Drop a possibly broken world and leave a ``.failed.json`` with the message."""
    global _WORLD
    if _WORLD is not None:
        world, _WORLD = _WORLD, None
        with contextlib.suppress(Exception):  # the episode is already reported as failed
            world.close()
    lines = message.strip().splitlines()
    record["error"] = lines[0] if lines else "unknown error"
    _write_json(_sidecar(out_dir, record["episode"], ".failed.json"), record)
    return record


# ---------------------------------------------------------------- manifest


def collection_header(
    scenario: Scenario, episodes: int, seed: int, stride_s: float, tracking: bool = True
) -> dict:
    """What identifies a collection (a resume must match it) and how it was made.

    ``tracking``: the histories are the tracker's tracks (its configuration, matched to the
    scenario's sensor as the loop matches it, is recorded as ``tracker``); else raw
    detections (``tracker: null``)."""
    tracker = asdict(TrackerConfig.for_sensing(scenario.sensing)) if tracking else None
    return {
        "scenario": scenario.model_dump(mode="json"),
        "scenario_name": scenario.name,
        "backend": str(scenario.backend),
        "shift_level": scenario.shift_level,
        "shift_axes": list(scenario.shift_axes),
        "ego": scenario.ego.enabled,
        "base_seed": seed,
        "episodes_requested": episodes,
        "episode_seeds": {str(i): seed + i for i in range(episodes)},
        "stride_s": stride_s,
        "tracking": tracking,
        "tracker": tracker,
        "histories": "tracker tracks (ids >= 1,000,000); futures, labels and route maneuvers "
        "of the world agent each track followed"
        if tracking
        else "raw detections under their world ids",
        "labeler_thresholds": DEFAULT_THRESHOLDS.as_dict(),
        "provenance": provenance(scenario),  # no predictor runs: inference "none"
    }


def build_manifest(out_dir: Path, header: dict) -> dict:
    """The manifest from every shard and failure sidecar present; written atomically."""
    shards, failed = [], []
    per_class = dict.fromkeys(MANEUVERS, 0)
    per_kind = dict.fromkeys(KINDS, 0)
    agree = agree_total = 0
    for path in sorted(out_dir.iterdir()):
        m = _SHARD_RE.match(path.name)
        if not m:
            continue
        side = _sidecar(out_dir, int(m.group(1)), ".json")
        if not side.is_file():  # shard of an interrupted write: its sidecar follows the shard
            continue
        rec = json.loads(side.read_text())
        entry = dict(rec["shard"])
        entry.update(episode=rec["episode"], seed=rec["seed"])
        shards.append(entry)
        for k, v in rec["per_class"].items():
            per_class[k] += v
        for k, v in rec["per_kind"].items():
            per_kind[k] += v
        agree += rec["agree"]
        agree_total += rec["agree_total"]
    for path in sorted(out_dir.glob("episode_*.failed.json")):
        rec = json.loads(path.read_text())
        failed.append({"episode": rec["episode"], "seed": rec["seed"], "error": rec["error"]})
    manifest = dict(header)
    manifest.update(
        shards=shards,
        failed=failed,
        num_episodes=len(shards),
        num_scenes=sum(s["num_scenes"] for s in shards),
        num_samples=sum(s["num_samples"] for s in shards),
        per_class=per_class,
        per_kind=per_kind,
        route_agreement={
            "agree": agree,
            "total": agree_total,
            "rate": agree / agree_total if agree_total else None,
            "note": "labeler vs route maneuver, vehicles whose junction crossing lies "
            "inside the 3 s horizon, stop labels excluded",
        },
        created=datetime.now(UTC).isoformat(timespec="seconds"),
    )
    _write_json(out_dir / MANIFEST, manifest)
    return manifest


def _check_resume(out_dir: Path, header: dict) -> None:
    path = out_dir / MANIFEST
    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text())
    except json.JSONDecodeError:
        return  # rebuilt from the shards anyway
    old.setdefault("tracking", False)  # collections before the tracker were raw detections
    old.setdefault("tracker", None)
    for key in ("scenario", "base_seed", "stride_s", "tracking", "tracker"):
        if old.get(key) != header[key]:
            raise SimError(
                f"{out_dir} holds a collection with a different {key}; "
                "use a new --out directory (or the same arguments to resume)"
            )


# ---------------------------------------------------------------- driver


def collect(
    scenario: Scenario,
    out_dir: Path | str,
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    stride_s: float = 1.0,
    world_factory: WorldFactory = make_world,
    progress: bool = True,
    tracking: bool = True,
) -> dict:
    """Collect ``episodes`` episodes of ``scenario`` into ``out_dir``; return the manifest.

    Args:
        scenario: the resolved scenario (shift applied); its ``ego.enabled`` decides whether
            a speed-keeping ego drives.
        out_dir: data directory (created; an existing collection of the same scenario,
            seed and stride is resumed).
        episodes: number of episodes; episode ``i`` uses seed ``seed + i``.
        workers: worker processes (each runs one world).
        stride_s: seconds between consecutive windows of an episode.
        world_factory: builds a world from a scenario in each worker (top-level callable,
            so that the worker process can import it); defaults to
            :func:`sim.worlds.base.make_world`.
        progress: show a tqdm bar over episodes.
        tracking: the histories are the tracker's tracks, as the closed loop's predictor sees
            them (the default, as in ``run``); ``False``: the raw detections.

    Raises:
        SimError: bad counts or stride, or ``out_dir`` holding a collection made with other
            arguments (scenario, seed, stride, tracking or tracker configuration).
    """
    if episodes < 1 or workers < 1:
        raise SimError(f"--episodes and --workers must be >= 1, got {episodes} and {workers}")
    step_s = scenario.episode.step_s
    if stride_s <= 0 or abs(stride_s / step_s - round(stride_s / step_s)) > 1e-6:
        raise SimError(
            f"--stride-s must be a positive multiple of episode.step_s = {step_s}, got {stride_s}"
        )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    header = collection_header(scenario, episodes, seed, stride_s, tracking)
    _check_resume(out_dir, header)
    for tmp in out_dir.glob("*.tmp*"):
        tmp.unlink()  # leftovers of a killed write
    todo = [i for i in range(episodes) if not _finished(out_dir, i)]
    build_manifest(out_dir, header)
    bar = tqdm(
        total=episodes,
        initial=episodes - len(todo),
        unit="episode",
        desc=f"collect {scenario.name}",
        disable=not progress,
    )
    jobs = [(scenario, world_factory, out_dir, i, seed + i, stride_s, tracking) for i in todo]
    while jobs:
        jobs = _run_pool(jobs, min(workers, len(jobs)), out_dir, header, bar)
    bar.close()
    return build_manifest(out_dir, header)


def _run_pool(jobs: list[tuple], workers: int, out_dir: Path, header: dict, bar: tqdm) -> list:
    """Run jobs with at most ``workers`` in flight; return the jobs not started when a worker
    process died (its in-flight episodes are recorded as failed)."""
    pending = list(reversed(jobs))
    with episode_pool(workers) as pool:  # one episode per fresh process (episode_pool.py)
        running = {}
        while pending or running:
            while pending and len(running) < workers:
                job = pending.pop()
                running[pool.submit(_worker_episode, job)] = job
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                job = running.pop(fut)
                try:
                    rec = fut.result()
                except BrokenProcessPool:
                    for lost in [job, *running.values()]:
                        message = "the worker process died (a crash inside the simulator?)"
                        lost_rec = {"episode": lost[3], "seed": lost[4]}
                        rec = _record_failure(out_dir, lost_rec, message)
                        bar.update(1)
                        bar.write(f"episode {rec['episode']} failed: {rec['error']}")
                    build_manifest(out_dir, header)
                    return list(reversed(pending))
                bar.update(1)
                if "error" in rec:
                    bar.write(f"episode {rec['episode']} failed: {rec['error']}")
                build_manifest(out_dir, header)
    return []


def summary_lines(manifest: dict) -> list[str]:
    """A short human summary of a manifest."""
    agree = manifest["route_agreement"]
    rate = "n/a" if agree["rate"] is None else f"{100.0 * agree['rate']:.1f}%"
    lines = [
        f"{manifest['num_episodes']} episodes, {manifest['num_scenes']} scene windows, "
        f"{manifest['num_samples']} samples (shift {manifest['shift_level']:g} "
        f"{','.join(manifest['shift_axes']) or '-'}; "
        f"{'tracked' if manifest.get('tracking') else 'raw detections'})",
        "per class: " + ", ".join(f"{k} {v}" for k, v in manifest["per_class"].items()),
        "per kind:  " + ", ".join(f"{k} {v}" for k, v in manifest["per_kind"].items()),
        f"labeler vs route agreement: {rate} of {agree['total']} junction-crossing samples",
        f"failed episodes: {len(manifest['failed'])}",
    ]
    lines += [
        f"  episode {f['episode']} (seed {f['seed']}): {f['error']}" for f in manifest["failed"]
    ]
    return lines

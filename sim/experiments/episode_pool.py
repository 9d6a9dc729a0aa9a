"""The process pool every multi-episode command runs on: one episode per fresh process.

SUMO draws a ``jmIgnoreFoeProb`` random number per approaching foe while it iterates a map
keyed by vehicle pointers, so in a process that ran other episodes before, the heap they left
changes the order of the draws and the traffic. A fresh process per episode
(``max_tasks_per_child=1``) gives every episode the same start, so its result depends on its
inputs only, not on the order, the worker count or the other episodes
(``tests/sim/test_sweep.py``). Workers run one thread each (W workers on W cores, no
BLAS/torch oversubscription). Ray tasks get the same with ``max_calls=1``
(``sim/experiments/sweep.py``).

The processes are forked from a fork server that imported the loop's modules once (torch,
libsumo, the simulator code) and never ran anything: every episode still starts from the same
untouched state, and a new process costs milliseconds instead of the 2-3 s a spawned
interpreter spends importing them, which was a fifth of a typical cell's time.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
# imported once by the fork server; importing runs no simulation and starts no threads
PRELOAD = (
    "torch",
    "libsumo",
    "sim.loop.closed_loop",
    "sim.experiments.sweep",
    "sim.experiments.pin_code_state",  # the commit of the code imported (see there)
)


def one_thread() -> None:
    """Put torch on one thread in this process (the loop predicts one small scene per step,
    where intra-op threads only add synchronisation). Signals are left as they are: the
    main process of ``run`` or ``sweep`` calls this too, and must still stop on Ctrl-C."""
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def worker_init() -> None:
    """Worker initializer: torch on one thread, Ctrl-C left to the parent.

    A terminal's Ctrl-C reaches the whole process group; the parent stops the pool itself
    (:func:`episode_pool`), so workers ignore SIGINT instead of each printing a traceback.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_thread()


def _start_fork_server() -> None:
    """Start the fork server (once per process) with SIGINT ignored, which it inherits.

    It spends seconds importing :data:`PRELOAD` before it ignores SIGINT itself, and a
    terminal's Ctrl-C reaches it too: it would die printing a traceback. Its children (the
    workers) inherit the ignored SIGINT as well; the parent ends them (:func:`episode_pool`).
    """
    from multiprocessing import forkserver

    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: start it as it is
        forkserver.ensure_running()
        return
    try:
        forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


def _end_workers_and_shut_down(pool: ProcessPoolExecutor) -> None:
    """Shut ``pool`` down after Ctrl-C, SIGTERM or an error in the parent, ending its workers
    instead of waiting for them (the running episodes' results would be thrown away anyway).

    The workers are ended again every 0.1 s until the shutdown returns: a worker that has
    just finished its one task is replaced by a fresh one (``max_tasks_per_child=1``), and a
    replacement started during the shutdown waits for work forever while the shutdown joins
    it (3 of 12 sweeps interrupted just as a worker finished hung so; 0 of 16 since). (Not
    shutdown(wait=False): it leaves the pool's manager thread waiting, and the interpreter's
    exit joins it.)
    """
    stop = threading.Event()

    def end_workers() -> None:
        while not stop.is_set():
            processes = getattr(pool, "_processes", None) or {}  # pid -> Process (CPython)
            for process in list(processes.values()):
                with contextlib.suppress(OSError, AttributeError, ValueError):
                    process.terminate()
            stop.wait(0.1)

    reaper = threading.Thread(target=end_workers, name="episode-pool-reaper", daemon=True)
    reaper.start()
    try:
        pool.shutdown(wait=True, cancel_futures=True)
    finally:
        stop.set()
        reaper.join()


@contextlib.contextmanager
def episode_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` one-thread processes, each running one task then exiting.

    The thread variables are set while the pool starts its processes and restored after
    (the fork server, started with the first pool, keeps them).
    """
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    os.environ.update(dict.fromkeys(THREAD_VARS, "1"))
    context = get_context("forkserver")
    context.set_forkserver_preload(list(PRELOAD))
    _start_fork_server()
    pool = ProcessPoolExecutor(
        max_workers=max(1, workers),
        mp_context=context,
        initializer=worker_init,
        max_tasks_per_child=1,
    )
    failed = False
    try:
        yield pool
    except BaseException:
        failed = True
        raise
    finally:
        if failed:
            _end_workers_and_shut_down(pool)
        else:
            pool.shutdown(wait=True, cancel_futures=True)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

"""The episode pool: every task in its own process, one thread each, environment restored."""

import os

from sim.experiments.episode_pool import THREAD_VARS, episode_pool


def _pid_and_threads(_: int) -> tuple[int, str | None]:
    return os.getpid(), os.environ.get("OMP_NUM_THREADS")


def test_every_task_runs_in_a_fresh_one_thread_process(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    with episode_pool(1) as pool:
        out = list(pool.map(_pid_and_threads, range(3)))
    assert len({pid for pid, _ in out}) == 3  # one worker, yet three processes
    assert {threads for _, threads in out} == {"1"}
    assert os.environ["OMP_NUM_THREADS"] == "7"
    assert all(k in THREAD_VARS for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"))


def test_one_thread_leaves_ctrl_c_to_the_process():
    """Building components puts torch on one thread in the main process of run and sweep;
    that must not make them ignore Ctrl-C (only pool workers do)."""
    import signal

    from sim.experiments.episode_pool import one_thread

    before = signal.getsignal(signal.SIGINT)
    one_thread()
    assert signal.getsignal(signal.SIGINT) is before

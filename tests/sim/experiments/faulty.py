"""Fault injection for sweep tests: a predictor that cannot be built inside a worker process,
so that a cell fails in its worker after the sweep's up-front checks (which build the
components in the parent) passed."""

from __future__ import annotations

import multiprocessing


class FailingInWorker:
    """Builds in the main process; raises ``RuntimeError`` when built in a worker."""

    name = "failing_in_worker"

    def __init__(self) -> None:
        if multiprocessing.parent_process() is not None:
            raise RuntimeError("injected predictor fault")

    def predict(self, inp):  # pragma: no cover - never reached in a worker
        raise RuntimeError("injected predictor fault")

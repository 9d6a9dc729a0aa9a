"""Imported by the sweeps' fork server (:data:`sim.experiments.episode_pool.PRELOAD`): it
reads the git state of the checkout once, beside the code it imports, and every cell forked
from it inherits that reading (:func:`sim.experiments.provenance.git_state` is cached). A
cell then reports the commit whose code it runs, not the checkout's HEAD at the cell's time:
a commit made while a sweep ran was otherwise reported by the later cells of code imported
before it (this happened on 2026-12-17)."""

from sim.experiments.provenance import git_state

git_state()

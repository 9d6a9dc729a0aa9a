"""Table VIII on known samples: metrics, a perfect and a reversed score, files."""

from __future__ import annotations

import numpy as np
import pytest

from detectors.base import DetectorError
from detectors.table_pgp import PAPER_TABLE8, table8, write_table8
from predictors.base import TF, Prediction


def known(m: int = 40, k: int = 3, z: int = 10, reverse: bool = False):
    """Sample i has modes spread by a_i around a centre offset by a_i from the truth, so every
    error grows with a_i and so does every entropy score (unless ``reverse``)."""
    rng = np.random.default_rng(0)
    a = np.linspace(0.5, 4.0, m)
    spread = a[::-1] if reverse else a
    future = np.zeros((m, TF, 2))
    dirs = rng.normal(size=(k, 1, z, 1, 2))
    t = np.arange(1, TF + 1)[None, None, None, :, None] / TF
    traj = a[None, :, None, None, None] * t + spread[None, :, None, None, None] * dirs * t
    probs = np.tile(np.linspace(2, 1, z) / np.linspace(2, 1, z).sum(), (k, m, 1))

    def pred(tr, pr):
        return Prediction(
            probs=pr,
            traj=tr.astype(np.float32),
            valid=np.ones(m, bool),
            ids=np.arange(m),
            mode_names=None,
        )

    per = pred(traj, probs)
    uc = pred(traj[:1], probs[:1])
    return per, uc, future, a


def test_rows_and_known_metrics():
    per, uc, future, a = known()
    entries = table8(per, uc, future)
    assert sorted((e.row, e.column) for e in entries) == sorted(PAPER_TABLE8)
    by = {(e.row, e.column): e for e in entries}
    d = np.linalg.norm(per.traj.astype(np.float64) - future[None, :, None], axis=-1)
    np.testing.assert_allclose(
        by[("minminADE", "ensemble")].metric_mean, d.mean(-1).min(axis=(0, 2)).mean(), rtol=1e-9
    )
    np.testing.assert_allclose(
        by[("(mean)minFDE", "ensemble")].metric_mean, d[..., -1].min(-1).mean(0).mean(), rtol=1e-9
    )
    np.testing.assert_allclose(
        by[("meanmaxpADE", "ensemble")].metric_mean, d[:, :, 0].mean(-1).mean(0).mean(), rtol=1e-9
    )  # mode 0 = maxp
    for e in entries:  # every score ranks exactly like the error: IS = 1
        assert e.optimal <= e.uncertainty + 1e-12 <= e.random + 1e-9
        assert e.improvement == pytest.approx(1.0, abs=0.02), (e.row, e.column)


def test_a_reversed_score_is_worse_than_random(tmp_path):
    per, uc, future, _ = known(reverse=True)
    entries = table8(per, uc, future)
    assert all(e.improvement < 0 for e in entries)
    paths = write_table8(entries, tmp_path, header="known samples", notes=["a note"])
    md = paths["md"].read_text()
    assert "0.498/0.837/0.945/0.242" in md and "a note" in md and "not weak here" not in md
    assert paths["csv"].read_text().count("\n") == 1 + len(entries)


def test_inconsistent_inputs_are_refused():
    per, uc, future, _ = known()
    with pytest.raises(DetectorError, match="table VIII needs"):
        table8(per, per, future)
    bad = future.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(DetectorError, match="complete futures"):
        table8(per, uc, bad)

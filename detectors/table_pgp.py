"""Table VIII of the paper: failure detection for a clustering predictor (PGP), with and without
unified clustering, beside the paper's figures.

Inputs are plain predictions, so this module needs no predictor code:

- ``per_member``: a :class:`~predictors.base.Prediction` with ``K`` members and ``Z`` cluster
  modes each (``traj (K, M, Z, T, 2)``, ``probs`` = cluster shares);
- ``unified``: the same samples clustered jointly, ``K = 1``;
- ``future (M, T, 2)``: the true futures of the ``M`` samples (all frames present).

Rows (metric / uncertainty score, as in the paper's Tables VII-VIII):

========================  =====================================  =====================
row                       metric per sample                      score
========================  =====================================  =====================
(mean)minADE   single     minADE over the member's Z modes       APE over its Z modes
(mean)minFDE   single     minFDE over the member's Z modes       FPE over its Z modes
(mean)minADE   ensemble   mean over members of their minADE      ``meanAPE``
(mean)minFDE   ensemble   mean over members of their minFDE      ``meanFPE``
minminADE      ensemble   minADE over all K x Z modes            ``APE_all``
meanmaxpADE    ensemble   mean over members of the ADE of each   ``APE_maxp``
                          member's most probable mode
minADE (uc)    ensemble   minADE over the Z unified modes        APE over them
minFDE (uc)    ensemble   minFDE over the Z unified modes        FPE over them
========================  =====================================  =====================

The single-model entries are the means over the ``K`` members of each member's figures
(its own metric, score, and AUCOC). Every entry is ``AUCOC_optimal / AUCOC_uncertainty /
AUCOC_random / IS`` (:mod:`detectors.evaluation`; lower AUCOC is better, IS 1 is optimal,
0 random).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from detectors.base import DetectorError
from detectors.evaluation import summarize_cutoff
from detectors.scores import get_score
from predictors.base import Prediction

PAPER_TABLE8: dict[tuple[str, str], tuple[float, float, float, float]] = {
    ("(mean)minADE", "single"): (0.498, 0.837, 0.945, 0.242),
    ("(mean)minADE", "ensemble"): (0.529, 0.832, 0.945, 0.271),
    ("(mean)minFDE", "single"): (0.623, 1.273, 1.554, 0.302),
    ("(mean)minFDE", "ensemble"): (0.747, 1.249, 1.548, 0.373),
    ("minminADE", "ensemble"): (0.367, 0.628, 0.708, 0.234),
    ("meanmaxpADE", "ensemble"): (1.538, 2.497, 3.115, 0.392),
    ("minADE (uc)", "ensemble"): (0.488, 0.797, 0.908, 0.264),
    ("minFDE (uc)", "ensemble"): (0.612, 0.181, 1.466, 0.333),
}
"""The paper's Table VIII (nuScenes): optimal / uncertainty / random AUCOC and IS. Its
``minFDE (uc)`` uncertainty AUCOC (0.181) lies below its optimal one (0.612), which no
ranking can achieve; it is reproduced as printed (a typo in the paper, probably 1.181)."""

PAPER_READING = (
    "the paper: scores computed from PGP's outputs detect failures only weakly (IS 0.23-0.39,"
    " against 0.68-0.92 for Trajectron++ in Table VII), which it attributes to the sampling"
    " of an unconstrained latent and to the clustering; unified clustering of all members'"
    " samples improves on the single model in both accuracy and detection"
)


@dataclass(frozen=True)
class Entry:
    """One cell of the table: the metric's mean and its cut-off figures."""

    row: str
    column: str
    score: str
    metric_mean: float
    optimal: float
    uncertainty: float
    random: float
    improvement: float

    @property
    def paper(self) -> tuple[float, float, float, float] | None:
        return PAPER_TABLE8.get((self.row, self.column))


def _errors(traj: np.ndarray, future: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ADE, FDE (K, M, Z)`` of every mode against ``future (M, T, 2)``."""
    d = np.linalg.norm(traj.astype(np.float64) - future[None, :, None], axis=-1)
    return d.mean(-1), d[..., -1]


def _entry(row: str, column: str, score: str, metric: np.ndarray, us: np.ndarray) -> Entry:
    s = summarize_cutoff(row, metric, {score: us}, higher_is_better=False)
    return Entry(
        row,
        column,
        score,
        float(metric.mean()),
        s.optimal,
        s.aucoc[score],
        s.random,
        s.improvement[score],
    )


def _mean_entry(entries: list[Entry]) -> Entry:
    e0 = entries[0]
    avg = lambda f: float(np.mean([getattr(e, f) for e in entries]))  # noqa: E731
    return Entry(
        e0.row,
        e0.column,
        e0.score,
        avg("metric_mean"),
        avg("optimal"),
        avg("uncertainty"),
        avg("random"),
        avg("improvement"),
    )


def table8(per_member: Prediction, unified: Prediction, future: np.ndarray) -> list[Entry]:
    """The entries of Table VIII for ``M`` samples (see the module docstring).

    Raises:
        DetectorError: inconsistent shapes, or a prediction without samples' agents.
    """
    future = np.asarray(future, dtype=np.float64)
    k, m = per_member.num_members, per_member.num_agents
    if unified.num_members != 1 or unified.num_agents != m or future.shape[0] != m or m == 0:
        raise DetectorError(
            f"table VIII needs K members x M samples, a K = 1 unified prediction of the same M "
            f"and M futures; got {per_member.probs.shape}, {unified.probs.shape}, {future.shape}"
        )
    if not np.isfinite(future).all():
        raise DetectorError("table VIII needs complete futures (target samples only)")
    ade, fde = _errors(per_member.traj, future)  # (K, M, Z)
    out: list[Entry] = []
    ape, fpe = get_score("meanAPE"), get_score("meanFPE")
    singles_a, singles_f = [], []
    for j in range(k):
        one = per_member.member(j)
        singles_a.append(_entry("(mean)minADE", "single", "APE", ade[j].min(-1), ape.compute(one)))
        singles_f.append(_entry("(mean)minFDE", "single", "FPE", fde[j].min(-1), fpe.compute(one)))
    out.append(_mean_entry(singles_a))
    out.append(_mean_entry(singles_f))
    out.append(
        _entry("(mean)minADE", "ensemble", "meanAPE", ade.min(-1).mean(0), ape.compute(per_member))
    )
    out.append(
        _entry("(mean)minFDE", "ensemble", "meanFPE", fde.min(-1).mean(0), fpe.compute(per_member))
    )
    out.append(
        _entry(
            "minminADE",
            "ensemble",
            "APE_all",
            ade.min(axis=(0, 2)),
            get_score("APE_all").compute(per_member),
        )
    )
    top = per_member.probs.argmax(-1)  # (K, M)
    maxp = np.take_along_axis(ade, top[..., None], axis=-1)[..., 0].mean(0)
    out.append(
        _entry(
            "meanmaxpADE", "ensemble", "APE_maxp", maxp, get_score("APE_maxp").compute(per_member)
        )
    )
    ade_u, fde_u = _errors(unified.traj, future)
    out.append(
        _entry("minADE (uc)", "ensemble", "APE (uc)", ade_u[0].min(-1), ape.compute(unified))
    )
    out.append(
        _entry("minFDE (uc)", "ensemble", "FPE (uc)", fde_u[0].min(-1), fpe.compute(unified))
    )
    return out


def _fmt(v: float) -> str:
    return "nan" if not math.isfinite(v) else f"{v:.3f}"


def reading(entries: list[Entry]) -> list[str]:
    """What our figures say on the paper's two claims, one sentence each."""
    by = {(e.row, e.column): e for e in entries}
    lines = []
    ours = [e.improvement for e in entries if math.isfinite(e.improvement)]
    if ours:
        med = float(np.median(ours))
        lines.append(
            f"output-based scores: IS {min(ours):.2f} to {max(ours):.2f}, median {med:.2f}, on "
            "our data (paper 0.23-0.39): "
            + (
                "weak here too"
                if med < 0.5
                else "not weak here, the paper's reading does not carry over to our data"
            )
            + "."
        )
    uc, single = by.get(("minADE (uc)", "ensemble")), by.get(("(mean)minADE", "single"))
    if uc and single:
        better_acc = uc.metric_mean < single.metric_mean
        better_det = uc.improvement > single.improvement
        lines.append(
            f"unified clustering vs a single model: minADE {uc.metric_mean:.3f} vs "
            f"{single.metric_mean:.3f} m ({'better' if better_acc else 'not better'}), IS "
            f"{_fmt(uc.improvement)} vs {_fmt(single.improvement)} "
            f"({'better' if better_det else 'not better'}); the paper found both better."
        )
    return lines


def write_table8(
    entries: list[Entry], out_dir: Path | str, header: str = "", notes: list[str] | None = None
) -> dict[str, Path]:
    """``table8_pgp.csv`` and ``table8_pgp.md`` under ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "table8_pgp.csv", out / "table8_pgp.md"
    with open(csv_path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "row",
                "column",
                "score",
                "metric_mean_m",
                "aucoc_optimal",
                "aucoc_uncertainty",
                "aucoc_random",
                "IS",
                "paper_optimal",
                "paper_uncertainty",
                "paper_random",
                "paper_IS",
            ]
        )
        for e in entries:
            p = e.paper or (math.nan,) * 4
            w.writerow(
                [
                    e.row,
                    e.column,
                    e.score,
                    f"{e.metric_mean:.4f}",
                    f"{e.optimal:.4f}",
                    f"{e.uncertainty:.4f}",
                    f"{e.random:.4f}",
                    _fmt(e.improvement),
                    *[_fmt(x) for x in p],
                ]
            )
    lines = ["# Table VIII: PGP, AUCOC optimal / uncertainty (lower is better) / random / IS", ""]
    if header:
        lines += [header, ""]
    lines += [
        "| row | column | score | mean (m) | ours | paper (nuScenes) |",
        "|---|---|---|---|---|---|",
    ]
    for e in entries:
        ours = "/".join(_fmt(x) for x in (e.optimal, e.uncertainty, e.random, e.improvement))
        paper = "/".join(_fmt(x) for x in e.paper) if e.paper else "-"
        lines.append(
            f"| {e.row} | {e.column} | {e.score} | {e.metric_mean:.3f} | {ours} | {paper} |"
        )
    lines += ["", "Reading:", "", f"- {PAPER_READING}."]
    lines += [f"- ours: {s}" for s in reading(entries)]
    lines += [f"- {n}" for n in notes or []]
    md_path.write_text("\n".join(lines) + "\n")
    return {"csv": csv_path, "md": md_path}

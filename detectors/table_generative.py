"""Table VII of the paper for a sampling predictor (Trajectron++-style): failure detection by
trajectory scores, single model against deep ensemble, beside the paper's figures.

Given ``K`` members with ``Z`` modes each (``traj (K, M, Z, T, 2)``, ``probs (K, M, Z)``,
truth ``future (M, T, 2)``), the rows pair an error with the score that should rank it
(the paper's section V, "How well does uncertainty-based failure detection perform in
generative model-based trajectory prediction?"):

- ``(mean)minADE``: single model, each member's minADE over its Z modes ranked by the APE
  of its Z positions; ensemble, the members' mean minADE ranked by ``meanAPE``;
- ``(mean)minFDE``: minFDE by FPE; meanminFDE by ``meanFPE``;
- ``(mean)meanADE``: the mean ADE over the Z modes by APE; meanmeanADE by ``meanAPE``;
- ``(mean)meanFDE``: meanFDE by FPE; meanmeanFDE by ``meanFPE``;
- ``minminADE`` (ensemble only): the min over all K Z modes by ``APE_all``;
- ``meanmaxpADE`` (ensemble only): the members' mean ADE of their most probable mode by
  ``APE_maxp``.

A single member's APE/FPE is ``meanAPE``/``meanFPE`` of that member alone (``K = 1``), so
every score comes from :mod:`detectors.scores`. Each cell is AUCOC optimal / uncertainty /
random and IS (:func:`detectors.evaluation.summarize_cutoff`, errors: lower is better); the
single-model cell is the mean over the ``K`` members of their own cells (the range is kept).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np

from detectors.base import DetectorError
from detectors.evaluation import summarize_cutoff
from detectors.scores import get_score
from predictors.base import Prediction

ROWS: tuple[tuple[str, str | None, str], ...] = (
    ("(mean)minADE", "minADE", "meanAPE"),
    ("(mean)minFDE", "minFDE", "meanFPE"),
    ("(mean)meanADE", "meanADE", "meanAPE"),
    ("(mean)meanFDE", "meanFDE", "meanFPE"),
    ("minminADE", None, "APE_all"),
    ("meanmaxpADE", None, "APE_maxp"),
)
"""Row label, the single model's per-member error (None: ensemble only), ensemble score."""

PAPER_TABLE7: dict[str, tuple[tuple[float, ...] | None, tuple[float, ...]]] = {
    "(mean)minADE": ((0.088, 0.167, 0.378, 0.730), (0.096, 0.160, 0.384, 0.778)),
    "(mean)minFDE": ((0.132, 0.308, 0.689, 0.683), (0.151, 0.293, 0.702, 0.742)),
    "(mean)meanADE": ((0.322, 0.386, 1.045, 0.912), (0.339, 0.394, 1.040, 0.922)),
    "(mean)meanFDE": ((0.608, 0.754, 2.096, 0.902), (0.637, 0.763, 2.082, 0.913)),
    "minminADE": (None, (0.055, 0.112, 0.234, 0.682)),
    "meanmaxpADE": (None, (0.181, 0.280, 0.801, 0.841)),
}
"""The paper's Table VII (Trajectron++ on nuScenes): AUCOC optimal / uncertainty / random, IS."""

PAPER_READING = (
    "The paper (Trajectron++ on nuScenes, Table VII): the trajectory-entropy scores rank the "
    "errors well (IS 0.68-0.92), and the deep ensemble improves IS over the single model on "
    "every row it has both (minADE 0.730 -> 0.778, minFDE 0.683 -> 0.742, meanADE 0.912 -> "
    "0.922, meanFDE 0.902 -> 0.913): 'promising performance of the uncertainty-based failure "
    "detector'."
)


def member_errors(traj: np.ndarray, probs: np.ndarray, future: np.ndarray) -> dict[str, np.ndarray]:
    """Per-member errors ``(K, M)`` in metres: ``minADE``, ``minFDE`` (over the member's Z
    modes), ``meanADE``, ``meanFDE`` (mean over them), ``maxpADE`` (its most probable mode),
    and ``minminADE (M,)`` over all ``K Z`` modes.

    Args:
        traj: ``(K, M, Z, T, 2)``; probs: ``(K, M, Z)``; future: ``(M, T, 2)``.
    """
    traj = np.asarray(traj, dtype=np.float64)
    future = np.asarray(future, dtype=np.float64)
    k, m, z = traj.shape[:3]
    if future.shape != (m, *traj.shape[3:]) or np.shape(probs) != (k, m, z):
        raise DetectorError(
            f"future must be {(m, *traj.shape[3:])} and probs {(k, m, z)}, got "
            f"{future.shape} and {np.shape(probs)}"
        )
    disp = np.linalg.norm(traj - future[None, :, None], axis=-1)  # (K, M, Z, T)
    ade, fde = disp.mean(-1), disp[..., -1]
    best = np.argmax(probs, axis=-1)[..., None]
    return {
        "minADE": ade.min(-1),
        "minFDE": fde.min(-1),
        "meanADE": ade.mean(-1),
        "meanFDE": fde.mean(-1),
        "maxpADE": np.take_along_axis(ade, best, -1)[..., 0],
        "minminADE": ade.min(axis=(0, 2)),
    }


@dataclass(frozen=True)
class Cell:
    """AUCOC optimal / uncertainty / random and IS of one error ranked by one score."""

    optimal: float
    uncertainty: float
    random: float
    improvement: float
    spread: tuple[float, float] | None = None  # min, max IS over members (single model)

    def text(self) -> str:
        return f"{self.optimal:.3f}/{self.uncertainty:.3f}/{self.random:.3f}/{self.improvement:.3f}"


def _cell(metric_name: str, metric: np.ndarray, score: np.ndarray) -> Cell:
    s = summarize_cutoff(metric_name, metric, {"s": score}, higher_is_better=False)
    return Cell(s.optimal, s.aucoc["s"], s.random, s.improvement["s"])


@dataclass(frozen=True)
class Table7:
    """The table: label -> (single-model cell or None, ensemble cell), plus prediction
    quality (mean errors, metres) and the sample count."""

    rows: dict[str, tuple[Cell | None, Cell]]
    quality: dict[str, float]
    samples: int
    members: int
    modes: int


def table7(pred: Prediction, future: np.ndarray) -> Table7:
    """Table VII of ``pred`` (``K >= 2`` members, valid samples only) against ``future``.

    Raises:
        DetectorError: fewer than two members, invalid samples, or mismatched shapes.
    """
    k, m = pred.num_members, pred.num_agents
    if k < 2:
        raise DetectorError(f"Table VII needs a deep ensemble (K >= 2), got K = {k}")
    if m == 0 or not pred.valid.all():
        raise DetectorError("Table VII needs at least one sample and only valid predictions")
    err = member_errors(pred.traj, pred.probs, future)
    members = [pred.member(i) for i in range(k)]
    rows: dict[str, tuple[Cell | None, Cell]] = {}
    for label, single_err, score_name in ROWS:
        spec = get_score(score_name)
        single = None
        if single_err is not None:
            cells = [
                _cell(single_err, err[single_err][i], spec.compute(members[i])) for i in range(k)
            ]
            imp = [c.improvement for c in cells]
            single = Cell(
                float(np.mean([c.optimal for c in cells])),
                float(np.mean([c.uncertainty for c in cells])),
                float(np.mean([c.random for c in cells])),
                float(np.mean(imp)),
                (float(min(imp)), float(max(imp))),
            )
        if label == "minminADE":
            ens_err = err["minminADE"]
        elif label == "meanmaxpADE":
            ens_err = err["maxpADE"].mean(0)
        else:
            ens_err = err[single_err].mean(0)
        rows[label] = (single, _cell(label, ens_err, spec.compute(pred)))
    quality = {
        "single_minADE_m": float(err["minADE"].mean()),
        "single_minFDE_m": float(err["minFDE"].mean()),
        "single_meanADE_m": float(err["meanADE"].mean()),
        "ensemble_minminADE_m": float(err["minminADE"].mean()),
        "ensemble_meanmaxpADE_m": float(err["maxpADE"].mean()),
    }
    return Table7(rows, quality, m, k, pred.num_modes)


def _paper(v: tuple[float, ...] | None) -> str:
    return "-" if v is None else "/".join(f"{x:.3f}" for x in v)


def to_markdown(t: Table7, title: str, baselines: dict[str, float] | None = None) -> str:
    """The table as Markdown, ours beside the paper's, with the paper's reading and ours."""
    lines = [
        f"# {title}",
        "",
        f"AUCOC optimal / uncertainty (lower is better) / random, and IS (higher is better); "
        f"{t.samples} samples, K = {t.members} members x Z = {t.modes} modes. Single model: "
        "mean over the members of their own cells (IS range in brackets).",
        "",
        "| row | single model (ours) | deep ensemble (ours) | single model (paper) | "
        "deep ensemble (paper) |",
        "|---|---|---|---|---|",
    ]
    for label, (single, ens) in t.rows.items():
        paper_single, paper_ens = PAPER_TABLE7[label]
        s = "-"
        if single is not None:
            lo, hi = single.spread or (single.improvement, single.improvement)
            s = f"{single.text()} [{lo:.3f}-{hi:.3f}]"
        lines.append(
            f"| **{label}** | {s} | {ens.text()} | {_paper(paper_single)} | {_paper(paper_ens)} |"
        )
    lines += ["", "Prediction quality (mean over the samples, metres):", ""]
    lines += [f"- {name}: {value:.3f}" for name, value in t.quality.items()]
    if baselines:
        lines += [f"- {name}: {value:.3f}" for name, value in baselines.items()]
    lines += ["", "**Paper's reading.** " + PAPER_READING, "", "**Ours.** " + reading(t)]
    return "\n".join(lines) + "\n"


def reading(t: Table7) -> str:
    """One paragraph against the paper's reading: the direction (does the ensemble's IS
    exceed the single model's on the rows that have both?) and the size (our IS range
    against the paper's 0.68-0.92)."""
    both = [(lab, s, e) for lab, (s, e) in t.rows.items() if s is not None]
    better = [lab for lab, s, e in both if e.improvement > s.improvement]
    worse = [lab for lab, s, e in both if e.improvement <= s.improvement]
    values = [e.improvement for _, e in t.rows.values()] + [s.improvement for _, s, _ in both]
    gains = ", ".join(f"{lab} {s.improvement:.3f} -> {e.improvement:.3f}" for lab, s, e in both)
    direction = (
        f"As in the paper, the ensemble's IS is above the single model's on all {len(both)} "
        "rows that have both"
        if not worse
        else f"Unlike the paper, the ensemble's IS is not above the single model's on "
        f"{', '.join(worse)} ({len(better)} of {len(both)} rows above)"
    )
    lo, hi = min(values), max(values)
    size = (
        f"IS spans {lo:.3f}-{hi:.3f}, "
        + ("within" if lo >= 0.68 else "below" if hi < 0.68 else "partly below")
        + " the paper's 0.68-0.92"
    )
    return f"{direction} ({gains}). {size}."


def to_csv(t: Table7) -> str:
    """One line per (row, column): label, column, AUCOC optimal/uncertainty/random, IS, and
    the paper's four figures (empty where the paper has none)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(
        ["row", "column", "aucoc_optimal", "aucoc_uncertainty", "aucoc_random", "IS"]
        + ["paper_optimal", "paper_uncertainty", "paper_random", "paper_IS"]
    )
    for label, (single, ens) in t.rows.items():
        paper = PAPER_TABLE7[label]
        for col, cell, ref in (("single", single, paper[0]), ("ensemble", ens, paper[1])):
            if cell is None:
                continue
            ours = [cell.optimal, cell.uncertainty, cell.random, cell.improvement]
            w.writerow([label, col, *(f"{v:.6f}" for v in ours), *(ref or ("",) * 4)])
    return buf.getvalue()

"""The PGP-style deep ensemble behind the ``Predictor`` protocol (its checkpoints:
:mod:`predictors.pgp.checkpoint`).

A :class:`PGPPredictor` needs the lane graph of the network it predicts on. The checkpoint
holds the weights only (they fit any SUMO network); the map is bound explicitly:

- offline, ``predguard evaluate``/``train`` build the graph of the data set's network (the
  manifest's scenario; ``sim.cli.commands.train.network_file``) and call :meth:`for_network`;
- in the closed loop, whoever builds the predictor for an episode calls
  ``predictor.for_network(net_file)`` with the world's net file (the generated presets' file is
  ``sim.worlds.sumo.netgen.build_network(scenario.network)``). :func:`needs_network` tells a
  factory that a predictor wants this.

An unbound predictor refuses to predict (one line), rather than guess a map: a predictor run
on the wrong network would be silently wrong.

Output (:meth:`PGPPredictor.predict`): per member ``S`` sampled trajectories (``samples``),
clustered by K-means into ``Z = clusters`` modes (``traj`` = the cluster means, ``probs`` = the
cluster shares), ``mode_names=None``. With ``unified=True`` all members' samples are clustered
jointly into ``Z`` modes (the paper's unified clustering); the prediction then has ``K = 1``
and its ``samples`` hold all ``K x S`` draws.

Randomness: every call draws traversals, latents and K-means seeds from generators seeded
with ``seed``, so equal inputs give equal outputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from predictors.base import TF, Prediction, PredictionInput, PredictorError
from predictors.pgp.clustering import cluster_trajectories
from predictors.pgp.features import GraphTables, build_batch, graph_tables, start_nodes
from predictors.pgp.lane_graph import LaneGraph, load_lane_graph
from predictors.pgp.model import PGPNet
from predictors.pgp.sampling import decode_world, draw_traversals, encode_agents

# K-means defaults: 3 seeded k-means++ starts, each set's best kept after the first Lloyd
# update (the least k-means objective after it, from its cluster sums; until 12-17 night the
# least inertia to the updated centres, which needed a second 3-run-wide assignment) and
# iterated alone, at most 2 updates (then the final assignment), on the positions at 1.5 s
# and 3 s (frames 2 and 5 of TF = 6; the modes are the cluster means of the whole
# trajectories, as PGP's own cluster_traj averages the full trajectories of a K-means on
# every third pose). The restarts are there so that the scores do not jitter with the
# clustering's seed: on bench_pgp's N = 50 scene (the same samples clustered with 8 seeds,
# 64 samples per member) the seed-to-seed spread of meanAPE is 0.19 of its spread over
# agents with one start, 0.16 with these restarts (0.16 with all 3 run to the end); DE 0.42
# / 0.31 / 0.33 (bench_pgp ``score_jitter``, docs/results/pgp_speed/). Table VIII with
# these settings: docs/results/offline/table8_pgp.md.
N_INIT = 3
MAX_ITER = 2
FRAMES = (2, 5)
PRUNE_AFTER: int | None = 1


def needs_network(predictor: object) -> bool:
    """True for predictors that must be bound to a network with ``for_network(net_file)``."""
    return callable(getattr(predictor, "for_network", None))


class PGPPredictor:
    """PGP-style ensemble with K-means modes.

    Args:
        net: the stacked network (``K`` members).
        graph: the lane graph to predict on, or None (bind later with :meth:`for_network`).
        unified: cluster all members' samples jointly (output ``K = 1``).
        clustering: ``"torch"`` (batched, default) or ``"sklearn"``.
        n_init: K-means restarts.
        max_iter: most Lloyd iterations of each K-means run.
        seed: seed of the sampling and the clustering.
        keep_samples: put the sampled trajectories in ``Prediction.samples``.
        name: ``Prediction.source``.
        samples: trajectories per agent and member (``S``; default the config's).
        frames: the frames whose positions the K-means clusters (``None``: all ``TF``).
        prune_after: keep each set's best K-means restart after this many updates and
            iterate it alone (``None``: every restart to the end).
    """

    def __init__(
        self,
        net: PGPNet,
        graph: LaneGraph | None = None,
        unified: bool = False,
        clustering: str = "torch",
        n_init: int = N_INIT,
        max_iter: int = MAX_ITER,
        seed: int = 0,
        keep_samples: bool = True,
        name: str = "",
        samples: int | None = None,
        frames: tuple[int, ...] | None = FRAMES,
        prune_after: int | None = PRUNE_AFTER,
    ) -> None:
        self.net = net.eval()
        self.cfg = net.cfg
        self.unified = unified
        self.clustering = clustering
        self.n_init = n_init
        self.max_iter = max_iter
        self.seed = seed
        self.keep_samples = keep_samples
        self.samples = int(samples) if samples is not None else net.cfg.samples
        self.frames = None if frames is None else tuple(int(f) for f in frames)
        self.prune_after = prune_after
        self.name = name or (f"pgp_ens{net.members}" + ("_uc" if unified else ""))
        self.inference = f"torch/{torch.__version__}"
        self._tables: GraphTables | None = None
        self._codes: torch.Tensor | None = None
        if graph is not None:
            self._bind(graph)

    @property
    def members(self) -> int:
        return self.net.members

    @property
    def graph(self) -> LaneGraph | None:
        return None if self._tables is None else self._tables.graph

    def _bind(self, graph: LaneGraph) -> None:
        self._tables = graph_tables(graph, self.cfg)
        with torch.inference_mode():
            self._codes = self.net.encode_nodes(self._tables.node_feats)

    def with_options(self, **changes) -> PGPPredictor:
        """A copy with other constructor options (``unified``, ``clustering``, ...), sharing
        the network and the bound graph."""
        opts = {
            "unified": self.unified,
            "clustering": self.clustering,
            "n_init": self.n_init,
            "max_iter": self.max_iter,
            "seed": self.seed,
            "keep_samples": self.keep_samples,
            "samples": self.samples,
            "frames": self.frames,
            "prune_after": self.prune_after,
        } | changes
        out = PGPPredictor(self.net, None, **opts)
        out._tables, out._codes = self._tables, self._codes
        return out

    def for_network(self, net_file: Path | str) -> PGPPredictor:
        """A copy bound to the lane graph of the SUMO network ``net_file``."""
        return self.for_graph(load_lane_graph(net_file))

    def for_graph(self, graph: LaneGraph) -> PGPPredictor:
        """A copy bound to ``graph``."""
        out = self.with_options()
        out._bind(graph)
        return out

    def sample(self, inp: PredictionInput) -> tuple[np.ndarray, np.ndarray]:
        """``samples (K, N, S, TF, 2)`` world frame and ``valid (N,)``: the sampled
        trajectories of every member, before clustering."""
        if self._tables is None or self._codes is None:
            raise PredictorError(
                "the pgp predictor has no lane graph: bind it with for_network(net_file)"
            )
        hist, valid = inp.hist, inp.valid
        n = hist.shape[0]
        ok = np.isfinite(np.where(valid[..., None], hist, 0.0)).all(axis=(1, 2))
        ok &= np.isfinite(hist[:, -1]).all(axis=1)
        hist = np.where(ok[:, None, None] & valid[..., None], hist, 0.0).astype(np.float32)
        valid = valid & ok[:, None]
        hist[~ok, -1] = 0.0
        k, s = self.members, self.samples
        if n == 0:
            return np.zeros((k, 0, s, TF, 2), np.float32), np.zeros(0, bool)
        start = start_nodes(self._tables, hist, inp.kind)
        batch = build_batch(self._tables, self.cfg, hist, valid, inp.kind, start=start)
        gen = torch.Generator().manual_seed(int(self.seed))
        now = torch.from_numpy(np.ascontiguousarray(hist[:, -1, :3]))
        with torch.inference_mode():
            enc = encode_agents(self.net, batch, self._codes)
            paths = draw_traversals(enc, self._tables.paths, torch.from_numpy(start), s, gen)
            z = torch.randn(k, n, s, self.cfg.latent, generator=gen)
            world = decode_world(self.net, enc, *paths, z, now).numpy()  # (K, N, S, TF, 2)
        ok &= np.isfinite(world).all(axis=(0, 2, 3, 4))
        return world, ok

    def predict(self, inp: PredictionInput) -> Prediction:
        """Cluster modes of every agent (see the module docstring); ``N`` as the input's."""
        samples, ok = self.sample(inp)
        return self.cluster(samples, ok, inp.ids, unified=self.unified)

    def cluster(
        self, samples: np.ndarray, valid: np.ndarray, ids: np.ndarray, unified: bool
    ) -> Prediction:
        """The :class:`Prediction` of sampled trajectories ``(K, N, S, TF, 2)``: per member,
        or (``unified``) all members jointly."""
        k, n, s = samples.shape[:3]
        z = self.cfg.clusters
        x = samples
        if not np.isfinite(x).all():  # invalid agents' samples: zeros, not NaN sums
            x = np.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)
        if unified:
            x = x.transpose(1, 0, 2, 3, 4).reshape(1, n, k * s, TF, 2)
        km, kn, ks = x.shape[:3]
        if n == 0:
            traj = np.zeros((km, 0, z, TF, 2), np.float32)
            probs = np.zeros((km, 0, z), np.float32)
        else:
            t = torch.from_numpy(np.ascontiguousarray(x)).reshape(km * kn, ks, TF, 2)
            # cluster relative to the mean sample: the same partition, better conditioned
            centres, shares = cluster_trajectories(
                t,
                z,
                self.clustering,
                self.n_init,
                self.max_iter,
                seed=self.seed,
                frames=self.frames,
                origin=t.mean(dim=(1, 2), keepdim=True),
                prune_after=self.prune_after,
            )
            traj = centres.reshape(km, kn, z, TF, 2).numpy()
            probs = shares.reshape(km, kn, z).numpy()
        return Prediction(
            probs=probs.astype(np.float32, copy=False),
            traj=traj.astype(np.float32, copy=False),
            valid=valid.copy(),
            ids=np.asarray(ids),
            source=self.name if not unified or self.unified else self.name + "_uc",
            mode_names=None,
            samples=np.asarray(x, dtype=np.float32) if self.keep_samples else None,
        )

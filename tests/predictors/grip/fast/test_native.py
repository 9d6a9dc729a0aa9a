"""The native kernels: equal to the torch path, built per size and target, and optional."""

import math
import platform
import re

import numpy as np
import pytest
import torch

from predictors.base import TF, PredictorError
from predictors.data.synthetic import make_windows
from predictors.grip.fast import native
from predictors.grip.fast.scene import native_features
from predictors.grip.fast.stacked import NativePass, native_kernels
from predictors.grip.features import build_batch
from predictors.grip.model import GripConfig, GripNet
from predictors.grip.predictor import GripPredictor, torch_forward


def _batch(agents: tuple[int, int], seed: int, nan_agent: bool = False):
    w = make_windows(episodes=1, scenes_per_episode=2, agents=agents, seed=seed)
    hist, valid = w.hist.copy(), w.valid.copy()
    valid[:, :2, :3] = False  # partial histories
    if nan_agent:
        hist[0, 1, -1, 0] = np.nan  # a non-finite input: that agent is invalid
    return build_batch(hist, valid, w.kind, w.agent_mask)


def _both_paths(net: GripNet, batch):
    """(logits, traj) of the C pass and of the torch path."""
    lib = native_kernels(net.cfg)
    assert lib is not None  # the C pass runs for this architecture
    return NativePass(net, lib)(batch)[:2], torch_forward(net, batch)[:2]


def test_the_kernel_builds_on_this_machine():
    # the Makefile installs a C compiler: the fast path is what the tests and benchmarks run
    assert native.kernels(GripConfig().decoder_hidden, TF) is not None


@pytest.mark.parametrize("hidden", [32, 16, 12, 6])  # vector widths 16/8, 16/8, 4, 2
def test_native_pass_equals_torch_pass(hidden):
    cfg = GripConfig(hidden=16, graph_feature=32, decoder_hidden=hidden, maneuver_hidden=16)
    net = GripNet(cfg, members=3, seeds=[1, 2, 3])
    batch = _batch((3, 23), seed=hidden, nan_agent=True)
    (logits, traj), (ref_logits, ref_traj) = _both_paths(net, batch)
    ok = batch.agent_ok
    assert not bool(ok.all())  # the NaN agent is in the batch
    torch.testing.assert_close(logits[:, ok], ref_logits[:, ok], atol=1e-5, rtol=0)
    torch.testing.assert_close(traj[:, ok], ref_traj[:, ok], atol=1e-5, rtol=1e-6)
    assert not torch.equal(traj[:, ok], ref_traj[:, ok])  # two different computations


def test_native_pass_on_the_shipped_architecture_and_large_scenes():
    net = GripNet(GripConfig(), members=5, seeds=[4, 5, 6, 7, 8])
    full = make_windows(episodes=1, scenes_per_episode=1, agents=(20, 20), seed=2).scene(0)
    whole = build_batch(full.hist[None], full.valid[None], full.kind[None])
    assert bool(whole.frame_valid.all())  # the pass without a frame mask
    for batch in (_batch((1, 1), seed=1), _batch((60, 60), seed=60), whole):
        (_, traj), (_, ref_traj) = _both_paths(net, batch)
        ok = batch.agent_ok
        torch.testing.assert_close(traj[:, ok], ref_traj[:, ok], atol=1e-5, rtol=1e-6)


def test_saturated_gates_stay_finite_and_match():
    # huge weights drive every sigmoid into exp's clamped range
    net = GripNet(GripConfig(decoder_hidden=16), members=2, seeds=[9, 10])
    with torch.no_grad():
        for name, p in net.named_parameters():
            if name.startswith("gru"):
                p.mul_(300.0)
    batch = _batch((4, 9), seed=3)
    (_, traj), (_, ref_traj) = _both_paths(net, batch)
    ok = batch.agent_ok
    assert bool(torch.isfinite(traj[:, ok]).all())
    torch.testing.assert_close(traj[:, ok], ref_traj[:, ok], atol=1e-4, rtol=1e-5)


def test_predguard_native_0_selects_the_torch_path(monkeypatch):
    net = GripNet(GripConfig(decoder_hidden=16), members=2, seeds=[1, 2])
    w = make_windows(episodes=1, scenes_per_episode=2, agents=(3, 6), seed=5)
    want = GripPredictor(net, use_native=False).predict_scenes(w.hist, w.valid, w.kind)
    assert GripPredictor(net).inference.startswith("native/")
    monkeypatch.setenv("PREDGUARD_NATIVE", "0")
    assert native.kernels(16, TF) is None
    pred = GripPredictor(net)
    assert pred.inference == f"torch/{torch.__version__}"
    got = pred.predict_scenes(w.hist, w.valid, w.kind)
    assert all(np.array_equal(got[key], want[key]) for key in want)


def test_vector_width_divides_the_hidden_size():
    avx512 = "fpu sse avx2 avx512f fma"
    assert native.vector_width(32, avx512) == 16
    assert native.vector_width(32, "fpu sse avx2 fma") == 8
    assert native.vector_width(12, avx512) == 4
    assert native.vector_width(7, avx512) == 1
    for hidden in range(1, 65):
        assert hidden % native.vector_width(hidden, avx512) == 0


def test_without_a_compiler_torch_ops_run_and_say_so(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("PREDGUARD_CACHE", str(tmp_path))  # no library built yet
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(native, "_loaded", {})
    assert native.kernels(32, TF) is None
    assert "native kernels unavailable" in capsys.readouterr().err
    pred = GripPredictor(GripNet(GripConfig(), members=2, seeds=[1, 2]))  # still predicts
    assert pred.inference.startswith("torch/")
    w = make_windows(episodes=1, scenes_per_episode=1, agents=(2, 5), seed=1)
    assert math.isfinite(float(pred.predict_scenes(w.hist, w.valid, w.kind)["traj"].sum()))
    assert list(tmp_path.iterdir()) == []  # nothing half-built left behind


def test_a_failed_build_is_reported_in_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("PREDGUARD_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # a "compiler" that fails
    monkeypatch.setattr(native, "_loaded", {})
    assert native.kernels(32, TF) is None
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "failed" in err
    assert list(tmp_path.iterdir()) == []


def test_libraries_are_cached_per_size(monkeypatch, tmp_path):
    monkeypatch.setenv("PREDGUARD_CACHE", str(tmp_path))
    monkeypatch.setattr(native, "_loaded", {})
    assert native.kernels(32, TF) is not None
    assert native.kernels(16, TF) is not None
    assert len(list(tmp_path.glob("grip_kernels_*.so"))) == 2
    monkeypatch.setattr(native, "_loaded", {})
    stamp = {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    assert native.kernels(32, TF) is not None  # loaded, not rebuilt
    assert {p: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == stamp


@pytest.mark.parametrize(
    "cfg",
    [
        GripConfig(),
        GripConfig(hidden=16, graph_feature=32, decoder_hidden=16, maneuver_hidden=16),
        GripConfig(blocks=1),
        GripConfig(blocks=3, hidden=48, graph_feature=80),
    ],
    ids=["shipped", "small", "one_block", "three_blocks"],
)
def test_native_pass_equals_torch_pass_per_architecture(cfg):
    net = GripNet(cfg, members=3, seeds=[5, 6, 7])
    lib = native_kernels(cfg)
    assert lib is not None and cfg.hidden % lib.vector_width == 0  # the C pass runs
    full = make_windows(episodes=1, scenes_per_episode=1, agents=(13, 13), seed=4).scene(0)
    batches = [
        _batch((2, 17), seed=8, nan_agent=True),  # padded scenes, partial histories, a NaN
        build_batch(full.hist[None], full.valid[None], full.kind[None]),  # no frame mask
    ]
    for batch in batches:
        (logits, traj), (ref_logits, ref_traj) = _both_paths(net, batch)
        ok = batch.agent_ok
        assert logits.shape == ref_logits.shape == (3, *batch.speed.shape, 4)
        torch.testing.assert_close(logits[:, ok], ref_logits[:, ok], atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(traj[:, ok], ref_traj[:, ok], atol=1e-5, rtol=1e-5)


def test_native_features_equal_build_batch():
    lib = native.kernels(GripConfig().decoder_hidden, TF)
    w = make_windows(episodes=1, scenes_per_episode=3, agents=(2, 19), seed=11)
    hist, valid, kind = w.hist.astype(np.float64), w.valid.copy(), w.kind.copy()
    valid[:, :3, :2] = False  # partial histories
    hist[0, 1, 2, 1] = np.inf  # an observed non-finite value: agent dropped
    hist[1, 0, 0, 0] = np.nan  # in an unobserved frame: harmless
    valid[1, 0, 0] = False
    kind[2, :2] = (-3, 99)  # out-of-range kinds are clamped
    ref = build_batch(hist, valid, kind, w.agent_mask)
    got = native_features(hist, valid, kind, w.agent_mask, lib.features).arrays()
    assert not bool(ref.agent_ok[0, 1]) and bool(ref.agent_ok[1, 0])
    assert set(got) == set(ref.__dataclass_fields__)
    for name in ref.__dataclass_fields__:
        a, b = getattr(ref, name), torch.from_numpy(got[name])
        assert a.shape == b.shape and a.dtype == b.dtype, name
        if a.dtype == torch.bool:
            assert torch.equal(a, b), name
        else:
            torch.testing.assert_close(b, a, atol=2e-5, rtol=1e-5, msg=name)


@pytest.mark.parametrize("use_native", [True, False], ids=["C", "torch"])
def test_a_non_finite_output_marks_its_agents_invalid(use_native):
    net = GripNet(GripConfig(), members=2, seeds=[3, 4])
    with torch.no_grad():
        net.p("out.b")[1, 0] = float("nan")  # member 1's trajectories: NaN for every agent
    pred = GripPredictor(net, use_native=use_native)
    assert pred.inference.startswith("native/" if use_native else "torch/")
    w = make_windows(episodes=1, scenes_per_episode=2, agents=(3, 5), seed=2)
    out = pred.predict_scenes(w.hist, w.valid, w.kind, w.agent_mask)
    assert not out["valid"].any()
    assert np.isfinite(out["traj"]).all() and np.isfinite(out["probs"]).all()
    np.testing.assert_allclose(out["probs"], 0.25)


@pytest.mark.parametrize("evidential", [False, True], ids=["ensemble", "edl"])
def test_native_predict_scenes_equals_the_torch_path(evidential):
    # features, pass and finalize on numpy buffers against build_batch, torch pass, finalize
    members = 1 if evidential else 3
    net = GripNet(GripConfig(), members=members, seeds=list(range(members)))
    fast = GripPredictor(net, evidential=evidential)
    ref = GripPredictor(net, evidential=evidential, use_native=False)
    w = make_windows(episodes=1, scenes_per_episode=3, agents=(2, 11), seed=6)
    hist, valid = w.hist.copy(), w.valid.copy()
    valid[:, :2, :2] = False  # partial histories
    hist[1, 0, -1, 1] = np.nan  # an invalid agent: placeholders
    got = fast.predict_scenes(hist, valid, w.kind, w.agent_mask)
    want = ref.predict_scenes(hist, valid, w.kind, w.agent_mask)
    keys = {"probs", "traj", "valid"} | ({"alpha"} if evidential else set())
    assert got.keys() == want.keys() == keys
    np.testing.assert_array_equal(got["valid"], want["valid"])
    assert not got["valid"][1, 0] and got["valid"][0, 0]
    for key in got.keys() - {"valid"}:
        assert got[key].dtype == want[key].dtype == np.float32, key
        np.testing.assert_allclose(got[key], want[key], atol=1e-5, rtol=1e-5, err_msg=key)


def test_inference_names_the_path_the_vector_isa_and_the_compiler():
    pred = GripPredictor(GripNet(GripConfig(), members=1))
    lib = native_kernels(GripConfig())
    assert pred.inference == f"native/{lib.isa}-vw{lib.vector_width}/{lib.compiler}"
    assert re.fullmatch(r"native/[a-z0-9.-]+-vw\d+/(gcc|clang)-\d+\.\d+", pred.inference)
    if "avx512f" in native._cpu_flags().split():  # -march=native compiled for AVX-512 here
        assert pred.inference.startswith("native/avx512-vw16/")


def test_the_portable_build_is_another_library_of_the_same_function(monkeypatch):
    net = GripNet(GripConfig(), members=2, seeds=[1, 2])
    w = make_windows(episodes=1, scenes_per_episode=2, agents=(3, 17), seed=12)
    fast, ref = GripPredictor(net), GripPredictor(net, use_native=False)
    monkeypatch.setenv(native.ARCH_ENV, "portable")
    portable = GripPredictor(net)
    lib = native_kernels(net.cfg)
    assert lib.arch == "portable" and lib.vector_width == native.PORTABLE_WIDTH
    assert lib.path != fast._native.lib.path  # its own cache entry
    if platform.machine() == "x86_64":
        assert lib.isa == "sse4.2"  # x86-64-v2: no AVX, no FMA
    assert portable.inference.startswith(f"native/{lib.isa}-vw4/")
    got = portable.predict_scenes(w.hist, w.valid, w.kind, w.agent_mask)
    for other in (fast, ref):
        want = other.predict_scenes(w.hist, w.valid, w.kind, w.agent_mask)
        np.testing.assert_array_equal(got["valid"], want["valid"])
        for key in ("probs", "traj"):
            np.testing.assert_allclose(got[key], want[key], atol=1e-5, rtol=1e-5, err_msg=key)


def test_an_unknown_build_target_is_refused(monkeypatch):
    monkeypatch.setenv(native.ARCH_ENV, "fastest")
    with pytest.raises(PredictorError, match="PREDGUARD_NATIVE_ARCH must be one of"):
        GripPredictor(GripNet(GripConfig(), members=1))
    assert native.vector_width(32, "avx512f", "portable") == 4
    assert "-march=x86-64-v2" in native.arch_flags("portable", "x86_64")
    assert "-ffp-contract=off" in native.arch_flags("portable", "aarch64")

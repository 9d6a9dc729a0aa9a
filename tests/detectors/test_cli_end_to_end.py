"""`predguard calibrate` then `evaluate` on real (untrained, seeded) GRIP+++ checkpoints and a
small synthetic data set: the whole path from weights and shards to report files."""

import json

import pytest

from detectors.calibration import load_calibration
from sim.cli.app import main


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    from predictors.checkpoint import save_checkpoint
    from predictors.data.synthetic import make_windows, write_dataset
    from predictors.grip.model import GripConfig, GripNet

    root = tmp_path_factory.mktemp("e2e")
    write_dataset(root / "id", make_windows(episodes=1, scenes_per_episode=8, seed=1))
    write_dataset(root / "shift", make_windows(episodes=1, scenes_per_episode=8, seed=2))
    save_checkpoint(GripNet(GripConfig(), members=5, seeds=[0, 1, 2, 3, 4]), root / "w/ensemble")
    save_checkpoint(GripNet(GripConfig(), members=1, seeds=[9]), root / "w/edl", edl=True)
    return root


def test_calibrate_then_evaluate(workspace, capsys):
    w, out = workspace / "w", workspace / "report"
    assert main(["calibrate", "--quiet", "--weights", str(w), str(workspace / "id")]) == 0
    cal = load_calibration(w)
    assert {"TE", "MI", "APE_z", "u", "TE_edl"} <= set(cal.thresholds)
    assert cal.rate == 0.05 and cal.num_samples > 0
    capsys.readouterr()
    args = ["evaluate", "--quiet", "--json", "--weights", str(w), "--out", str(out)]
    assert main([*args, str(workspace / "id"), str(workspace / "shift")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["meta"]["data_sets"] == ["id", "shift"]
    assert len(report["findings"]) == 5
    assert "Model 5" in report["tables"]["table1_auroc_id"]["rows"]
    assert (out / "report.md").read_text().count("DOES NOT HOLD") <= 5
    assert (out / "fig4_cutoff_shift.png").is_file() and (out / "alarms.csv").is_file()


def test_evaluate_rejects_data_with_other_shapes(workspace, capsys):
    """A data set whose arrays do not have this code's shapes (here 4 history frames instead
    of 6) is one clear line and exit code 2."""
    import numpy as np

    from predictors.data.dataset import MANIFEST, SHARD_ARRAYS, file_sha256, load_dataset

    windows, _ = load_dataset(workspace / "id")
    bad = workspace / "short_history"
    bad.mkdir()
    arrays = {name: getattr(windows, name) for name in SHARD_ARRAYS}
    arrays["hist"], arrays["valid"] = arrays["hist"][:, :, 2:], arrays["valid"][:, :, 2:]
    np.savez_compressed(bad / "shard-0.npz", **arrays)
    entry = {
        "file": "shard-0.npz",
        "num_scenes": windows.num_scenes,
        "num_samples": windows.num_samples,
        "sha256": file_sha256(bad / "shard-0.npz"),
    }
    (bad / MANIFEST).write_text(json.dumps({"shards": [entry]}))
    args = ["evaluate", "--quiet", "--no-alarms", "--weights", str(workspace / "w")]
    assert main([*args, str(workspace / "id"), str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    # refused when the shard is read (predictors.data.dataset checks every shard's shapes)
    assert err == [
        f"predguard: error: {bad / 'shard-0.npz'}: hist must be (8, 12, 6, 4), got (8, 12, 4, 4)"
    ]

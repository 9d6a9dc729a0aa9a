"""The model card's calibration command of the sampling families (Trajectron++)."""

import json

from predictors.data.synthetic import make_windows, write_dataset
from predictors.trajectron.train import TrainConfig, train_to_dir
from sim.experiments.offline_generative import main


def test_calibrate_writes_thresholds_at_the_rate(tmp_path):
    windows = make_windows(episodes=4, scenes_per_episode=6, seed=3)
    write_dataset(tmp_path / "data", windows)
    model = tmp_path / "trajectron"
    cfg = TrainConfig(members=2, epochs=1, samples_per_epoch=64, threads=1)
    train_to_dir(tmp_path / "data", model, cfg, progress=False)
    assert main(["calibrate", "trajectron", str(tmp_path / "data"), str(model)]) == 0
    cal = json.loads((model / "calibration.json").read_text())
    assert {"APE_all", "FPE_all", "meanAPE"} <= set(cal["thresholds"])
    # maneuver-free latent modes: the per-mode scores APE_z / FPE_z are not calibrated
    assert not {"APE_z", "FPE_z"} & set(cal["thresholds"])
    for name, achieved in cal["achieved_rate"].items():
        assert 0.0 < achieved <= 0.05 + 1.0 / cal["num_samples"], name


def test_usage_is_exit_2(capsys):
    assert main(["calibrate", "trajectron"]) == 2
    assert "usage" in capsys.readouterr().out

"""The model card's calibration command of the sampling families (Trajectron++, PGP)."""

import json

import pytest

from predictors.data.synthetic import make_windows, write_dataset
from predictors.trajectron.train import TrainConfig, train_to_dir
from sim.experiments.offline_generative import main
from tests.predictors.pgp.conftest import tiny_graph, tiny_net  # noqa: F401 (fixtures)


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


def test_calibrate_binds_a_lane_graph_family_to_the_data_network(
    tmp_path,
    tiny_net,  # noqa: F811 (the fixture imported above)
    tiny_graph,  # noqa: F811
):
    """PGP predicts on the lane graph of the data's network: calibrated with it, refused
    (one line) without it."""
    from predictors.base import PredictorError
    from predictors.pgp.checkpoint import save_checkpoint
    from predictors.pgp.model import PGPConfig, PGPNet
    from sim.experiments.offline_generative import calibrate_family
    from tests.predictors.pgp.test_train import lane_windows

    arch = PGPConfig(hidden=8, decoder_hidden=8, latent=3, max_nodes=8, max_hops=2, samples=10)
    model = tmp_path / "pgp"
    save_checkpoint(PGPNet(arch, 2, seeds=[1, 2]), model)
    windows = lane_windows(tiny_graph, scenes=6)
    with pytest.raises(PredictorError, match="lane graph"):
        calibrate_family("pgp", windows, model)
    path = calibrate_family("pgp", windows, model, network=tiny_net)
    cal = json.loads(path.read_text())
    assert path.parent == model and {"meanAPE", "APE_all"} <= set(cal["thresholds"])
    assert cal["num_samples"] == 6 * 4

"""`train --model` and `evaluate --predictor` refuse what they cannot do, with one line."""

from __future__ import annotations

from predictors.data.synthetic import make_windows, write_dataset
from sim.cli.app import main


def test_unknown_model_and_non_sumo_data_are_exit_2(tmp_path, capsys):
    write_dataset(tmp_path / "d", make_windows(episodes=2, scenes_per_episode=3, seed=1))
    assert (
        main(["train", str(tmp_path / "d"), "--model", "pgpx", "--out", str(tmp_path / "w")]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown --model 'pgpx'" in err
    # synthetic data name no SUMO scenario: there is no network to build the lane graph from
    assert main(["train", str(tmp_path / "d"), "--model", "pgp", "--out", str(tmp_path / "w")]) == 2
    assert "collected on a SUMO scenario" in capsys.readouterr().err
    args = ["evaluate", str(tmp_path / "d"), "--weights", str(tmp_path), "--predictor", "x"]
    assert main(args) == 2
    assert "unknown predictor 'x'" in capsys.readouterr().err

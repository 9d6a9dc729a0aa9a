import json

import typer
from typer.testing import CliRunner

from predictors.data.synthetic import make_windows, write_dataset
from sim.cli.app import main
from sim.cli.commands import predict_eval, train


def _app() -> typer.Typer:
    app = typer.Typer()
    train.register(app)
    predict_eval.register(app)
    return app


def test_train_then_predict_eval(tmp_path):
    write_dataset(tmp_path / "data", make_windows(episodes=4, scenes_per_episode=6, seed=2))
    runner = CliRunner()
    common = ["--epochs", "2", "--stage1-epochs", "1", "--quiet", "--threads", "1"]
    data = str(tmp_path / "data")
    ens, edl = str(tmp_path / "w" / "ensemble"), str(tmp_path / "w" / "edl")
    res = runner.invoke(_app(), ["train", data, "--members", "2", "--out", ens, *common])
    assert res.exit_code == 0, res.output
    res = runner.invoke(_app(), ["train", data, "--edl", "--out", edl, *common])
    assert res.exit_code == 0, res.output
    metrics = json.loads((tmp_path / "w" / "ensemble" / "metrics.json").read_text())
    assert len(metrics["history"]) == 2 and "accuracy" in metrics["val"]
    res = runner.invoke(
        _app(), ["predict-eval", "--weights", str(tmp_path / "w"), str(tmp_path / "data"), "--json"]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert set(out) == {"ensemble", "ensemble[0]", "ensemble[1]", "edl", "kinematic"}
    assert sum(map(sum, out["ensemble"]["confusion"])) == out["ensemble"]["samples"]


def test_bad_data_dir_is_exit_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["train", str(tmp_path / "empty"), "--out", str(tmp_path / "w")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "manifest.json" in err
    write_dataset(tmp_path / "d", make_windows(episodes=2, scenes_per_episode=3, seed=1))
    (tmp_path / "d" / "shard_0001.npz").unlink()
    assert main(["train", str(tmp_path / "d"), "--out", str(tmp_path / "w")]) == 2
    assert "not on disk" in capsys.readouterr().err


def test_train_init_fine_tunes_and_records_its_start(tmp_path, capsys):
    write_dataset(tmp_path / "data", make_windows(episodes=4, scenes_per_episode=6, seed=2))
    common = ["--epochs", "1", "--stage1-epochs", "0", "--quiet", "--threads", "1"]
    data, w = str(tmp_path / "data"), tmp_path / "w"
    assert main(["train", data, "--members", "2", "--out", str(w / "a"), *common]) == 0
    assert main(["train", data, "--edl", "--out", str(w / "edl"), *common]) == 0
    args = ["train", data, "--members", "2", "--init", str(w / "a"), "--out", str(w / "b")]
    assert main([*args, *common]) == 0
    from predictors.data.dataset import file_sha256

    training = json.loads((w / "b" / "config.json").read_text())["training"]
    assert training["init_from"] == str(w / "a")
    assert training["init_weights_sha256"] == file_sha256(w / "a" / "weights.safetensors")
    metrics = json.loads((w / "b" / "metrics.json").read_text())
    assert [h["epoch"] for h in metrics["history"]] == [0, 1]
    capsys.readouterr()
    # an EDL checkpoint cannot start an ensemble, nor 2 members a 3-member run: one line each
    bad = ["train", data, "--members", "2", "--init", str(w / "edl"), "--out", str(w / "c")]
    assert main([*bad, *common]) == 2
    err = capsys.readouterr().err.strip()
    assert "grip_edl checkpoint" in err and err.count("\n") == 0
    bad = ["train", data, "--members", "3", "--init", str(w / "a"), "--out", str(w / "c")]
    assert main([*bad, *common]) == 2
    assert "cannot fine-tune" in capsys.readouterr().err


def test_train_trajectron_through_the_cli(tmp_path, capsys):
    """The model card's `train --model trajectron` command runs (it was unreachable behind
    the PGP branch's model check) and writes a checkpoint the family loads."""
    write_dataset(tmp_path / "data", make_windows(episodes=4, scenes_per_episode=6, seed=2))
    out = tmp_path / "w" / "trajectron"
    args = ["train", str(tmp_path / "data"), "--model", "trajectron", "--members", "2"]
    more = ["--epochs", "1", "--samples-per-epoch", "64", "--threads", "1", "--quiet"]
    assert main([*args, *more, "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    config = json.loads((out / "config.json").read_text())
    assert config["model"].startswith("trajectron") and config["training"]["members"] == 2
    from predictors.trajectron.checkpoint import load_net

    assert load_net(out)[0].members == 2
    assert main(["train", str(tmp_path / "data"), "--model", "grap", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "grip, trajectron or pgp" in err

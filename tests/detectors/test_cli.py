"""`predguard calibrate` / `evaluate`: bad input is one clear line and exit code 2."""

from sim.cli.app import main


def test_evaluate_unknown_score_lists_names(tmp_path, capsys):
    code = main(["evaluate", "--weights", str(tmp_path), "--scores", "TE,bogus", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1
    assert "unknown score 'bogus'; registered scores: TE, DE, MI, NMaP" in err


def test_evaluate_without_calibration_is_one_clear_line(tmp_path, capsys):
    code = main(["evaluate", "--weights", str(tmp_path), str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err == (
        f"predguard: error: weights at {tmp_path} have no calibration.json; "
        f"run `predguard calibrate --weights {tmp_path} DATA`\n"
    )


def test_calibrate_bad_rate_and_missing_weights(tmp_path, capsys):
    assert main(["calibrate", "--weights", str(tmp_path), "--rate", "1.5", str(tmp_path)]) == 2
    assert "--rate must be in (0, 1)" in capsys.readouterr().err
    missing = tmp_path / "nope"
    assert main(["calibrate", "--weights", str(missing), str(tmp_path)]) == 2
    assert f"weights directory {missing} does not exist" in capsys.readouterr().err

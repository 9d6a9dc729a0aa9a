"""Every usage error of every command: exit code 2 and one line naming the command and the
culprit, never a traceback, whichever click Typer bundles (issue 14, item 1)."""

from __future__ import annotations

from pathlib import Path

import pytest

from predictors.registry import families
from sim.cli.app import CLICK_ERRORS, main
from tests.sim.cli.cases import bad_command_lines, commands


def test_click_classes_cover_the_installed_typer() -> None:
    import typer.main

    with pytest.raises(CLICK_ERRORS):
        typer.main.get_command(__import__("sim.cli.app").cli.app.app).main(
            ["run", "--seed", "abc", "sumo_cross"], standalone_mode=False
        )


def test_generated_command_lines_cover_every_command(tmp_path: Path) -> None:
    lines = bad_command_lines(tmp_path)
    covered = {" ".join(line.args[:2]) for line in lines}
    for name in commands():
        assert any(c.startswith(name) for c in covered), name
    assert len(lines) >= 150


def test_every_bad_command_line_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    failures = []
    for line in bad_command_lines(tmp_path):
        code = main(list(line.args))
        err = capsys.readouterr().err
        rows = [r for r in err.splitlines() if r.strip()]
        ok = code == 2 and len(rows) == 1 and "Traceback" not in err
        if ok and line.culprit is not None:
            ok = line.culprit in rows[0]
        if not ok:
            failures.append(f"{' '.join(line.args)!r} ({line.why}): exit {code}, {err!r}")
    assert not failures, "\n".join(failures[:10])


def test_help_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    for name in commands():
        assert main([*name.split(), "--help"]) == 0
    assert "Usage" in capsys.readouterr().out


def test_predictor_help_names_every_registered_family(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("COLUMNS", "400")  # one help line per option, unwrapped
    for command in ("run", "sweep"):
        assert main([command, "--help"]) == 0
        text = capsys.readouterr().out
        for name in families():
            assert name in text, f"{command} --help does not name the predictor {name!r}"

"""At least 300 generated bad scenario files per run: each is refused by ``scenario show``
with exit code 2 and one line, none is accepted, none crashes or hangs (issue 14, item 9)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scenarios import ScenarioError, load_scenario
from sim.cli.app import main
from tests.scenarios.mutations import mutations, preset_trees, to_toml

COUNT = 320


def test_writer_round_trips_the_presets(tmp_path: Path) -> None:
    for name, tree in preset_trees().items():
        path = tmp_path / f"{name}.toml"
        path.write_text(to_toml(tree))
        assert load_scenario(path).model_dump(exclude={"source"}) == load_scenario(name).model_dump(
            exclude={"source"}
        )


def test_generated_bad_files_are_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every file through the loader at levels 0, 0.5 and 1; every 8th through the CLI."""
    failures = []
    cases = mutations(COUNT, seed=14)
    assert len(cases) >= 300
    for i, case in enumerate(cases):
        path = tmp_path / f"m{i}.toml"
        path.write_bytes(case.text.encode("utf-8", "surrogateescape"))
        level = (0.0, 0.5, 1.0)[i % 3]
        try:
            load_scenario(path, shift_level=level)
            failures.append(f"{case.why}: accepted at level {level}")
        except ScenarioError as exc:
            if "\n" in str(exc):
                failures.append(f"{case.why}: a message of several lines")
        if i % 8 == 0:
            code = main(["scenario", "show", str(path), "--shift", str(level)])
            err = capsys.readouterr().err
            rows = [r for r in err.splitlines() if r.strip()]
            if code != 2 or len(rows) != 1 or "Traceback" in err:
                failures.append(f"{case.why}: exit {code}, {err[-300:]!r}")
    assert not failures, "\n".join(failures[:10])


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.binary(max_size=400) | st.text(max_size=400).map(str.encode))
def test_arbitrary_bytes_never_crash(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "fuzz.toml"
    path.write_bytes(data)
    try:
        load_scenario(path)
    except ScenarioError as exc:
        assert "\n" not in str(exc)

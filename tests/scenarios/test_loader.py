"""Loading scenario files: every problem is one exact line naming file, key and expectation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from scenarios import Scenario, ScenarioError, load_scenario
from scenarios.loader import parse_axes, preset_names, preset_path, scenario_hash


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    """A scenario file of ``text``, with ``backend = "sumo"`` first unless it names one."""
    path = tmp_path / name
    path.write_text(text if "backend" in text else 'backend = "sumo"\n' + text)
    return path


def error_of(path: Path, **kwargs) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize(
    ("toml", "expected"),
    [
        # out of range
        ("[behavior]\nsigma = 1.5\n", "behavior.sigma: expected a number between 0 and 1, got 1.5"),
        (
            "[sensing]\ndropout_prob = -0.1\n",
            "sensing.dropout_prob: expected a number between 0 and 1, got -0.1",
        ),
        (
            "[demand]\nflow_vph = -5.0\n",
            "demand.flow_vph: expected a number between 0 and 4000, got -5.0",
        ),
        ("[network]\nlanes = 0\n", "network.lanes: expected an integer between 1 and 4, got 0"),
        (
            "[network]\nspeed_limit_mps = 0\n",
            "network.speed_limit_mps: expected a number > 0 and <= 40, got 0",
        ),
        (
            "[demand.flow_scale]\nsouth = -1\n",
            "demand.flow_scale.south: expected a number between 0 and 4, got -1",
        ),
        # unknown keys
        (
            "[demand]\nflowz = 3\n",
            "demand.flowz: unknown key (expected one of: flow_vph, flow_scale, turns, mix)",
        ),
        (
            "foo = 1\n",
            "foo: unknown key (expected one of: name, description, backend, network, demand, "
            "behavior, sensing, ego, episode, shift)",
        ),
        (
            "[demand.flow_scale]\nsouthx = 1\n",
            "demand.flow_scale.southx: unknown key (expected one of: south, east, north, west)",
        ),
        # wrong types
        (
            '[behavior]\nsigma = "high"\n',
            "behavior.sigma: expected a number between 0 and 1, got 'high'",
        ),
        ("[network]\nlanes = 2.5\n", "network.lanes: expected an integer between 1 and 4, got 2.5"),
        ("[network]\ncrossings = 1\n", "network.crossings: expected true or false, got 1"),
        (
            '[network]\ntype = "ring"\n',
            "network.type: expected one of 'cross', 'tee', 'file', got 'ring'",
        ),
        ("behavior = 3\n", "behavior: expected a table, got 3"),
        ("name = 3\n", "name: expected a string, got 3"),
        # cross-field checks
        ("[demand.mix]\ncar = 0.9\n", "demand.mix: mix shares must sum to 1, got 1.2000"),
        ("[episode]\nstep_s = 0.3\n", "episode.step_s must divide 0.5 s, got 0.3"),
        (
            '[network]\ntype = "tee"\n[ego]\napproach = "north"\n',
            "ego.approach = 'north' does not exist on a 'tee' network",
        ),
        (
            "shift_level = 0.5\n",
            "shift_level: set by the loader (--shift / --shift-axes), not in the file",
        ),
    ],
)
def test_exact_messages(tmp_path: Path, toml: str, expected: str) -> None:
    path = write(tmp_path, toml)
    assert error_of(path) == f"{path}: {expected}"


def test_toml_syntax_error_names_line(tmp_path: Path) -> None:
    path = write(tmp_path, 'name = "x"\n[network\nlanes = 2\n')
    assert error_of(path) == (
        f"{path}: TOML syntax error: Expected ']' at the end of a table declaration "
        "(at line 3, column 9)"
    )


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    message = error_of(path)
    assert message.startswith(f"{path}: no such file")
    assert "sumo_cross" in message  # lists the presets


def test_empty_file_and_missing_backend_are_refused(tmp_path: Path) -> None:
    empty = tmp_path / "empty.toml"
    empty.write_text("# only a comment\n")
    assert error_of(empty) == (
        f"{empty}: empty scenario file (it needs at least backend = 'sumo' or 'highway')"
    )
    bare = tmp_path / "bare.toml"
    bare.write_text("[behavior]\nsigma = 0.2\n")
    assert error_of(bare).startswith(f"{bare}: backend: missing required key")


def test_backend_alone_is_the_default_scenario(tmp_path: Path) -> None:
    path = write(tmp_path, "")
    scenario = load_scenario(path)
    assert scenario.model_dump(exclude={"source"}) == Scenario().model_dump(exclude={"source"})
    assert scenario.source == str(path.resolve())
    assert scenario.shift_level == 0.0 and scenario.shift_axes == ()


def test_scenario_is_frozen(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, ""))
    with pytest.raises(Exception, match="frozen"):
        scenario.behavior.sigma = 0.9  # type: ignore[misc]


def test_sumocfg_resolved_relative_to_file(tmp_path: Path) -> None:
    (tmp_path / "nets").mkdir()
    (tmp_path / "nets" / "a.sumocfg").write_text("<configuration/>")
    sub = tmp_path / "cfg"
    sub.mkdir()
    path = write(
        sub, '[network]\ntype = "file"\nsumocfg = "../nets/a.sumocfg"\njunction_id = "J"\n'
    )
    scenario = load_scenario(path)
    assert scenario.network.sumocfg == (tmp_path / "nets" / "a.sumocfg").resolve()
    assert scenario.network.sumocfg.is_absolute()


def test_missing_sumocfg(tmp_path: Path) -> None:
    path = write(tmp_path, '[network]\ntype = "file"\nsumocfg = "x.sumocfg"\njunction_id = "J"\n')
    assert (
        error_of(path)
        == f"{path}: network.sumocfg: no such file: {tmp_path.resolve() / 'x.sumocfg'}"
    )


def test_file_network_needs_junction(tmp_path: Path) -> None:
    path = write(tmp_path, '[network]\ntype = "file"\n')
    assert error_of(path) == (
        f"{path}: network.type = 'file' needs network.sumocfg and network.junction_id"
    )


def test_shift_errors_name_file_and_key(tmp_path: Path) -> None:
    path = write(tmp_path, "[shift.behavior]\nbehavior.sigma = 2.0\n")
    assert error_of(path, shift_level=0.5) == (
        f"{path}: shift.behavior.behavior.sigma: expected a number between 0 and 1, got 2.0"
    )
    assert error_of(write(tmp_path, ""), shift_level=1.5) == (
        f"{tmp_path / 's.toml'}: shift level: expected a number between 0 and 1, got 1.5"
    )


def test_shift_level_and_axes_recorded(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "[shift.behavior]\nbehavior.sigma = 0.5\n[shift.sensing]\nsensing.dropout_prob = 0.2\n",
    )
    scenario = load_scenario(path, 0.5, ["sensing"])
    assert scenario.shift_level == 0.5
    assert scenario.shift_axes == ("sensing",)
    assert scenario.sensing.dropout_prob == pytest.approx(0.1)
    assert scenario.behavior.sigma == 0.3  # behaviour axis held at base
    assert load_scenario(path, 0.0).shift_axes == ()


def test_parse_axes() -> None:
    assert parse_axes(None) is None
    assert parse_axes("") is None
    assert parse_axes("behavior, sensing,behavior") == ("behavior", "sensing")
    with pytest.raises(ScenarioError) as info:
        parse_axes("behavior,weather")
    assert str(info.value) == (
        "--shift-axes: unknown axis 'weather' (expected one of: behavior, composition, "
        "geometry, demand, sensing, signals)"
    )


def test_presets_by_path_and_name() -> None:
    assert {"sumo_cross", "sumo_tee_skewed"} <= set(preset_names())
    path = preset_path("sumo_cross")
    assert path.is_file() and path.name == "sumo_cross.toml"
    assert preset_path("sumo_cross.toml") == path
    assert load_scenario("sumo_cross").source == str(path)
    with pytest.raises(ScenarioError, match="no such preset"):
        preset_path("nope")


def test_scenario_hash(tmp_path: Path) -> None:
    a = load_scenario(write(tmp_path, "[network]\nlanes = 2\n[behavior]\nsigma = 0.1\n", "a.toml"))
    b = load_scenario(write(tmp_path, "[network]\nlanes = 2\n[behavior]\nsigma = 0.9\n", "b.toml"))
    c = load_scenario(write(tmp_path, "[network]\nlanes = 3\n", "c.toml"))
    assert scenario_hash(a, ["network"]) == scenario_hash(b, ["network"])
    assert scenario_hash(a, ["network"]) != scenario_hash(c, ["network"])
    assert scenario_hash(a) != scenario_hash(b)
    assert scenario_hash(a) == scenario_hash(a.model_copy())  # source/name do not matter
    assert len(scenario_hash(a)) == 64
    # stable across processes: the digest depends only on the JSON of the sections
    payload = json.dumps(
        a.model_dump(mode="json", include={"network"}), sort_keys=True, separators=(",", ":")
    )
    import hashlib

    assert scenario_hash(a, ["network"]) == hashlib.sha256(payload.encode()).hexdigest()
    with pytest.raises(ScenarioError, match="unknown section 'netwrk'"):
        scenario_hash(a, ["netwrk"])

"""``predguard scenario show``: print a scenario resolved at a shift level (and which shift axes
act on it). ``scenario inspect``: the junctions, approaches, movements, lanes, vehicle classes
and signal programs of a SUMO network, and a ready scenario for one junction. ``scenario
from-osm``: an OpenStreetMap extract -> network, demand and scenario
(:mod:`sim.worlds.sumo.osm`).

Also the shared scenario options of every command that takes a scenario (``collect``, ``run``,
``sweep``): use :data:`ScenarioArg`, :data:`ShiftOption`, :data:`ShiftAxesOption` and
:func:`load_from_options` so they all parse ``FILE --shift L --shift-axes a,b`` the same way.
"""

from __future__ import annotations

from typing import Annotated, Any

import typer

from scenarios import Scenario, load_scenario, parse_axes
from scenarios.shift import axis_effects
from scenarios.spec import SHIFT_AXES
from sim.cli.options import SEED_MAX, finite

ScenarioArg = Annotated[
    str, typer.Argument(help="Scenario .toml file, or the name of a preset (e.g. sumo_cross).")
]
ShiftOption = Annotated[
    float,
    typer.Option(
        "--shift",
        min=0.0,
        max=1.0,
        callback=finite,
        help="Shift dial level in [0, 1] (0: the file's base values).",
    ),
]
ShiftAxesOption = Annotated[
    str | None,
    typer.Option(
        "--shift-axes",
        help=f"Comma-separated axes that move (default: all of {','.join(SHIFT_AXES)}).",
    ),
]


def load_from_options(file: str, shift: float = 0.0, shift_axes: str | None = None) -> Scenario:
    """Load a scenario from the CLI's ``FILE --shift --shift-axes`` values (ScenarioError)."""
    return load_scenario(file, shift_level=shift, shift_axes=parse_axes(shift_axes))


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    if value is None:
        return "(none)"
    if isinstance(value, str):
        return value if value else '""'
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_fmt(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return ", ".join(_fmt(v) for v in value) if value else "(none)"
    return str(value)


def _section(lines: list[str], name: str, data: dict, base: dict | None) -> None:
    """Append ``[name]`` with its scalar keys, then its sub-tables, TOML style."""
    scalars = {k: v for k, v in data.items() if not (isinstance(v, dict) and k != "flow_scale")}
    lines.append(f"[{name}]")
    width = max((len(k) for k in scalars), default=0)
    for key, value in scalars.items():
        text = f"  {key:<{width}} = {_fmt(value)}"
        if base is not None and base.get(key) != value:
            text += f"   (base {_fmt(base.get(key))})"
        lines.append(text)
    for key, value in data.items():
        if isinstance(value, dict) and key != "flow_scale":
            _section(lines, f"{name}.{key}", value, None if base is None else base.get(key, {}))


def _flatten_targets(tree: dict, prefix: str = "") -> list[str]:
    out: list[str] = []
    for key, value in tree.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict):
            out.extend(_flatten_targets(value, dotted + "."))
        else:
            out.append(f"{dotted} -> {_fmt(value)}")
    return out


def render_text(scenario: Scenario, base: Scenario | None = None) -> str:
    """A readable, sectioned view of a resolved scenario; changed knobs show their base."""
    data = scenario.model_dump(mode="json")
    base_data = base.model_dump(mode="json") if base is not None else None
    title = f"{scenario.name}: {scenario.description}" if scenario.description else scenario.name
    lines = [title, f"source  = {scenario.source}", f"backend = {scenario.backend.value}"]
    if scenario.shift_level > 0.0:
        axes = ", ".join(scenario.shift_axes) or "(no axis has targets)"
        lines.append(f"shift   = level {scenario.shift_level:g} on {axes}")
    else:
        lines.append("shift   = level 0 (base values)")
    for name in ("network", "demand", "behavior", "sensing", "ego", "episode"):
        lines.append("")
        _section(lines, name, data[name], None if base_data is None else base_data[name])
    lines += ["", "[shift] what each axis does on this scenario"]
    for axis, effect in axis_effects(scenario).items():
        lines.append(f"  {axis:<11} {effect}")
    switch = scenario.shift.categorical_level
    lines += ["", f"[shift] targets at level 1 (categorical knobs switch at {switch:g})"]
    for axis in SHIFT_AXES:
        targets = _flatten_targets(scenario.shift.axis(axis))
        if targets:
            lines.append(f"  {axis}:")
            lines.extend(f"    {target}" for target in targets)
    return "\n".join(lines)


def register(app: typer.Typer) -> None:
    """Add the ``scenario`` command group to the CLI."""
    group = typer.Typer(help="Inspect scenario files.", no_args_is_help=True)

    @group.command("show")
    def show(
        file: ScenarioArg,
        shift: ShiftOption = 0.0,
        shift_axes: ShiftAxesOption = None,
        as_json: Annotated[
            bool, typer.Option("--json", help="Print the resolved scenario as JSON.")
        ] = False,
    ) -> None:
        """Print the scenario FILE resolved at a shift level (base values when --shift is 0)."""
        scenario = load_from_options(file, shift, shift_axes)
        if as_json:
            typer.echo(scenario.model_dump_json(indent=2))
            return
        base = load_scenario(file) if scenario.shift_level > 0.0 else None
        typer.echo(render_text(scenario, base))

    @group.command("inspect")
    def inspect(
        file: Annotated[str, typer.Argument(help="A .sumocfg or .net.xml file.")],
        junction: Annotated[
            str | None, typer.Option("--junction", help="Show only this junction.")
        ] = None,
        write: Annotated[
            str | None,
            typer.Option(
                "--write",
                help="Write a ready-to-run scenario TOML for --junction (or the top one).",
            ),
        ] = None,
    ) -> None:
        """List a SUMO network's junctions (signalized first) with approaches, movements, lanes,
        vehicle classes and signal programs; --write FILE.toml makes a scenario of one."""
        from pathlib import Path

        from sim.errors import SimError
        from sim.worlds.sumo.inspect import (
            find_junction,
            network_files,
            rank_junctions,
            render,
            scenario_toml,
        )

        path = Path(file)
        net, extra, cfg = network_files(path)
        reports = rank_junctions(net, extra)
        if junction is not None:
            find_junction(reports, junction)
        typer.echo(render(reports, path, junction))
        if write is not None:
            if cfg is None:
                raise SimError(
                    "--write needs a .sumocfg (the scenario runs its demand); a bare net has none"
                )
            out = Path(write)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(scenario_toml(cfg, junction, out.parent))
            typer.echo(f"wrote {out}")

    @group.command("from-osm")
    def from_osm_command(
        file: Annotated[str, typer.Argument(help="An OpenStreetMap .osm extract.")],
        out: Annotated[str, typer.Option("--out", help="Folder for the network and scenario.")],
        seed: Annotated[
            int, typer.Option("--seed", min=0, max=SEED_MAX, help="Seed of the random demand.")
        ] = 42,
    ) -> None:
        """Build a SUMO network (urban options), random car/bicycle/pedestrian demand and a ready
        scenario (OUT/scenario.toml) from an OpenStreetMap extract."""
        from pathlib import Path

        from sim.worlds.sumo.osm import from_osm

        toml = from_osm(Path(file), Path(out), seed)
        typer.echo(f"wrote {toml}")

    app.add_typer(group, name="scenario")

"""A ``file`` scenario's SUMO inputs, made safe to run: SUMO writes nothing outside the run.

A ``.sumocfg`` (and the route and additional files it names) may ask SUMO to write anywhere:
``<tripinfo-output value="/etc/x"/>``, ``../`` paths, detectors with ``file="..."``,
``<param key="device.ssm.file" .../>``. SumoWorld never hands SUMO the user's files; it runs
copies made here, in the world's temporary folder:

- **The config.** Each option of the ``.sumocfg`` is looked up in SUMO's own option table
  (``sumo --save-template``, read once per process: name, synonyms, section, type). Kept:
  every option that writes nothing, and the *input* section's file options (``net-file``,
  ``route-files``, ``additional-files``, ``weight-files``, ``load-state``), resolved against
  the config's folder as SUMO would. Dropped: every other file option (all outputs, logs,
  state saves, GUI files), every option whose name says it writes (``*output*``,
  ``output-prefix``/``-suffix``, ``save-*``, ``*.file``), the SSM and ToC devices (SumoWorld
  sets the ego's own SSM device), TraCI server and GUI options, ``seed`` and
  ``step-length`` (set by the scenario). An option SUMO does not know is a SimError.
- **Route and additional files.** Copied, ``<include href>`` followed (and copied) the same
  way. In every element, ``file``/``output``/``dest`` attributes (detectors, meanData, route
  probes, calibrators, timed events) are redirected into the run's ``outputs/`` folder, except
  the input ``file`` of ``variableSpeedSign`` and ``rerouter`` (made absolute); ``<param>``
  entries whose key names a file or output are redirected likewise, and device requests for
  SSM/ToC (``has.ssm.device``, ``device.ssm.*``, ``device.toc.*``) are removed. Each
  ``<vType>`` may be edited on the way (the behaviour shift: :mod:`sim.worlds.sumo.filedemand`).
"""

from __future__ import annotations

import functools
import re
import shutil
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

from sim.errors import SimError

INPUT_FILE_OPTIONS = frozenset(
    {"net-file", "route-files", "additional-files", "weight-files", "load-state"}
)
DROPPED_SECTIONS = frozenset(
    {"output", "traci_server", "gui_only", "ssm_device", "toc_device", "random_number"}
)
SET_BY_WORLD = frozenset({"seed", "step-length"})
INPUT_FILE_TAGS = frozenset({"variableSpeedSign", "rerouter"})
"""Elements whose ``file`` attribute is read, not written."""
OUTPUT_ATTRS = ("file", "output", "dest")
_WRITE_NAME = re.compile(r"(output|^save-|prefix$|suffix$|\.file$|-file$|-log$|^log$)")
_DEVICE_PARAM = re.compile(r"^(has\.(ssm|toc)\.device|device\.(ssm|toc)\.)")
VTypeEdit = Callable[[ET.Element], None]


def sumo_binary() -> str:
    """The ``sumo`` next to the running interpreter (the venv), else the one on PATH."""
    local = Path(sys.executable).parent / "sumo"
    if local.exists():
        return str(local)
    found = shutil.which("sumo")
    if found is None:
        raise SimError("sumo not found: install eclipse-sumo (pip install eclipse-sumo)")
    return found


@functools.lru_cache(maxsize=1)
def option_table() -> dict[str, tuple[str, str, str]]:
    """``name or synonym -> (canonical name, section, type)`` of every SUMO option."""
    with tempfile.TemporaryDirectory(prefix="predguard_sumo_opts_") as tmp:
        out = Path(tmp) / "template.xml"
        subprocess.run(
            [sumo_binary(), "--save-template", str(out)], capture_output=True, check=False
        )
        try:
            root = ET.parse(out).getroot()
        except (ET.ParseError, OSError) as exc:
            raise SimError(f"cannot read SUMO's option template: {exc}") from None
    table: dict[str, tuple[str, str, str]] = {}
    for section in root:
        for opt in section:
            entry = (opt.tag, section.tag, opt.get("type", ""))
            table[opt.tag] = entry
            for syn in (opt.get("synonymes") or "").split():
                table.setdefault(syn, entry)
    return table


def keeps_option(name: str, section: str, kind: str) -> bool:
    """Whether an option of a user's ``.sumocfg`` is passed on (see the module docstring)."""
    if name in INPUT_FILE_OPTIONS:
        return True
    if name in SET_BY_WORLD or section in DROPPED_SECTIONS or kind.startswith("FILE"):
        return False
    return _WRITE_NAME.search(name) is None


@dataclass
class FileInputs:
    """The sanitised copies of a file scenario (paths inside the run's folder)."""

    config: Path
    net_file: Path
    route_files: list[Path] = field(default_factory=list)
    additional_files: list[Path] = field(default_factory=list)
    dropped: list[str] = field(default_factory=list)
    """Options of the user's config that were not passed on."""


class _Copier:
    """Sanitised copies of XML inputs into ``inputs/``, redirected outputs into ``outputs/``."""

    def __init__(self, workdir: Path, vtype_edit: VTypeEdit | None) -> None:
        self.inputs = workdir / "inputs"
        self.outputs = workdir / "outputs"
        self.inputs.mkdir(parents=True, exist_ok=True)
        self.outputs.mkdir(parents=True, exist_ok=True)
        self.vtype_edit = vtype_edit
        self._count = 0
        self._done: dict[Path, Path] = {}

    def _name(self, value: str, folder: Path) -> Path:
        self._count += 1
        base = re.sub(r"[^A-Za-z0-9._-]", "_", Path(value).name) or "output"
        return folder / f"{self._count:03d}_{base.lstrip('.') or 'output'}"

    def copy(self, src: Path) -> Path:
        src = src.resolve()
        if src in self._done:
            return self._done[src]
        try:
            tree = ET.parse(src)
        except (ET.ParseError, OSError) as exc:
            raise SimError(f"cannot read SUMO input {src}: {exc}") from None
        dst = self._name(src.name, self.inputs)
        self._done[src] = dst
        for elem in tree.getroot().iter():
            self._clean(elem, src.parent)
        tree.write(dst, encoding="unicode")
        return dst

    def _clean(self, elem: ET.Element, here: Path) -> None:
        if elem.tag == "include" and elem.get("href"):
            elem.set("href", str(self.copy(here / elem.get("href"))))
            return
        for attr in OUTPUT_ATTRS:
            value = elem.get(attr)
            if value is None:
                continue
            if attr == "file" and elem.tag in INPUT_FILE_TAGS:
                elem.set(attr, str((here / value).resolve()))
            else:
                elem.set(attr, str(self._name(value, self.outputs)))
        if elem.tag == "param":
            key = elem.get("key", "")
            if _DEVICE_PARAM.search(key):
                elem.set("key", "predguard.removed." + key)
                elem.set("value", "")
            elif re.search(r"(file|output)", key, re.IGNORECASE) and elem.get("value"):
                elem.set("value", str(self._name(elem.get("value"), self.outputs)))
        if elem.tag == "vType" and self.vtype_edit is not None:
            self.vtype_edit(elem)


def _files(value: str, here: Path) -> list[Path]:
    parts = [p.strip() for p in value.replace(" ", ",").split(",") if p.strip()]
    return [p if p.is_absolute() else here / p for p in map(Path, parts)]


def prepare_inputs(
    cfg: Path,
    workdir: Path,
    vtype_edit: VTypeEdit | None = None,
    first_additional: Callable[[], list[Path]] | None = None,
) -> FileInputs:
    """Sanitised copies of ``cfg`` and its route/additional files in ``workdir``.

    Args:
        cfg: the user's ``.sumocfg``.
        workdir: the run's private folder (``inputs/``, ``outputs/`` and the config go there).
        vtype_edit: called on every ``<vType>`` element of the copies (edits it in place).
        first_additional: called once the copies are made; returns additional files of ours
            to load before the scenario's (not copied).
    Raises:
        SimError: unreadable config or input, no net file, an option SUMO does not know.
    """
    try:
        root = ET.parse(cfg).getroot()
    except (ET.ParseError, OSError) as exc:
        raise SimError(f"cannot read network.sumocfg {cfg}: {exc}") from None
    table = option_table()
    here = cfg.resolve().parent
    copier = _Copier(workdir, vtype_edit)
    kept: dict[str, str] = {}
    out = FileInputs(config=workdir / "run.sumocfg", net_file=Path())
    for elem in root.iter():
        value = elem.get("value")
        if value is None or elem is root:
            continue
        entry = table.get(elem.tag)
        if entry is None:
            raise SimError(f"network.sumocfg {cfg}: SUMO has no option {elem.tag!r}")
        name, section, kind = entry
        if not keeps_option(name, section, kind):
            out.dropped.append(name)
            continue
        if name == "net-file":
            nets = _files(value, here)
            if not nets:
                continue
            out.net_file = nets[0].resolve()
            value = str(out.net_file)
        elif name == "route-files":
            out.route_files = [copier.copy(p) for p in _files(value, here)]
            value = ",".join(map(str, out.route_files))
        elif name == "additional-files":
            out.additional_files = [copier.copy(p) for p in _files(value, here)]
            value = ",".join(map(str, out.additional_files))
        elif name in INPUT_FILE_OPTIONS:
            value = ",".join(str(p.resolve()) for p in _files(value, here))
        kept[name] = value
    if out.net_file == Path():
        raise SimError(f"network.sumocfg {cfg} names no <input><net-file>")
    ours = [str(p) for p in first_additional()] if first_additional else []
    if ours:
        kept["additional-files"] = ",".join([*ours, *map(str, out.additional_files)])
    lines = ["<configuration>"]
    for name, value in kept.items():
        lines.append(f"  <{name} value={_quote(value)}/>")
    lines.append("</configuration>")
    out.config.write_text("\n".join(lines) + "\n")
    return out


def _quote(value: str) -> str:
    return quoteattr(value)

"""The shift dial on a ``file`` scenario's own traffic: its vTypes' behaviour and its demand.

Applied to every ``<vType>`` the scenario loads (route and additional files, vTypes inside a
``vTypeDistribution`` included) while :mod:`sim.worlds.sumo.sumocfg` copies them, and to
SUMO's default types (``DEFAULT_VEHTYPE``, ``DEFAULT_BIKETYPE``, ``DEFAULT_PEDTYPE``) unless
the scenario defines them itself:

- **Behaviour** (every ``behavior.*`` target of a moved axis, at ``level``): each vType's own
  value moves linearly towards the target, ``(1 - level) * own + level * target``, where
  ``own`` is the vType's attribute or, when it has none, SUMO's default for its vClass
  (:data:`SUMO_DEFAULTS`, read from SUMO 1.28's vehicletype getters). The targets of
  ``accel_mps2``, ``decel_mps2`` and ``min_gap_m`` are scaled by the kind's factors of a
  generated network (:data:`sim.worlds.sumo.demand.KIND_TYPES`: a bicycle gets 0.45 x the
  accel target), so at level 1 the scenario's types behave as a generated network's would.
  Pedestrian types take only the speed factor, impatience and the junction-model knobs, as on
  generated networks. ``jmIgnoreFoeSpeed`` is set to 50 m/s where ``jm_ignore_foe_prob``
  moves and the type leaves it unset (as generated networks do: SUMO's default 0 would let
  drivers ignore only stopped foes).
- **Demand** (``network.demand_scale`` and ``network.kind_scale``): a type's ``scale``
  attribute (SUMO scales the traffic of that type: flows, trips, vehicles and persons) is
  multiplied by ``demand_scale * kind_scale[kind]``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

from scenarios.spec import Scenario
from sim.worlds.sumo.demand import KIND_TYPES
from sim.worlds.sumo.snapshot import VCLASS_KIND

# SUMO 1.28 defaults by vClass: accel, decel, sigma, tau, minGap, speed deviation
_CAR = (2.6, 4.5, 0.5, 1.0, 2.5, 0.1)
SUMO_DEFAULTS: dict[str, tuple[float, float, float, float, float, float]] = {
    "passenger": _CAR,
    "taxi": (2.6, 4.5, 0.5, 1.0, 2.5, 0.05),
    "delivery": (2.6, 4.5, 0.5, 1.0, 2.5, 0.05),
    "emergency": (2.6, 4.5, 0.5, 1.0, 2.5, 0.0),
    "authority": (2.6, 4.5, 0.5, 1.0, 2.5, 0.0),
    "army": (2.6, 4.5, 0.5, 1.0, 2.5, 0.0),
    "bus": (1.2, 4.0, 0.5, 1.0, 2.5, 0.0),
    "coach": (2.0, 4.0, 0.5, 1.0, 2.5, 0.05),
    "truck": (1.3, 4.0, 0.5, 1.0, 2.5, 0.05),
    "trailer": (1.1, 4.0, 0.5, 1.0, 2.5, 0.05),
    "motorcycle": (6.0, 10.0, 0.5, 1.0, 2.5, 0.1),
    "moped": (1.1, 7.0, 0.5, 1.0, 2.5, 0.1),
    "bicycle": (1.2, 3.0, 0.5, 1.0, 0.5, 0.1),
    "scooter": (1.2, 3.0, 0.5, 1.0, 0.5, 0.1),
    "pedestrian": (1.5, 2.0, 0.5, 1.0, 0.25, 0.1),
    "wheelchair": (1.5, 2.0, 0.5, 1.0, 0.5, 0.1),
    "tram": (1.0, 3.0, 0.0, 1.0, 2.5, 0.0),
}
FIXED_DEFAULTS = {
    "impatience": 0.0,
    "jmIgnoreFoeProb": 0.0,
    "jmDriveAfterRedTime": -1.0,
    "jmIgnoreJunctionFoeProb": 0.0,
    "lcAssertive": 1.0,
}
KNOB_ATTR = {
    "sigma": "sigma",
    "tau_s": "tau",
    "accel_mps2": "accel",
    "decel_mps2": "decel",
    "min_gap_m": "minGap",
    "impatience": "impatience",
    "jm_ignore_foe_prob": "jmIgnoreFoeProb",
    "jm_drive_after_red_time_s": "jmDriveAfterRedTime",
    "jm_ignore_junction_foe_prob": "jmIgnoreJunctionFoeProb",
    "lc_assertive": "lcAssertive",
}
PEDESTRIAN_KNOBS = frozenset(
    {
        "speed_factor_mean",
        "speed_factor_dev",
        "impatience",
        "jm_ignore_foe_prob",
        "jm_drive_after_red_time_s",
        "jm_ignore_junction_foe_prob",
    }
)
DEFAULT_TYPES = {
    "DEFAULT_VEHTYPE": "passenger",
    "DEFAULT_BIKETYPE": "bicycle",
    "DEFAULT_PEDTYPE": "pedestrian",
}


def behavior_targets(scenario: Scenario) -> dict[str, float]:
    """``knob -> target at level 1`` of every ``behavior.*`` target in the moved axes."""
    out: dict[str, float] = {}
    for axis in scenario.shift_axes:
        section = scenario.shift.axis(axis).get("behavior", {})
        for knob, value in section.items():
            out[knob] = float(value)
    return out


def _own(elem: ET.Element, attr: str, vclass: str) -> float:
    value = elem.get(attr)
    if value is not None:
        return float(value)
    if attr in FIXED_DEFAULTS:
        return FIXED_DEFAULTS[attr]
    accel, decel, sigma, tau, min_gap, _ = SUMO_DEFAULTS.get(vclass, _CAR)
    return {"accel": accel, "decel": decel, "sigma": sigma, "tau": tau, "minGap": min_gap}[attr]


def _speed_factor(elem: ET.Element, vclass: str) -> tuple[float, float, float, float]:
    """``(mean, dev, low, high)`` of a vType's speed factor (SUMO's ``normc`` defaults)."""
    dev = SUMO_DEFAULTS.get(vclass, _CAR)[5]
    mean, low, high = 1.0, 0.2, 2.0
    text = (elem.get("speedFactor") or "").strip()
    if text.startswith("norm"):
        args = [float(a) for a in text[text.index("(") + 1 : text.rindex(")")].split(",")]
        mean, dev = args[0], args[1] if len(args) > 1 else 0.0
        if len(args) >= 4:
            low, high = args[2], args[3]
    elif text:
        mean = float(text)
        dev = 0.0 if elem.get("speedDev") is None else dev
    if elem.get("speedDev") is not None:
        dev = float(elem.get("speedDev"))
    return mean, dev, low, high


def kind_of(vclass: str) -> str:
    return VCLASS_KIND.get(vclass, "car")


class VTypeShift:
    """The edit applied to each ``<vType>`` (see the module docstring)."""

    def __init__(self, scenario: Scenario) -> None:
        level = scenario.shift_level
        self.targets = behavior_targets(scenario) if level > 0.0 else {}
        self.level = level
        net = scenario.network
        self.demand_scale = float(net.demand_scale)
        self.kind_scale = {str(k): float(v) for k, v in net.kind_scale.items()}
        self.seen: set[str] = set()

    @property
    def active(self) -> bool:
        return bool(self.targets) or self.demand_scale != 1.0 or bool(self.kind_scale)

    def __call__(self, elem: ET.Element) -> None:
        if elem.get("id"):
            self.seen.add(elem.get("id"))
        vclass = elem.get("vClass") or DEFAULT_TYPES.get(elem.get("id", ""), "passenger")
        kind = kind_of(vclass)
        lv = self.level
        for knob, target in self.targets.items():
            if kind == "pedestrian" and knob not in PEDESTRIAN_KNOBS:
                continue
            if knob in ("speed_factor_mean", "speed_factor_dev"):
                continue
            attr = KNOB_ATTR[knob]
            kt = KIND_TYPES.get(kind, KIND_TYPES["car"])
            scale = {"accel": kt.accel_scale, "decel": kt.decel_scale}.get(attr, 1.0)
            if attr == "minGap":
                scale = kt.min_gap_scale
            value = (1.0 - lv) * _own(elem, attr, vclass) + lv * target * scale
            elem.set(attr, f"{value:.6g}")
            if attr == "decel" and elem.get("emergencyDecel") is not None:
                elem.set("emergencyDecel", f"{max(float(elem.get('emergencyDecel')), value):.6g}")
            if attr == "jmIgnoreFoeProb" and elem.get("jmIgnoreFoeSpeed") is None:
                elem.set("jmIgnoreFoeSpeed", "50")
        if "speed_factor_mean" in self.targets or "speed_factor_dev" in self.targets:
            mean, dev, low, high = _speed_factor(elem, vclass)
            if "speed_factor_mean" in self.targets:
                mean = (1.0 - lv) * mean + lv * self.targets["speed_factor_mean"]
            if "speed_factor_dev" in self.targets:
                dev = (1.0 - lv) * dev + lv * self.targets["speed_factor_dev"]
            elem.set("speedFactor", f"normc({mean:.6g},{dev:.6g},{low:.6g},{high:.6g})")
            elem.attrib.pop("speedDev", None)
        factor = self.demand_scale * self.kind_scale.get(kind, 1.0)
        if factor != 1.0:
            own = float(elem.get("scale", "1"))
            elem.set("scale", f"{own * factor:.6g}")

    def default_types_file(self, defined: Iterable[str], out: Path) -> Path | None:
        """An additional file redefining SUMO's default types that ``defined`` lacks, edited;
        ``None`` when nothing changes them."""
        if not self.active:
            return None
        lines = ["<additional>"]
        for type_id, vclass in DEFAULT_TYPES.items():
            if type_id in defined:
                continue
            elem = ET.Element("vType", {"id": type_id, "vClass": vclass})
            self(elem)
            lines.append("  " + ET.tostring(elem, encoding="unicode"))
        lines.append("</additional>")
        out.write_text("\n".join(lines) + "\n")
        return out

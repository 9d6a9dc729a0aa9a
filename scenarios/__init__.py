"""scenarios: WHAT is simulated. Typed scenario specs, the shift dial, TOML presets.

Imports nothing else of predguard. Start with :func:`load_scenario`.
"""

from scenarios.errors import ScenarioError
from scenarios.loader import load_scenario, parse_axes, preset_path, scenario_hash
from scenarios.spec import SHIFT_AXES, Scenario

__all__ = [
    "SHIFT_AXES",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "parse_axes",
    "preset_path",
    "scenario_hash",
]

"""Scenario files: TOML on disk, validated by the Rust core.

Validation (unknown keys, bad values, non-integer tick ratios) happens in
one place, ``fluidamp-sim/src/scenario.rs``; every error is a
:class:`fluidamp.ScenarioError` whose message names the file and the key.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from fluidamp import _fluidamp

#: Folder of the shipped scenarios (package data; the repository's ``scenarios/``).
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

#: The paper's experiments that ``fluidamp reproduce`` runs, in figure order.
PAPER_SCENARIOS = (
    "hydraulic_free_load",  # Fig. 5, reference rig (100 Hz spool), 1 kHz
    "hydraulic_wall",  # Fig. 6, reference rig (100 Hz spool), 1 kHz
    "hydraulic_free_load_ideal_valve",  # Fig. 5 where the valve is not the limit
    "hydraulic_wall_ideal_valve",  # Fig. 6 where the valve is not the limit
    "pneumatic_free_load",  # Fig. 7, 32/12 mm cylinder, 5/3 valve (100 Hz spool), 1 kHz
    "pneumatic_hard_contacts",  # Fig. 8, same rig, repeated contacts with a 1e6 N/m obstacle
    "hydraulic_2dof_free_load",  # Fig. 5 on the paper's 2-DOF rig (pitch cylinder + reach motor)
    "hydraulic_2dof_wall",  # Fig. 6 on the 2-DOF rig, task-space obstacle
)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    data : dict
        The full scenario with every default filled in (SI units).
    source : str
        Where it came from (a path), used in error messages.
    """

    data: dict
    source: str

    @property
    def name(self) -> str:
        return self.data["name"]

    def to_json(self) -> str:
        return json.dumps(self.data)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Scenario":
        """A copy with values replaced by dotted key path, re-validated.

        >>> sc2 = sc.with_overrides({"controller.m_v": 3.0, "sensors.loop_delay": 2e-4})
        """
        data = copy.deepcopy(self.data)
        for path, value in overrides.items():
            node = data
            parts = path.split(".")
            for p in parts[:-1]:
                node = _child(node, p, path, self.source)
            last = _index(parts[-1])
            if isinstance(node, dict) and last not in node:
                raise _fluidamp.ScenarioError(f"{self.source}: `{path}`: no such key")
            node[last] = value
        text = json.dumps(data)
        return Scenario(json.loads(_fluidamp.validate_scenario(text, "json", self.source)), self.source)


def _index(p: str):
    return int(p) if p.isdigit() else p


def _child(node, p, path, source):
    key = _index(p)
    try:
        return node[key]
    except (KeyError, IndexError, TypeError):
        raise _fluidamp.ScenarioError(f"{source}: `{path}`: no such key") from None


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios (``valves/...`` and ``faults/...`` for the sub-folders)."""
    return sorted(p.relative_to(SCENARIO_DIR).with_suffix("").as_posix() for p in SCENARIO_DIR.rglob("*.toml"))


def resolve_scenario(name: str | Path) -> Path:
    """A scenario file: ``name`` itself where it exists, else the shipped
    scenario of that name (``hydraulic_wall``, ``valves/...``).

    Raises
    ------
    FileNotFoundError
        Naming the file and the shipped names.
    """
    path = Path(name)
    if path.exists():
        return path
    shipped = SCENARIO_DIR / f"{Path(str(name)).with_suffix('').as_posix()}.toml"
    if path.suffix in ("", ".toml") and shipped.is_file():
        return shipped
    raise FileNotFoundError(f"{name}: no such file, and no shipped scenario of that name (shipped: {', '.join(shipped_scenarios())})")


def load_scenario(path: str | Path) -> Scenario:
    """Reads and validates a TOML scenario file, or a shipped scenario by name.

    Raises
    ------
    FileNotFoundError
        If neither the file nor a shipped scenario of that name exists.
    fluidamp.ScenarioError
        If a key is unknown or a value is out of range; the message names both.
    """
    path = resolve_scenario(path)
    text = path.read_text()
    data = json.loads(_fluidamp.validate_scenario(text, "toml", str(path)))
    return Scenario(data, str(path))


def paper_scenarios() -> list[Scenario]:
    """The shipped reproductions of the paper's figures."""
    return [load_scenario(SCENARIO_DIR / f"{n}.toml") for n in PAPER_SCENARIOS]

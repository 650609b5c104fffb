"""Scenario files: TOML on disk, validated by the Rust core.

Validation (unknown keys, bad values, non-integer tick ratios) happens in
one place, ``fluidamp-sim/src/scenario.rs``; every error is a
:class:`fluidamp.ScenarioError` whose message names the file and the key.
Here its message is made one line (a TOML syntax error's source excerpt
dropped, serde's type names said in words), and an override's value is
checked against the type of the value it replaces, so ``--set
controller.rate_hz=abc`` names ``controller.rate_hz``.
"""

from __future__ import annotations

import copy
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from fluidamp import _fluidamp
from fluidamp.errors import InputFileError, read_text

#: Folder of the shipped scenarios (package data; the repository's ``scenarios/``).
SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

#: The paper's experiments that ``fluidamp reproduce`` runs, in figure order,
#: each with what it is in a results table's words (scripts/results_table.py).
PAPER_SCENARIOS = {
    "hydraulic_free_load": "Fig. 5, 100 Hz spool, 1 kHz",  # reference rig
    "hydraulic_wall": "Fig. 6, 100 Hz spool, 1 kHz",  # reference rig
    "hydraulic_free_load_ideal_valve": "Fig. 5, ideal spool, 1 kHz",  # where the valve is not the limit
    "hydraulic_wall_ideal_valve": "Fig. 6, ideal spool, 1 kHz",
    "pneumatic_free_load": "Fig. 7, pneumatic free load",  # 32/12 mm cylinder, 5/3 valve (100 Hz spool)
    "pneumatic_hard_contacts": "Fig. 8, pneumatic hard contacts",  # same rig, a 1e6 N/m obstacle
    "hydraulic_2dof_free_load": "2-DOF free load, ideal spools",  # pitch cylinder + reach motor
    "hydraulic_2dof_wall": "2-DOF wall, ideal spools",  # task-space obstacle
}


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

        ``controller.kind`` set to another controller replaces the controller
        table by that controller's defaults (rate and ρ kept); other
        ``controller.*`` overrides then apply to it.
        """
        data = copy.deepcopy(self.data)
        overrides = dict(overrides)
        kind = overrides.pop("controller.kind", None)
        if kind is not None and isinstance(data.get("controller"), dict) and kind != data["controller"].get("kind"):
            # Another controller on the same rig: its own gains at their
            # defaults (the shipped tuning), the rig's rate and amplification kept.
            old = data["controller"]
            data["controller"] = {"kind": kind, **{k: old[k] for k in ("rate_hz", "rho") if k in old}}
            data = json.loads(_validate(json.dumps(data), "json", self.source))  # its defaults, for the overrides below
        for path, value in overrides.items():
            node = data
            parts = path.split(".")
            for i, p in enumerate(parts[:-1]):
                node = _child(node, p, path, ".".join(parts[: i + 1]), self.source)
            last = _index(parts[-1])
            where = ".".join(parts[:-1])
            if not isinstance(node, (dict, list)):
                raise _error(self.source, path, f"no such key (`{where}` is {_kind(node)}, not a table)")
            if isinstance(node, dict) and last not in node:
                raise _error(self.source, path, f"no such key; `{where or '<top level>'}` has {_keys(node)}")
            if isinstance(node, list) and not (isinstance(last, int) and last < len(node)):
                raise _error(self.source, path, f"no such entry; `{where}` has {len(node)} (indices 0 to {len(node) - 1})")
            old = node[last]
            # null clears an optional table (`supervisor`); the schema says where it may
            if old is not None and value is not None and _kind(old) != _kind(value):
                raise _error(self.source, path, f"expected {_kind(old)} (now {json.dumps(old)}), got {json.dumps(value)}")
            node[last] = value
        text = json.dumps(data)
        return Scenario(json.loads(_validate(text, "json", self.source)), self.source)


def _index(p: str):
    return int(p) if p.isdigit() else p


def _child(node, p, path, prefix, source):
    key = _index(p)
    if isinstance(node, dict) and key in node or isinstance(node, list) and isinstance(key, int) and key < len(node):
        return node[key]
    raise _error(source, path, f"no such key (`{prefix}` is not {'an entry' if isinstance(node, list) else 'a key'})")


def _kind(v) -> str:
    """A JSON value's type in words (an int is a number where a float is)."""
    if isinstance(v, bool):
        return "true or false"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, dict):
        return "a table"
    return "null"


def _keys(node: dict) -> str:
    ks = sorted(node)
    return ", ".join(f"`{k}`" for k in ks[:30]) + (" ..." if len(ks) > 30 else "")


def _error(source: str, key: str, message: str) -> "_fluidamp.ScenarioError":
    return _fluidamp.ScenarioError(f"{source}: `{key}`: {message}")


#: serde's names of the expected types, in words.
_SERDE_TYPES = {"f64": "a number", "f32": "a number", "u64": "a whole number >= 0", "u32": "a whole number >= 0",
                "usize": "a whole number >= 0", "i64": "a whole number", "a sequence": "a list", "a boolean": "true or false"}


def _one_line(message: str) -> str:
    """A Rust scenario error (which names the whole key, fluidamp-sim
    scenario.rs) as one line, in words rather than Rust's type names."""
    m = re.match(r"^(?P<src>.*?): `(?P<key>[^`]*)`: (?P<msg>.*)$", message, re.S)
    if not m:
        return " ".join(message.split())
    src, key, msg = m["src"], m["key"], m["msg"]
    if msg.startswith("TOML parse error"):
        lines = [ln.strip() for ln in msg.splitlines() if ln.strip()]
        where = re.search(r"line \d+, column \d+", lines[0])
        return f"{src}: {where.group(0) if where else 'TOML'}: {lines[-1]}"
    msg = re.sub(r" at line \d+ column \d+$", "", " ".join(msg.split()))
    f = re.match(r"unknown field `([^`]+)`, (expected .*|there are no fields)$", msg)
    if f:
        msg = f"unknown key, {f[2]}"
    for rust, words in _SERDE_TYPES.items():
        msg = re.sub(rf"expected {re.escape(rust)}\b", f"expected {words}", msg)
    return f"{src}: `{key}`: {msg}"


def _validate(text: str, fmt: str, source: str) -> str:
    try:
        return _fluidamp.validate_scenario(text, fmt, source)
    except _fluidamp.ScenarioError as e:
        raise _fluidamp.ScenarioError(_one_line(str(e))) from None


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios (``valves/...`` and ``faults/...`` for the sub-folders)."""
    return sorted(p.relative_to(SCENARIO_DIR).with_suffix("").as_posix() for p in SCENARIO_DIR.rglob("*.toml"))


def resolve_scenario(name: str | Path) -> Path:
    """A scenario file: ``name`` itself where it exists, else the shipped
    scenario of that name (``hydraulic_wall``, ``valves/...``).

    Raises
    ------
    fluidamp.errors.InputFileError
        Naming the file and the shipped names.
    """
    path = Path(name)
    if path.exists():
        return path
    shipped = SCENARIO_DIR / f"{Path(str(name)).with_suffix('').as_posix()}.toml"
    if path.suffix in ("", ".toml") and shipped.is_file():
        return shipped
    raise InputFileError(f"{name}: no such file, and no shipped scenario of that name (shipped: {', '.join(shipped_scenarios())})")


def load_scenario(path: str | Path) -> Scenario:
    """Reads and validates a TOML scenario file, or a shipped scenario by name.

    Raises
    ------
    fluidamp.errors.InputFileError
        If neither the file nor a shipped scenario of that name exists, or it
        is a folder or not UTF-8 text.
    fluidamp.ScenarioError
        If a key is unknown or a value is out of range; the message names both.
    """
    path = resolve_scenario(path)
    text = read_text(path, "scenario file")
    data = json.loads(_validate(text, "toml", str(path)))
    return Scenario(data, str(path))


def paper_scenarios() -> list[Scenario]:
    """The shipped reproductions of the paper's figures."""
    return [load_scenario(SCENARIO_DIR / f"{n}.toml") for n in PAPER_SCENARIOS]

"""Sweep specs (docs/sweeps.md): reading and checking one, and expanding it
into its samples.

Every mistake is found here, before anything runs: unknown keys, wrong
types, empty grids, bad distributions, a `[study]` that names what the
spec does not have, and every sample's scenario (each (map, controller)
scenario with each sample's values is validated by the Rust schema). The
errors are :class:`SweepSpecError` naming the file and the key.
"""

from __future__ import annotations

import itertools
import math
import re

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fluidamp import _fluidamp
from fluidamp.errors import InputFileError, SweepSpecError, read_text
from fluidamp.scenario import Scenario, load_scenario
from fluidamp.sweep.classify import Rules

#: Folder of the shipped sweep specs (the repository's ``sweeps/``).
SWEEP_DIR = Path(__file__).resolve().parents[1] / "sweeps"


@dataclass
class MapSpec:
    """One map: a base scenario, its overrides, a grid and/or random sample."""

    name: str
    base: Path
    overrides: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    random: dict = field(default_factory=dict)
    random_samples: int = 0
    random_seed: int = 0
    axes: tuple = ()
    points: list = field(default_factory=list)
    controller_overrides: dict = field(default_factory=dict)
    controllers: tuple = ()


@dataclass
class SweepSpec:
    """A parsed sweep spec (docs/sweeps.md)."""

    name: str
    source: str
    description: str
    defaults: dict
    controllers: dict
    maps: list
    rules: Rules
    study: dict | None
    chunk_size: int = 0


_TOP_KEYS = {"name", "description", "defaults", "controllers", "map", "classify", "study", "chunk_size", "base", "overrides", "grid", "random", "axes"}
_MAP_KEYS = {"name", "base", "overrides", "grid", "random", "axes", "controllers", "points", "controller_overrides"}
_STUDY_KEYS = {"delay", "passive", "baseline", "nominal_map", "nominal", "nominals"}
_DISTS = {"uniform", "loguniform", "choice", "integers"}
#: Map and controller names become file names (``<map>_<controller>.png``).
_NAME = re.compile(r"[A-Za-z0-9_.-]{1,100}")


def _flatten(d: Mapping, prefix: str = "") -> dict:
    """Nested tables → dotted keys; lists and inline values stay values.

    A table under ``overrides`` written as ``[x.plant.valve]`` means the
    keys inside it; a whole-table replacement is written with an explicit
    key, e.g. ``controller = { kind = "force_tracking", ... }`` inside a
    controller table (see :func:`_controller_overrides`).
    """
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _table(v, where: str) -> dict:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise SweepSpecError(f"{where}: must be a table, got {v!r}")
    return v


def _name(v, where: str) -> str:
    if not isinstance(v, str) or not _NAME.fullmatch(v) or v.startswith("."):
        raise SweepSpecError(f"{where}: must be 1 to 100 of the characters A-Z a-z 0-9 _ . - not starting with . (it names files), got {v!r}")
    return v


def _check_dist(k: str, d, src: str, where: str) -> None:
    """One `[map.random]` entry: exactly one distribution, its bounds, an optional quantum."""
    form = "one of {uniform|loguniform|integers = [lo, hi]} or {choice = [...]}, optionally with quantum > 0"
    if not isinstance(d, dict) or not (set(d) - {"quantum"}) <= _DISTS or len(set(d) & _DISTS) != 1:
        raise SweepSpecError(f"{src}: `{where}.random.{k}`: must be {form}, got {d!r}")
    kind = next(iter(set(d) & _DISTS))
    v = d[kind]
    if kind == "choice":
        if not isinstance(v, list) or not v:
            raise SweepSpecError(f"{src}: `{where}.random.{k}.choice`: must be a non-empty list of values, got {v!r}")
    else:
        num = _is_int if kind == "integers" else _is_num
        if not (isinstance(v, list) and len(v) == 2 and all(num(x) for x in v) and v[0] <= v[1]):
            what = "whole numbers" if kind == "integers" else "finite numbers"
            raise SweepSpecError(f"{src}: `{where}.random.{k}.{kind}`: must be [lo, hi], two {what} with lo <= hi, got {v!r}")
        if kind == "loguniform" and v[0] <= 0:
            raise SweepSpecError(f"{src}: `{where}.random.{k}.loguniform`: bounds must be > 0, got {v!r}")
    if "quantum" in d and not (_is_num(d["quantum"]) and d["quantum"] > 0):
        raise SweepSpecError(f"{src}: `{where}.random.{k}.quantum`: must be a number > 0, got {d['quantum']!r}")


def _parse_map(m, i: int, path: Path, src: str, controllers: dict) -> MapSpec:
    where = f"map[{i}]"
    if not isinstance(m, dict):
        raise SweepSpecError(f"{src}: `{where}`: must be a table ([[map]])")
    bad = set(m) - _MAP_KEYS
    if bad:
        raise SweepSpecError(f"{src}: `{where}`: unknown key(s) {sorted(bad)}; expected some of {sorted(_MAP_KEYS)}")
    if "base" not in m:
        raise SweepSpecError(f"{src}: `{where}`: `base` (a scenario file) is required")
    if not isinstance(m["base"], str) or not m["base"]:
        raise SweepSpecError(f"{src}: `{where}.base`: must be a scenario file path (relative to the spec), got {m['base']!r}")
    base = (path.parent / m["base"]).resolve()
    name = _name(m.get("name", f"map{i}"), f"{src}: `{where}.name`")
    grid = _flatten(_table(m.get("grid"), f"{src}: `{where}.grid`"))
    if "grid" in m and not grid:
        raise SweepSpecError(f"{src}: `{where}.grid`: empty; give at least one key = [values], or leave the grid out")
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise SweepSpecError(f"{src}: `{where}.grid.{k}`: must be a non-empty list of values, got {v!r}")
    rnd = dict(_table(m.get("random"), f"{src}: `{where}.random`"))
    n_rand = rnd.pop("samples", 0)
    seed_rand = rnd.pop("seed", 0)
    if not (_is_int(n_rand) and n_rand >= 0):
        raise SweepSpecError(f"{src}: `{where}.random.samples`: must be a whole number >= 0, got {n_rand!r}")
    if not (_is_int(seed_rand) and seed_rand >= 0):
        raise SweepSpecError(f"{src}: `{where}.random.seed`: must be a whole number >= 0, got {seed_rand!r}")
    for k, v in rnd.items():
        _check_dist(k, v, src, where)
    if rnd and n_rand <= 0:
        raise SweepSpecError(f"{src}: `{where}.random.samples`: must be > 0 when random keys are given")
    if n_rand and not rnd:
        raise SweepSpecError(f"{src}: `{where}.random`: `samples` = {n_rand} but no key to draw; add e.g. \"controller.rho\" = {{ uniform = [1.0, 5.0] }}")
    pts_raw = m.get("points", [])
    if not isinstance(pts_raw, list) or not all(isinstance(p, dict) for p in pts_raw):
        raise SweepSpecError(f"{src}: `{where}.points`: must be a list of tables ([[map.points]])")
    points = [_flatten(p) for p in pts_raw]
    if "points" in m and not points:
        raise SweepSpecError(f"{src}: `{where}.points`: empty; give at least one [[map.points]] table, or leave points out")
    if not grid and not rnd and not points:
        raise SweepSpecError(f"{src}: `{where}`: nothing to sweep; give a [map.grid], a [map.random] or [[map.points]]")
    cov = _table(m.get("controller_overrides"), f"{src}: `{where}.controller_overrides`")
    if not all(isinstance(v, dict) for v in cov.values()):
        raise SweepSpecError(f"{src}: `{where}.controller_overrides`: must be a table of tables, one per controller")
    ctrl = m.get("controllers", list(controllers))
    if not isinstance(ctrl, list) or not ctrl or not all(isinstance(c, str) for c in ctrl):
        raise SweepSpecError(f"{src}: `{where}.controllers`: must be a non-empty list of controller names, got {ctrl!r}")
    for c in list(ctrl) + list(cov):
        if c not in controllers:
            raise SweepSpecError(f"{src}: `{where}.controllers`: unknown controller {c!r}; defined: {sorted(controllers)}")
    swept = list(grid) + list(rnd) + sorted({k for p in points for k in p})
    axes = m.get("axes", (list(grid)[:2] or list(rnd)[:2]))
    if not isinstance(axes, list) or len(axes) > 2 or not all(isinstance(a, str) for a in axes):
        raise SweepSpecError(f"{src}: `{where}.axes`: must be a list of one or two swept keys, got {axes!r}")
    for a in axes:
        if a not in swept:
            raise SweepSpecError(f"{src}: `{where}.axes`: {a!r} is not swept in this map; swept: {swept}")
    return MapSpec(name=name, base=base, overrides=_flatten(_table(m.get("overrides"), f"{src}: `{where}.overrides`")), grid=grid, random=rnd,
                   random_samples=n_rand, random_seed=seed_rand, axes=tuple(axes), controllers=tuple(ctrl), points=points,
                   controller_overrides=cov)


def _check_study(st, src: str, controllers: dict, maps: list) -> None:
    """The `[study]` table names a delay key swept in a map, known controllers and a nominal point of that map."""
    where = "study"
    if not isinstance(st, dict):
        raise SweepSpecError(f"{src}: `{where}`: must be a table")
    bad = set(st) - _STUDY_KEYS
    if bad:
        raise SweepSpecError(f"{src}: `{where}`: unknown key(s) {sorted(bad)}; expected some of {sorted(_STUDY_KEYS)}")
    delay = st.get("delay", "sensors.loop_delay")
    if not isinstance(delay, str):
        raise SweepSpecError(f"{src}: `{where}.delay`: must be a dotted scenario key, got {delay!r}")
    with_delay = [m.name for m in maps if delay in m.grid]
    if not with_delay:
        raise SweepSpecError(f"{src}: `{where}.delay`: no map has {delay!r} in its grid")
    for k, dflt in (("passive", "coordination"), ("baseline", "force_tracking")):
        c = st.get(k, dflt)
        if c not in controllers:
            raise SweepSpecError(f"{src}: `{where}.{k}`: controller {c!r} is not in [controllers] (defined: {sorted(controllers)})")

    def nominal(map_name, point, w):  # w: the file and key, for messages
        if map_name not in with_delay:
            raise SweepSpecError(f"{w}: map {map_name!r} is not a map with {delay!r} in its grid (those are {with_delay})")
        if not isinstance(point, dict):
            raise SweepSpecError(f"{w}: the nominal point must be a table of parameter = value")
        m = next(m for m in maps if m.name == map_name)
        swept = set(m.grid) | set(m.random) | {k for p in m.points for k in p}
        for k, v in point.items():
            if k not in swept:
                raise SweepSpecError(f"{w}: {k!r} is not a parameter of map {map_name!r} (swept: {sorted(swept)})")
            if not _is_num(v):
                raise SweepSpecError(f"{w}: {k!r} must be a number, got {v!r}")

    nominal(st.get("nominal_map", with_delay[0]), st.get("nominal", {}), f"{src}: `{where}.nominal`")
    extra = st.get("nominals", {})
    if not isinstance(extra, dict) or not all(isinstance(v, dict) for v in extra.values()):
        raise SweepSpecError(f"{src}: `{where}.nominals`: must be a table of {{ map = ..., point = {{...}} }} tables")
    for label, e in extra.items():
        if set(e) - {"map", "point"} or "map" not in e:
            raise SweepSpecError(f"{src}: `{where}.nominals.{label}`: needs `map` (and optionally `point`), got {sorted(e)}")
        nominal(e["map"], e.get("point", {}), f"{src}: `{where}.nominals.{label}`")


def load_spec(path: str | Path) -> SweepSpec:
    """Reads and checks a sweep spec; errors name the file and the key."""
    path = Path(path)
    src = str(path)
    text = read_text(path, "sweep spec")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SweepSpecError(f"{src}: {e}") from None
    bad = set(raw) - _TOP_KEYS
    if bad:
        raise SweepSpecError(f"{src}: unknown top-level key(s) {sorted(bad)}; expected some of {sorted(_TOP_KEYS)}")
    name = raw.get("name") or path.stem
    if not isinstance(name, str):
        raise SweepSpecError(f"{src}: `name`: must be a string, got {name!r}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SweepSpecError(f"{src}: `description`: must be a string, got {description!r}")
    chunk = raw.get("chunk_size", 0)
    if not (_is_int(chunk) and chunk >= 0):
        raise SweepSpecError(f"{src}: `chunk_size`: must be a whole number >= 0 (0 = automatic), got {chunk!r}")
    controllers = raw.get("controllers", {})
    if not isinstance(controllers, dict) or not all(isinstance(v, dict) for v in controllers.values()):
        raise SweepSpecError(f"{src}: `controllers`: must be a table of tables ([controllers.NAME])")
    controllers = controllers or {"default": {}}  # the base scenario's own controller
    for c in controllers:
        _name(c, f"{src}: `controllers.{c}` (its name)")
    maps_raw = raw.get("map", [])
    if not isinstance(maps_raw, list):
        raise SweepSpecError(f"{src}: `map`: must be [[map]] tables")
    maps_raw = list(maps_raw)
    if "base" in raw:
        maps_raw.insert(0, {k: raw[k] for k in ("base", "overrides", "grid", "random", "axes") if k in raw} | {"name": name})
    elif set(raw) & {"overrides", "grid", "random", "axes"}:
        raise SweepSpecError(f"{src}: top-level {sorted(set(raw) & {'overrides', 'grid', 'random', 'axes'})} need a top-level `base`")
    if not maps_raw:
        raise SweepSpecError(f"{src}: no map: give `base` and `grid`/`random`, or [[map]] tables")
    maps = [_parse_map(m, i, path, src, controllers) for i, m in enumerate(maps_raw)]
    names = [m.name for m in maps]
    if len(set(names)) != len(names):
        raise SweepSpecError(f"{src}: map names must be unique, got {names}")
    rules = Rules.from_mapping(raw.get("classify", {}), src)
    study = raw.get("study")
    if study is not None:
        _check_study(study, src, controllers, maps)
    defaults = _flatten(_table(raw.get("defaults"), f"{src}: `defaults`"))
    return SweepSpec(name=name, source=src, description=description, defaults=defaults, controllers=controllers, maps=maps,
                     rules=rules, study=study, chunk_size=chunk)


def _draw(rng: np.random.Generator, d: Mapping) -> Any:
    if "uniform" in d:
        lo, hi = d["uniform"]
        x = float(rng.uniform(lo, hi))
    elif "loguniform" in d:
        lo, hi = d["loguniform"]
        x = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    elif "integers" in d:
        lo, hi = d["integers"]
        x = int(rng.integers(lo, hi + 1))
    else:
        c = d["choice"]
        x = c[int(rng.integers(0, len(c)))]
    q = d.get("quantum")
    if q:
        # whole multiples, e.g. a loop delay in plant steps
        x = round(round(x / q) * q, 12)
    return x


def _points(m: MapSpec) -> list[dict]:
    """The map's parameter sets: explicit points × grid × random sample
    (any of them may be empty)."""
    keys = list(m.grid)
    grid = [dict(zip(keys, vals)) for vals in itertools.product(*(m.grid[k] for k in keys))] or [{}]
    explicit = m.points or [{}]
    rand = [{}]
    if m.random:
        rng = np.random.default_rng(m.random_seed)
        rand = [{k: _draw(rng, d) for k, d in m.random.items()} for _ in range(m.random_samples)]
    return [p | g | r for p in explicit for g in grid for r in rand]


def _controller_overrides(sc: Scenario, table: Mapping) -> Scenario:
    """Applies a controller table: a `controller` sub-table replaces the
    whole controller (e.g. another kind), then dotted keys are overrides."""
    table = dict(table)
    whole = table.pop("controller", None)
    if whole is not None:
        sc = sc.with_overrides({"controller": dict(whole)})
    flat = _flatten(table)
    return sc.with_overrides(flat) if flat else sc


@dataclass(frozen=True)
class Group:
    """Samples of one (map, controller): the prepared scenario and its points."""

    map: str
    controller: str
    scenario: dict
    source: str
    points: list


def prepare(spec: SweepSpec) -> list[Group]:
    """Validates every (map, controller) scenario and every sample's values
    up front, so a typo or a bad value fails before any simulation, naming
    the map, the controller, the sample and the key."""
    groups = []
    for m in spec.maps:
        try:
            base = load_scenario(m.base)
        except InputFileError as e:
            raise SweepSpecError(f"{spec.source}: map {m.name!r}: `base`: {e}") from None
        except _fluidamp.ScenarioError as e:
            raise SweepSpecError(f"{spec.source}: map {m.name!r}: base scenario: {e}") from None
        try:
            if spec.defaults:
                base = base.with_overrides(spec.defaults)
        except _fluidamp.ScenarioError as e:
            raise SweepSpecError(f"{spec.source}: `defaults`: {e}") from None
        pts = _points(m)
        for c in m.controllers:
            try:
                sc = _controller_overrides(base, spec.controllers[c])
                if m.overrides:
                    sc = sc.with_overrides(m.overrides)
                if c in m.controller_overrides:
                    # this map's own tuning of this controller (e.g. per rig)
                    sc = _controller_overrides(sc, m.controller_overrides[c])
            except _fluidamp.ScenarioError as e:
                raise SweepSpecError(f"{spec.source}: map {m.name!r}, controller {c!r}: {e}") from None
            # every sample's keys and values, through the same schema as the run
            for i, p in enumerate(pts):
                if not p:
                    continue
                try:
                    sc.with_overrides(p)
                except _fluidamp.ScenarioError as e:
                    shown = ", ".join(f"{k} = {v!r}" for k, v in p.items())
                    raise SweepSpecError(f"{spec.source}: map {m.name!r}, controller {c!r}, point {i} ({shown}): {e}") from None
            groups.append(Group(m.name, c, sc.data, f"{spec.source}:{m.name}:{c}", pts))
    return groups


def samples(spec: SweepSpec, groups: list[Group] | None = None) -> list[dict]:
    """Every sample of the spec: ``sample`` id, map, controller, parameters."""
    groups = prepare(spec) if groups is None else groups
    out = []
    for g in groups:
        for p in g.points:
            out.append({"sample": len(out), "map": g.map, "controller": g.controller, "params": p})
    return out

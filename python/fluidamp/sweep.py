"""Parameter sweeps and robustness maps on Dask.

A sweep spec (TOML, ``sweeps/*.toml``; format in docs/sweeps.md) names one
or more *maps*: a base scenario, a grid and/or a seeded random sample over
any scenario key by dotted path, and the controllers to compare (each a
table of overrides). Every sample is one simulation and one row: the
parameters, the seed, the summary figures and a classification of the
trace (:func:`classify`).

Samples run in chunks on a Dask cluster: a local one sized to the machine
by default, or a running one (``scheduler=ADDRESS``). Rows are appended to
``rows.partial.jsonl`` as each chunk finishes, so a worker that dies loses
only the chunk it was running; those samples are reported as failed, with
the reason, in ``failed.csv`` and on the console.

>>> from fluidamp.sweep import run_sweep
>>> res = run_sweep("sweeps/robustness.toml", "out/robustness")   # doctest: +SKIP
>>> res.rows.groupby("controller")["stability"].value_counts()     # doctest: +SKIP
"""

from __future__ import annotations

import itertools
import json
import math
import os
import time

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from fluidamp import _fluidamp
from fluidamp.scenario import Scenario, load_scenario

#: Folder of the shipped sweep specs (the repository's ``sweeps/``).
SWEEP_DIR = Path(__file__).resolve().parent / "sweeps"

#: Classification labels.
STABLE, OSCILLATING, UNSTABLE = "stable", "oscillating", "unstable"
_SEVERITY = {STABLE: 0, OSCILLATING: 1, UNSTABLE: 2}

#: Summary figures copied into every row (docs/scenarios.md).
SUMMARY_KEYS = (
    "force_tracking_rms_ratio",
    "force_tracking_rms_error_n",
    "passive",
    "supply_energy_min_j",
    "initial_storage_j",
    "max_abs_v_e_m_s",
    "valve_saturation_fraction",
    "fault_fraction",
    "diverged_at_s",
    "ledger_closure_rel_error",
    "wall_time_s",
)

SATURATED_BIT = 1  # control::status::SATURATED


class SweepSpecError(ValueError):
    """A sweep spec is invalid; the message names the file and the key."""


# --------------------------------------------------------------------------
# Classification
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Rules:
    """How a trace is classified (docs/sweeps.md, "Classification").

    The signal is the force-tracking error ``e = F_a − ρF_h`` (true forces).
    Its slow part (the operator's motion, payload steps) is removed by a
    centred moving average of ``detrend_s``; what remains, ``o(t)``, is the
    oscillation an instability shows up as (the ≈ 96 Hz hydraulic mode, the
    shape mode, contact bouncing). Over the last ``tail_s`` seconds (for the
    2 s sweep runs: everything after the 0.5 s start-up), split into
    windows of ``window_s``, ``A_k`` = rms of ``o`` in window k, and
    ``g`` = least-squares slope of ``ln A_k`` against time [1/s].

    With ``A = max_k A_k`` (bursts count: a loop that goes unstable at
    every motion reversal is not stable), the threshold
    ``A* = max(amplitude_floor_n, amplitude_rel · S)`` and the scale
    ``S = rms(ρF_h)`` over the tail:

    1. the runner flagged divergence (non-finite or implausible state) → unstable;
    2. ``max |e|`` over the tail exceeds ``runaway_rel · max(S, amplitude_floor_n)``
       → unstable: a slow runaway (a negative effective mass, a swing into
       an end stop) that the detrending would hide;
    3. ``A ≤ A*`` → stable;
    4. ``g > growth_per_s`` (growing envelope) → unstable;
    5. valve saturated in more than ``saturation_fraction`` of the tail's
       samples → unstable (only the valve limit bounds the oscillation);
    6. ``g < −growth_per_s`` (decaying envelope) → stable;
    7. otherwise → oscillating (sustained oscillation, a limit cycle).

    A stable run can still track badly: the force error is a separate column.
    """

    detrend_s: float = 0.05
    tail_s: float = 1.5
    window_s: float = 0.1
    amplitude_floor_n: float = 50.0
    amplitude_rel: float = 0.1
    growth_per_s: float = 1.0
    saturation_fraction: float = 0.2
    runaway_rel: float = 3.0

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any], where: str = "classify") -> "Rules":
        known = {f.name for f in fields(cls)}
        bad = set(m) - known
        if bad:
            raise SweepSpecError(f"`{where}`: unknown key(s) {sorted(bad)}; expected some of {sorted(known)}")
        return cls(**{k: float(v) for k, v in m.items()})


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average of n samples, edges by the shorter window."""
    if n <= 1:
        return x.copy()
    c = np.concatenate(([0.0], np.cumsum(x)))
    half = n // 2
    i = np.arange(x.size)
    lo = np.clip(i - half, 0, x.size)
    hi = np.clip(i - half + n, 0, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def classify(
    t: np.ndarray,
    f_err: np.ndarray,
    *,
    rho_f_h: np.ndarray | None = None,
    status: np.ndarray | None = None,
    diverged_at_s: float | None = None,
    rules: Rules = Rules(),
) -> dict:
    """Classifies one run from its trace (rules in :class:`Rules`).

    Parameters
    ----------
    t : array
        Sample times [s], uniformly spaced.
    f_err : array
        Force-tracking error F_a − ρF_h [N].
    rho_f_h : array, optional
        Desired force ρF_h [N], for the relative amplitude threshold.
    status : array, optional
        Controller status bits per sample (bit 0 = valve saturated).
    diverged_at_s : float, optional
        Time the runner flagged divergence, or None.

    Returns
    -------
    dict
        ``stability`` (stable / oscillating / unstable), ``osc_amplitude_n``
        (A, the largest window's), ``osc_threshold_n`` (A*), ``envelope_growth_per_s`` (g),
        ``tail_saturation_fraction``, ``peak_error_n`` (max |e| in the tail).

    Examples
    --------
    >>> t = np.arange(0, 2, 1e-3)
    >>> classify(t, 300 * np.exp(2 * t) * np.sin(2 * np.pi * 96 * t))["stability"]
    'unstable'
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(f_err, dtype=float)
    out = {"stability": UNSTABLE, "osc_amplitude_n": math.nan, "osc_threshold_n": math.nan, "envelope_growth_per_s": math.nan, "tail_saturation_fraction": math.nan, "peak_error_n": math.nan}
    if t.size < 4 or not np.all(np.isfinite(e)):
        return out
    dt = float(np.median(np.diff(t)))
    o = e - _moving_average(e, max(1, int(round(rules.detrend_s / dt))))
    tail = t >= t[-1] - rules.tail_s
    # windows counted back from the end, so the last one is always full
    nw = max(1, int(round(rules.window_s / dt)))
    idx = np.flatnonzero(tail)
    k = idx.size // nw
    if k == 0:
        return out
    blocks = o[idx[idx.size - k * nw :]].reshape(k, nw)
    amp = np.sqrt(np.mean(blocks * blocks, axis=1))
    tc = t[idx[idx.size - k * nw :]].reshape(k, nw).mean(axis=1)
    a = float(amp.max())
    scale = float(np.sqrt(np.mean(np.asarray(rho_f_h, dtype=float)[tail] ** 2))) if rho_f_h is not None else 0.0
    thr = max(rules.amplitude_floor_n, rules.amplitude_rel * scale)
    g = float(np.polyfit(tc, np.log(np.maximum(amp, 1e-12)), 1)[0]) if k >= 3 else 0.0
    sat = float(np.mean((np.asarray(status, dtype=np.int64)[tail] & SATURATED_BIT) != 0)) if status is not None else 0.0
    peak = float(np.max(np.abs(e[tail])))
    out.update(osc_amplitude_n=a, osc_threshold_n=thr, envelope_growth_per_s=g, tail_saturation_fraction=sat, peak_error_n=peak)
    if diverged_at_s is not None:
        label = UNSTABLE
    elif peak > rules.runaway_rel * max(scale, rules.amplitude_floor_n):
        label = UNSTABLE
    elif a <= thr:
        label = STABLE
    elif g > rules.growth_per_s:
        label = UNSTABLE
    elif sat > rules.saturation_fraction:
        label = UNSTABLE
    elif g < -rules.growth_per_s:
        label = STABLE
    else:
        label = OSCILLATING
    out["stability"] = label
    return out


# --------------------------------------------------------------------------
# Spec
# --------------------------------------------------------------------------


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
_DISTS = {"uniform", "loguniform", "choice", "integers"}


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


def load_spec(path: str | Path) -> SweepSpec:
    """Reads and checks a sweep spec; errors name the file and the key."""
    path = Path(path)
    src = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SweepSpecError(f"{src}: {e}") from None
    bad = set(raw) - _TOP_KEYS
    if bad:
        raise SweepSpecError(f"{src}: unknown top-level key(s) {sorted(bad)}; expected some of {sorted(_TOP_KEYS)}")
    name = raw.get("name") or path.stem
    controllers = raw.get("controllers") or {"default": {}}
    if not isinstance(controllers, dict):
        raise SweepSpecError(f"{src}: `controllers` must be a table of tables")
    maps_raw = list(raw.get("map", []))
    if "base" in raw:
        maps_raw.insert(0, {k: raw[k] for k in ("base", "overrides", "grid", "random", "axes") if k in raw} | {"name": name})
    if not maps_raw:
        raise SweepSpecError(f"{src}: no map: give `base` and `grid`/`random`, or [[map]] tables")
    maps = []
    for i, m in enumerate(maps_raw):
        where = f"{src}: `map[{i}]`"
        bad = set(m) - _MAP_KEYS
        if bad:
            raise SweepSpecError(f"{where}: unknown key(s) {sorted(bad)}; expected some of {sorted(_MAP_KEYS)}")
        if "base" not in m:
            raise SweepSpecError(f"{where}: `base` (a scenario file) is required")
        base = (path.parent / m["base"]).resolve()
        grid = _flatten(m.get("grid", {}))
        for k, v in grid.items():
            if not isinstance(v, list) or not v:
                raise SweepSpecError(f"{where}.grid.{k}: must be a non-empty list of values")
        rnd = dict(m.get("random", {}))
        n_rand = int(rnd.pop("samples", 0))
        seed_rand = int(rnd.pop("seed", 0))
        for k, v in rnd.items():
            if not isinstance(v, dict) or not (set(v) - {"quantum"}) <= _DISTS or len(set(v) & _DISTS) != 1:
                raise SweepSpecError(f"{where}.random.{k}: must be one of {{uniform|loguniform|integers = [lo, hi]}} or {{choice = [...]}}, optionally with quantum")
        if rnd and n_rand <= 0:
            raise SweepSpecError(f"{where}.random.samples: must be > 0 when random keys are given")
        if not grid and not rnd:
            grid = {}
        if not all(isinstance(p, dict) for p in m.get("points", [])):
            raise SweepSpecError(f"{where}.points: must be a list of tables")
        points = [_flatten(p) for p in m.get("points", [])]
        cov = m.get("controller_overrides", {})
        if not isinstance(cov, dict) or not all(isinstance(v, dict) for v in cov.values()):
            raise SweepSpecError(f"{where}.controller_overrides: must be a table of tables, one per controller")
        ctrl = tuple(m.get("controllers", controllers.keys()))
        for c in list(ctrl) + list(cov):
            if c not in controllers:
                raise SweepSpecError(f"{where}.controllers: unknown controller {c!r}; defined: {sorted(controllers)}")
        axes = tuple(m.get("axes", list(grid)[:2] or list(rnd)[:2]))
        maps.append(MapSpec(name=m.get("name", f"map{i}"), base=base, overrides=_flatten(m.get("overrides", {})), grid=grid, random=rnd, random_samples=n_rand, random_seed=seed_rand, axes=axes, controllers=ctrl, points=points, controller_overrides=cov))
    names = [m.name for m in maps]
    if len(set(names)) != len(names):
        raise SweepSpecError(f"{src}: map names must be unique, got {names}")
    rules = Rules.from_mapping(raw.get("classify", {}), f"{src}: classify")
    study = raw.get("study")
    if study is not None:
        bad = set(study) - {"delay", "passive", "baseline", "nominal_map", "nominal", "nominals"}
        if bad:
            raise SweepSpecError(f"{src}: `study`: unknown key(s) {sorted(bad)}; expected some of delay, passive, baseline, nominal_map, nominal, nominals")
    return SweepSpec(name=name, source=src, description=raw.get("description", ""), defaults=_flatten(raw.get("defaults", {})), controllers=controllers, maps=maps, rules=rules, study=study, chunk_size=int(raw.get("chunk_size", 0)))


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
    """Validates every (map, controller) scenario up front, so a typo fails
    before any simulation, naming the key."""
    groups = []
    for m in spec.maps:
        base = load_scenario(m.base)
        if spec.defaults:
            base = base.with_overrides(spec.defaults)
        pts = _points(m)
        for c in m.controllers:
            try:
                sc = _controller_overrides(base, spec.controllers[c])
                if m.overrides:
                    sc = sc.with_overrides(m.overrides)
                if c in m.controller_overrides:
                    # this map's own tuning of this controller (e.g. per rig)
                    sc = _controller_overrides(sc, m.controller_overrides[c])
                # every swept key must exist for this controller
                if pts and pts[0]:
                    sc.with_overrides(pts[0])
            except _fluidamp.ScenarioError as e:
                raise SweepSpecError(f"{spec.source}: map {m.name!r}, controller {c!r}: {e}") from None
            groups.append(Group(m.name, c, sc.data, f"{spec.source}:{m.name}:{c}", pts))
    return groups


# --------------------------------------------------------------------------
# Running samples (this part runs on the workers)
# --------------------------------------------------------------------------


def run_sample(scenario: dict, source: str, params: Mapping, rules: Rules = Rules()) -> dict:
    """One simulation → one row (without the sample bookkeeping columns).

    Deterministic in (scenario, params): the scenario's ``seed`` drives the
    sensor noise, so a row is reproduced by running it again.
    """
    sc = Scenario(scenario, source).with_overrides(params) if params else Scenario(scenario, source)
    cols, summary_json = _fluidamp.run_scenario(sc.to_json(), "json", source)
    s = json.loads(summary_json)
    row = {"seed": sc.data["seed"]}
    row.update({k: s[k] for k in SUMMARY_KEYS})
    f_a = np.asarray(cols["f_a"])
    ref = np.asarray(cols["rho_f_h"])
    row.update(classify(np.asarray(cols["t"]), f_a - ref, rho_f_h=ref, status=np.asarray(cols["status"]), diverged_at_s=s["diverged_at_s"], rules=rules))
    return row


def run_chunk(scenario: dict, source: str, items: list, rules: Rules) -> list[dict]:
    """Runs samples ``items = [(sample_id, params), ...]`` of one group.

    A sample whose parameters are rejected or whose run raises becomes a
    row with ``error`` set; it never takes the rest of the chunk with it.
    """
    rows = []
    for sid, params in items:
        t0 = time.perf_counter()
        try:
            row = run_sample(scenario, source, params, rules)
            row["error"] = None
        except Exception as e:  # noqa: BLE001 - reported per sample, not raised
            row = {"error": f"{type(e).__name__}: {e}"}
        row["sample"] = sid
        row["run_s"] = time.perf_counter() - t0
        rows.append(row)
    return rows


# --------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------


@dataclass
class SweepResult:
    """What a sweep produced.

    Attributes
    ----------
    rows : pandas.DataFrame
        One row per finished sample (``rows.parquet`` / ``rows.csv``).
    failed : pandas.DataFrame
        Samples without a result row: ``sample``, ``map``, ``controller``,
        the parameters and ``reason`` (``failed.csv``).
    info : dict
        ``sweep.json``: counts, timings, ``runs_per_s``, workers.
    study : dict or None
        ``study.json`` when the spec has a ``[study]`` table.
    out : Path
    """

    rows: Any
    failed: Any
    info: dict
    study: dict | None
    out: Path


def samples(spec: SweepSpec, groups: list[Group] | None = None) -> list[dict]:
    """Every sample of the spec: ``sample`` id, map, controller, parameters."""
    groups = prepare(spec) if groups is None else groups
    out = []
    for g in groups:
        for p in g.points:
            out.append({"sample": len(out), "map": g.map, "controller": g.controller, "params": p})
    return out


def _chunks(groups: list[Group], chunk_size: int) -> list[tuple[int, list]]:
    """(group index, [(sample id, params), ...]) in submission order."""
    out = []
    sid = 0
    for gi, g in enumerate(groups):
        items = []
        for p in g.points:
            items.append((sid, p))
            sid += 1
            if len(items) == chunk_size:
                out.append((gi, items))
                items = []
        if items:
            out.append((gi, items))
    return out


def _auto_chunk(n: int, workers: int) -> int:
    # ≈ 8 chunks per worker for load balance, at most 64 samples (≈ 1 s)
    # so a lost worker costs little and the progress bar moves.
    return int(max(1, min(64, math.ceil(n / (8 * max(1, workers))))))


def _client(workers: int | None, scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="30s"), None
    import logging

    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_sweep(
    spec: str | Path | SweepSpec,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool | Callable[[int, int], None] = False,
    plots: bool = True,
) -> SweepResult:
    """Runs a sweep on Dask and writes its files under ``out``.

    Parameters
    ----------
    spec : path or SweepSpec
    out : path
        Output folder: ``rows.parquet``, ``rows.csv``, ``failed.csv``,
        ``sweep.json``, ``<map>_<controller>.png`` heatmaps, and with a
        ``[study]`` table ``study.json`` and ``max_stable_delay.png``.
    workers : int, optional
        Size of the local cluster (default: one per CPU). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler, e.g. ``tcp://10.0.0.5:8786``;
        its workers need fluidamp installed.
    progress : bool or callable
        True for a progress bar on the terminal; a callable gets (done, total).
    """
    import pandas as pd
    from dask.distributed import as_completed

    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    groups = prepare(spec)
    all_samples = samples(spec, groups)
    n = len(all_samples)
    client, cluster = _client(workers, scheduler)
    partial = out / "rows.partial.jsonl"
    failed_path = out / "failed.partial.jsonl"
    rows: list[dict] = []
    failed: list[dict] = []
    try:
        n_workers = len(client.scheduler_info(n_workers=-1)["workers"]) if scheduler else (workers or os.cpu_count() or 1)
        chunk = spec.chunk_size or _auto_chunk(n, n_workers)
        chunks = _chunks(groups, chunk)
        # the scenario of each group is sent once, not with every chunk
        # (a list: scattering a dict would scatter its values under their own keys)
        scen = {gi: client.scatter([groups[gi].scenario], broadcast=True)[0] for gi in {gi for gi, _ in chunks}}
        t0 = time.perf_counter()
        futs = {}
        for gi, items in chunks:
            f = client.submit(run_chunk, scen[gi], groups[gi].source, items, spec.rules, pure=False)
            futs[f] = (gi, items)
        bar = _Progress(n, progress)
        with open(partial, "w") as fp, open(failed_path, "w") as ff, bar:
            for f in as_completed(futs):
                gi, items = futs.pop(f)
                g = groups[gi]
                try:
                    res = f.result()
                except Exception as e:  # noqa: BLE001 - a lost worker or a crash: the chunk's samples failed
                    reason = f"{type(e).__name__}: {e}"
                    for sid, p in items:
                        rec = {"sample": sid, "map": g.map, "controller": g.controller, **p, "reason": reason}
                        failed.append(rec)
                        ff.write(json.dumps(rec, default=_json_default) + "\n")
                    ff.flush()
                    bar.advance(len(items))
                    continue
                for (sid, p), r in zip(items, res):
                    row = {"sample": sid, "map": g.map, "controller": g.controller, **p, **{k: v for k, v in r.items() if k != "sample"}}
                    if row.get("error"):
                        rec = {"sample": sid, "map": g.map, "controller": g.controller, **p, "reason": row["error"]}
                        failed.append(rec)
                        ff.write(json.dumps(rec, default=_json_default) + "\n")
                    else:
                        row.pop("error", None)
                        rows.append(row)
                        fp.write(json.dumps(row, default=_json_default) + "\n")
                fp.flush()
                ff.flush()
                bar.advance(len(items))
        elapsed = time.perf_counter() - t0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()

    df = pd.DataFrame(rows).sort_values("sample").reset_index(drop=True) if rows else pd.DataFrame()
    fdf = pd.DataFrame(failed).sort_values("sample").reset_index(drop=True) if failed else pd.DataFrame(columns=["sample", "map", "controller", "reason"])
    _write_table(df, out / "rows")
    fdf.to_csv(out / "failed.csv", index=False)
    info = {
        "spec": spec.source,
        "name": spec.name,
        "samples": n,
        "rows": len(df),
        "failed": len(fdf),
        "failed_samples": [int(s) for s in fdf["sample"]] if len(fdf) else [],
        "workers": n_workers,
        "scheduler": scheduler,
        "chunk_size": chunk,
        "elapsed_s": elapsed,
        "runs_per_s": len(df) / elapsed if elapsed > 0 else math.nan,
        "sim_seconds_per_run": float(np.mean([g.scenario["duration"] for g in groups])),
    }
    (out / "sweep.json").write_text(json.dumps(info, indent=2, default=_json_default) + "\n")
    partial.unlink(missing_ok=True)
    failed_path.unlink(missing_ok=True)
    study = None
    if spec.study is not None and len(df):
        from fluidamp import study as study_mod

        study = study_mod.delay_study(spec, df, info)
        (out / "study.json").write_text(json.dumps(study, indent=2, default=_json_default) + "\n")
    if plots and len(df):
        from fluidamp.sweep_plots import plot_delay_study, plot_sweep_maps

        plot_sweep_maps(spec, df, out)
        if study is not None:
            plot_delay_study(study, out / "max_stable_delay.png")
    return SweepResult(df, fdf, info, study, out)


def _write_table(df, stem: Path) -> None:
    df.to_parquet(stem.with_suffix(".parquet"), index=False)
    df.to_csv(stem.with_suffix(".csv"), index=False, float_format="%.9g")


def _json_default(x):
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


class _Progress:
    """A rich progress bar (typer brings rich), or a callback, or nothing."""

    def __init__(self, total: int, how):
        self.total, self.done, self.how, self.bar = total, 0, how, None

    def __enter__(self):
        if self.how is True:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]} runs/s"), TimeElapsedColumn(), TimeRemainingColumn(), transient=False)
            self.bar.__enter__()
            self.task = self.bar.add_task("sweep", total=self.total, rate="-")
            self.t0 = time.perf_counter()
        return self

    def advance(self, k: int) -> None:
        self.done += k
        if self.bar is not None:
            rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
            self.bar.update(self.task, advance=k, rate=f"{rate:.0f}")
        elif callable(self.how):
            self.how(self.done, self.total)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)
        return False


def rerun_row(spec: str | Path | SweepSpec, row: Mapping) -> dict:
    """Runs one row's sample again from its (map, controller, parameters,
    seed) and returns the fresh row: the figures match the stored ones
    (except ``wall_time_s``)."""
    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    groups = {(g.map, g.controller): g for g in prepare(spec)}
    g = groups[(row["map"], row["controller"])]
    keys = list(g.points[0]) if g.points else []
    params = {k: _plain(row[k]) for k in keys}
    params["seed"] = int(row["seed"])
    return run_sample(g.scenario, g.source, params, spec.rules)


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v

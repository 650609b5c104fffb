"""Delay-margin study: the maximum stable loop delay per controller, from
the rows of a sweep whose maps have the loop delay as an axis.

A spec's ``[study]`` table (docs/sweeps.md)::

    [study]
    delay = "sensors.loop_delay"        # the delay key
    passive = "coordination"            # controller names in [controllers]
    baseline = "force_tracking"
    nominal_map = "rho"                 # map and point of the headline figure
    nominal = { "controller.rho" = 3.0 }
    # optional further headline points, e.g. another rig:
    nominals.pneumatic = { map = "pneumatic_rho", point = { "controller.rho" = 5.0 } }

For each map with the delay in its grid, each controller and each value of
the map's other axis, the delays are sorted and

* ``max_stable_delay_s`` is the largest grid delay d such that every grid
  delay ≤ d is classified stable for every seed and every other parameter
  (conservative: a stable island above a failure does not count); None if
  the smallest delay already fails;
* ``max_stable_passive_delay_s`` the same with "stable and passive";
* ``first_unstable_delay_s`` the smallest delay that fails (None if none).

``delay_margin_ratio`` is the passive controller's ``max_stable_delay_s``
over the baseline's at the nominal point; None (with a note) when it is
undefined (baseline unstable at every delay tried, or stable at zero only).
Each ``nominals.<label>`` point gets the same figures under
``study.json["nominals"][label]``. With the classification columns in the
rows, each point also gets ``oscillation_by_delay``: per controller, the
worst sustained oscillation over the seeds at each grid delay and the
threshold it was judged against, so a margin that sits on a threshold shows
as one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from fluidamp.errors import SweepSpecError
from fluidamp.sweep.classify import STABLE
from fluidamp.sweep.spec import SweepSpec


def _margins(sub, delay: str) -> dict:
    ok_by_d = sub.groupby(delay).apply(lambda g: bool((g["stability"] == STABLE).all()), include_groups=False).sort_index()
    okp_by_d = sub.groupby(delay).apply(lambda g: bool(((g["stability"] == STABLE) & g["passive"].astype(bool)).all()), include_groups=False).sort_index()

    def last_ok(s):
        best = None
        for d, ok in s.items():
            if not ok:
                break
            best = float(d)
        return best

    first_bad = next((float(d) for d, ok in ok_by_d.items() if not ok), None)
    return {"max_stable_delay_s": last_ok(ok_by_d), "max_stable_passive_delay_s": last_ok(okp_by_d), "first_unstable_delay_s": first_bad}


def delay_study(spec: SweepSpec, rows, info: dict) -> dict:
    """study.json from a finished sweep's rows (see the module doc); the
    spec's ``[study]`` table was checked by :func:`fluidamp.sweep.load_spec`."""
    st: dict[str, Any] = dict(spec.study or {})
    delay = st.get("delay", "sensors.loop_delay")
    passive = st.get("passive", "coordination")
    baseline = st.get("baseline", "force_tracking")
    curves: dict[str, Any] = {}
    for m in spec.maps:
        if delay not in m.grid:
            continue
        rm = rows[rows["map"] == m.name]
        others = [a for a in m.axes if a != delay]
        y = others[0] if others else None
        ys = sorted(rm[y].unique()) if y else [None]
        cur: dict[str, Any] = {"axis": y, "values": [_plain(v) for v in ys], "delays_s": sorted(float(d) for d in rm[delay].unique())}
        for c in m.controllers:
            rc = rm[rm["controller"] == c]
            per = {"max_stable_delay_s": [], "max_stable_passive_delay_s": [], "first_unstable_delay_s": []}
            for v in ys:
                sub = rc if y is None else rc[rc[y] == v]
                r = _margins(sub, delay) if len(sub) else dict.fromkeys(per)
                for k in per:
                    per[k].append(r[k])
            cur[c] = per
        curves[m.name] = cur
    out: dict[str, Any] = {
        "delay_key": delay,
        "passive_controller": passive,
        "baseline_controller": baseline,
        "runs": int(info["rows"]),
        "failed": int(info["failed"]),
        "elapsed_s": info["elapsed_s"],
        "runs_per_s": info["runs_per_s"],
        "workers": info["workers"],
        "curves": curves,
    }
    nm = st.get("nominal_map") or next(iter(curves), None)
    out.update(_nominal(spec, rows, curves, nm, dict(st.get("nominal", {})), delay, passive, baseline, "study"))
    # the spec's [study] table was checked by load_spec
    out["nominals"] = {}
    for label, e in st.get("nominals", {}).items():
        out["nominals"][label] = _nominal(spec, rows, curves, e["map"], dict(e.get("point", {})), delay, passive, baseline, f"study.nominals.{label}")
    return out


def _nominal(spec, rows, curves, nm, nominal, delay, passive, baseline, where) -> dict:
    """Margins of both controllers at one point of one map, and their ratio."""
    if nm not in curves:
        raise SweepSpecError(f"{spec.source}: {where}: map {nm!r} is not a map with {delay!r} in its grid")
    rm = rows[rows["map"] == nm]
    for k, v in nominal.items():
        if k not in rm:
            raise SweepSpecError(f"{spec.source}: {where}: {k!r} is not a parameter of map {nm!r}")
        rm = rm[np.isclose(rm[k].astype(float), float(v))]
    per_c = {c: _margins(rm[rm["controller"] == c], delay) for c in (passive, baseline) if len(rm[rm["controller"] == c])}
    out: dict[str, Any] = {"nominal": {"map": nm, **nominal}}
    out["delay_grid_s"] = sorted(float(d) for d in rm[delay].unique())
    out["max_stable_delay_s"] = {c: r["max_stable_delay_s"] for c, r in per_c.items()}
    out["max_stable_passive_delay_s"] = {c: r["max_stable_passive_delay_s"] for c, r in per_c.items()}
    out["first_unstable_delay_s"] = {c: r["first_unstable_delay_s"] for c, r in per_c.items()}
    a = out["max_stable_delay_s"].get(passive)
    b = out["max_stable_delay_s"].get(baseline)
    if a is None and b is None:
        ratio, note = None, "both controllers fail at the smallest delay tried"
    elif b is None:
        ratio, note = None, f"{baseline} fails at the smallest delay tried; {passive} is stable up to {a:g} s"
    elif a is None:
        ratio, note = 0.0, f"{passive} fails at the smallest delay tried; {baseline} is stable up to {b:g} s"
    elif b == 0.0:
        ratio, note = (None if a > 0 else math.nan), f"{baseline} is stable at zero delay only"
    else:
        ratio, note = a / b, f"max stable delay {passive} {a:g} s / {baseline} {b:g} s"
    if ratio is not None and not math.isfinite(ratio):
        ratio = None
    out["delay_margin_ratio"] = ratio
    out["delay_margin_note"] = note
    fa = out["first_unstable_delay_s"].get(passive)
    fb = out["first_unstable_delay_s"].get(baseline)
    out["first_unstable_delay_ratio"] = (fa / fb) if (fa is not None and fb) else None
    # The classes hide how close each delay is to a rule's threshold: the
    # worst sustained oscillation over the seeds at each grid delay, and the
    # threshold it was judged against, show it.
    if "osc_amplitude_n" in rm and "osc_threshold_n" in rm:
        amp: dict[str, Any] = {}
        for c in per_c:
            g = rm[rm["controller"] == c].groupby(delay)
            worst = g["osc_amplitude_n"].max()
            thr = g["osc_threshold_n"].min()
            amp[c] = {"osc_amplitude_n": [_finite(worst.get(d)) for d in out["delay_grid_s"]],
                      "osc_threshold_n": [_finite(thr.get(d)) for d in out["delay_grid_s"]]}
        out["oscillation_by_delay"] = amp
    return out


def _finite(v):
    """A float for JSON, None where there is none (a missing or NaN value)."""
    return float(v) if v is not None and np.isfinite(v) else None


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v

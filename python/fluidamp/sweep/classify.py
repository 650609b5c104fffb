"""Classification of one sweep run from its trace: stable, oscillating or
unstable (rules in :class:`Rules`, docs/sweeps.md "Classification")."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np

from fluidamp.errors import SweepSpecError

#: Classification labels.
STABLE, OSCILLATING, UNSTABLE = "stable", "oscillating", "unstable"
_SEVERITY = {STABLE: 0, OSCILLATING: 1, UNSTABLE: 2}

SATURATED_BIT = 1  # control::status::SATURATED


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

    *Impacts* (with ``contact`` given): the rows within ``impact_s`` of a
    wall contact that begins after at least ``impact_quiet_s`` without one
    are the loop's ring-down from an impulse of the environment and are
    left out of the windows and of the peak; what rings on past it, chatter
    in contact and re-striking bounces are judged. ``impact_s = 0`` turns
    it off.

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
    impact_s: float = 0.1
    impact_quiet_s: float = 0.2

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any], source: str = "spec") -> "Rules":
        """The rules of a spec's ``[classify]`` table; ``source`` (the file) names it in errors."""
        if not isinstance(m, Mapping):
            raise SweepSpecError(f"{source}: `classify`: must be a table of rule values")
        known = {f.name for f in fields(cls)}
        bad = set(m) - known
        if bad:
            raise SweepSpecError(f"{source}: `classify`: unknown key(s) {sorted(bad)}; expected some of {sorted(known)}")
        out = {}
        for k, v in m.items():
            lo, hi, closed = _RULE_RANGES[k]
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and (v >= lo if closed else v > lo) and v <= hi
            if not ok:
                rng = f"{'>=' if closed else '>'} {lo:g}" + (f" and <= {hi:g}" if hi < math.inf else "")
                raise SweepSpecError(f"{source}: `classify.{k}`: must be a number {rng}, got {v!r}")
            out[k] = float(v)
        return cls(**out)


#: Allowed values of each rule: (lower bound, upper bound, lower bound included).
_RULE_RANGES = {
    "detrend_s": (0.0, math.inf, False), "tail_s": (0.0, math.inf, False), "window_s": (0.0, math.inf, False),
    "amplitude_floor_n": (0.0, math.inf, True), "amplitude_rel": (0.0, math.inf, True), "growth_per_s": (0.0, math.inf, True),
    "saturation_fraction": (0.0, 1.0, True), "runaway_rel": (0.0, math.inf, False),
    "impact_s": (0.0, math.inf, True), "impact_quiet_s": (0.0, math.inf, True),
}


def classify(
    t: np.ndarray,
    f_err: np.ndarray,
    *,
    rho_f_h: np.ndarray | None = None,
    status: np.ndarray | None = None,
    contact: np.ndarray | None = None,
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
    contact : array, optional
        Per sample, whether a wall touches the tool (a run's ``f_wall`` ≠ 0:
        :func:`contact_of`); without it no impact is excused.
    diverged_at_s : float, optional
        Time the runner flagged divergence, or None.

    Returns
    -------
    dict
        ``stability`` (stable / oscillating / unstable), ``osc_amplitude_n``
        (A, the largest window's), ``osc_threshold_n`` (A*), ``envelope_growth_per_s`` (g),
        ``tail_saturation_fraction``, ``peak_error_n`` (max |e| in the tail
        outside impacts and faults), ``impacts``, ``impact_peak_error_n`` and
        ``fault_excused_s`` (tail time left out for faults and their recovery).

    Examples
    --------
    >>> t = np.arange(0, 2, 1e-3)
    >>> classify(t, 300 * np.exp(2 * t) * np.sin(2 * np.pi * 96 * t))["stability"]
    'unstable'
    """
    # One rule for a run's summary and a sweep's row: the Rust classifier
    # (fluidamp-sim stability.rs) through the extension.
    from fluidamp import _fluidamp

    t = np.asarray(t, dtype=float)
    e = np.asarray(f_err, dtype=float)
    r = np.asarray(rho_f_h, dtype=float) if rho_f_h is not None else np.zeros_like(e)
    st = None if status is None else [int(x) for x in np.asarray(status, dtype=np.int64)]
    ct = None if contact is None else [bool(x) for x in np.asarray(contact)]
    t0 = float(t[0]) if t.size else 0.0
    return _verdict(json.loads(_fluidamp.stability_verdict(t.tolist(), e.tolist(), r.tolist(), st, ct, diverged_at_s is not None, t0, _rules_json(rules))))


def classify_run(cols: Mapping[str, Any], axes: list[str], *, t_start: float, diverged_at_s: float | None = None,
                 rules: Rules = Rules()) -> dict:
    """Classifies a run from its columns (as ``run_scenario`` returns them)
    by the rule of its own summary (fluidamp-sim summary.rs
    ``column_verdicts``), under ``rules``: each axis' force error (``f_a`` −
    ``rho_f_h`` on one axis, ``tau_a_NAME`` − ``rho_f_h_NAME`` on several,
    ``axes`` their names as the summary lists them), its wall contacts and
    status bits, judged from ``t_start`` [s] when ``rules.tail_s`` is 0. The
    run's verdict is its worst axis'; returns it as :func:`classify` does."""
    from fluidamp import _fluidamp

    v = json.loads(_fluidamp.stability_verdict_columns(_arrays(cols), list(axes), diverged_at_s is not None, float(t_start), _rules_json(rules)))
    return _verdict(v["run"])


def _rules_json(rules: Rules) -> str:
    """The rules as the extension reads them (stability.rs `Rules`)."""
    return json.dumps({f.name: getattr(rules, f.name) for f in fields(rules)})


def _arrays(cols: Mapping[str, Any]) -> dict:
    """A run's columns as the contiguous float arrays the extension takes."""
    return {k: np.ascontiguousarray(v, dtype=float) for k, v in cols.items()}


def _verdict(v: dict) -> dict:
    """The Rust verdict's JSON as the row's classification columns."""
    v["stability"] = str(v["stability"]).lower()
    return {k: (math.nan if v.get(k) is None else v[k]) if k != "stability" else v[k]
            for k in ("stability", "osc_amplitude_n", "osc_threshold_n", "envelope_growth_per_s", "tail_saturation_fraction", "peak_error_n",
                      "impacts", "impact_peak_error_n", "fault_excused_s")}


def contact_of(cols: Mapping[str, Any]) -> np.ndarray:
    """Per row of a run's columns, whether a wall touches the tool: any
    ``f_wall`` column (``f_wall_x``, ``f_wall_y`` on the arm) non-zero, the
    rule of the runs' own verdicts (fluidamp-sim trace.rs, through the extension)."""
    from fluidamp import _fluidamp

    return np.asarray(_fluidamp.trace_contact(_arrays(cols)), dtype=bool)

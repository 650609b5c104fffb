"""Sampled-data stability: eigenvalues of the linearised loop against m_v,
gains and T_s, and the same question asked of the nonlinear simulator.

A scenario is *stable* here when its loop is stable in every load case it
contains (:func:`load_cases`): free motion, with its payloads attached, in
contact with its walls. Predicted: every closed-loop eigenvalue inside the
unit circle. Simulated (:func:`simulated_probe`): the scenario's rig at
rest, pushed by a small step of the operator's intended position, with
sensor noise, quantisation and Coulomb friction off so that the run is the
small-signal experiment the linearisation describes; the envelope of
F_a − ρF_h must shrink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fluidamp.analysis.linear import linearise, mode_margins

#: m_v candidates [kg] for the smallest-stable searches (roughly 1-2-3-5 per decade).
M_V_CANDIDATES = (0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0)


def _data(scenario):
    return scenario.data if hasattr(scenario, "data") else scenario


def load_cases(scenario) -> list[dict]:
    """The operating conditions a scenario puts its loop in."""
    d = _data(scenario)
    cases = [{"label": "free"}]
    if d.get("payload"):
        cases.append({"label": "payload", "payload": True})
    if d.get("wall") and d["human"]["kind"] == "impedance":
        cases.append({"label": "contact", "contact": True})
    return cases


def with_overrides(scenario, overrides: dict | None):
    if not overrides:
        return scenario
    return scenario.with_overrides(overrides)


def predicted(scenario, overrides: dict | None = None, cases: list[dict] | None = None,
              valve_gains: tuple = ("model",)) -> dict:
    """Worst case over the load cases (and over ``valve_gains``, see
    :func:`fluidamp.analysis.linear.plant_model`) of the linearised loop's
    margins: max spectral radius, min damping ratio, and per-case results."""
    sc = with_overrides(scenario, overrides)
    cases = load_cases(sc) if cases is None else cases
    per = {}
    for c in cases:
        kw = {k: v for k, v in c.items() if k != "label"}
        for vg in valve_gains:
            label = c["label"] if len(valve_gains) == 1 else f"{c['label']}, valve gain {vg}"
            per[label] = linearise(sc, valve_gain=vg, **kw).margins()
    return {
        "stable": all(m["stable"] for m in per.values()),
        "spectral_radius": max(m["spectral_radius"] for m in per.values()),
        "min_damping": min(m["min_damping"] for m in per.values()),
        "max_growth_rate": max(-m["min_decay_rate"] for m in per.values()),
        "cases": per,
    }


# ------------------------------------------------------------------ simulation
def probe_scenario(scenario, case: dict, *, duration: float = 1.5, step: float = 1e-5):
    """The small-signal experiment for one load case (see module docstring)."""
    d = _data(scenario)
    ov = {
        "duration": duration,
        "sensors.x_p.quantum": 0.0,
        "sensors.f_a.noise_std": 0.0,
        "sensors.f_h.noise_std": 0.0,
        "sensors.pressure.noise_std": 0.0,
        "plant.friction.coulomb": 0.0,
        "sim.record_rate_hz": 1.0 / d["sim"]["step"],
        "payload": [],
    }
    if case.get("payload"):
        ov["payload"] = [{"mass": sum(p["mass"] for p in d["payload"]), "attach": 0.0, "detach": duration + 1.0}]
    if d["human"]["kind"] != "impedance":
        raise ValueError("the simulated probe needs an impedance operator")
    m = d["human"]["motion"]
    if case.get("contact"):
        # walk the hand into the wall over 0.3 s and hold: the arrival is the kick
        target = m["offset"] + m["ramp_delta"]
        motion = {"offset": m["offset"], "ramp_delta": target - m["offset"], "ramp_start": 0.0, "ramp_end": 0.3}
    else:
        ov["wall"] = []
        motion = {"offset": m["offset"], "ramp_delta": step, "ramp_start": 0.01, "ramp_end": 0.011}
    ov["human.motion"] = motion
    return scenario.with_overrides(ov)


@dataclass
class ProbeResult:
    stable: bool
    growth_rate: float  # envelope growth of F_a − ρF_h [1/s] (negative: decaying)
    amplitude_kick: float  # peak |F_a − ρF_h| just after the kick [N]
    amplitude_start: float  # [N], at the start of the growth window
    amplitude_end: float  # [N], over the last 0.1 s
    diverged: bool


def _envelope_growth(t, e, t_a, t_b, win=0.1):
    def amp(t0):
        m = (t >= t0) & (t < t0 + win)
        seg = e[m]
        return float(np.max(np.abs(seg - np.mean(seg)))) if seg.size else math.nan

    a1, a2 = amp(t_a), amp(t_b - win)
    g = math.log(max(a2, 1e-300) / max(a1, 1e-300)) / (t_b - win - t_a)
    return g, a1, a2


def simulated_probe(scenario, case: dict | None = None, *, duration: float = 1.5) -> ProbeResult:
    """Runs :func:`probe_scenario` and measures the envelope growth rate of
    F_a − ρF_h between [t0, t0 + 0.1 s] and the last 0.1 s (t0 = 0.2 s
    free, 0.5 s after the walk into a wall)."""
    import fluidamp

    case = case or {"label": "free"}
    sc = probe_scenario(scenario, case, duration=duration)
    res = fluidamp.simulate(sc, allow_divergence=True)
    tr = res.trace
    if res.summary["diverged_at_s"] is not None:
        return ProbeResult(False, math.inf, math.nan, math.nan, math.nan, True)
    t = tr["t"].to_numpy()
    e = (tr["f_a"] - tr["rho_f_h"]).to_numpy()
    t_kick, t0 = (0.3, 0.5) if case.get("contact") else (0.011, 0.2)
    k = (t >= t_kick) & (t < t_kick + 0.05)
    a_kick = float(np.max(np.abs(e[k])))
    g, a1, a2 = _envelope_growth(t, e, t0, t[-1])
    # A fast instability is already clipped (valve, anti-windup) to a limit
    # cycle by t0 and does not grow any more, but it is far larger than the
    # kick it came from: stable means decaying *and* below the kick response.
    sat = res.summary["valve_saturation_fraction"] > 0.01
    return ProbeResult(bool(g < 0 and a2 <= a_kick and not sat), g, a_kick, a1, a2, False)


def simulated(scenario, overrides: dict | None = None, cases: list[dict] | None = None, **kw) -> dict:
    sc = with_overrides(scenario, overrides)
    cases = load_cases(sc) if cases is None else cases
    per = {c["label"]: simulated_probe(sc, c, **kw) for c in cases}
    return {"stable": all(p.stable for p in per.values()), "max_growth_rate": max(p.growth_rate for p in per.values()), "cases": per}


# ----------------------------------------------------------------- searches
def smallest_stable_m_v(scenario, rate_hz: float, *, how: str = "predicted", candidates=M_V_CANDIDATES,
                        overrides: dict | None = None) -> dict:
    """Smallest m_v on the candidate grid for which the scenario is stable
    at ``rate_hz`` (other gains as in the file), by ``how`` = "predicted" or
    "simulated". Returns the value (None if none is) and every verdict, so
    that a non-monotonic boundary shows."""
    verdicts = {}
    for m_v in candidates:
        ov = dict(overrides or {})
        ov.update({"controller.rate_hz": float(rate_hz), "controller.m_v": float(m_v)})
        r = predicted(scenario, ov) if how == "predicted" else simulated(scenario, ov)
        verdicts[m_v] = r
    stable = [m for m in candidates if verdicts[m]["stable"]]
    first = stable[0] if stable else None
    # monotone above the first stable one?
    mono = first is not None and all(verdicts[m]["stable"] for m in candidates if m >= first)
    return {"m_v": first, "monotone": mono, "verdicts": verdicts}


def stability_map(scenario, x_key: str, x_values, y_key: str, y_values, *, overrides: dict | None = None,
                  cases: list[dict] | None = None) -> dict:
    """Worst-case spectral radius and min damping over a 2-D grid of
    scenario keys (dotted paths, e.g. controller.m_v and controller.rate_hz)."""
    x_values, y_values = list(x_values), list(y_values)
    rad = np.full((len(y_values), len(x_values)), np.nan)
    zeta = np.full_like(rad, np.nan)
    for i, yv in enumerate(y_values):
        for j, xv in enumerate(x_values):
            ov = dict(overrides or {})
            ov.update({x_key: float(xv), y_key: float(yv)})
            try:
                r = predicted(scenario, ov, cases)
            except Exception:  # a grid point the scenario rejects (e.g. a rate that is not a whole number of plant steps)
                continue
            rad[i, j] = r["spectral_radius"]
            zeta[i, j] = r["min_damping"]
    return {"x_key": x_key, "x": np.array(x_values), "y_key": y_key, "y": np.array(y_values), "spectral_radius": rad,
            "min_damping": zeta}


def plot_stability_map(maps, path=None, title: str = "", points=None):
    """One panel per map: the least damping ratio of the sampled loop's
    modes (colour), the stability boundary ζ = 0 (black) and ζ = 0.05
    (dashed). ``points``: optional list of (x, y, marker, label) per panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    if isinstance(maps, dict):
        maps = [maps]
    fig, axes = plt.subplots(1, len(maps), figsize=(5.2 * len(maps), 4.3), constrained_layout=True, squeeze=False)
    for k, (ax, m) in enumerate(zip(axes[0], maps)):
        z = np.clip(m["min_damping"], -0.1, 0.2)
        pc = ax.pcolormesh(m["x"], m["y"], z, shading="nearest", cmap="RdYlGn", norm=TwoSlopeNorm(0.0, -0.1, 0.2))
        ax.contour(m["x"], m["y"], m["min_damping"], levels=[0.0], colors="k", linewidths=1.4)
        ax.contour(m["x"], m["y"], m["min_damping"], levels=[0.05], colors="k", linewidths=0.8, linestyles="--")
        ax.set_xscale("log")
        if m["y_key"].endswith("rate_hz") or m["y_key"].endswith("k_f") or m["y_key"].endswith(".b"):
            ax.set_yscale("log")
        if m["y_key"].endswith("rate_hz"):
            ax.set_yticks(m["y"], [f"{v / 1000:.3g}k" for v in m["y"]])
            ax.minorticks_off()
        ax.set_xlabel(m["x_key"])
        ax.set_ylabel(m["y_key"])
        ax.set_title(m.get("title", ""), fontsize=9)
        if points and k < len(points):
            for x, y, mk, lab in points[k]:
                ax.plot(x, y, mk, ms=8, mec="k", label=lab)
            ax.legend(fontsize=7, loc="best")
        fig.colorbar(pc, ax=ax, label="least damping ratio ζ (< 0: unstable)")
    if title:
        fig.suptitle(title, fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig

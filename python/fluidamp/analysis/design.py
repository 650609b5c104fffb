"""``fluidamp design RIG.toml --rate HZ``: the smallest virtual inertia m_v
(and shape gains) that meets a stated stability margin at a sample rate.

A small m_v is what makes the tool feel light (F_a − F_d = −m_v ẍ_v, the
operator carries M_p + m_v), so the search walks the m_v candidates upwards
and stops at the first one for which some gain set on a grid around the
file's gains meets the margin:

    every mode of the sampled, linearised loop has damping ratio ζ ≥ ζ_min
    (s = ln z / T_s) in every load case of the rig (free, with its payloads,
    in contact with its walls), with the controller's valve gain and with
    the truth valve's direction-averaged gain at the rig's initial pressures.

Among the gain sets that meet it, the one with the largest least damping is
recommended. The recommendation is then written as a scenario file and
checked in the nonlinear simulator: the small-signal probe of
:mod:`fluidamp.analysis.stability` for every load case, and the full
scenario run (force error, ledger verdict). The next-smaller m_v candidate
is reported with its best gains and its own simulated probe, so the user
sees what one step lighter would do.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fluidamp.analysis import stability as st

DEFAULT_MARGIN = 0.05  # least damping ratio of any closed-loop mode

#: Gain grid, as factors on the file's gains (b, k_f, c_v); the lead is
#: tried as in the file and as the spool/ZOH/delay formula at the new rate.
B_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)
KF_FACTORS = (0.5, 1.0, 2.0)
CV_FACTORS = (1.0, 2.0)


def lead_formula(data: dict, rate_hz: float) -> float:
    """τ_c ≈ 2ζ_s/ω_s + loop delay + T_s/2 (coordination.rs, `lead`)."""
    v = data["plant"]["valve"]
    spool = 2 * v["spool_damping"] / (2 * math.pi * v["spool_bandwidth_hz"]) if v["spool_bandwidth_hz"] > 0 else 0.0
    return spool + data["sensors"]["loop_delay"] + 0.5 / rate_hz


def gain_candidates(data: dict, rate_hz: float) -> list[dict]:
    c = data["controller"]
    leads = [c["lead"]]
    if c["lead"] > 0:
        leads.append(round(lead_formula(data, rate_hz), 6))
    out = []
    for fb, fk, fc, lead in itertools.product(B_FACTORS, KF_FACTORS, CV_FACTORS, sorted(set(leads))):
        out.append({"controller.b": c["b"] * fb, "controller.k_f": c["k_f"] * fk, "controller.c_v": c["c_v"] * fc,
                    "controller.lead": lead})
    return out


@dataclass
class Candidate:
    m_v: float
    gains: dict | None  # best gain set (largest least damping)
    min_damping: float  # its least damping over the load cases
    meets: bool


@dataclass
class DesignResult:
    rate_hz: float
    margin: float
    recommended: Candidate | None
    next_smaller: Candidate | None
    searched: list = field(default_factory=list)
    scenario: object = None  # the recommended Scenario
    checks: dict = field(default_factory=dict)

    def overrides(self) -> dict:
        if self.recommended is None:
            return {}
        return {"controller.rate_hz": self.rate_hz, "controller.m_v": self.recommended.m_v, **self.recommended.gains}


def valve_gains(data: dict) -> tuple:
    """The truth valve's gain differs from the controller's γ_q by a few
    per cent, by flow direction and chamber pressures (docs/analysis.md §1):
    a truth-plant design must meet the margin with the model gain and with
    the direction-averaged gain at the rig's initial pressures."""
    return ("model", "mean") if data["plant"]["kind"] == "hydraulic" else ("model",)


def _distance(data: dict, g: dict) -> float:
    """How far a gain set is from the file's: sum of |log factor| (the
    file's gains are tuned for tracking; keep them where the margin allows)."""
    c = data["controller"]
    d = 0.0
    for k, v in g.items():
        ref = c[k.split(".")[-1]]
        d += abs(math.log(v / ref)) if ref > 0 and v > 0 else (0.0 if v == ref else 1.0)
    return d


def best_gains(scenario, rate_hz: float, m_v: float, margin: float) -> Candidate:
    """The gain set for this m_v: among those meeting the margin, the one
    nearest the file's gains; if none does, the one with the largest least
    damping (what the report shows for a failing candidate)."""
    meeting, best = [], None
    for g in gain_candidates(scenario.data, rate_hz):
        ov = {"controller.rate_hz": float(rate_hz), "controller.m_v": float(m_v), **g}
        r = st.predicted(scenario, ov, valve_gains=valve_gains(scenario.data))
        c = Candidate(m_v, g, r["min_damping"], r["min_damping"] >= margin and r["stable"])
        if c.meets:
            meeting.append(c)
        if best is None or c.min_damping > best.min_damping:
            best = c
    if meeting:
        return min(meeting, key=lambda c: (_distance(scenario.data, c.gains), -c.min_damping))
    return best


def design(scenario, rate_hz: float, *, margin: float = DEFAULT_MARGIN, candidates=st.M_V_CANDIDATES,
           check: bool = True) -> DesignResult:
    """Searches m_v upwards; see the module docstring."""
    rate_hz = float(rate_hz)
    scenario.with_overrides({"controller.rate_hz": rate_hz})  # a rate that is not a whole number of plant steps fails here
    res = DesignResult(rate_hz, margin, None, None)
    prev = None
    for m_v in candidates:
        cand = best_gains(scenario, rate_hz, m_v, margin)
        res.searched.append(cand)
        if cand.meets:
            res.recommended, res.next_smaller = cand, prev
            break
        prev = cand
    if res.recommended is not None:
        res.scenario = scenario.with_overrides(res.overrides())
        if check:
            res.checks = check_in_simulation(scenario, res)
    return res


def check_in_simulation(scenario, res: DesignResult) -> dict:
    """Small-signal probes of the recommendation and of the next-smaller
    candidate, and the full scenario run of the recommendation."""
    import fluidamp

    from fluidamp.analysis import passivity as pv

    out = {"recommended_probe": st.simulated(res.scenario)}
    lm = pv.port_model(res.scenario)
    out["human_port"] = pv.continuous_force_admittance(lm, "human", pv.frequency_grid(lm.ts, f_lo=0.1, n=600))
    if res.next_smaller is not None:
        ns = scenario.with_overrides({"controller.rate_hz": res.rate_hz, "controller.m_v": res.next_smaller.m_v,
                                      **res.next_smaller.gains})
        out["next_smaller_probe"] = st.simulated(ns)
    run = fluidamp.simulate(res.scenario, allow_divergence=True)
    out["run"] = {k: run.summary[k] for k in ("force_tracking_rms_ratio", "passive", "supply_energy_min_j", "diverged_at_s",
                                               "valve_saturation_fraction")}
    return out


def write_scenario(res: DesignResult, path: Path, source: str) -> Path:
    """The recommended scenario as TOML, with a header saying where it came from."""
    import tomli_w

    from fluidamp.output import atomic_write

    data = json.loads(json.dumps(res.scenario.data))
    # a scenario name is a folder name: "1e+06" would not be one
    data["name"] = f"{data['name']}_design_{res.rate_hz:g}hz".replace("+", "")
    r = res.recommended
    data["description"] = (f"fluidamp design {source} --rate {res.rate_hz:g}: smallest m_v with every mode of the sampled loop "
                           f"at damping >= {res.margin:g} in all load cases (least {r.min_damping:.3f})")
    head = (f"# Written by `fluidamp design {source} --rate {res.rate_hz:g} --margin {res.margin:g}`.\n"
            f"# m_v = {r.m_v:g} kg: the smallest candidate whose sampled, linearised loop keeps every mode at\n"
            f"# damping ratio >= {res.margin:g} (least: {r.min_damping:.3f}) free, with payloads and in contact (docs/analysis.md).\n")
    atomic_write(path, head + tomli_w.dumps(data))
    return path


def report(res: DesignResult) -> str:
    """Human-readable summary for the CLI."""
    lines = [f"rate {res.rate_hz:g} Hz, margin: every closed-loop mode damping ratio >= {res.margin:g} in every load case"]
    for c in res.searched:
        mark = "meets" if c.meets else "fails"
        lines.append(f"  m_v = {c.m_v:>6g} kg: best least damping {c.min_damping:+.4f} ({mark})")
    if res.recommended is None:
        lines.append("no candidate meets the margin: raise the rate, relax --margin, or widen the gain grid")
        return "\n".join(lines)
    r = res.recommended
    g = ", ".join(f"{k.split('.')[-1]} = {v:g}" for k, v in r.gains.items())
    lines.append(f"recommended: m_v = {r.m_v:g} kg, {g}")
    ch = res.checks
    if ch:
        p = ch["recommended_probe"]
        lines.append("simulated small-signal probe: " + ", ".join(
            f"{k} {'stable' if v.stable else 'NOT stable'} (envelope {v.growth_rate:+.2f} /s)" for k, v in p["cases"].items()))
        if "next_smaller_probe" in ch:
            q = ch["next_smaller_probe"]
            ns = res.next_smaller
            verdict = "unstable, as predicted" if not q["stable"] else (
                "stable in simulation but short of the margin" if ns.min_damping > 0 else "stable in simulation although predicted unstable")
            lines.append(f"next-smaller m_v = {ns.m_v:g} kg (best least damping {ns.min_damping:+.4f}): " + ", ".join(
                f"{k} {'stable' if v.stable else 'not stable'} ({v.growth_rate:+.2f} /s)" for k, v in q["cases"].items()) + f" -> {verdict}")
        else:
            lines.append("next-smaller m_v: none, the smallest candidate already meets the margin")
        hp = ch["human_port"]
        lines.append(f"human port (not part of the margin): min Re Y_h = {hp.min_re:.3g} m/(N s) at {hp.f_min_re:.3g} Hz, "
                     + ("positive real" if hp.passive else "not positive real: the operator can draw energy there (docs/analysis.md §2)"))
        run = ch["run"]
        lines.append(f"full scenario run: force error {run['force_tracking_rms_ratio']:.4f}, passive {run['passive']}, "
                     f"min ∫P_total {run['supply_energy_min_j']:.3g} J, valve saturated {run['valve_saturation_fraction']:.3f}"
                     + (f", DIVERGED at {run['diverged_at_s']:.3g} s" if run["diverged_at_s"] is not None else ""))
    return "\n".join(lines)

"""``fluidamp design RIG.toml --rate HZ``: the coordination controller for a
user's own rig, checked in simulation on the load cases of a human power
amplifier.

The rule (docs/theory.md §4.6) takes the rig's valve and loop from the file
— the spool's bandwidth and damping, the loop delay, the controller rate —
into the controller's valve model, which fixes the command plan and the
prediction horizon H. What is left to choose is how much of the plant's
acceleration the horizon's prediction uses (w: felt inertia K H²(1 − w)/2,
robust while the moving mass M stays above Π*(w)·K H², Π*(0) = 0.28,
Π*(1/3) = 0.26, Π*(2/3) = 0.38), the observer's bandwidth and the virtual
inertia. Candidates are tried in that order of preference, each on every
load case, first with the rig's default spool plan and, where none passes,
again with a gentler plan (GENTLE_OVERDRIVE):

* free motion with the file's operator;
* a payload attached and removed (the file's, else half the moving mass);
* a wall at the stiffnesses of ``walls`` (default 1e5, 1e6, 1e7 N/m), the
  file's wall position and damping if it has one;
* the operator at the stiffnesses of ``operators`` (default 500 and
  10 000 N/m, damping scaled with the square root);
* free motion with one plant step more loop delay than the controller's
  valve model knows (the margin a real rig's uncertain delay needs);
* on request (``end_stop``, one axis): the operator pressing the tool onto
  the cylinder's lower end stop, the hand 1 cm past it and ±2 cm at 1 Hz;
  it passes when the run is passive and stable and the virtual end stops
  hold the tool 1 mm or more short of the cylinder's stop (its force error
  does not count: held, the law does not amplify);

each judged passive (eq. 4) and stable (no sustained oscillation or growth,
fluidamp-sim stability.rs). The 2-DOF arm gets the same rule per actuator
(:func:`rule_arm`, :func:`load_cases_arm`). The recommendation is the passing candidate
with the least worst-case force error. When none passes, the report says
why in the rig's terms (Π against Π*, what rate, spool or delay would
bring it to REMEDY_PI; the
operator's amplified grip against the fluid spring) and the
best candidate found is returned, marked as not meeting the load cases.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import re
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fluidamp import _fluidamp
from fluidamp.scenario import Scenario

#: Robust mass ratio Π*(w) = M/(K H²) below which the delayed loop's
#: predictor meets the tool's hydraulic mode in its active band
#: (docs/theory.md §4.4; continuous-time limit of the implicit law).
PI_CRIT = {2 / 3: 0.380, 1 / 2: 0.314, 1 / 3: 0.265, 0.0: 0.278}

#: The amplified operator stiffness (1 + ρ)·k_h, relative to the fluid
#: spring's K, above which `why` names the grip (docs/results.md: the
#: pneumatic rig family's failures gather there).
OPERATOR_RATIO = 5.0

#: Accelerations shares tried, most tracking first.
ACCEL_WEIGHTS = (2 / 3, 1 / 3, 0.0)
#: Observer bandwidths tried, per unit of controller rate [rad/s per Hz].
OBSERVER_PER_RATE = (2.0, 4.0)
#: Crossovers of the encoder / fluid-spring position fusion tried [Hz] (0 = encoder only).
SPRING_FUSION_HZ = (5.0, 0.0)
#: Virtual inertias tried [kg].
VIRTUAL_MASSES = (0.2, 1.0)
#: Overdrive of the fallback spool plan: when no candidate passes with the
#: rig's default plan (overdrive up to 30, docs/theory.md §4.3), the rule
#: tries them all again with the shortest plan of two or more periods whose
#: first command is at most this multiple of its target opening. A plan
#: that overdrives a slow spool 20-fold at a fast rate saturates the valve
#: (±1) at a twentieth of full flow, and the prediction, which assumes the
#: plan is sent, is then wrong; a gentler plan costs a longer horizon.
GENTLE_OVERDRIVE = 4.0
#: Passivity observer/controller of every candidate, a safety net, not the
#: mechanism: damping and energy credit per kg of the moving mass [N·s/m/kg,
#: J/kg] (the damper's time constant M/c = 50 ms whatever the tool; 400 N·s/m
#: and 0.5 J on a 20 kg tool).
PO_DAMPING_PER_KG, PO_ENERGY_PER_KG = 20.0, 0.025

#: Time constant τ_E [s] with which the coordination stiffness k_E pulls the
#: coordination error back (docs/theory.md §3): k_E = c_E/τ_E, c_E = b +
#: K(1 − λ)/k_f the law's low-frequency coupling damper.
COORDINATION_TAU_S = 1.0

#: Virtual end stops on x_v (docs/theory.md §4.1), this share of the stroke
#: inside each of the cylinder's end stops [-]; on the arm, of each joint's
#: range inside its end stops (docs/theory.md §8).
STOP_MARGIN = 0.05
#: Time constant of the approach to a virtual end stop [s]: the virtual mass
#: slows down over its last v·τ (a cushion: 70 mm at 0.35 m/s, 20 mm at
#: 0.1 m/s) instead of stopping within one period, which strikes the fluid
#: spring with a kilonewton spike (docs/theory.md §4.1).
STOP_TAU_S = 0.2

DEFAULT_WALLS = (1e5, 1e6, 1e7)
DEFAULT_OPERATORS = (500.0, 10_000.0)


@dataclass
class CaseResult:
    """One load case's verdict."""

    name: str
    force_error: float
    force_error_n: float
    passive: bool
    stable: bool
    stability: str
    max_oscillation_n: float
    #: Whether the force error counts (not at an end stop, where the law holds
    #: the tool instead of amplifying), and what the report shows in its place.
    tracks: bool = True
    held: str = ""
    #: End-stop case: the tool stayed off the cylinder's own stop.
    clear: bool = True

    @property
    def ok(self) -> bool:
        return self.passive and self.stable and self.clear


@dataclass
class Candidate:
    settings: dict
    results: list = field(default_factory=list)

    @property
    def passes(self) -> bool:
        return bool(self.results) and all(r.ok for r in self.results)

    @property
    def worst_error(self) -> float:
        """The largest rms force error over the load cases [N]: what the
        operator feels (the ratio to rms(ρF_h) blows up where ρF_h is small)."""
        return max((r.force_error_n for r in self.results if r.tracks), default=math.inf)

    @property
    def failed(self) -> list:
        return [r.name for r in self.results if not r.ok]


@dataclass
class Design:
    """What ``design`` returns."""

    source: str
    rate_hz: float
    facts: dict
    best: Candidate
    passes: bool
    candidates: list
    case_names: list
    why: str | None
    felt_inertia_kg: float
    felt_drag_n_s_per_m: float
    elapsed_s: float
    #: What `why` proposes, as scenario overrides, most direct first: for
    #: free motion `controller.rate_hz`, `plant.valve.spool_bandwidth_hz`,
    #: `sensors.loop_delay` (the largest delay [s]); for the amplified grip
    #: `controller.rho` (the largest ρ).
    remedies: list = field(default_factory=list)
    #: The first remedy is a rate `design` already checked (`verify_rate`).
    remedy_checked: bool = False

    def controller_table(self) -> dict:
        """The ``[controller]`` table the design writes."""
        return copy.deepcopy(self.best.settings)


def _base(data: dict, rate_hz: float) -> dict:
    d = copy.deepcopy(data)
    d["controller"]["rate_hz"] = float(rate_hz)
    return d


def _free_and_payload(sc: Scenario, d0: dict, default_mass: float) -> list[tuple[str, dict]]:
    """The free-motion case (no wall, no payload, 3 s) and the payload
    attached and removed (the file's mass, else `default_mass` [kg])."""
    free = copy.deepcopy(d0)
    free["wall"], free["payload"] = [], []
    free["duration"], free["metric_start"] = 3.0, 0.5
    if free["human"]["kind"] != "impedance":
        raise ValueError(f"{sc.source}: `fluidamp design` needs an impedance operator (`human.kind = \"impedance\"`) to hold the tool")
    pay = copy.deepcopy(free)
    mass = sc.data["payload"][0]["mass"] if sc.data.get("payload") else default_mass
    pay["payload"] = [{"mass": float(mass), "attach": 1.0, "detach": 2.0}]
    return [("free", free), (f"payload {mass:g} kg", pay)]


def _unmodelled_delay(free: dict) -> tuple[str, dict]:
    """Free motion with one plant step more loop delay than the controller's
    valve model knows: the margin a user's rig needs, whose delay is never
    known exactly."""
    late = copy.deepcopy(free)
    step = float(late.get("sim", {}).get("step", 1e-4))
    nominal = float(late.get("sensors", {}).get("loop_delay", 0.0))
    late.setdefault("sensors", {})["loop_delay"] = nominal + step
    late["_valve_model"] = {"loop_delay": nominal}
    return (f"delay +{step * 1e3:g} ms unmodelled", late)


def _end_stop_pressed(free: dict, lower: float) -> tuple[str, dict]:
    """The operator presses the tool onto the cylinder's lower end stop at
    `lower` [m]: the hand goes to 1 cm past it over the first second, then
    ±2 cm at 1 Hz, for 4 s. A controller with virtual end stops holds the
    tool short of the cylinder's stop there (F_a ≠ ρF_h by design,
    docs/theory.md §4.7)."""
    p = copy.deepcopy(free)
    x0 = float(p["plant"].get("x0", 0.0))
    p["duration"] = 4.0
    p["human"]["motion"] = {"offset": 0.0, "ramp_delta": lower - 0.01 - x0, "ramp_start": 0.0, "ramp_end": 1.0,
                            "amplitude": 0.02, "frequency_hz": 1.0, "sine_start": 1.0}
    p["_end_stop"] = lower
    return ("end stop pressed", p)


def load_cases(sc: Scenario, rate_hz: float, walls=DEFAULT_WALLS, operators=DEFAULT_OPERATORS, end_stop: bool = False) -> list[tuple[str, dict]]:
    """The load cases of a one-axis rig, as scenario data (see the module header)."""
    d0 = _base(sc.data, rate_hz)
    if "plant" not in d0:
        raise ValueError(f"{sc.source}: `fluidamp design` handles one-axis rigs (a `[plant]` table)")
    cases = _free_and_payload(sc, d0, 0.5 * d0["plant"]["m_p"])
    free = cases[0][1]
    hum = free["human"]
    for k in walls:
        w = copy.deepcopy(free)
        w["duration"] = 4.0
        if sc.data.get("wall"):
            wall = dict(sc.data["wall"][0])
            w["human"]["motion"] = copy.deepcopy(sc.data["human"]["motion"])
            w["duration"] = max(4.0, min(float(sc.data["duration"]), 6.0))
        else:
            x0 = d0["plant"]["x0"]
            wall = {"position": x0 + 0.02, "side": "above", "damping": 1.0e3}
            w["human"]["motion"] = {**w["human"]["motion"], "amplitude": 0.02, "frequency_hz": 1.0, "ramp_delta": 0.03,
                                   "ramp_start": 0.0, "ramp_end": 1.0, "sine_start": 1.0, "offset": 0.0}
        wall["stiffness"] = float(k)
        w["wall"] = [wall]
        cases.append((f"wall {k:.0e} N/m", w))
    cases.append(_unmodelled_delay(free))
    if end_stop:
        cases.append(_end_stop_pressed(free, float(facts(d0, sc.source)["end_stops_m"][0])))
    k0, c0 = hum["stiffness"], hum["damping"]
    for k in operators:
        o = copy.deepcopy(free)
        o["human"]["stiffness"] = float(k)
        o["human"]["damping"] = float(c0 * math.sqrt(k / k0)) if k0 > 0 else c0
        cases.append((f"operator {k:g} N/m", o))
    return cases


def facts(data: dict, source: str = "rig") -> dict:
    """Stiffness, moving mass, valve-model horizon and Π (fluidamp-sim Scenario::facts)."""
    return json.loads(_fluidamp.rig_facts(json.dumps(data), "json", source))


def rule(sc: Scenario, rate_hz: float) -> list[dict]:
    """Candidate `[controller]` tables in order of preference (the module header)."""
    c = sc.data["controller"]
    base = {
        "kind": "coordination",
        "rate_hz": float(rate_hz),
        "rho": float(c.get("rho", 3.0)),
        "b": 0.0,
        "k_f": 50.0,
        "lambda": 0.0,
        "observer_force_weight": 0.0,
        "discretisation": "implicit",
        "c_v": 0.0,
        "valve_model": {},
    }
    d = _base(sc.data, rate_hz)
    d["controller"] = {**base, "m_v": VIRTUAL_MASSES[0], "accel_weight": 0.0, "observer_bandwidth": 2.0 * rate_hz,
                       "po_damping": 400.0, "po_energy": 0.5}
    f = facts(d, sc.source)
    m = float(f["moving_mass_kg"])
    base["po_damping"], base["po_energy"] = round(PO_DAMPING_PER_KG * m, 1), round(PO_ENERGY_PER_KG * m, 4)
    c_e = base["b"] + float(f["stiffness_n_per_m"]) * (1.0 - base["lambda"]) / base["k_f"]
    base["k_e"] = float(f"{c_e / COORDINATION_TAU_S:.3g}")
    lo, hi = f["end_stops_m"]
    base["x_v_min"], base["x_v_max"] = round(lo + STOP_MARGIN * (hi - lo), 6), round(hi - STOP_MARGIN * (hi - lo), 6)
    base["x_v_stop_tau"] = STOP_TAU_S
    pi = f.get("pi", math.inf)
    # The valve model is the rig's own valve and loop with the rule's plan
    # (left out of the table, so that it follows the rig's valve, delay and
    # rate; the report and the file's comment give the periods it comes to).
    valve = {}
    ws = sorted(ACCEL_WEIGHTS, key=lambda w: (pi < 1.2 * PI_CRIT[w], -w))
    out = []
    hydraulic = d["plant"]["kind"] in ("hydraulic", "hydraulic_ideal")
    gentle = gentle_plan(d, sc.source)
    for valve in ({},) + (({"plan_periods": gentle},) if gentle else ()):
        for w in ws:
            for fu in SPRING_FUSION_HZ if hydraulic else (0.0,):
                for k in OBSERVER_PER_RATE:
                    for m_v in VIRTUAL_MASSES:
                        out.append({**base, "m_v": m_v, "accel_weight": round(w, 4), "observer_bandwidth": k * rate_hz,
                                    "observer_spring_fusion_hz": fu, "valve_model": dict(valve)})
    return out


def gentle_plan(d: dict, source: str) -> int | None:
    """Periods of the rule's fallback spool plan for rig data `d` (a
    controller table with an empty valve model): the shortest plan of two
    or more periods with an overdrive of at most GENTLE_OVERDRIVE, where it
    differs from the rig's default plan; None where that plan is already
    gentle or none is."""
    f = facts(d, source)
    if "overdrive" not in f or (f["overdrive"] <= GENTLE_OVERDRIVE and f["plan_periods"] >= 2):
        return None
    for n in itertools.count(2):
        dd = copy.deepcopy(d)
        dd["controller"]["valve_model"] = {"plan_periods": n}
        try:
            g = facts(dd, source)
        except _fluidamp.ScenarioError:  # past the core's longest plan
            return None
        if g.get("overdrive", math.inf) <= GENTLE_OVERDRIVE:
            return n


def _run(data: dict, source: str) -> dict:
    cols, summary = _fluidamp.run_scenario(json.dumps(data), "json", source)
    s = json.loads(summary)
    s["_cols"] = cols
    return s


def _scenario_of(d: dict) -> dict:
    """Load case `d` without the rule's own keys (`_valve_model`, `_end_stop`): a scenario."""
    return {k: v for k, v in d.items() if not k.startswith("_")}


def _case_scenario(d: dict, settings: dict) -> dict:
    """Load case `d` with `settings` as its controller table: the scenario it runs."""
    dd = copy.deepcopy(_scenario_of(d))
    dd["controller"] = copy.deepcopy(settings)
    vm = d.get("_valve_model", {})
    if "arm" in dd:  # the valve model is per actuator
        for ax in _ARM_AXES:
            dd["controller"][ax]["valve_model"] = {**dd["controller"][ax].get("valve_model", {}), **vm}
    else:
        dd["controller"]["valve_model"] = {**dd["controller"].get("valve_model", {}), **vm}
    return dd


#: The option that sets a load case, by the start of its name.
_CASE_OPTIONS = {"wall": "--walls", "operator": "--operators"}


def check_cases(cases: list[tuple[str, dict]], source: str) -> None:
    """Every load case must be a scenario the rig accepts: a `walls` or
    `operators` value outside what a scenario may hold would otherwise run
    as a failed case of every candidate and be reported as the rig's
    failure. Each is checked with the rig's own controller table (which
    loaded), so a refusal is the load case's. Raises ValueError naming the
    option, the case and the key."""
    for name, d in cases:
        try:
            _fluidamp.validate_scenario(json.dumps(_scenario_of(d)), "json", source)
        except ValueError as e:
            opt = next((o for k, o in _CASE_OPTIONS.items() if name.startswith(k)), None)
            raise ValueError(f"{opt + ': ' if opt else ''}the load case `{name}` is not a scenario this rig accepts: {str(e).removeprefix(source + ': ')}") from None


def evaluate(cases: list[tuple[str, dict]], settings: dict, source: str, pool: ThreadPoolExecutor) -> Candidate:
    """Runs every load case with `settings` as the controller table."""
    runs = []
    for name, d in cases:
        runs.append((name, pool.submit(_run, _case_scenario(d, settings), f"{source} [{name}]")))
    cand = Candidate(settings)
    stops = {name: d["_end_stop"] for name, d in cases if "_end_stop" in d}
    for name, fut in runs:
        try:
            s = fut.result()
        except ValueError as e:  # a setting the rig rejects
            cand.results.append(CaseResult(name, math.inf, math.inf, False, False, f"invalid: {e}", math.nan))
            continue
        err_n = s["force_tracking_rms_error_n"]
        if err_n is None:  # n axes: the worst axis [N or N·m]
            err_n = max(a["force_tracking_rms_error"] for a in s["axes"])
        r = CaseResult(name, float(s["force_tracking_rms_ratio"]), float(err_n), bool(s["passive"]), bool(s["stable"]),
                       s["stability"], float(s["max_oscillation_n"] if s["max_oscillation_n"] is not None else math.nan))
        if name in stops:
            # Pressed onto the end stop the force error is large by design; what
            # counts is that the tool stays off the cylinder's stop (1 mm clear).
            x_min = float(np.min(s["_cols"]["x_p"]))
            r.tracks, r.clear = False, x_min > stops[name] + 1e-3
            r.held = f"held {100 * (s['virtual_stop_fraction'] or 0.0):.0f} %, lowest x_p {1e3 * x_min:.1f} mm (stop {1e3 * stops[name]:.0f} mm)"
        cand.results.append(r)
    return cand


def felt(data: dict, settings: dict, source: str) -> tuple[float, float]:
    """What the operator feels in free motion: F_a − ρF_h ≈ −(m ẍ_p + c ẋ_p + f0)
    fitted below 2 Hz (the error's slow part) [kg, N·s/m]."""
    from scipy.signal import butter, filtfilt

    dd = copy.deepcopy(data)
    dd["controller"] = copy.deepcopy(settings)
    dd["duration"] = 6.0
    s = _run(dd, source)
    c = {k: np.asarray(v) for k, v in s["_cols"].items()}
    if s.get("diverged_at_s") is not None or not all(np.all(np.isfinite(c[k])) for k in ("f_a", "rho_f_h", "v_p")):
        return math.nan, math.nan
    t = c["t"]
    m = t >= 0.5
    dt = float(np.median(np.diff(t)))
    b, a = butter(2, 2.0 * 2.0 * dt)
    e = filtfilt(b, a, (c["f_a"] - c["rho_f_h"])[m])
    v = filtfilt(b, a, c["v_p"][m])
    acc = np.gradient(v, t[m])
    x = np.c_[acc, v, np.ones_like(v)]
    coef = np.linalg.lstsq(x, -e, rcond=None)[0]
    return float(coef[0]), float(coef[1])


#: The mass ratio Π (with a plan the spool can follow) that `why`'s
#: remedies aim for: of the sampled hydraulic rigs (docs/results.md) 90 %
#: pass at 0.6-1 and 99 % above 1, against 62 % at 0.3-0.45.
REMEDY_PI = 0.6
#: Share of the sampled hydraulic rigs with Π between the bound and
#: REMEDY_PI that pass (docs/results.md, 60 of 85).
REMEDY_BAND_PASS = 0.71
#: Spool bandwidths `why` tries for a faster valve [Hz] (0 = an ideal spool).
FASTER_SPOOLS_HZ = (100.0, 200.0, 300.0, 500.0, 1000.0, 0.0)
#: Controller rates `why` tries [Hz] (whole numbers of the usual 1e-4 s plant step).
FASTER_RATES_HZ = (1000.0, 2000.0, 2500.0, 5000.0, 10000.0)


def followed_horizon(sc: Scenario, rate_hz: float, follow: bool = True) -> float:
    """The horizon H [s] of the rule's plan at `rate_hz` that the rig's spool
    can follow: the default plan's, or the fallback plan's where the
    default one overdrives the spool more than GENTLE_OVERDRIVE-fold
    (docs/results.md: the better predictor of a rig's outcome). With
    `follow` False, the default plan's, overdriven or not."""
    cands = rule(sc, rate_hz)
    d = _base(sc.data, rate_hz)
    d["controller"] = cands[0]  # the default plan
    f = facts(d, sc.source)
    if follow and f["overdrive"] > GENTLE_OVERDRIVE:
        d["controller"] = next((c for c in cands if c["valve_model"]), cands[0])
        f = facts(d, sc.source)
    return float(f["horizon_s"])


def _horizon_at(sc: Scenario):
    """`why`'s `horizon_at` for a one-axis hydraulic rig: H [s] at a rate
    [Hz] with the rig's spool, or with a spool of `spool_hz` [Hz]."""
    def at(rate_hz: float, spool_hz: float | None = None) -> float:
        s = sc if spool_hz is None else sc.with_overrides({"plant.valve.spool_bandwidth_hz": spool_hz})
        return followed_horizon(s.with_overrides({"controller.rate_hz": rate_hz}), rate_hz)
    return at


def why(f: dict, rate_hz: float, failed: dict, horizon_at=None, remedies: list | None = None) -> str:
    """The reason no candidate passes, in the rig's terms. `horizon_at(rate,
    spool_hz=None)`, where given, is the horizon [s] the rule's plans reach
    at another rate or with another spool (:func:`_horizon_at`); without it
    the plan keeps its periods at a faster rate. The changes it proposes for
    free motion are appended to `remedies` as scenario overrides
    (:attr:`Design.remedies`)."""
    k, m, h = f["stiffness_n_per_m"], f["moving_mass_kg"], f.get("horizon_s", math.nan)
    ts = f.get("controller_period_s", math.nan)
    delay = h - f.get("horizon_periods", 0) * ts
    if horizon_at is not None:
        # The best candidate may use a plan that overdrives the spool: judge
        # the rig by the horizon of a plan its spool can follow.
        try:
            h_followed = horizon_at(rate_hz)
        except (ValueError, _fluidamp.ScenarioError):
            h_followed = h
        if h_followed > h:
            h, f = h_followed, {**f, "horizon_periods": round((h_followed - delay) / ts)}
    kh2 = k * h * h
    pi = m / kh2 if kh2 > 0 else math.inf
    lines = []
    need = min(PI_CRIT.values()) * 1.2

    def clears(k_eff: float, h_new: float | None) -> bool:
        return h_new is not None and m / (k_eff * h_new**2) >= REMEDY_PI

    def horizon(rate: float, spool_hz: float | None = None) -> float | None:
        # At a faster rate the plan of a slow spool takes more periods
        # (horizon_at); without it, the same periods, a shorter horizon.
        if horizon_at is None:
            return delay + f["horizon_periods"] / rate if spool_hz is None else None
        try:
            return horizon_at(rate, spool_hz)
        except (ValueError, _fluidamp.ScenarioError):  # a rate or spool the rig's table refuses
            return None

    faster_rates = [r for r in FASTER_RATES_HZ if r > rate_hz]
    # A faster valve where the rig has a spool (not an ideal one already)
    # and its horizon can be found (horizon_at).
    now = f.get("spool_bandwidth_hz")
    faster_spools = [sp for sp in FASTER_SPOOLS_HZ if sp == 0.0 or sp > now] if now and horizon_at is not None else []

    def rate_clearing(k_eff: float):
        return next((int(r) for r in faster_rates if clears(k_eff, horizon(r))), None)

    def spool_clearing(k_eff: float):
        return next((sp for sp in faster_spools if clears(k_eff, horizon(rate_hz, sp))), None)

    def both_clearing(k_eff: float):
        # neither alone: the slowest spool with the slowest faster rate
        return next(((int(r), sp) for r in faster_rates for sp in faster_spools if clears(k_eff, horizon(r, sp))), None)

    def spool_name(sp: float) -> str:
        return f"a spool of {sp:g} Hz or faster" if sp else "an ideal spool"

    def options(k_eff: float, delay_ok: float = -1.0, found: list | None = None) -> str:
        rate_ok, spool_ok = rate_clearing(k_eff), spool_clearing(k_eff)
        opts = ([(f"a controller rate of {rate_ok} Hz", {"controller.rate_hz": float(rate_ok)})] if rate_ok else []) \
            + ([(spool_name(spool_ok), {"plant.valve.spool_bandwidth_hz": spool_ok})] if spool_ok is not None else []) \
            + ([(f"a loop delay of {delay_ok * 1e3:.2f} ms or less", {"sensors.loop_delay": delay_ok})] if delay_ok > 0 else [])
        if not opts and (pair := both_clearing(k_eff)):
            opts = [(f"{spool_name(pair[1])} with a controller rate of {pair[0]} Hz",
                     {"plant.valve.spool_bandwidth_hz": pair[1], "controller.rate_hz": float(pair[0])})]
        if found is not None:
            found += [o for _, o in opts]
        return f"; {' or '.join(t for t, _ in opts)} would bring Π to {REMEDY_PI:g} (docs/results.md: how often that sufficed on the sampled rigs)" if opts else ""

    if pi < REMEDY_PI:
        h_max = math.sqrt(m / (k * REMEDY_PI))
        delay_ok = h_max - f["horizon_periods"] * ts
        text = options(k, delay_ok, remedies)
        if not text:
            # Whatever the valve and the rate, the horizon is at least the delay.
            text = (f"; no controller rate up to {FASTER_RATES_HZ[-1]:g} Hz or valve brings Π to {REMEDY_PI:g} behind the loop delay of "
                    f"{delay * 1e3:.2f} ms: it would have to come under {h_max * 1e3:.2f} ms at the least")
        head = (f"the valve model's horizon H = {h * 1e3:.2f} ms (loop delay {delay * 1e3:.2f} ms + {f['horizon_periods']} periods of "
                f"{ts * 1e3:.2f} ms to plan the spool) against the fluid spring K = {k / 1e6:.2f} MN/m makes K·H² = {kh2:.1f} kg: ")
        if pi < need:
            head += f"a passive coordination needs the moving mass above {need:.2f}·K·H² = {need * kh2:.1f} kg, and it is {m:.1f} kg"
        else:
            head += (f"Π = M/(K·H²) = {pi:.2f} clears the bound {need:.2f}, not by much (of the sampled rigs with Π {need:.1f}-{REMEDY_PI:g}, "
                     f"{REMEDY_BAND_PASS * 100:.0f} % pass, docs/results.md)")
        lines.append(head + text + (" (a wall stiffer than the fluid spring lowers it further: its load cases say whether it is enough)" if text else ""))
    failing = [c for cases in failed.values() for c in cases]
    # The operator's grip, amplified: the tool is held by (1 + ρ)·k_h, which
    # the fluid spring must carry at that mode. Of the sampled pneumatic rigs
    # (docs/results.md) those with it above OPERATOR_RATIO·K passed in 52 %,
    # those below in 97 %.
    k_h0, rho = f.get("operator_stiffness_n_per_m"), f.get("rho")
    if k_h0 and rho:
        grips = [float(g.group(1)) for g in (re.fullmatch(r"operator ([0-9.e+-]+) N/m", c) for c in failing) if g]
        grips += [k_h0] if any(not c.startswith("operator ") for c in failing) else []
        k_h = max(grips, default=0.0)
        amp = (1.0 + rho) * k_h
        if amp > OPERATOR_RATIO * k:
            rho_max = math.floor(10.0 * (OPERATOR_RATIO * k / k_h - 1.0)) / 10.0
            if remedies is not None and rho_max > 0.0:
                remedies.append({"controller.rho": rho_max})
            lines.append(f"the operator's grip amplified, (1 + ρ)·k_h = {amp:.3g} N/m (k_h = {k_h:.0f} N/m), is {amp / k:.1f}× the fluid spring's "
                         f"K = {k:.3g} N/m; below {OPERATOR_RATIO:.0f}× (ρ ≤ {OPERATOR_RATIO * k / k_h - 1:.1f} with this grip, or a stiffer spring) "
                         f"97 % of the sampled pneumatic rigs pass")
    # Pressed on a wall the tool sits on the fluid spring and the wall in
    # parallel: the mode the horizon must keep up with is that of K + k_w
    # (the cause only where free motion passes).
    for c in failing:
        hit = re.fullmatch(r"wall ([0-9.e+-]+) N/m", c)
        if not hit or not pi >= need or "free" in failing:
            continue
        k_w = float(hit.group(1))
        pi_w = m / ((k + k_w) * h * h)
        if pi_w < need:
            lines.append(f"in contact with the {k_w:.0e} N/m wall the tool's mode is that of K + k_w = {(k + k_w) / 1e6:.2f} MN/m: "
                         f"Π = M/((K + k_w)·H²) = {pi_w:.2f}, below {need:.2f}" + options(k + k_w))
    if "stiffness_at_stop_n_per_m" in f and pi >= need:
        k_s = f["stiffness_at_stop_n_per_m"]
        pi_s = m / (k_s * h * h)
        if pi_s < need:
            lines.append(f"held at the virtual end stop ({f['stop_m'] * 1e3:.0f} mm) the tool sits on the fluid spring there, K = {k_s / 1e6:.2f} MN/m: "
                         f"Π = {pi_s:.2f}, below {need:.2f}" + options(k_s))
    for name, cases in failed.items():
        lines.append(f"best candidate fails {', '.join(cases)}")
    return "; ".join(lines) if lines else NO_REASON


#: What :func:`why` says when it finds no cause in the rig's terms.
NO_REASON = "no candidate passed every load case"

#: The facts of one actuator that :func:`why` reads (per actuator on the arm).
_AXIS_FACTS = ("stiffness_n_per_m", "moving_mass_kg", "horizon_s", "horizon_periods", "controller_period_s")


def why_arm(f: dict, rate_hz: float, failed: dict) -> str:
    """:func:`why` for the 2-DOF arm: each actuator's horizon against its
    fluid spring and effective inertia (its Π against the bound, and the
    rate or delay that would bring it to REMEDY_PI), then the failing load cases."""
    lines = []
    for i, name in enumerate(_ARM_AXES if "horizon_s" in f else ()):
        axis = {k: (f[k][i] if isinstance(f[k], list) else f[k]) for k in _AXIS_FACTS}
        if (r := why(axis, rate_hz, {})) != NO_REASON:
            lines.append(f"the {name} actuator (its moving mass: the effective inertia with the other actuator held): {r}")
    lines += [f"best candidate fails {', '.join(cases)}" for cases in failed.values()]
    return "; ".join(lines) if lines else NO_REASON


_ARM_AXES = ("pitch", "reach")


def load_cases_arm(sc: Scenario, rate_hz: float, walls=DEFAULT_WALLS, operators=DEFAULT_OPERATORS) -> list[tuple[str, dict]]:
    """The load cases of the 2-DOF arm: as for one axis, with the file's
    wall (its normal and position) at the stiffnesses of `walls`, and the
    operator's stiffness the same along both world axes."""
    d0 = _base(sc.data, rate_hz)
    cases = _free_and_payload(sc, d0, 5.0)
    free = cases[0][1]
    hum = free["human"]
    if sc.data.get("wall"):
        for k in walls:
            w = copy.deepcopy(d0)
            w["payload"] = []
            w["duration"] = max(4.0, min(float(sc.data["duration"]), 6.0))
            w["wall"] = [{**sc.data["wall"][0], "stiffness": float(k)}]
            cases.append((f"wall {k:.0e} N/m", w))
    cases.append(_unmodelled_delay(free))
    k0, c0 = hum["stiffness"][0], hum["damping"][0]
    for k in operators:
        o = copy.deepcopy(free)
        o["human"]["stiffness"] = [float(k), float(k)]
        c = float(c0 * math.sqrt(k / k0)) if k0 > 0 else c0
        o["human"]["damping"] = [c, c]
        cases.append((f"operator {k:g} N/m", o))
    return cases


def rule_arm(sc: Scenario, rate_hz: float) -> list[dict]:
    """Candidate `[controller]` tables of the arm: the one-axis rule per
    actuator (b = 0, k_f = 50 s⁻¹, λ = 0, the valve model from each
    actuator's valve), the file's virtual inertia and dampers to ground, and
    the same w and observer candidates on both axes."""
    c = sc.data["controller"]
    if "m_v" not in c:
        raise ValueError(f"`fluidamp design` on the arm keeps the file's virtual inertia `controller.m_v` (joint space), and this file's "
                         f"`controller` (kind = {c.get('kind')!r}) has none: design a copy with a coordination table")
    f = facts(_base(sc.data, rate_hz), sc.source)
    axis = {"b": 0.0, "k_f": 50.0, "lambda": 0.0}
    # Per actuator, the one-axis k_E = (b + K(1 − λ)/k_f)/τ_E with its own K,
    # and the virtual end stops STOP_MARGIN of each joint's range inside it.
    k_e = [float(f"{(axis['b'] + k * (1.0 - axis['lambda']) / axis['k_f']) / COORDINATION_TAU_S:.3g}") for k in f["stiffness_n_per_m"]]
    ranges = f["joint_ranges"]
    stops = {"q_v_min": [round(lo + STOP_MARGIN * (hi - lo), 6) for lo, hi in ranges],
             "q_v_max": [round(hi - STOP_MARGIN * (hi - lo), 6) for lo, hi in ranges], "q_v_stop_tau": STOP_TAU_S}
    out = []
    for w in ACCEL_WEIGHTS:
        for k in OBSERVER_PER_RATE:
            for scale in (1.0, 3.0):
                gains = {**axis, "accel_weight": round(w, 4), "observer_bandwidth": k * rate_hz, "observer_force_weight": 0.0, "valve_model": {}}
                out.append({"kind": "coordination", "rate_hz": float(rate_hz), "rho": float(c.get("rho", 3.0)),
                            "m_v": [[float(f"{scale * v:.6g}") if scale != 1.0 else v for v in row] for row in c["m_v"]], "c_v": list(c["c_v"]), "discretisation": "implicit",
                            **stops, **{ax: {**gains, "k_e": k_e[i]} for i, ax in enumerate(_ARM_AXES)}})
    return out


def _group(settings: dict) -> tuple:
    """The rule's preference group of a candidate: its spool plan, then its w."""
    if "accel_weight" in settings:
        return (json.dumps(settings["valve_model"], sort_keys=True), settings["accel_weight"])
    return ("{}", settings[_ARM_AXES[0]]["accel_weight"])


def _overdriven_rate(sc: Scenario, rate_hz: float, m: float, k: float) -> float | None:
    """The first faster rate of FASTER_RATES_HZ at which the default plan's
    horizon, overdriven as it may be, brings Π = `m`/(`k` H²) to REMEDY_PI."""
    for r in FASTER_RATES_HZ:
        if r <= rate_hz:
            continue
        try:
            h = followed_horizon(sc.with_overrides({"controller.rate_hz": r}), r, follow=False)
        except (ValueError, _fluidamp.ScenarioError):  # a rate the rig's table refuses
            continue
        if m / (k * h * h) >= REMEDY_PI:
            return r
    return None


def design(sc: Scenario, rate_hz: float, *, walls=DEFAULT_WALLS, operators=DEFAULT_OPERATORS, end_stop: bool = False, workers: int = 2,
           verify_rate: bool = True) -> Design:
    """The rule's recommendation for `sc` at `rate_hz` (see the module header).
    With `verify_rate`, a refused one-axis hydraulic rig for which `why`
    proposes no faster rate is designed once more at the first rate whose
    default (overdriven) plan would bring Π to REMEDY_PI, and that rate is
    proposed first if every load case passes there: an overdriven plan holds
    on some rigs (the reference rig at 2 and 5 kHz), which `why`'s horizon
    of a plan the spool can follow does not count on."""
    t0 = time.perf_counter()
    rate_hz = float(rate_hz)
    sc.with_overrides({"controller.rate_hz": rate_hz})  # a rate that is not a whole number of plant steps fails here
    arm = "arm" in sc.data
    if arm and end_stop:
        raise ValueError("--end-stop: the load case of the tool pressed onto an end stop is defined for one-axis rigs; the 2-DOF arm has none")
    cases = load_cases_arm(sc, rate_hz, walls, operators) if arm else load_cases(sc, rate_hz, walls, operators, end_stop)
    cands = (rule_arm if arm else rule)(sc, rate_hz)
    check_cases(cases, sc.source)
    tried = []
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for s in cands:
            c = evaluate(cases, s, sc.source, pool)
            tried.append(c)
            # The rule's order is its preference: stop at the first group
            # (plan, then w) whose candidates pass, once all of it has been tried.
            same = [t for t in tried if _group(t.settings) == _group(s)]
            if any(t.passes for t in same) and len(same) == len([x for x in cands if _group(x) == _group(s)]):
                break
    passing = [c for c in tried if c.passes]
    if passing:
        best = min(passing, key=lambda c: c.worst_error)
        reason = None
    else:
        best = max(tried, key=lambda c: (sum(r.ok for r in c.results), -c.worst_error))
    d = _base(sc.data, rate_hz)
    d["controller"] = best.settings
    # The rig's figures K, M, H, Π: per actuator on the arm.
    f = facts(d, sc.source)
    if not arm and d.get("human", {}).get("kind") == "impedance":
        f = {**f, "rho": float(d["controller"]["rho"]), "operator_stiffness_n_per_m": float(d["human"]["stiffness"])}
    remedies, checked_rate = [], False
    if not passing:
        if not arm and "end stop pressed" in best.failed:
            # Held at the lower virtual stop the tool sits on the fluid spring
            # there, stiffer than mid-stroke (a shorter cap chamber).
            at = copy.deepcopy(d)
            at["plant"]["x0"] = best.settings["x_v_min"]  # every candidate of the rule has its stops
            at["wall"], at["payload"] = [], []
            f = {**f, "stiffness_at_stop_n_per_m": facts(at, sc.source)["stiffness_n_per_m"], "stop_m": at["plant"]["x0"]}
        if arm:
            reason = why_arm(f, rate_hz, {"best": best.failed})
        else:
            hydraulic = d["plant"]["kind"] == "hydraulic"
            if hydraulic:
                f = {**f, "spool_bandwidth_hz": float(d["plant"]["valve"]["spool_bandwidth_hz"])}
            reason = why(f, rate_hz, {"best": best.failed}, _horizon_at(sc) if hydraulic else None, remedies)
            if hydraulic and verify_rate and not any("controller.rate_hz" in r for r in remedies):
                r_try = _overdriven_rate(sc, rate_hz, float(f["moving_mass_kg"]), float(f["stiffness_n_per_m"]))
                checked = design(sc, r_try, walls=walls, operators=operators, end_stop=end_stop, workers=workers, verify_rate=False) if r_try else None
                if checked is not None and checked.passes:
                    remedies.insert(0, {"controller.rate_hz": float(r_try)})
                    checked_rate = True
                    reason = (f"a controller rate of {r_try:g} Hz passes every load case (designed there: its spool plan overdrives the spool "
                              f"{checked.facts['overdrive']:.0f}-fold and holds on this rig); " + reason)
    # What the operator feels means something only where free motion is stable.
    m, c = felt(cases[0][1], best.settings, sc.source) if best.results[0].ok and not arm else (math.nan, math.nan)
    return Design(sc.source, rate_hz, f, best, bool(passing), tried, [n for n, _ in cases], reason, m, c, time.perf_counter() - t0, remedies, checked_rate)


def report(res: Design) -> str:
    """The short report the CLI prints."""
    s = res.best.settings
    f = res.facts
    head = "recommended" if res.passes else "BEST FOUND — does not pass every load case"
    ax = s if "accel_weight" in s else s[_ARM_AXES[0]]
    m_v = f"{s['m_v']:g} kg" if not isinstance(s["m_v"], list) else f"{s['m_v']} (joint space)"
    lines = [f"{head}: rate {res.rate_hz:g} Hz, m_v {m_v}, accel_weight {ax['accel_weight']:.3g}, observer {ax['observer_bandwidth']:g} rad/s"
             + ("" if ax is s else " on every axis")]
    def pi_crit(w):
        return PI_CRIT[min(PI_CRIT, key=lambda c: abs(c - w))]

    if ax is s and "pi" in f:
        lines[0] += (f", valve model: plan {f['plan_periods']} and horizon {f['horizon_periods']} periods after the "
                     f"{(f['horizon_s'] - f['horizon_periods'] * f['controller_period_s']) * 1e3:.2f} ms loop delay "
                     f"(H = {f['horizon_s'] * 1e3:.2f} ms, overdrive {f['overdrive']:.2g})")
        lines.append(f"margin: Π = M/(K H²) = {f['pi']:.3g} (robust above ≈ {pi_crit(ax['accel_weight']):.2f}), "
                     f"K = {_stiffness(f['stiffness_n_per_m'])}, M = {f['moving_mass_kg']:g} kg")
    elif ax is not s:
        lines[0] += ", each actuator's valve model from its own valve and the loop delay"
        for i, name in enumerate(_ARM_AXES if "pi" in f else ()):
            lines.append(f"margin {name}: Π = M/(K H²) = {f['pi'][i]:.3g} (robust above ≈ {pi_crit(s[name]['accel_weight']):.2f}), "
                         f"K = {_stiffness(f['stiffness_n_per_m'][i])}, M = {f['moving_mass_kg'][i]:.3g} kg (the other actuator held), "
                         f"H = {f['horizon_s'][i] * 1e3:.2f} ms")
    if math.isfinite(res.felt_inertia_kg):
        lines.append(f"the operator feels {res.felt_inertia_kg:.1f} kg of extra inertia and {res.felt_drag_n_s_per_m:.0f} N·s/m of drag in free motion"
                     + (f"; observer fed the encoder below {s['observer_spring_fusion_hz']:g} Hz and the fluid spring above" if s.get("observer_spring_fusion_hz") else ""))
    elif ax is s:
        lines.append("felt inertia and drag: not measured, free motion is not passive and stable")
    w = max(22, *(len(r.name) for r in res.best.results))
    lines.append(f"{'load case':{w + 3}s} force error [-]  [N rms]  passive  stable")
    for r in res.best.results:
        err = f"{r.force_error:14.4f} {r.force_error_n:8.1f}" if r.tracks else f"{'(held: n/a)':>14s} {'':8s}"
        lines.append(f"  {r.name:{w}s} {err}  {str(r.passive):7s}  {r.stability}"
                     + (f" ({r.max_oscillation_n:.0f} N)" if r.stability != "stable" and not math.isnan(r.max_oscillation_n) else "")
                     + (f"; {r.held}" if r.held else "") + ("" if r.clear else "; STRUCK the cylinder's stop"))
    if res.why:
        lines.append(f"why: {res.why}")
    lines.append(f"{len(res.candidates)} candidates in {res.elapsed_s:.1f} s")
    return "\n".join(lines)


def _stiffness(k: float) -> str:
    """A stiffness in MN/m, or kN/m below 0.1 MN/m (an air spring's)."""
    return f"{k / 1e6:.3g} MN/m" if k >= 1e5 else f"{k / 1e3:.3g} kN/m"


def write(res: Design, rig: Path, out: Path | None = None, designed_on: str | None = None) -> Path:
    """Writes the rig file with only its ``[controller]`` table replaced (comments
    and the rest kept; tomlkit), to `out` or in place. `designed_on` names the
    file the design ran on when it is another scenario of the same rig."""
    import tomlkit

    rig = Path(rig)
    doc = tomlkit.parse(rig.read_text())
    t = tomlkit.table()
    status = "meets" if res.passes else f"does NOT meet: fails {', '.join(res.best.failed)}"
    on = f" on {designed_on}" if designed_on else ""
    t.comment(f"from `fluidamp design --rate {res.rate_hz:g}`{on} ({status}; load cases {', '.join(res.case_names)}; docs/theory.md 4.6)")
    units = {"rate_hz": "Hz", "rho": "-", "m_v": "kg, virtual inertia", "b": "N s/m", "k_f": "1/s", "lambda": "-",
             "k_e": f"N/m, coordination stiffness: K/k_f over {COORDINATION_TAU_S:g} s",
             "accel_weight": "-, share of the estimated acceleration in the horizon's prediction",
             "observer_bandwidth": "rad/s", "observer_force_weight": "-", "c_v": "N s/m",
             "po_damping": "N s/m, passivity controller (safety net)", "po_energy": "J", "u_safe": "-",
             "x_v_min": f"m, virtual end stop: {STOP_MARGIN:.0%} of the stroke inside the cylinder's end stop", "x_v_max": "m, virtual end stop",
             "x_v_stop_tau": "s, time constant of the approach to a virtual end stop"}
    if "arm" in doc:
        units.update(m_v="joint space [[kg m^2, kg m], [kg m, kg]]", c_v="N m s/rad, N s/m: virtual dampers to ground",
                     k_e=f"N/m, coordination stiffness: this actuator's K/k_f over {COORDINATION_TAU_S:g} s",
                     q_v_min=f"rad, m: virtual end stops, {STOP_MARGIN:.0%} of each joint's range inside it", q_v_max="rad, m: virtual end stops",
                     q_v_stop_tau="s, time constant of the approach to a virtual end stop")
    f = res.facts

    def vm_note(i):
        """The valve model table's comment; `i` the actuator on the arm (None: one axis)."""
        pick = (lambda key: f[key]) if i is None else (lambda key: f[key][i])
        valve = "plant.valve" if i is None else f"{_ARM_AXES[i]}.valve"
        return (f"the controller's model of the valve: left-out values are the rig's own ({valve}, sensors.loop_delay) and the rule's plan"
                + (f"; here {pick('plan_periods')} + {pick('horizon_periods')} periods, H = {pick('horizon_s') * 1e3:.2f} ms" if "horizon_s" in f else ""))

    def fill(table, values, axis=None):
        for k, v in values.items():
            if k == "valve_model":
                vm = tomlkit.table()
                vm.comment(vm_note(axis))
                for kk, vv in v.items():
                    vm.add(kk, vv)
                    if kk == "plan_periods":
                        vm[kk].comment(f"-, the rule's fallback plan: its first command at most {GENTLE_OVERDRIVE:g}x the target opening (docs/theory.md 4.6)")
                table.add(k, vm)
            elif isinstance(v, dict):  # an actuator's table (the arm)
                sub = tomlkit.table()
                fill(sub, v, _ARM_AXES.index(k))
                table.add(k, sub)
            else:
                table.add(k, v)
                if k in units:
                    table[k].comment(units[k])

    fill(t, res.controller_table())
    doc["controller"] = t
    dest = Path(out) if out is not None else rig
    text = tomlkit.dumps(doc)
    # The written file must load as a scenario before it replaces anything.
    _fluidamp.validate_scenario(text, "toml", str(dest))
    tmp = dest.with_name(dest.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(dest)
    return dest

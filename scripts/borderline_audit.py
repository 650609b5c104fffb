"""Margins of the tests' comparisons against bounds and between methods
(docs/test_margins.md): for each, the measured value, the bound, the margin
between them, and the value's spread under rounding-level perturbations of
the run (the rig's mass scaled by 1 + k·2⁻⁵⁰, k = ±1, ±2, ±4, ±8: what
another machine's libm or compiler changes), and margin / spread. A comparison is
decisive when the margin is at least 10x that spread, or, for a comparison
against a numerical tolerance, when the error is at most a tenth of it.

    .venv/bin/python scripts/borderline_audit.py > /tmp/margins.md
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import fluidamp  # noqa: E402

D = fluidamp.scenario.SCENARIO_DIR
EPS = 2.0 ** -50
#: The perturbations: the rig's mass times 1 + k·2⁻⁵⁰.
KS = (-8, -4, -2, -1, 1, 2, 4, 8)
ROWS = []


def load(name, **ov):
    sc = fluidamp.load_scenario(D / f"{name}.toml")
    return sc.with_overrides(ov) if ov else sc


def perturbed(sc, k):
    """The scenario with its moving mass scaled by 1 + k·2⁻⁵⁰."""
    if "arm" in sc.data:
        return sc.with_overrides({"arm.m_b": sc.data["arm"]["m_b"] * (1 + k * EPS)})
    return sc.with_overrides({"plant.m_p": sc.data["plant"]["m_p"] * (1 + k * EPS)})


def spread(f, sc):
    """f at the nominal scenario and max |f(perturbed) − f(nominal)|."""
    v0 = f(sc)
    dv = max(abs(f(perturbed(sc, k)) - v0) for k in KS)
    return v0, dv


def bound_row(test, what, value, dv, bound, sense):
    """A value against a bound (sense '<' or '>'). ``dv`` None: not
    perturbed (linear algebra on the linearised loop, or a small-signal
    run); its numerical tolerance is taken as 1e-9 of its magnitude (the
    non-chaotic runs above move by ≤ 1e-12 relative, LAPACK on these
    ~15-state models agrees to ~1e-12)."""
    margin = (bound - value) if sense == "<" else (value - bound)
    shown = "not perturbed" if dv is None else f"{dv:.2g}"
    dv = 1e-9 * max(abs(value), abs(bound)) if dv is None else dv
    ratio = margin / dv if dv > 0 else math.inf
    ok = margin > 0 and ratio >= 10
    ROWS.append((test, what, f"{value:.6g}", f"{sense} {bound:.6g}", f"{margin:.3g}", shown, "∞" if ratio == math.inf else f"{ratio:.3g}", "yes" if ok else "NO"))


def tol_row(test, what, err, tol):
    """An error against a numerical tolerance: decisive when err ≤ tol/10."""
    ratio = tol / err if err > 0 else math.inf
    ROWS.append((test, what, f"{err:.3g}", f"≤ {tol:.3g}", f"{tol - err:.3g}", "-", "∞" if ratio == math.inf else f"{ratio:.3g}", "yes" if ratio >= 10 else "NO"))


def summary(sc, allow=True):
    return fluidamp.simulate(sc, allow_divergence=allow).summary


def fig(key, **ov):
    return lambda sc: summary(sc.with_overrides(ov) if ov else sc)[key]


def passive_margin(sc):
    """min ∫P_total − (−W(0) − tol): > 0 passive, < 0 not (eq. 4)."""
    s = summary(sc)
    w0 = s.get("initial_storage_j", s.get("w0_j"))
    smin = s.get("supply_energy_min_j", s.get("min_supply_j"))
    return smin + w0 + s["passivity_tolerance_j"]


def reproductions():
    import test_reproductions as tr

    t = "test_reproductions"
    for name, err in (("hydraulic_free_load", 0.08), ("hydraulic_wall", 0.15)):
        sc = load(name)
        v, dv = spread(fig("force_tracking_rms_ratio"), sc)
        bound_row(f"{t}::reference_rig_is_passive_and_stable…", f"{name} force error", v, dv, err, "<")
        v, dv = spread(passive_margin, sc)
        bound_row(f"{t}::reference_rig_is_passive_and_stable…", f"{name} passive: min S + W(0) + tol [J]", v, dv, 0.0, ">")
        v, dv = spread(osc_ratio, sc)
        bound_row(f"{t}::reference_rig_is_passive_and_stable…", f"{name} stable: oscillation / threshold", v, dv, 1.0, "<")
        v, dv = spread(fig("coordination_rms_m"), sc)
        bound_row(f"{t}::reference_rig_is_passive_and_stable…", f"{name} coordination rms [m]", v, dv, 1e-3, "<")
        s = tr._with_valve_model(name, spool_bandwidth_hz=0.0, loop_delay=0.0, plan_periods=1, horizon_periods=1)
        v, dv = spread(fig("force_tracking_rms_ratio"), s)
        bound_row(f"{t}::the_valve_model_is_what_makes…", f"{name}, valve believed ideal: force error", v, dv, 1.0, ">")
    s = tr._with_valve_model("hydraulic_free_load_ideal_valve", spool_bandwidth_hz=100.0, plan_periods=2, horizon_periods=2)
    v, dv = spread(fig("force_tracking_rms_ratio"), s)
    bound_row(f"{t}::the_valve_model_is_what_makes…", "ideal valve believed 100 Hz: force error", v, dv, 1.0, ">")
    sc = load("hydraulic_free_load")
    on = spread(fig("force_tracking_rms_ratio"), sc)
    off = spread(fig("force_tracking_rms_ratio", **{"controller.po_damping": 0.0}), sc)
    bound_row(f"{t}::passivity_controller…", "free: on / (1.1 off)", on[0] / (1.1 * off[0]), on[1] / off[0] + off[1] * on[0] / off[0] ** 2, 1.0, "<")
    v, dv = spread(fig("supply_energy_min_j", **{"controller.po_damping": 0.0}), sc)
    bound_row(f"{t}::passivity_controller…", "free without PC: min S [J]", v, dv, -0.1, "<")
    const = spread(fig("force_tracking_rms_ratio", **{"controller.po_damping": 0.0, "controller.c_v": 200.0}), sc)
    bound_row(f"{t}::passivity_controller…", "free: const c_v / (2 on)", const[0] / (2 * on[0]), const[1] / on[0] + on[1] * const[0] / on[0] ** 2, 1.0, ">")
    v, dv = spread(lambda s: passive_margin(s.with_overrides({"controller.po_damping": 0.0, "controller.c_v": 200.0})), sc)
    bound_row(f"{t}::passivity_controller…", "free, const c_v = 200: passive [J]", v, dv, 0.0, ">")
    for name in ("hydraulic_free_load_ideal_valve", "hydraulic_wall_ideal_valve"):
        sc = load(name)
        v, dv = spread(fig("force_tracking_rms_ratio"), sc)
        bound_row(f"{t}::ideal_valve_reproductions…", f"{name} force error", v, dv, 0.05, "<")
        v, dv = spread(passive_margin, sc)
        bound_row(f"{t}::ideal_valve_reproductions…", f"{name} passive [J]", v, dv, 0.0, ">")
        imp = summary(sc)["force_tracking_rms_ratio"]
        e = spread(fig("force_tracking_rms_ratio", **{"controller.discretisation": "explicit"}), sc)
        bound_row(f"{t}::implicit_virtual_mass…", f"{name} explicit / (10 implicit)", e[0] / (10 * imp), e[1] / (10 * imp), 1.0, ">")
    for name, c in (("pneumatic_free_load", 1e-3), ("pneumatic_hard_contacts", 3.5e-3)):
        sc = load(name)
        v, dv = spread(fig("force_tracking_rms_ratio"), sc)
        bound_row(f"{t}::pneumatic_reproductions…", f"{name} force error", v, dv, 0.10, "<")
        v, dv = spread(fig("coordination_rms_m"), sc)
        bound_row(f"{t}::pneumatic_reproductions…", f"{name} coordination [m]", v, dv, c, "<")
        v, dv = spread(passive_margin, sc)
        bound_row(f"{t}::pneumatic_reproductions…", f"{name} passive [J]", v, dv, 0.0, ">")
        v, dv = spread(lambda s: float(np.max(np.abs(fluidamp.simulate(s).trace["u"]))), sc)
        bound_row(f"{t}::pneumatic_reproductions…", f"{name} valve never saturated: max |u|", v, dv, 1.0, "<")
    v, dv = spread(fig("coordination_rms_m"), load("pneumatic_hard_contacts", **{"plant.pneumatic.valve.leakage": 1e-10}))
    bound_row(f"{t}::pneumatic_hard_contacts_with_valve_centre_leakage", "coordination [m]", v, dv, 3.5e-3, "<")
    sc = load("pneumatic_free_load")
    iso = spread(fig("force_tracking_rms_ratio", **{"plant.pneumatic.thermal": "polytropic", "plant.pneumatic.n": 1.0}), sc)
    adi = spread(fig("force_tracking_rms_ratio", **{"plant.pneumatic.thermal": "polytropic", "plant.pneumatic.n": 1.4}), sc)
    bound_row(f"{t}::pneumatic_isothermal…", "adiabatic / (1.25 isothermal)", adi[0] / (1.25 * iso[0]), (adi[1] + iso[1]) / (1.25 * iso[0]), 1.0, "<")
    for n, b in (("free_load", 0.07), ("wall", 0.13)):
        sc = fluidamp.load_scenario(D / "valves" / f"hydraulic_{n}_300hz_spool.toml")
        v, dv = spread(fig("force_tracking_rms_ratio"), sc)
        bound_row(f"{t}::mid_range_valve_files…", f"300 Hz spool, {n} force error", v, dv, b, "<")
        v, dv = spread(passive_margin, sc)
        bound_row(f"{t}::mid_range_valve_files…", f"300 Hz spool, {n} passive [J]", v, dv, 0.0, ">")
    for name in ("hydraulic_2dof_free_load", "hydraulic_2dof_wall", "valves/hydraulic_2dof_free_load_100hz_spool", "valves/hydraulic_2dof_wall_100hz_spool"):
        sc = load(name)
        for i in (0, 1):
            v, dv = spread(lambda s, i=i: summary(s)["axes"][i]["force_tracking_rms_ratio"], sc)
            bound_row(f"{t}::2dof…", f"{name} axis {i} force error", v, dv, 0.05, "<")
        v, dv = spread(passive_margin, sc)
        bound_row(f"{t}::2dof…", f"{name} passive [J]", v, dv, 0.0, ">")
        v, dv = spread(osc_ratio, sc)
        bound_row(f"{t}::2dof…", f"{name} stable: oscillation / threshold", v, dv, 1.0, "<")
    sc = load("hydraulic_2dof_free_load")
    leak = spread(fig("ledger_closure_rel_error"), sc)
    tight = spread(fig("ledger_closure_rel_error", **{"reach.leakage": 0.0}), sc)
    bound_row(f"{t}::2dof_ledger_gap…", "closure without leakage", tight[0], tight[1], 0.03, "<")
    bound_row(f"{t}::2dof_ledger_gap…", "closure with leakage / (10 without)", leak[0] / (10 * tight[0]), (leak[1] + 10 * tight[1]) / (10 * tight[0]), 1.0, ">")


def osc_ratio(sc):
    """The verdict's largest oscillation over its threshold: < 1 stable."""
    s = summary(sc)
    return s["max_oscillation_n"] / s["oscillation_threshold_n"]


def reproduction_traces():
    import test_reproductions as tr

    t = "test_reproductions"
    sc = load("hydraulic_free_load")

    def identity(s):
        s = s.with_overrides({"duration": 8.0, "sim.record_rate_hz": 1e4})
        x = fluidamp.simulate(s).trace.iloc[:-1]
        tt, v, rho = x.t.to_numpy(), x.v_p.to_numpy(), s.data["controller"]["rho"]
        p = (rho * x.f_h.to_numpy() - x.f_a.to_numpy()) * v
        e = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(tt))])
        ke = 0.5 * s.data["plant"]["m_p"] * v * v
        sl = x.supply_j.to_numpy()
        return np.max(np.abs(ke - ke[0] + e - sl)) / np.max(np.abs(sl))

    v, dv = spread(identity, sc)
    bound_row(f"{t}::supply_is_tool_kinetic…", "gap / max S", v, dv, 1e-4, "<")
    for name in tr.REFERENCE_RIG:
        def obs(s):
            s = s.with_overrides({"sim.record_rate_hz": 1e4})
            x = fluidamp.simulate(s).trace.iloc[:-1]
            tt, v, rho = x.t.to_numpy(), x.v_p.to_numpy(), s.data["controller"]["rho"]
            p = (rho * x.f_h.to_numpy() - x.f_a.to_numpy()) * v
            e = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(tt))])
            tick = np.round(tt * 1e4).astype(int) % 10 == 0
            return np.max(np.abs(x.e_port_ctrl.to_numpy()[tick] - e[tick])) / np.max(np.abs(e))
        v, dv = spread(obs, load(name))
        bound_row(f"{t}::passivity_observer…", f"{name} |E_port − true| / max", v, dv, 0.05, "<")
    split = {n: [tr._impact_split(fluidamp.simulate(perturbed(load(n), k)).trace) for k in (0, *KS)] for n in ("hydraulic_wall", "hydraulic_wall_ideal_valve")}
    w, iv = split["hydraulic_wall"], split["hydraulic_wall_ideal_valve"]
    sp = lambda xs: max(abs(x - xs[0]) for x in xs[1:])  # noqa: E731
    bound_row(f"{t}::wall_error_is_the_contact_impacts…", "error share in impact windows", w[0][0], sp([x[0] for x in w]), 0.3, ">")
    bound_row(f"{t}::wall_error_is_the_contact_impacts…", "time share", w[0][1], sp([x[1] for x in w]), 0.15, "<")
    bound_row(f"{t}::wall_error_is_the_contact_impacts…", "outside / (0.5 inside)", w[0][3] / (0.5 * w[0][2]), sp([x[3] / (0.5 * x[2]) for x in w]), 1.0, "<")
    bound_row(f"{t}::wall_error_is_the_contact_impacts…", "inside / (2.5 ideal inside)", w[0][2] / (2.5 * iv[0][2]), sp([a[2] / (2.5 * b[2]) for a, b in zip(w, iv)]), 1.0, ">")
    kh2 = 7.2417e6 * 2.1e-3**2
    for wgt in (0.0, 1 / 3, 2 / 3):
        theory = kh2 * (1.0 - wgt) / 2.0
        ms = [tr._low_frequency_fit(fluidamp.simulate(perturbed(sc, k).with_overrides({"controller.accel_weight": wgt})).trace)[0] for k in (0, *KS)]
        bound_row(f"{t}::felt_inertia_is_the_horizons…", f"w = {wgt:.3g}: |m − K H²(1 − w)/2| / (0.25 theory)", abs(ms[0] - theory) / (0.25 * theory), sp([abs(m - theory) / (0.25 * theory) for m in ms]), 1.0, "<")
    sc = load("pneumatic_hard_contacts")

    def contacts(s):
        x = fluidamp.simulate(s).trace
        touch = (x["f_wall"] > 1.0).to_numpy()
        return int((touch[1:] & ~touch[:-1]).sum())

    v, dv = spread(contacts, sc)
    bound_row(f"{t}::pneumatic_contacts…", "separate contacts (count)", v, dv, 6, ">")


def end_stops():
    import copy

    t = "test_reproductions"

    def without_stops(sc, keys):
        d = copy.deepcopy(sc.data)
        for k in keys:
            d["controller"].pop(k)
        return fluidamp.scenario.Scenario(d, sc.source)

    one = ("x_v_min", "x_v_max", "x_v_stop_tau")
    soft = load("hydraulic_free_load", duration=30.0, **{"human.stiffness": 500.0, "human.damping": 50.0, "sim.record_rate_hz": 1000.0})
    name = "virtual_end_stops_keep_a_soft_operator…"
    v, dv = spread(fig("max_oscillation_n"), without_stops(soft, one))
    bound_row(f"{t}::{name}", "without stops: largest oscillation [N]", v, dv, 350.0, ">")
    v, dv = spread(fig("max_oscillation_n"), soft)
    bound_row(f"{t}::{name}", "with stops: largest oscillation [N]", v, dv, 200.0, "<")
    v, dv = spread(lambda s: float(fluidamp.simulate(s).trace["x_p"].min()), soft)
    bound_row(f"{t}::{name}", "with stops: lowest x_p [m]", v, dv, -0.097, ">")
    v, dv = spread(fig("virtual_stop_fraction"), soft)
    bound_row(f"{t}::{name}", "with stops: held fraction", v, dv, 0.01, ">")

    arm = ("q_v_min", "q_v_max", "q_v_stop_tau")
    pulled = load("hydraulic_2dof_free_load", **{"human.motion_y.amplitude": 0.2})
    name = "arm_virtual_stops_keep_the_carriage…"

    def r_min(s):
        return float(fluidamp.simulate(s, allow_divergence=True).trace["x_p_reach"].min())

    def f_stop(s):
        return float(fluidamp.simulate(s, allow_divergence=True).trace["f_env_reach"].abs().max())

    free = without_stops(pulled, arm)
    for what, f, bound, sense in (("r_min [m]", r_min, 0.401, "<"), ("rack stop force [N]", f_stop, 3000.0, ">"), ("largest oscillation [N]", fig("max_oscillation_n"), 60.0, ">")):
        v, dv = spread(f, free)
        bound_row(f"{t}::{name}", f"without stops: {what}", v, dv, bound, sense)
    for what, f, bound, sense in (("r_min [m]", r_min, 0.41, ">"), ("rack stop force [N]", f_stop, 1000.0, "<"), ("oscillation / threshold", osc_ratio, 1.0, "<"), ("held fraction", fig("virtual_stop_fraction"), 0.1, ">")):
        v, dv = spread(f, pulled)
        bound_row(f"{t}::{name}", f"with stops: {what}", v, dv, bound, sense)
    v, dv = spread(passive_margin, pulled)
    bound_row(f"{t}::{name}", "with stops: passive [J]", v, dv, 0.0, ">")


def force_tracking():
    from fluidamp.sweep import classify

    t = "test_force_tracking"
    sc = load("hydraulic_free_load", duration=2.0, controller={"kind": "force_tracking"})
    v, dv = spread(fig("force_tracking_rms_ratio"), sc)
    bound_row(f"{t}::reference_tuning…", "baseline force error", v, dv, 0.06, "<")

    def amp(s):
        x = fluidamp.simulate(s).trace
        r = classify(x["t"].to_numpy(), (x["f_a"] - x["rho_f_h"]).to_numpy(), rho_f_h=x["rho_f_h"].to_numpy(), status=x["status"].to_numpy())
        return r["osc_amplitude_n"] / r["osc_threshold_n"]

    v, dv = spread(amp, sc)
    bound_row(f"{t}::reference_tuning…", "stable: oscillation / threshold", v, dv, 1.0, "<")


PAPER_LAW = {"controller.m_v": 2.0, "controller.valve_model": {"spool_bandwidth_hz": 0.0, "loop_delay": 0.0}, "controller.accel_weight": 0.0,
             "controller.observer_spring_fusion_hz": 0.0, "controller.lambda": 0.0, "controller.b": 400.0, "controller.k_f": 100.0,
             "controller.c_v": 0.0, "controller.po_damping": 0.0, "controller.observer_bandwidth": 300.0, "controller.observer_force_weight": 1.0}


def rust_sim_figures():
    """The figures of crates/fluidamp-sim/tests that come from closed-loop
    runs, reproduced here through the same scenarios for their spread."""
    t = "sim tests/sim/physics.rs"
    imp = load("hydraulic_free_load", **PAPER_LAW, **{"plant.kind": "hydraulic_ideal", "duration": 3.0, "payload": []})
    v, dv = spread(fig("force_tracking_rms_ratio"), imp)
    bound_row(f"{t}::implicit_virtual_mass_is_stable…", "implicit force error", v, dv, 0.06, "<")
    e = spread(fig("force_tracking_rms_ratio", **{"controller.discretisation": "explicit"}), imp)
    bound_row(f"{t}::implicit_virtual_mass_is_stable…", "explicit / (10 implicit)", e[0] / (10 * v), (e[1] + 10 * dv) / (10 * v), 1.0, ">")
    ideal = load("hydraulic_free_load", **PAPER_LAW, **{"plant.valve.spool_bandwidth_hz": 0.0})
    v, dv = spread(fig("force_tracking_rms_ratio"), ideal)
    bound_row(f"{t}::paper_law_tracks_on_truth_plant…", "ideal spool force error", v, dv, 0.05, "<")
    v, dv = spread(fig("max_abs_v_e_m_s"), ideal)
    bound_row(f"{t}::paper_law_tracks_on_truth_plant…", "ideal spool max |v_E| [m/s]", v, dv, 0.02, "<")
    v, dv = spread(fig("force_tracking_rms_ratio"), load("hydraulic_free_load", **PAPER_LAW, **{"plant.valve.spool_bandwidth_hz": 100.0}))
    bound_row(f"{t}::paper_law_tracks_on_truth_plant…", "100 Hz spool force error", v, dv, 1.0, ">")
    law = {k: v for k, v in PAPER_LAW.items() if k != "controller.valve_model"}
    real = load("hydraulic_free_load", **law, **{"controller.valve_model": {}, "plant.valve.spool_bandwidth_hz": 100.0})
    v, dv = spread(fig("force_tracking_rms_ratio"), real)
    bound_row(f"{t}::the_valve_in_the_model…", "100 Hz spool, valve model: force error", v, dv, 0.10, "<")
    v, dv = spread(osc_ratio, real)
    bound_row(f"{t}::the_valve_in_the_model…", "stable: oscillation / threshold", v, dv, 1.0, "<")
    net = real.with_overrides({"controller.po_damping": 400.0})
    v, dv = spread(passive_margin, net)
    bound_row(f"{t}::the_valve_in_the_model…", "with the PC: passive [J]", v, dv, 0.0, ">")
    t = "sim tests/sim/faults.rs"
    for name, allowed in (("load_cell_nan", 1e-9), ("stuck_encoder", 0.25), ("supply_drop", 0.02), ("late_sample", 1e-9)):
        sc = fluidamp.load_scenario(D / "faults" / f"{name}.toml")

        def after(s, bare=False):
            x = fluidamp.simulate(s.with_overrides({"supervisor": None}) if bare else s, allow_divergence=True).trace
            tt = x.t.to_numpy()
            i0 = int(np.argmax(tt >= 1.0))
            st = x.status.to_numpy().astype(np.int64)
            fault = np.flatnonzero((st[i0:] & 8) != 0)
            det = tt[i0 + fault[0]] - 1.0 if len(fault) else math.inf
            vp, fh, xp = x.v_p.to_numpy(), x.f_h.to_numpy(), x.x_p.to_numpy()
            pw = -fh[i0:] * vp[i0:]
            e = np.concatenate([[0.0], np.cumsum(0.5 * (pw[1:] + pw[:-1]) * np.diff(tt[i0:]))])
            v_end = float(np.max(np.abs(vp[tt >= tt[-1] - 0.5])))
            travel = float(np.max(np.abs(xp[i0:] - xp[i0])))
            ke = 0.5 * s.data["plant"]["m_p"] * vp[i0] ** 2
            bound = ke + s.data["plant"]["m_p"] * s.data["plant"]["gravity"] * travel
            return det, v_end, travel, float(np.max(e)), bound

        base = after(sc)
        pert = [after(perturbed(sc, k)) for k in KS]
        sp = lambda i: max(abs(p[i] - base[i]) for p in pert)  # noqa: E731
        if allowed > 1e-6:
            bound_row(f"{t}::every_fault_latches…", f"{name}: detection latency [s]", base[0], sp(0), allowed, "<")
        else:
            ROWS.append((f"{t}::every_fault_latches…", f"{name}: detected in the same update", f"{base[0]:.3g}", "≤ 1e-9 s", "-", f"{sp(0):.2g}", "-", "yes" if base[0] <= 1e-9 and sp(0) == 0 else "NO"))
        bound_row(f"{t}::every_fault_latches…", f"{name}: v_end [m/s]", base[1], sp(1), 1e-3, "<")
        bound_row(f"{t}::every_fault_latches…", f"{name}: travel [m]", base[2], sp(2), 2e-3, "<")
        bound_row(f"{t}::every_fault_latches…", f"{name}: energy to operator / bound", base[3] / base[4], max(abs(p[3] / p[4] - base[3] / base[4]) for p in pert), 1.0, "<")
        if name in ("stuck_encoder", "supply_drop"):
            b = after(sc, bare=True)
            bp = [after(perturbed(sc, k), bare=True) for k in KS]
            bound_row(f"{t}::without_the_supervisor…", f"{name}, bare law: v_end [m/s] (or travel {b[2]:.4g} m > 5e-3)", b[1], max(abs(p[1] - b[1]) for p in bp), 1e-3, ">")
    # The 2-DOF arm's supervisor (tests/sim/arm.rs): the first fault report.
    t = "sim tests/sim/arm.rs"
    arm = fluidamp.load_scenario(D / "faults" / "hydraulic_2dof_stuck_reach_encoder.toml")

    def first_fault(s):
        f = fluidamp.simulate(s).summary["faults"][0]
        return f["detection_latency_s"], f["travel_after_m"]

    cases = [(f"stuck {c}", "the_arm_supervisor_closes…", arm.with_overrides({"sensors.fault": [{"kind": "stuck", "channel": c, "start": 1.0, "duration": 0.0}]}), 0.1) for c in ("r", "theta")]
    with tempfile.TemporaryDirectory() as tmp:
        # A new table cannot come in as an override: the supply drop is written out.
        text = (D / "faults" / "hydraulic_2dof_stuck_reach_encoder.toml").read_text()
        text = text.replace('[[sensors.fault]]\nkind = "stuck"\nchannel = "r"', '[[sensors.fault]]\nkind = "offset"\nchannel = "r"\nvalue = 0.0', 1)
        path = Path(tmp) / "supply.toml"
        path.write_text(text + "\n[supply_drop]\nstart = 1.0\npressure = 1.0e6\ntime_constant = 0.02\n")
        drop = fluidamp.load_scenario(path).with_overrides({"sensors.fault": []})
        for what, test, sc, latency in cases + [("supply drop", "a_supply_drop_on_the_arm…", drop, None)]:
            base = first_fault(sc)
            pert = [first_fault(perturbed(sc, k)) for k in KS]
            sp = lambda i: max(abs(p[i] - base[i]) for p in pert)  # noqa: E731
            if latency is None:
                bound_row(f"{t}::{test}", f"{what}: detection latency [s] > 6.8 ms", base[0], sp(0), 0.0068, ">")
                bound_row(f"{t}::{test}", f"{what}: detection latency [s] < 9.2 ms", base[0], sp(0), 0.0092, "<")
            else:
                bound_row(f"{t}::{test}", f"{what}: detection latency [s]", base[0], sp(0), latency, "<")
            bound_row(f"{t}::{test}", f"{what}: travel [m]", base[1], sp(1), 5e-3, "<")


def rust_closures():
    """Integration-error figures of the Rust tests, through the same scenarios."""
    t = "sim tests/sim/arm.rs::ledger_closes…"
    for name, ov, b in (("hydraulic_2dof_free_load", {}, 1e-9), ("hydraulic_2dof_wall", {}, 1e-6),
                        ("hydraulic_2dof_wall", {"wall.0.damping": 0.0, "sim.step": 5e-5}, 5e-9)):
        sc = load(name, **{"pitch.kind": "hydraulic_ideal", "reach.kind": "motor_ideal", "duration": 5.0, **ov})
        v, dv = spread(fig("ledger_closure_rel_error"), sc)
        bound_row(t, f"{name} {ov or ''}: closure", v, dv, b, "<")
    sc = load("hydraulic_2dof_wall", **{"pitch.kind": "hydraulic_ideal", "reach.kind": "motor_ideal", "duration": 5.0})
    coarse = spread(fig("ledger_closure_rel_error"), sc)
    fine = spread(fig("ledger_closure_rel_error", **{"sim.step": 2.5e-5}), sc)
    bound_row(t, "wall: closure at h/4 / (closure at h / 8)", fine[0] / (coarse[0] / 8), (fine[1] + fine[0] * coarse[1] / coarse[0]) / (coarse[0] / 8), 1.0, "<")
    t = "sim tests/sim/pneumatic.rs::ledger_closes…"
    for name, step in (("pneumatic_free_load", 1e-4), ("pneumatic_hard_contacts", 5e-5)):
        sc = load(name, **{"plant.kind": "pneumatic_ideal", "plant.friction.viscous": 0.0, "plant.friction.coulomb": 0.0, "plant.friction.stribeck": 0.0,
                           "duration": 4.0, "sim.step": step})
        v, dv = spread(fig("ledger_closure_rel_error"), sc)
        bound_row(t, f"{name}: closure", v, dv, 1e-6, "<")
    t = "sim tests/sim/physics.rs::merged_steps_stay_within…"
    q = {"sensors.x_p.quantum": 0.0, "sensors.f_a.noise_std": 0.0, "sensors.f_h.noise_std": 0.0, "sensors.pressure.noise_std": 0.0, "duration": 4.0}

    def gaps(s):
        a = fluidamp.simulate(s).trace
        b = fluidamp.simulate(s.with_overrides({"sim.step": 1e-5, "sim.max_step": 0.0})).trace
        w = lambda c: float(np.max(np.abs(a[c].to_numpy() - b[c].to_numpy())))  # noqa: E731
        return w("x_p"), w("v_p"), max(w("p1"), w("p2")), w("f_a")

    sc = load("hydraulic_free_load", **q)
    base = gaps(sc)
    pert = [gaps(perturbed(sc, k)) for k in KS]
    for i, (label, b) in enumerate((("x_p [m]", 0.5e-6), ("v_p [m/s]", 0.075e-3), ("pressure [Pa]", 1250.0), ("F_a [N]", 0.5))):
        bound_row(t, f"merged vs 1e-5 s steps: {label}", base[i], max(abs(p[i] - base[i]) for p in pert), b, "<")


def main():
    rust_closures()
    rust_sim_figures()
    reproductions()
    reproduction_traces()
    end_stops()
    force_tracking()
    print("| test | comparison | measured | bound | margin | spread | margin/spread | decisive |")
    print("|---|---|---|---|---|---|---|---|")
    for r in ROWS:
        print("| " + " | ".join(str(x) for x in r) + " |")


if __name__ == "__main__":
    main()

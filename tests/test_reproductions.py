"""The paper's reproductions (Figs. 5 to 8) against the issues' targets.

Targets not yet met are marked ``xfail(strict=True)`` with the measured
figure: the test fails loudly the day a change meets the target, so the
marker and docs/results.md must then be updated.
"""

import pytest

import fluidamp


@pytest.fixture(scope="module")
def runs():
    return {sc.name: fluidamp.simulate(sc, allow_divergence=True).summary for sc in fluidamp.paper_scenarios()}


def test_reproductions_run_to_the_end(runs):
    for name, s in runs.items():
        assert s["diverged_at_s"] is None, name
        assert s["sim_time_s"] == pytest.approx(10.0)
    assert set(runs) == {*REFERENCE_RIG, *IDEAL_VALVE, *PNEUMATIC, *TWO_DOF}


REFERENCE_RIG = ("hydraulic_free_load", "hydraulic_wall")
IDEAL_VALVE = ("hydraulic_free_load_ideal_valve", "hydraulic_wall_ideal_valve")
PNEUMATIC = ("pneumatic_free_load", "pneumatic_hard_contacts")
TWO_DOF = ("hydraulic_2dof_free_load", "hydraulic_2dof_wall")


def test_2dof_reproductions_meet_targets(runs):
    # Targets on the paper's 2-DOF rig at 1 kHz (ideal spools), with the
    # table `fluidamp design` gives (scripts/design_shipped.py): per-axis
    # force error <= 0.05, passive (n-DOF supply rate) and stable. Measured
    # 0.013 / 0.015 (free load) and 0.015 / 0.012 (wall), pitch / reach.
    for name in TWO_DOF:
        s = runs[name]
        assert s["passive"] and s["stable"], name
        assert [a["name"] for a in s["axes"]] == ["pitch", "reach"]
        for a in s["axes"]:
            assert a["force_tracking_rms_ratio"] <= 0.05, (name, a)


def test_2dof_rig_with_100hz_spools_meets_targets_with_the_designed_table():
    # The same arm with the one-axis reference rig's 100 Hz spool on both
    # actuators (scenarios/valves/), its table from `fluidamp design`: the
    # valve model per actuator. Measured 0.021 / 0.023 (free load) and
    # 0.025 / 0.020 (wall), passive and stable.
    d = fluidamp.scenario.SCENARIO_DIR / "valves"
    for n in ("free_load", "wall"):
        sc = fluidamp.load_scenario(d / f"hydraulic_2dof_{n}_100hz_spool.toml")
        assert sc.data["pitch"]["valve"]["spool_bandwidth_hz"] == 100.0 and sc.data["reach"]["valve"]["spool_bandwidth_hz"] == 100.0
        s = fluidamp.simulate(sc).summary
        assert s["passive"] and s["stable"], n
        for a in s["axes"]:
            assert a["force_tracking_rms_ratio"] <= 0.05, (n, a)


def test_2dof_ledger_gap_is_the_motor_leakage():
    # On the truth plant the ledger's closure gap is the energy the
    # controller's model does not know about. On the 2-DOF free-load run it is
    # dominated by the reach motor's cross-port leakage (holding the carriage
    # against gravity needs a steady flow the rack does not show): measured
    # 0.61 of the ledger's scale with the shipped leakage, 0.015 without.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_2dof_free_load.toml")
    leak = fluidamp.simulate(sc).summary["ledger_closure_rel_error"]
    tight = fluidamp.simulate(sc.with_overrides({"reach.leakage": 0.0})).summary["ledger_closure_rel_error"]
    assert tight < 0.03 and leak > 10 * tight, (leak, tight)


def test_reference_rig_is_passive_and_stable_in_both_figures_with_the_designed_gains(runs):
    # The shipped reference-rig table comes from `fluidamp design --rate
    # 1000` (scripts/design_shipped.py): the valve model of the 100 Hz spool
    # and the 0.1 ms loop delay, accel_weight 1/3, m_v = 0.2 kg. Passive and
    # stable with the 100 Hz spool at 1 kHz. Measured 0.057 / 0.104 force
    # error, largest oscillation 14 N / 9 N against the 50 N threshold
    # (docs/results.md). The wall figure moves by up to ~0.003
    # when the rig's mass changes by a few ulp (contacts are chaotic), so
    # its bound sits well above that.
    for name, err in (("hydraulic_free_load", 0.08), ("hydraulic_wall", 0.15)):
        s = runs[name]
        assert s["passive"] and s["stable"], (name, s["stability"], s["max_oscillation_n"])
        assert s["force_tracking_rms_ratio"] < err, name
        assert s["coordination_rms_m"] < 1e-3, name


def test_passivity_controller_is_what_makes_the_undamped_law_passive(runs):
    # docs/theory.md 4.5. The shipped files have no constant virtual damper
    # (c_v = 0); without the passivity controller the free-motion figure
    # leaks energy to the operator (measured min S = -0.29 J), with it it
    # is passive, at no cost in tracking (0.0568 against 0.0564), where a
    # constant c_v = 200 N s/m, the other way to passivity, costs 2.3x (0.132).
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_free_load.toml")
    off = fluidamp.simulate(sc.with_overrides({"controller.po_damping": 0.0})).summary
    const = fluidamp.simulate(sc.with_overrides({"controller.po_damping": 0.0, "controller.c_v": 200.0})).summary
    on = runs["hydraulic_free_load"]
    assert not off["passive"] and off["supply_energy_min_j"] < -0.1, off["supply_energy_min_j"]
    assert on["passive"]
    assert on["force_tracking_rms_ratio"] < 1.1 * off["force_tracking_rms_ratio"]
    assert const["passive"] and const["force_tracking_rms_ratio"] > 2.0 * on["force_tracking_rms_ratio"], const["force_tracking_rms_ratio"]


def test_coordination_stiffness_keeps_the_coordination_error_bounded():
    # docs/theory.md 3. Without k_E nothing in the law feeds E = x_p - x_v
    # back and it drifts: 8.6 mm rms over 200 s of Fig. 5 (149 mm at
    # 2000 s); with the designed k_E = K/k_f over 1 s it stays at what a
    # 10 s run has (0.17 mm over 200 s, 0.175 mm in 10 s).
    # Thresholds sit a factor 3 or more from both.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_free_load.toml")
    sc = sc.with_overrides({"duration": 200.0, "sim.record_rate_hz": 100.0})
    assert sc.data["controller"]["k_e"] > 0
    held = fluidamp.simulate(sc).summary
    free = fluidamp.simulate(sc.with_overrides({"controller.k_e": 0.0})).summary
    assert held["coordination_rms_m"] < 1.5e-3, held["coordination_rms_m"]
    assert free["coordination_rms_m"] > 4e-3, free["coordination_rms_m"]
    assert held["stable"] and abs(held["force_tracking_rms_ratio"] - free["force_tracking_rms_ratio"]) < 0.1 * free["force_tracking_rms_ratio"]


def _port_energy_trace(name, **ov):
    """A 10 kHz trace of `name` and the truth plant's port energy
    int (rho F_h - F_a) v_p dt along it (trapezoid)."""
    import numpy as np

    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / f"{name}.toml")
    sc = sc.with_overrides({**ov, "sim.record_rate_hz": 1e4})
    tr = fluidamp.simulate(sc).trace.iloc[:-1]
    t, v, rho = tr.t.to_numpy(), tr.v_p.to_numpy(), sc.data["controller"]["rho"]
    p_port = (rho * tr.f_h.to_numpy() - tr.f_a.to_numpy()) * v
    e_port = np.concatenate([[0.0], np.cumsum(0.5 * (p_port[1:] + p_port[:-1]) * np.diff(t))])
    return sc, tr, e_port


def test_supply_is_tool_kinetic_energy_plus_port_energy():
    # The identity the passivity observer rests on (theory.md 4.1):
    # S(t) = dKE_p(t) + int (rho F_h - F_a) v_p dt on the truth plant (payload
    # in F_env), from the trace alone (trapezoid at 10 kHz) against the
    # ledger's S, through the payload events of Fig. 5 (measured 3e-6 of max S).
    import numpy as np

    sc, tr, e_port = _port_energy_trace("hydraulic_free_load", duration=8.0)
    v = tr.v_p.to_numpy()
    ke = 0.5 * sc.data["plant"]["m_p"] * v * v
    s_ledger = tr.supply_j.to_numpy()
    gap = np.max(np.abs(ke - ke[0] + e_port - s_ledger))
    assert gap < 1e-4 * np.max(np.abs(s_ledger)), (gap, np.max(np.abs(s_ledger)))


def test_passivity_observer_tracks_the_true_port_energy():
    # The controller's E_port (trace column e_port_ctrl: its trapezoid sum
    # over the quantised encoder increments and the noisy load cells, at
    # 1 kHz) against the true port energy of the truth plant (10 kHz trace),
    # compared at the controller's sampling instants. Measured: within
    # 0.014 J of 0.60 J (Fig. 5) and 0.0028 J of 0.33 J (Fig. 6).
    import numpy as np

    for name in REFERENCE_RIG:
        _, tr, e_true = _port_energy_trace(name)
        tick = np.round(tr.t.to_numpy() * 1e4).astype(int) % 10 == 0
        gap = np.max(np.abs(tr.e_port_ctrl.to_numpy()[tick] - e_true[tick]))
        scale = np.max(np.abs(e_true))
        assert scale > 0.1 and gap < 0.05 * scale, (name, gap, scale)


def _with_valve_model(name, **vm):
    import copy

    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / f"{name}.toml")
    d = copy.deepcopy(sc.data)
    d["controller"]["valve_model"] = vm
    return fluidamp.scenario.Scenario(d, sc.source)


def test_the_valve_model_is_what_makes_the_real_valve_work(runs):
    # docs/theory.md 4. The same designed gains with a controller that
    # believes the valve ideal (no spool, no delay: plan and horizon of one
    # period) ring on the 100 Hz spool (measured 5.9 and 16.5, ~1.8 kN
    # oscillation, not passive). And the ideal-valve rig's gains with a
    # controller that expects a 100 Hz spool over-lead it (4.0). The model
    # must be the rig's valve, which `fluidamp design` takes from the file.
    for name in REFERENCE_RIG:
        s = fluidamp.simulate(_with_valve_model(name, spool_bandwidth_hz=0.0, loop_delay=0.0, plan_periods=1, horizon_periods=1), allow_divergence=True).summary
        assert s["stability"] == "unstable" and s["force_tracking_rms_ratio"] > 1.0, (name, s["force_tracking_rms_ratio"])
    s = fluidamp.simulate(_with_valve_model("hydraulic_free_load_ideal_valve", spool_bandwidth_hz=100.0, plan_periods=2, horizon_periods=2), allow_divergence=True).summary
    assert s["stability"] == "unstable" and s["force_tracking_rms_ratio"] > 1.0, s["force_tracking_rms_ratio"]


def test_ideal_valve_reproductions_meet_targets(runs):
    # Where the valve is not the limit, the designed gains (one-period plan,
    # H = 1.1 ms) meet the reproduction targets at 1 kHz: <= 5 % force error,
    # passive and stable in both figures (measured 0.0155 and 0.0368).
    for name in IDEAL_VALVE:
        s = runs[name]
        assert s["force_tracking_rms_ratio"] <= 0.05, name
        assert s["passive"] and s["stable"], name
        assert s["coordination_rms_m"] < 1e-3, name


@pytest.mark.xfail(strict=True, reason="issue target 0.03 not met in free motion with the 100 Hz spool at 1 kHz: measured 0.057, passive and stable (docs/results.md: the 2.1 ms horizon's felt inertia)")
def test_force_tracking_target_free_load_reference_rig_1khz(runs):
    assert runs["hydraulic_free_load"]["force_tracking_rms_ratio"] <= 0.03


@pytest.mark.xfail(strict=True, reason="issue target 0.05 not met against the wall with the 100 Hz spool at 1 kHz: measured 0.104, passive and stable; the error is in the contact impacts (docs/results.md)")
def test_force_tracking_target_wall_reference_rig_1khz(runs):
    assert runs["hydraulic_wall"]["force_tracking_rms_ratio"] <= 0.05


def _impact_split(tr, before=0.02, after=0.15):
    """Force error of a wall trace split at the contact impacts: windows
    from `before` s ahead of each new contact to `after` s behind it.
    Returns (share of the error energy in them, share of the time, rms
    ratio inside them, rms ratio outside them), after the first 0.5 s."""
    import numpy as np

    tr = tr[tr.t >= 0.5]
    t, e = tr.t.to_numpy(), (tr.f_a - tr.rho_f_h).to_numpy()
    scale = np.sqrt(np.mean(tr.rho_f_h.to_numpy() ** 2))
    touching = (tr.f_wall.to_numpy() != 0.0).astype(int)
    w = np.zeros(len(t), bool)
    for i in np.flatnonzero(np.diff(touching) == 1) + 1:
        w |= (t >= t[i] - before) & (t <= t[i] + after)
    rms = lambda x: float(np.sqrt(np.mean(x**2))) / scale  # noqa: E731
    return float((e[w] ** 2).sum() / (e**2).sum()), float(w.mean()), rms(e[w]), rms(e[~w])


def test_wall_error_is_the_contact_impacts_and_the_valve_makes_them():
    # What limits Fig. 6 (docs/results.md): the operator's return to the
    # wall strikes it and bounces (the wall's own restitution at 1e3 N s/m);
    # while the tool decelerates the lagging valve keeps feeding the fluid
    # spring. Measured: 41 % of the error energy in the impact windows, 10 %
    # of the time; 0.229 rms inside them against 0.052 with the ideal spool;
    # 0.092 outside them.
    runs = {}
    for name in ("hydraulic_wall", "hydraulic_wall_ideal_valve"):
        sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / f"{name}.toml")
        runs[name] = _impact_split(fluidamp.simulate(sc).trace)
    share, time_share, inside, outside = runs["hydraulic_wall"]
    assert share > 0.3 and time_share < 0.15, runs
    assert outside < 0.5 * inside, runs
    assert inside > 2.5 * runs["hydraulic_wall_ideal_valve"][2], runs


def _low_frequency_fit(tr):
    """Least-squares fit, below 2 Hz, of the force error F_a - rho F_h to
    -(m a_p + c v_p + f0): the inertia m [kg] and drag c [N s/m] the
    operator feels on top of the tool's own, and the rms of that band [N]."""
    import numpy as np
    from scipy.signal import butter, filtfilt

    tr = tr[tr.t >= 0.5]
    t = tr.t.to_numpy()
    bb, aa = butter(2, 2.0 / (0.5 / np.median(np.diff(t))))
    lp = lambda x: filtfilt(bb, aa, x)  # noqa: E731
    err = lp((tr.f_a - tr.rho_f_h).to_numpy())
    v = tr.v_p.to_numpy()
    x = np.c_[lp(np.gradient(v, t)), lp(v), np.ones_like(t)]
    coef, *_ = np.linalg.lstsq(x, err, rcond=None)
    return -coef[0], -coef[1], float(np.sqrt(np.mean(err**2)))


def test_felt_inertia_is_the_horizons_unpredicted_share():
    # docs/theory.md 4.4. The valve model predicts the delivered force over
    # the horizon H = 2.1 ms (0.1 ms delay + a two-period spool plan at
    # 1 kHz); of the plant acceleration over H only the share accel_weight w
    # is predicted, and the rest is felt by the operator as an extra inertia
    # K H^2 (1 - w) / 2 (K = 7.24 MN/m, K H^2 = 31.9 kg). Fitted below 2 Hz in
    # Fig. 5: 18.5, 12.0, 5.3 kg at w = 0, 1/3, 2/3 against 16.0, 10.6,
    # 5.3 kg predicted.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_free_load.toml")
    kh2 = 7.2417e6 * 2.1e-3**2
    for w in (0.0, 1 / 3, 2 / 3):
        r = fluidamp.simulate(sc.with_overrides({"controller.accel_weight": w}))
        m, _, _ = _low_frequency_fit(r.trace)
        theory = kh2 * (1.0 - w) / 2.0
        assert abs(m - theory) < 0.25 * theory, (w, m, theory)
        assert r.summary["passive"] and r.summary["stable"], w


def test_implicit_virtual_mass_is_what_makes_1khz_work(runs):
    # Same ideal-valve scenarios with forward Euler on the virtual mass:
    # sqrt(K/m_v) T_s ~ 6 with the designed m_v = 0.2 kg, the sampled virtual
    # mass rings (measured 4.0, 10.2).
    for name in IDEAL_VALVE:
        sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / f"{name}.toml")
        s = fluidamp.simulate(sc.with_overrides({"controller.discretisation": "explicit"}), allow_divergence=True).summary
        assert s["force_tracking_rms_ratio"] > 10 * runs[name]["force_tracking_rms_ratio"], name


def test_virtual_end_stops_keep_a_soft_operator_off_the_cylinder_stop():
    # docs/theory.md 4.1. Fig. 5's rig held by a soft 500 N/m operator: the
    # 9.7 kg payload carries the tool down onto the lower end stop (1e8 N/m,
    # at -0.1 m). Without the virtual end stops the loop is then caught in a
    # saturated limit cycle (measured 1168 N, the tool on the stop at
    # -100.1 mm, min S -3.4 J); with the designed stops (5 % of the stroke
    # inside, 0.2 s approach) the tool comes to rest short of the cylinder's
    # stop: lowest x_p -88.4 mm, largest oscillation 30 N (stable against
    # 50 N), passive. The bounds sit far from both figures.
    import copy

    import numpy as np

    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_free_load.toml")
    c = sc.data["controller"]
    assert c["x_v_min"] == pytest.approx(-0.09) and c["x_v_max"] == pytest.approx(0.09) and c["x_v_stop_tau"] > 0
    soft = sc.with_overrides({"duration": 30.0, "human.stiffness": 500.0, "human.damping": 50.0, "sim.record_rate_hz": 1000.0})
    d = copy.deepcopy(soft.data)
    for k in ("x_v_min", "x_v_max", "x_v_stop_tau"):
        d["controller"].pop(k)
    held = fluidamp.simulate(soft)
    free = fluidamp.simulate(fluidamp.scenario.Scenario(d, soft.source), allow_divergence=True).summary
    s, x_p = held.summary, held.trace["x_p"].to_numpy()
    assert free["stability"] == "unstable" and free["max_oscillation_n"] > 350.0, free["max_oscillation_n"]
    assert s["passive"] and s["max_oscillation_n"] < 200.0, (s["stability"], s["max_oscillation_n"])
    assert x_p.min() > -0.097, x_p.min()
    # The status says when the stops held the virtual mass, and that is not a fault.
    assert s["virtual_stop_fraction"] > 0.01 and free["virtual_stop_fraction"] == 0.0, s["virtual_stop_fraction"]  # measured 0.031
    assert s["fault_fraction"] == 0.0


def test_arm_virtual_stops_keep_the_carriage_off_its_end_stop():
    # docs/theory.md 8. The 2-DOF rig, the operator's vertical motion raised
    # to 0.2 m: the handle is pulled down and in, which carries the carriage
    # onto its inner rack stop (1e8 N/m at r = 0.4 m). Without the virtual
    # joint stops it strikes it (measured: r down to 0.3999 m, a 9.4 kN
    # stop force, an 84 N oscillation, unstable); with the designed ones
    # (5 % of each range inside, 0.2 s) the virtual reach stops at 0.42 m
    # and the carriage short of the rack stop (r >= 0.4158 m, stop force at
    # most 273 N, which is gravity and friction on the rack: no strike),
    # 17 N, stable against 50 N, passive, held 37 % of the time. The bounds
    # sit far from both figures.
    import copy

    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_2dof_free_load.toml")
    c = sc.data["controller"]
    assert c["q_v_min"][1] == pytest.approx(0.42) and c["q_v_stop_tau"] > 0
    pulled = sc.with_overrides({"human.motion_y.amplitude": 0.2})
    d = copy.deepcopy(pulled.data)
    for k in ("q_v_min", "q_v_max", "q_v_stop_tau"):
        d["controller"].pop(k)
    held = fluidamp.simulate(pulled)
    free = fluidamp.simulate(fluidamp.scenario.Scenario(d, pulled.source), allow_divergence=True)
    for r, stops in ((held, True), (free, False)):
        r.r_min, r.f_stop = r.trace["x_p_reach"].min(), r.trace["f_env_reach"].abs().max()
    assert free.r_min < 0.401 and free.f_stop > 3000.0, (free.r_min, free.f_stop)
    assert free.summary["stability"] != "stable" and free.summary["max_oscillation_n"] > 60.0, free.summary["max_oscillation_n"]
    assert held.r_min > 0.41 and held.f_stop < 1000.0, (held.r_min, held.f_stop)
    s = held.summary
    assert s["stability"] == "stable" and s["passive"], (s["stability"], s["max_oscillation_n"])
    assert s["virtual_stop_fraction"] > 0.1 and free.summary["virtual_stop_fraction"] == 0.0 and s["fault_fraction"] == 0.0


def test_pneumatic_reproductions_meet_targets(runs):
    # Figs. 7 and 8 on the pneumatic truth plant (energy-equation chambers
    # with wall heat transfer, 100 Hz spool, seal friction, F_a from the
    # chamber pressures) with the paper's lambda = 0 law at 1 kHz, m_v = 1 kg.
    # Targets: force error <= 0.10 in both, coordination <= 1 mm in free
    # motion and <= 3.5 mm with hard contacts, passive in both. Measured
    # 0.0186 / 0.285 mm and 0.0418 / 1.38 mm (docs/results.md).
    for name, coordination in (("pneumatic_free_load", 1e-3), ("pneumatic_hard_contacts", 3.5e-3)):
        s = runs[name]
        assert s["force_tracking_rms_ratio"] <= 0.10, name
        assert s["coordination_rms_m"] <= coordination, name
        assert s["passive"], name
        assert s["valve_saturation_fraction"] == 0.0, name


def test_pneumatic_hard_contacts_with_valve_centre_leakage():
    # A real proportional valve leaks at its centre, about 1e-10 m^3/(s Pa)
    # per edge: Fig. 8 must still coordinate within 3.5 mm, passive and
    # stable. Measured 3.31 mm (1.38 mm without leakage), force error 0.042;
    # a 1e-6 change of the mass moves it by 4e-9 m.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "pneumatic_hard_contacts.toml")
    s = fluidamp.simulate(sc.with_overrides({"plant.pneumatic.valve.leakage": 1e-10})).summary
    assert s["coordination_rms_m"] <= 3.5e-3 and s["passive"] and s["stable"], s["coordination_rms_m"]


def test_pneumatic_contacts_are_made_and_held():
    # Fig. 8 must really strike the obstacle several times (contact force
    # > 50 N, six separate contacts), not just approach it.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "pneumatic_hard_contacts.toml")
    tr = fluidamp.simulate(sc).trace
    touching = (tr["f_wall"] > 1.0).to_numpy()
    contacts = int((touching[1:] & ~touching[:-1]).sum())
    assert contacts >= 6, contacts
    assert tr["f_wall"].max() > 50.0


def test_pneumatic_isothermal_assumption_costs_little(runs):
    # The controller assumes isothermal air; with an isothermal truth plant
    # the free-motion error is 0.0183, with the default energy-equation plant
    # 0.0186 and with an isentropic one (n = 1.4) 0.0186 (docs/theory.md 7). Guard the
    # order of magnitude of the cost, not the digits.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "pneumatic_free_load.toml")
    iso = fluidamp.simulate(sc.with_overrides({"plant.pneumatic.thermal": "polytropic", "plant.pneumatic.n": 1.0})).summary
    adi = fluidamp.simulate(sc.with_overrides({"plant.pneumatic.thermal": "polytropic", "plant.pneumatic.n": 1.4})).summary
    assert adi["passive"] and iso["passive"]
    assert adi["force_tracking_rms_ratio"] <= 1.25 * iso["force_tracking_rms_ratio"]


def test_mid_range_valve_files_from_the_design_are_passive_and_stable():
    # scenarios/valves/: the reference rig with a 300 Hz spool and its own
    # designed table. Measured 0.051 / 0.094, passive and stable.
    d = fluidamp.scenario.SCENARIO_DIR
    mid = {n: fluidamp.simulate(fluidamp.load_scenario(d / "valves" / f"hydraulic_{n}_300hz_spool.toml")).summary for n in ("free_load", "wall")}
    for n, err in (("free_load", 0.07), ("wall", 0.13)):
        s = mid[n]
        assert s["passive"] and s["stable"] and s["force_tracking_rms_ratio"] < err, (n, s["force_tracking_rms_ratio"], s["stability"])


def test_results_doc_table_is_what_the_shipped_files_give(runs):
    # docs/results.md's paper table is generated (scripts/results_table.py);
    # the summaries here are those `fluidamp reproduce` writes.
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "results_table.py"
    spec = importlib.util.spec_from_file_location("results_table", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    doc = mod.DOC.read_text()
    assert mod.render(doc, runs) == doc, "docs/results.md is stale: run scripts/results_table.py results/summary.json"

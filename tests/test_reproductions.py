"""The paper's reproductions (Figs. 5 to 8) against the issues' targets.

Targets not yet met are marked ``xfail(strict=True)`` with the measured
figure: the test fails loudly the day a change meets the target, so the
marker and README must then be updated.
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
    # Targets on the paper's 2-DOF rig at 1 kHz (ideal spool, the
    # paper's lambda = 0 law per actuator): per-axis force error <= 0.05 and
    # passive (n-DOF supply rate). Measured 0.011 / 0.016 (free load) and
    # 0.015 / 0.012 (wall), pitch / reach (README).
    for name in TWO_DOF:
        s = runs[name]
        assert s["passive"], name
        assert [a["name"] for a in s["axes"]] == ["pitch", "reach"]
        for a in s["axes"]:
            assert a["force_tracking_rms_ratio"] <= 0.05, (name, a)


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


def test_reference_rig_is_passive_in_both_figures_with_one_tuning(runs):
    # The shipped reference-rig tuning (horizon T_p = 2 ms ~ the valve's group
    # delay, lambda = 0, passivity controller, 1 Hz prediction correction):
    # passive in free motion and against the wall with the 100 Hz spool at
    # 1 kHz. Measured 0.045 / 0.165 force error (README); the bounds guard
    # against regressions. The wall figure moves by up to 0.0026 when the
    # rig's mass changes by a few ulp (the contacts make it chaotic), so its
    # bound sits more than 10x that above it (docs/test_margins.md).
    for name, err in (("hydraulic_free_load", 0.05), ("hydraulic_wall", 0.2)):
        s = runs[name]
        assert s["passive"], name
        assert s["force_tracking_rms_ratio"] < err, name
        assert s["coordination_rms_m"] < 1e-3, name


def test_passivity_controller_is_what_makes_the_undamped_law_passive(runs):
    # docs/theory.md 4.1. The shipped files have no constant virtual damper
    # (c_v = 0); without the passivity controller neither figure is passive
    # (measured min S = -0.99 J and -0.71 J), with it both are, and in free
    # motion it costs no tracking (0.0448 against 0.0455), where a constant
    # c_v = 200 N s/m, the other way to passivity, costs 2.8x (0.126).
    for name in REFERENCE_RIG:
        sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / f"{name}.toml")
        off = fluidamp.simulate(sc.with_overrides({"controller.po_damping": 0.0}), allow_divergence=True).summary
        assert not off["passive"], name
        assert runs[name]["passive"], name
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_free_load.toml")
    off = fluidamp.simulate(sc.with_overrides({"controller.po_damping": 0.0})).summary["force_tracking_rms_ratio"]
    const = fluidamp.simulate(sc.with_overrides({"controller.po_damping": 0.0, "controller.c_v": 200.0})).summary
    on = runs["hydraulic_free_load"]["force_tracking_rms_ratio"]
    assert on < 1.05 * off, (on, off)
    assert const["passive"] and const["force_tracking_rms_ratio"] > 2.0 * on, (const["force_tracking_rms_ratio"], on)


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
    # 0.015 J of 0.80 J (Fig. 5) and 0.0011 J of 0.29 J (Fig. 6).
    import numpy as np

    for name in REFERENCE_RIG:
        _, tr, e_true = _port_energy_trace(name)
        tick = np.round(tr.t.to_numpy() * 1e4).astype(int) % 10 == 0
        gap = np.max(np.abs(tr.e_port_ctrl.to_numpy()[tick] - e_true[tick]))
        scale = np.max(np.abs(e_true))
        assert scale > 0.1 and gap < 0.05 * scale, (name, gap, scale)


def test_one_period_horizon_rings_on_contact_with_the_100hz_spool(runs):
    # The same tuning with T_p = T_s (what the sampled law does without a
    # prediction horizon): the 100 Hz spool makes the contact ring and the
    # loop stops being passive. This is the effect the horizon fixes.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_wall.toml")
    s = fluidamp.simulate(sc.with_overrides({"controller.horizon": 0.0}), allow_divergence=True).summary
    assert not s["passive"]
    assert s["force_tracking_rms_ratio"] > 1.0


def test_ideal_valve_reproductions_meet_targets(runs):
    # Where the valve is not the limit, the paper's lambda = 0 law meets the
    # reproduction targets at 1 kHz with m_v = 2 kg: <= 5 % force error and
    # passive in both figures (measured 0.046 and 0.0496 with the merged
    # steps of the files; 0.045 and 0.049 with every 1e-4 s tick).
    for name in IDEAL_VALVE:
        s = runs[name]
        assert s["force_tracking_rms_ratio"] <= 0.05, name
        assert s["passive"], name
        assert s["coordination_rms_m"] < 1e-3, name


def test_force_tracking_target_free_load_reference_rig_1khz(runs):
    # Fig. 5 with the 100 Hz spool at 1 kHz: <= 5 % (measured 0.045, passive).
    s = runs["hydraulic_free_load"]
    assert s["force_tracking_rms_ratio"] <= 0.05 and s["passive"], s["force_tracking_rms_ratio"]


@pytest.mark.xfail(strict=True, reason="target 0.05 not met against the wall with the 100 Hz spool at 1 kHz: measured 0.165, passive; 89 % of the error energy is in the contact impacts (docs/theory.md 5)")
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
    # What limits Fig. 6 (docs/theory.md 5): the operator's return to the
    # wall strikes it at ~0.054 m/s and bounces (the wall's own restitution,
    # ~0.7 at 1e3 N s/m); while the tool decelerates the lagging valve keeps
    # feeding the fluid spring. Measured: 89 % of the error energy in the
    # impact windows, 12 % of the time; 0.455 rms inside them against 0.142
    # with the ideal-spool file (an ideal spool with its own tuning, which a
    # lag-free valve needs: this file's lead and horizon over-lead there);
    # 0.059 outside them.
    runs = {}
    for name in ("hydraulic_wall", "hydraulic_wall_ideal_valve"):
        sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / f"{name}.toml")
        runs[name] = _impact_split(fluidamp.simulate(sc).trace)
    share, time_share, inside, outside = runs["hydraulic_wall"]
    # the share moves by 0.012 under a few-ulp change of the rig's mass: its
    # bound sits more than 10x that below the measured 0.886 (docs/test_margins.md)
    assert share > 0.7 and time_share < 0.15, runs
    assert outside < 0.25 * inside, runs  # measured 0.13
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


def test_prediction_correction_removes_felt_inertia():
    # docs/theory.md 4.2. The horizon's prediction K T_p (x_I' - v) assumes
    # the commanded ideal-actuator speed is delivered; the 2 ms lead against
    # a ~2.8 ms valve lag leaves a mismatch ~0.8 ms x acceleration, felt as
    # K T_p 0.8 ms ~ 12 kg of extra inertia. Measured in Fig. 5: 14.3 kg
    # without the correction, 9.6 kg with it at 1 Hz; force error 0.053 ->
    # 0.045, both passive.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_free_load.toml")
    assert sc.data["controller"]["horizon_correction_hz"] == 1.0
    on = fluidamp.simulate(sc)
    off = fluidamp.simulate(sc.with_overrides({"controller.horizon_correction_hz": 0.0}))
    m_on, _, rms_on = _low_frequency_fit(on.trace)
    m_off, _, rms_off = _low_frequency_fit(off.trace)
    assert 8.0 < m_off, m_off  # the mismatch is there to correct
    assert m_on < 0.75 * m_off and rms_on < 0.75 * rms_off, (m_on, m_off, rms_on, rms_off)
    assert on.summary["passive"] and off.summary["passive"]
    assert on.summary["force_tracking_rms_ratio"] < 0.9 * off.summary["force_tracking_rms_ratio"]


def test_implicit_virtual_mass_is_what_makes_1khz_work(runs):
    # Same ideal-valve scenarios with forward Euler on the virtual mass:
    # sqrt(K/m_v) T_s ~ 1.9, the sampled virtual mass rings (measured 5.7, 10.2).
    for name in IDEAL_VALVE:
        sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / f"{name}.toml")
        s = fluidamp.simulate(sc.with_overrides({"controller.discretisation": "explicit"}), allow_divergence=True).summary
        assert s["force_tracking_rms_ratio"] > 10 * runs[name]["force_tracking_rms_ratio"], name


def test_pneumatic_reproductions_meet_targets(runs):
    # Figs. 7 and 8 on the pneumatic truth plant (energy-equation chambers
    # with wall heat transfer, 100 Hz spool, seal friction, F_a from the
    # chamber pressures) with the paper's lambda = 0 law at 1 kHz, m_v = 1 kg.
    # Targets: force error <= 0.10 in both, coordination <= 1 mm in free
    # motion and <= 3.5 mm with hard contacts, passive in both. Measured
    # 0.022 / 0.28 mm and 0.054 / 1.5 mm (README).
    for name, coordination in (("pneumatic_free_load", 1e-3), ("pneumatic_hard_contacts", 3.5e-3)):
        s = runs[name]
        assert s["force_tracking_rms_ratio"] <= 0.10, name
        assert s["coordination_rms_m"] <= coordination, name
        assert s["passive"], name
        assert s["valve_saturation_fraction"] == 0.0, name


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
    # the free-motion error is 0.021, with the default energy-equation plant
    # 0.022 and with an isentropic one (n = 1.4) 0.023 (README). Guard the
    # order of magnitude of the cost, not the digits.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "pneumatic_free_load.toml")
    iso = fluidamp.simulate(sc.with_overrides({"plant.pneumatic.thermal": "polytropic", "plant.pneumatic.n": 1.0})).summary
    adi = fluidamp.simulate(sc.with_overrides({"plant.pneumatic.thermal": "polytropic", "plant.pneumatic.n": 1.4})).summary
    assert adi["passive"] and iso["passive"]
    assert adi["force_tracking_rms_ratio"] <= 1.25 * iso["force_tracking_rms_ratio"]


def test_mid_range_valve_files_are_passive_where_the_100hz_tuning_is_not():
    # scenarios/valves/: the reference rig with a 300 Hz spool, gains from
    # `fluidamp design` on the wall file. Measured: 0.053 / 0.101, both
    # passive. The shipped 100 Hz tuning on the same valve over-leads
    # (measured 3.5 / 9.4, the wall not passive), and so does the
    # ideal-spool tuning (0.14 / 1.34) - why these files exist.
    d = fluidamp.scenario.SCENARIO_DIR
    mid = {n: fluidamp.simulate(fluidamp.load_scenario(d / "valves" / f"hydraulic_{n}_300hz_spool.toml")).summary for n in ("free_load", "wall")}
    assert mid["free_load"]["passive"] and mid["wall"]["passive"], mid
    assert mid["free_load"]["force_tracking_rms_ratio"] < 0.06 and mid["wall"]["force_tracking_rms_ratio"] < 0.11, mid
    for name in ("hydraulic_wall", "hydraulic_wall_ideal_valve"):
        sc = fluidamp.load_scenario(d / f"{name}.toml").with_overrides({"plant.valve.spool_bandwidth_hz": 300.0})
        s = fluidamp.simulate(sc, allow_divergence=True).summary
        assert not s["passive"] or s["force_tracking_rms_ratio"] > 1.0, (name, s["force_tracking_rms_ratio"], s["passive"])

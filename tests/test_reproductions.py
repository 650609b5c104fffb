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
    # Issue 7 targets on the paper's 2-DOF rig at 1 kHz (ideal spool, the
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
    # delay, lambda = 0, passivity controller): passive in free motion and
    # against the wall with the 100 Hz spool at 1 kHz. Measured 0.053 / 0.156
    # force error (README); the bounds guard against regressions.
    for name, err in (("hydraulic_free_load", 0.06), ("hydraulic_wall", 0.17)):
        s = runs[name]
        assert s["passive"], name
        assert s["force_tracking_rms_ratio"] < err, name
        assert s["coordination_rms_m"] < 1e-3, name


def test_passivity_controller_is_what_makes_the_undamped_law_passive(runs):
    # docs/theory.md 4.1. The shipped files have no constant virtual damper
    # (c_v = 0); without the passivity controller neither figure is passive
    # (measured min S = -0.38 J and -0.76 J), with it both are, and in free
    # motion it costs no tracking (0.0526 against 0.0537), where a constant
    # c_v = 200 N s/m, the other way to passivity, costs 2.5x (0.132).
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
    # issue's targets at 1 kHz with m_v = 2 kg: <= 5 % force error and
    # passive in both figures (measured 0.046 and 0.0496 with the merged
    # steps of the files; 0.045 and 0.049 with every 1e-4 s tick).
    for name in IDEAL_VALVE:
        s = runs[name]
        assert s["force_tracking_rms_ratio"] <= 0.05, name
        assert s["passive"], name
        assert s["coordination_rms_m"] < 1e-3, name


@pytest.mark.xfail(strict=True, reason="target 0.05 not met with the 100 Hz spool at 1 kHz: measured 0.053 (free load), 0.156 (wall), both passive")
def test_force_tracking_target_reference_rig_1khz(runs):
    for name in REFERENCE_RIG:
        assert runs[name]["force_tracking_rms_ratio"] <= 0.05, name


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

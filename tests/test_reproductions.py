"""The paper's hydraulic reproductions (Figs. 5 and 6) against the issue's targets.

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
    assert set(runs) == {*REFERENCE_RIG, *IDEAL_VALVE}


REFERENCE_RIG = ("hydraulic_free_load", "hydraulic_wall")
IDEAL_VALVE = ("hydraulic_free_load_ideal_valve", "hydraulic_wall_ideal_valve")


def test_free_load_reference_rig_tracks_within_7_percent_and_is_passive(runs):
    # Measured 0.065 and passive at 1 kHz with the 100 Hz spool (README); guards against regressions.
    s = runs["hydraulic_free_load"]
    assert s["force_tracking_rms_ratio"] < 0.07
    assert s["passive"]


def test_ideal_valve_reproductions_meet_targets(runs):
    # Where the valve is not the limit, the paper's lambda = 0 law meets the
    # issue's targets at 1 kHz with m_v = 2 kg: <= 5 % force error and
    # passive in both figures (measured 0.045 and 0.049).
    for name in IDEAL_VALVE:
        s = runs[name]
        assert s["force_tracking_rms_ratio"] <= 0.05, name
        assert s["passive"], name
        assert s["coordination_rms_m"] < 1e-3, name


@pytest.mark.xfail(strict=True, reason="target 0.05 not met with the 100 Hz spool at 1 kHz: measured 0.065 (free load), 3.1 (wall, growing contact oscillation)")
def test_force_tracking_target_reference_rig_1khz(runs):
    for name in REFERENCE_RIG:
        assert runs[name]["force_tracking_rms_ratio"] <= 0.05, name


@pytest.mark.xfail(strict=True, reason="wall scenario not passive with the 100 Hz spool: min ∫P_total = -24 J (growing contact oscillation)")
def test_reference_rig_wall_passive(runs):
    assert runs["hydraulic_wall"]["passive"]


def test_implicit_virtual_mass_is_what_makes_1khz_work(runs):
    # Same ideal-valve scenarios with forward Euler on the virtual mass:
    # sqrt(K/m_v) T_s ~ 1.9, the sampled virtual mass rings (measured 5.7, 10.2).
    for name in IDEAL_VALVE:
        sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / f"{name}.toml")
        s = fluidamp.simulate(sc.with_overrides({"controller.discretisation": "explicit"}), allow_divergence=True).summary
        assert s["force_tracking_rms_ratio"] > 10 * runs[name]["force_tracking_rms_ratio"], name

"""The force-tracking baseline through the scenario's controller section,
on the hydraulic and the pneumatic plants (the controller is generic over
the actuator model)."""

import numpy as np
import pytest

import fluidamp
from fluidamp.sweep import STABLE, classify

ROOT = fluidamp.scenario.SCENARIO_DIR


@pytest.mark.parametrize("name", ["hydraulic_free_load", "pneumatic_free_load"])
def test_baseline_runs_on_both_plants(name):
    sc = fluidamp.load_scenario(ROOT / f"{name}.toml")
    rho = sc.data["controller"]["rho"]
    sc = sc.with_overrides({"duration": 1.0, "controller": {"kind": "force_tracking", "rho": rho}})
    # every default filled in, so dotted overrides reach the baseline's keys
    assert sc.with_overrides({"controller.k_p": 50.0}).data["controller"]["k_p"] == 50.0
    res = fluidamp.simulate(sc)
    s = res.summary
    assert s["controller"] == "force_tracking" and s["m_v"] == 0.0 and s["rho"] == rho
    assert s["diverged_at_s"] is None
    assert np.all(np.abs(res.trace["u"]) <= 1.0)
    # no virtual mass: x_v, v_v carry the observer's estimate of the tool
    np.testing.assert_allclose(res.trace["v_v"], res.trace["v_p_hat"])


def test_reference_tuning_is_the_default_and_stable_at_the_nominal_condition():
    sc = fluidamp.load_scenario(ROOT / "hydraulic_free_load.toml").with_overrides({"duration": 2.0, "controller": {"kind": "force_tracking"}})
    c = sc.data["controller"]
    assert (c["k_p"], c["k_i"], c["velocity_gain"], c["observer_bandwidth"], c["observer_force_weight"], c["lead"]) == (300.0, 1e5, 1.0, 2000.0, 1.0, 1e-3)
    res = fluidamp.simulate(sc)
    tr = res.trace
    r = classify(tr["t"].to_numpy(), (tr["f_a"] - tr["rho_f_h"]).to_numpy(), rho_f_h=tr["rho_f_h"].to_numpy(), status=tr["status"].to_numpy())
    assert r["stability"] == STABLE
    # Measured 0.042, about the passive controller's Fig. 5 figure (0.045);
    # that comparison is not decisive (a few-ulp change of the rig's mass
    # moves it by 0.0011), so the guard sits more than 10x that above
    # (docs/test_margins.md).
    assert res.summary["force_tracking_rms_ratio"] < 0.06


def _arm_baseline(name, **gains):
    sc = fluidamp.load_scenario(ROOT / f"{name}.toml").with_overrides({"controller.kind": "force_tracking"})
    if gains:
        sc = sc.with_overrides({f"controller.{k}": v for k, v in gains.items()})
    return fluidamp.simulate(sc, allow_divergence=True).summary


def test_baseline_on_the_arm_amplifies_in_joint_space():
    # One one-axis law per actuator, each fed the operator's force mapped to
    # its coordinate (F_h,a = J_a^-T tau_h), the one-axis reference tuning:
    # with ideal spools tau_a tracks rho tau_h on both joints. Measured
    # 0.021 / 0.0084 (pitch / reach), stable; coordination gives 0.013 / 0.015.
    s = _arm_baseline("hydraulic_2dof_free_load")
    assert s["controller"] == "force_tracking" and s["m_v"] == [[0.0, 0.0], [0.0, 0.0]]
    assert s["stable"], (s["stability"], s["max_oscillation_n"])
    for a in s["axes"]:
        assert a["force_tracking_rms_ratio"] < 0.05, a


def test_arm_with_100hz_spools_the_designed_coordination_is_stable_where_the_baseline_is_not():
    # The paper's claim on the 2-DOF rig: the shipped (designed) coordination
    # table is passive and stable with 100 Hz spools on both axes, the
    # baseline's one-axis tuning is not (measured 5.5 on the pitch axis,
    # unstable, not passive). With its integral gain a third (3e4 1/s^2) the
    # baseline is stable again (0.014) but still not passive
    # (min S -10 J against -W(0) = -0.004 J).
    coord = fluidamp.simulate(fluidamp.load_scenario(ROOT / "valves" / "hydraulic_2dof_free_load_100hz_spool.toml")).summary
    assert coord["passive"] and coord["stable"] and coord["force_tracking_rms_ratio"] < 0.05
    base = _arm_baseline("valves/hydraulic_2dof_free_load_100hz_spool")
    assert base["stability"] == "unstable" and base["force_tracking_rms_ratio"] > 1.0, base["force_tracking_rms_ratio"]
    slow = _arm_baseline("valves/hydraulic_2dof_free_load_100hz_spool", k_i=3e4)
    assert slow["stable"] and not slow["passive"], (slow["stability"], slow["supply_energy_min_j"])

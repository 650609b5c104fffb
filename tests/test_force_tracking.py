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

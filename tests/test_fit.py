"""Calibration from a log (fluidamp.fit, `fluidamp fit`): synthetic logs of
the reference rig perturbed by +-30 %, recorded through the scenario's
sensor model (1 um encoder, 0.5 N load-cell noise), fitted back from the
file's values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import fluidamp
from fluidamp.fit import _get, excitation, fit, measured_log, write_fitted
from fluidamp.plant import simulate_plant

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "scenarios" / "hydraulic_free_load.toml"
PARAMS = ["plant.fluid.beta", "plant.valve.k_v", "plant.friction.viscous", "plant.friction.coulomb", "plant.valve.spool_bandwidth_hz"]


def _rig():
    # The payload is a closed-loop experiment's event; the rig itself is the file's.
    return fluidamp.load_scenario(RIG).with_overrides({"payload": []})


def _synthetic(signs, seed=7):
    rig = _rig()
    truth = rig.with_overrides({k: _get(rig.data, k, "") * (1 + 0.3 * s) for k, s in zip(PARAMS, signs)} | {"seed": seed})
    return rig, truth, measured_log(simulate_plant(truth, excitation(), measure=True))


@pytest.mark.parametrize("signs", [(1, -1, 1, -1, 1), (-1, 1, -1, 1, -1)])
def test_fit_recovers_the_rig_within_3_percent(signs):
    rig, truth, log = _synthetic(signs)
    # The log is what the sensors read: quantised encoder, noisy load cell.
    assert np.allclose(log["x_p"] / 1e-6, np.round(log["x_p"] / 1e-6))
    res = fit(rig, log, PARAMS, channels=["x_p", "f_a"])
    for k in PARAMS:
        true = _get(truth.data, k, "")
        p = res.params[k]
        assert abs(p["start"] / true - 1) > 0.15  # it did have to move
        assert abs(p["value"] / true - 1) < 0.03, (k, p, true)
        # The interval is a real statement of precision: its half-width is
        # inside the 3 % target (viscous friction, the least excited, has
        # the widest, about 1.5 %; bench/fit_bench.py).
        lo, hi = p["ci95"]
        assert lo < p["value"] < hi and (hi - lo) / 2 / true < 0.03, (k, p)
    # At the optimum the residuals are the sensors' noise: the load cell's
    # 0.5 N and the encoder's quantisation 1 um/sqrt(12).
    assert res.rms["f_a"][1] == pytest.approx(0.5, rel=0.1)
    assert res.rms["x_p"][1] == pytest.approx(1e-6 / np.sqrt(12), rel=0.2)


def test_fit_from_pressures_alone(tmp_path):
    # Any subset of channels: the chamber pressures fix the bulk modulus and the valve gain.
    rig, truth, log = _synthetic((1, -1, 0, 0, 0))
    res = fit(rig, log[["t", "u", "p1", "p2"]], ["plant.fluid.beta", "plant.valve.k_v"])
    assert res.channels == ["p1", "p2"]
    for k in ("plant.fluid.beta", "plant.valve.k_v"):
        assert res.params[k]["value"] == pytest.approx(_get(truth.data, k, ""), rel=0.03)


def test_fitted_rig_file_keeps_everything_else(tmp_path):
    rig, truth, log = _synthetic((1, -1, 1, -1, 1))
    res = fit(rig, log, PARAMS[:2], channels=["x_p", "f_a"])
    out = write_fitted(res, RIG, tmp_path / "rig_fitted.toml")
    before, after = RIG.read_text().splitlines(), out.read_text().splitlines()
    assert len(before) == len(after)
    changed = [(a, b) for a, b in zip(before, after) if a != b]
    assert [b.split("=")[0].strip() for _, b in changed] == ["beta", "k_v"]
    for a, b in changed:
        # the comment is kept
        assert a.split("#", 1)[1] == b.split("#", 1)[1]
    sc = fluidamp.load_scenario(out)
    assert sc.data["plant"]["fluid"]["beta"] == pytest.approx(res.params["plant.fluid.beta"]["value"], rel=1e-6)


def test_fit_errors_name_the_problem():
    rig, _, log = _synthetic((1, -1, 1, -1, 1))
    with pytest.raises(ValueError, match="no such key"):
        fit(rig, log, ["plant.fluid.betta"])
    with pytest.raises(ValueError, match="no column `p1`"):
        fit(rig, log[["t", "u", "x_p"]], ["plant.fluid.beta"], channels=["p1"])
    with pytest.raises(ValueError, match="only positive"):
        fit(rig, log, ["plant.valve.p_t"])

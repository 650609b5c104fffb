"""The plant on its own (fluidamp.simulate_plant, `fluidamp plant`): the
open-loop reference cases A and B against their two reference simulators,
with the tolerances of crates/fluidamp-sim/tests/sim/fidelity.rs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fluidamp
from fluidamp.plant import InputTableError, simulate_plant

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "crates" / "fluidamp-sim" / "tests" / "data" / "hydraulic-open-loop"
HERE = Path(__file__).resolve().parent / "data"

# 100x below the Hopsan-rumoca agreement (fidelity.rs: x_p, v_p, p1, p2, f_a).
TOL = {"x_p": 2e-8, "v_p": 2e-6, "p1": 50.0, "p2": 50.0, "f_a": 0.05}
# Hopsan vs rumoca as the data's README documents it; ours vs Hopsan must stay within 5 % of it.
HOPSAN_VS_RUMOCA = {
    "A": {"x_p": 1.25e-6, "v_p": 0.205e-3, "p1": 0.026e5, "p2": 0.043e5, "f_a": 2.7},
    "B": {"x_p": 0.64e-6, "v_p": 0.18e-3, "p1": 0.023e5, "p2": 0.035e5, "f_a": 2.2},
}
# The reference input's jumps (reference.rs): u at 0.1 s and 0.6 s, f_ext at 1.0 s.
EVENTS = {0.1: "u", 0.6: "u", 1.0: "f_ext"}


def _load(tool: str, case: str) -> pd.DataFrame:
    return pd.read_csv(DATA / f"{tool}_case_{case}.csv.gz")


def _input_table(data: pd.DataFrame) -> pd.DataFrame:
    """The data's own input columns, with each jump written as a repeated
    time stamp (the row before it carries the value just before the jump:
    the signals are constant ahead of each event). The sine is interpolated
    linearly (u_hold="linear"): it is a continuous signal sampled at 1e-4 s."""
    tab = data[["t", "u", "f_ext"]].copy()
    tab["order"] = 1
    rows = []
    for te, col in EVENTS.items():
        i = int(np.argmin(np.abs(tab["t"].to_numpy() - te)))
        before = tab.iloc[i].copy()
        before[col] = tab[col].iloc[i - 1]
        before["order"] = 0
        rows.append(before)
    tab = pd.concat([tab, pd.DataFrame(rows)]).sort_values(["t", "order"]).drop(columns="order")
    return tab.reset_index(drop=True)


def _max_err(tr: pd.DataFrame, data: pd.DataFrame) -> dict:
    assert len(tr) == len(data) and np.allclose(tr["t"], data["t"], atol=1e-12)
    return {k: float(np.max(np.abs(tr[k].to_numpy() - data[k].to_numpy()))) for k in TOL}


@pytest.mark.parametrize("case", ["A", "B"])
def test_reference_case_through_simulate_plant(case):
    rumoca, hopsan = _load("rumoca", case), _load("hopsan", case)
    tab = _input_table(rumoca)
    # The jump rows precede the event samples.
    for te, col in EVENTS.items():
        at = tab[np.isclose(tab["t"], te)]
        assert len(at) == 2 and at[col].iloc[0] != at[col].iloc[1]
    res = simulate_plant(HERE / f"reference_case_{case}.toml", tab, u_hold="linear")
    tr = res.trace
    # The input the plant saw is the data's at every sample.
    assert np.max(np.abs(tr["u"].to_numpy() - rumoca["u"].to_numpy())) < 1e-12
    assert np.array_equal(tr["f_ext"].to_numpy(), rumoca["f_ext"].to_numpy())
    e = _max_err(tr, rumoca)
    assert all(e[k] <= TOL[k] for k in TOL), f"case {case} vs rumoca: {e}"
    eh = _max_err(tr, hopsan)
    lim = {k: 1.05 * v for k, v in HOPSAN_VS_RUMOCA[case].items()}
    assert all(eh[k] <= lim[k] for k in lim), f"case {case} vs hopsan: {eh}, limit {lim}"


def test_zoh_of_the_sampled_sine_is_a_half_sample_delay():
    # The same data read with the default rule (command held between rows):
    # the sine then lags by half a sample, which the reference tolerance sees.
    rumoca = _load("rumoca", "A")
    res = simulate_plant(HERE / "reference_case_A.toml", _input_table(rumoca))
    e = _max_err(res.trace, rumoca)
    assert e["x_p"] > 10 * TOL["x_p"], e


def test_plant_energy_balance_closes():
    # Valve shut, the model-consistent plant is a lossless fluid spring on the
    # rig's mass with its friction and gravity: the work of F_h and F_env
    # (the supply rate less the amplification's rho F_h v_p) is what the
    # plant stores, W - W(0) = 1/2 M_p v_p^2 + W_fluid - W(0), to integration
    # accuracy; friction removes what the ledger says it removes.
    sc = fluidamp.load_scenario(REPO / "scenarios" / "hydraulic_free_load.toml").with_overrides(
        {"plant.kind": "hydraulic_ideal", "payload": [], "sim.max_step": 0.0, "sim.record_rate_hz": 10000.0}
    )
    t = np.linspace(0.0, 2.0, 2001)
    tab = pd.DataFrame({"t": t, "f_h": 300.0 * np.sin(2 * np.pi * 3.0 * t)})
    tr = simulate_plant(sc, tab).trace
    rho = sc.data["controller"]["rho"]
    p_amp = rho * (tr["f_h"] * tr["v_p"]).to_numpy()
    dt = np.diff(tr["t"].to_numpy())
    amp = np.concatenate([[0.0], np.cumsum(0.5 * dt * (p_amp[1:] + p_amp[:-1]))])
    work_in = tr["supply_j"].to_numpy() - amp
    resid = work_in - tr["storage_j"].to_numpy()
    scale = np.max(np.abs(tr["storage_j"]))
    assert scale > 1e-3 and tr["friction_j"].iloc[-1] > 0.1 * scale
    # The trapezoid on the 1e-4 s rows for the rho F_h v_p part is the coarse term.
    assert np.max(np.abs(resid)) < 1e-5 * scale, (np.max(np.abs(resid)), scale)


def test_bad_tables_are_named():
    sc = HERE / "reference_case_A.toml"
    with pytest.raises(InputTableError, match="time column `t`"):
        simulate_plant(sc, pd.DataFrame({"time": [0.0, 1.0], "u": [0.0, 0.1]}))
    with pytest.raises(InputTableError, match="`t` must not decrease"):
        simulate_plant(sc, pd.DataFrame({"t": [0.0, 1.0, 0.5], "u": [0.0, 0.1, 0.2]}))
    with pytest.raises(InputTableError, match="`u` has empty"):
        simulate_plant(sc, pd.DataFrame({"t": [0.0, 1.0], "u": [0.0, np.nan]}))


def test_gravity_and_end_stops_from_the_scenario():
    # Vertical axis (gravity 9.81), valve shut: the actuator holds the
    # tool's weight from the first instant, so it stays at rest.
    sc = fluidamp.load_scenario("hydraulic_free_load").with_overrides({"payload": []})
    t = np.linspace(0.0, 1.0, 11)
    tr = simulate_plant(sc, pd.DataFrame({"t": t, "u": 0.0})).trace
    m_g = sc.data["plant"]["m_p"] * sc.data["plant"]["gravity"]
    assert tr["f_a"].iloc[0] == pytest.approx(m_g, rel=1e-12)
    assert tr["x_p"].abs().max() < 1e-9 and tr["v_p"].abs().max() < 1e-8
    # Valve open: the tool runs into the upper end stop at stroke/2 and is
    # held there by the stop's stiffness (1e8 N/m: penetration below 0.1 mm
    # at the supply's full force).
    tr = simulate_plant(sc, pd.DataFrame({"t": np.linspace(0.0, 3.0, 31), "u": 0.3})).trace
    half = sc.data["plant"]["cylinder"]["stroke"] / 2
    f_max = sc.data["plant"]["valve"]["p_s"] * sc.data["plant"]["cylinder"]["a1"]
    assert half < tr["x_p"].max() < half + f_max / sc.data["plant"]["end_stops"]["stiffness"]
    assert tr["x_p"].iloc[-1] == pytest.approx(half, abs=1e-3) and abs(tr["v_p"].iloc[-1]) < 1e-3

"""The public Python API and CLI: scenarios, errors, results, files."""

import json
import subprocess
import sys

import numpy as np
import pytest

import fluidamp

SUMMARY_KEYS = {
    "scenario", "controller", "control_rate_hz", "force_tracking_rms_ratio", "force_tracking_rms_error_n",
    "supply_energy_min_j", "initial_storage_j", "passive", "ledger_closure_rel_error", "max_abs_v_e_m_s",
    "valve_saturation_fraction", "sim_time_s", "wall_time_s", "realtime_factor", "coordination_rms_m",
}


def test_unknown_key_names_key_and_file(tmp_path, free_load_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(free_load_path.read_text().replace("spool_damping", "spool_dampin"))
    with pytest.raises(fluidamp.ScenarioError) as e:
        fluidamp.load_scenario(bad)
    msg = str(e.value)
    assert "plant.valve.spool_dampin" in msg and "bad.toml" in msg and "unknown key" in msg


def test_bad_value_names_key(tmp_path, free_load_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(free_load_path.read_text().replace("stiffness = 2000.0", "stiffness = -1.0"))
    with pytest.raises(fluidamp.ScenarioError, match=r"human\.stiffness.*> 0"):
        fluidamp.load_scenario(bad)


def test_override_of_missing_key_is_an_error(short):
    with pytest.raises(fluidamp.ScenarioError, match="controller.m_vv"):
        short.with_overrides({"controller.m_vv": 1.0})
    with pytest.raises(fluidamp.ScenarioError, match="controller.m_v"):
        short.with_overrides({"controller.m_v": 0.0})


def test_simulate_returns_si_trace_and_summary(short):
    res = fluidamp.simulate(short)
    assert SUMMARY_KEYS <= set(res.summary)
    tr = res.trace
    from fluidamp.simulate import COLUMNS

    assert list(tr.columns) == list(COLUMNS)
    # 1 s at 1 kHz recording, plus the final row
    assert abs(len(tr) - 1001) <= 1
    assert np.all(np.diff(tr["t"]) > 0)
    assert res.summary["sim_time_s"] == pytest.approx(1.0)
    # ρ F_h column is what its name says
    np.testing.assert_allclose(tr["rho_f_h"], res.summary["rho"] * tr["f_h"])


def test_same_seed_same_trace(short):
    a = fluidamp.simulate(short).trace
    b = fluidamp.simulate(short).trace
    assert a.equals(b)


def test_divergence_is_reported_with_time_and_the_partial_result_saves(tmp_path):
    # A wall far too stiff for the plant step (|λh| beyond RK4's stability):
    # the state leaves the plausible range, the run stops and says when, and
    # the partial result (summary, trace up to then, figure) still saves.
    sc = fluidamp.load_scenario(fluidamp.scenario.SCENARIO_DIR / "hydraulic_wall.toml")
    sc = sc.with_overrides({"duration": 2.5, "wall.0.stiffness": 1e12, "payload": []})
    with pytest.raises(fluidamp.DivergenceError, match="diverged at t =") as e:
        fluidamp.simulate(sc)
    t = e.value.result.summary["diverged_at_s"]
    assert 0.5 < t < 2.5 and e.value.result.trace["t"].iloc[-1] <= t + 1e-9
    d = e.value.result.save(tmp_path)
    assert sorted(p.name for p in d.iterdir()) == ["figure.png", "scenario.json", "summary.json", "trace.csv"]


def test_cli_run_writes_files(tmp_path, short):
    path = tmp_path / "short.toml"
    import tomllib  # noqa: F401  (3.11+)

    # write the validated scenario back as TOML via JSON → the CLI must accept JSON-equivalent TOML
    import tomli_w  # provided by the dev requirements

    path.write_text(tomli_w.dumps(short.data))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "fluidamp.cli", "run", str(path), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = out / short.name
    for f in ("trace.csv", "summary.json", "figure.png"):
        assert (d / f).stat().st_size > 0
    s = json.loads((d / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(s)


def test_cli_bad_scenario_exits_2_with_key(tmp_path, free_load_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(free_load_path.read_text().replace("[sim]", "[simm]"))
    r = subprocess.run([sys.executable, "-m", "fluidamp.cli", "run", str(bad), "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "simm" in r.stderr and "bad.toml" in r.stderr

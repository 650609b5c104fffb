"""Sweeps: classification rules on constructed traces, spec checks, seeded
sampling, a sweep on a localhost Dask cluster started here (scheduler and
two workers as processes), reproducible rows, and a worker killed mid-sweep."""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fluidamp import sweep as sw
from fluidamp.errors import OutputError
from fluidamp.sweep import OSCILLATING, STABLE, UNSTABLE, Rules, classify

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
FREE = ROOT / "scenarios" / "hydraulic_free_load.toml"

T = np.arange(0.0, 2.0, 1e-3)
SLOW = 150.0 * np.sin(2 * np.pi * 0.5 * T)  # a 0.5 Hz tracking error, no oscillation


def osc(amplitude, rate=0.0, f=96.0):
    return amplitude * np.exp(rate * T) * np.sin(2 * np.pi * f * T)


# --- classification on constructed traces ----------------------------------


def test_decaying_oscillation_is_stable():
    r = classify(T, SLOW + osc(400.0, -4.0), rho_f_h=np.full_like(T, 150.0))
    assert r["stability"] == STABLE
    assert r["envelope_growth_per_s"] < -1.0


def test_oscillation_decaying_but_still_large_is_stable():
    # above the threshold, but clearly decaying (rule 6)
    r = classify(T, osc(1500.0, -1.5), rho_f_h=np.full_like(T, 300.0))
    assert r["osc_amplitude_n"] > r["osc_threshold_n"]
    assert r["stability"] == STABLE


def test_growing_oscillation_is_unstable():
    r = classify(T, SLOW + osc(5.0, 3.0), rho_f_h=np.full_like(T, 150.0))
    assert r["stability"] == UNSTABLE
    assert r["envelope_growth_per_s"] == pytest.approx(3.0, rel=0.05)


def test_limit_cycle_is_sustained_oscillation():
    # constant 100 N at the hydraulic mode: above A* = max(50, 0.1·150), no growth
    r = classify(T, SLOW + osc(100.0), rho_f_h=np.full_like(T, 150.0))
    assert r["stability"] == OSCILLATING
    assert abs(r["envelope_growth_per_s"]) < 0.1
    assert r["osc_amplitude_n"] == pytest.approx(100.0 / np.sqrt(2), rel=0.05)


def test_limit_cycle_held_by_valve_saturation_is_unstable():
    status = np.ones(T.size, dtype=np.int64)  # SATURATED bit in every sample
    r = classify(T, SLOW + osc(100.0), rho_f_h=np.full_like(T, 150.0), status=status)
    assert r["stability"] == UNSTABLE
    assert r["tail_saturation_fraction"] == 1.0


def test_small_ripple_and_slow_error_are_stable():
    r = classify(T, SLOW + osc(10.0), rho_f_h=np.full_like(T, 150.0))
    assert r["stability"] == STABLE


def test_slow_runaway_is_unstable():
    # no oscillation at all, but the error swings to 10x the demand
    r = classify(T, 1500.0 * np.sin(2 * np.pi * 0.7 * T), rho_f_h=np.full_like(T, 150.0))
    assert r["stability"] == UNSTABLE
    assert r["peak_error_n"] > 3 * 150.0


def test_runner_divergence_and_nonfinite_are_unstable():
    assert classify(T, SLOW, diverged_at_s=1.2)["stability"] == UNSTABLE
    e = SLOW.copy()
    e[-1] = np.nan
    assert classify(T, e)["stability"] == UNSTABLE


def test_threshold_scales_with_the_demand():
    # 100 N of ripple is an oscillation at a 150 N demand, noise at 3 kN
    assert classify(T, osc(100.0), rho_f_h=np.full_like(T, 150.0))["stability"] == OSCILLATING
    assert classify(T, osc(100.0), rho_f_h=np.full_like(T, 3000.0))["stability"] == STABLE
    assert classify(T, osc(100.0), rules=Rules(amplitude_floor_n=200.0))["stability"] == STABLE


def test_a_wall_run_counts_its_impacts_and_judges_the_rest():
    # The shipped Fig. 6 run (2 s): its contacts are impacts whose first
    # 0.1 s the verdict leaves out; a sweep row gets the summary's figures
    # through the same Rust rule, from the trace's f_wall column.
    row = sw.run_sample(json.loads(json.dumps(sw_load(ROOT / "scenarios" / "hydraulic_wall.toml"))), "hydraulic_wall.toml", {"duration": 2.0})
    assert row["impacts"] >= 1 and row["impact_peak_error_n"] > 0.0, row
    assert row["stability"] == STABLE
    # Constructed: a 400 N, 40 Hz ring-down (decay 60/s) after contacts a
    # second apart; periodic, so an oscillation unless the contact is known.
    since = np.where(T >= 1.4, T - 1.4, np.where(T >= 0.6, T - 0.6, np.inf))
    touching = since < 0.4
    e = np.where(touching, 400.0 * np.exp(-60.0 * np.where(touching, since, 0.0)) * np.sin(2 * np.pi * 40.0 * np.where(touching, since, 0.0)), 0.0)
    e = e + 10.0 * np.sin(2 * np.pi * 130.0 * T)
    r = np.full_like(T, 600.0)
    assert classify(T, e, rho_f_h=r, rules=Rules(tail_s=0.0))["stability"] == OSCILLATING
    v = classify(T, e, rho_f_h=r, contact=touching, rules=Rules(tail_s=0.0))
    assert v["stability"] == STABLE and v["impacts"] == 2, v
    assert sw.contact_of({"t": T, "f_wall": np.where(touching, -5.0, 0.0)}).tolist() == touching.tolist()


def test_a_sweep_runs_the_2dof_arm_and_judges_it_as_its_summary_does():
    # An arm sample is judged on each axis' torque error (tau_a_NAME -
    # rho_f_h_NAME), the run taking its worst axis'. With the summary's
    # window (tail 0: from metric_start) and default rules, a row's verdict
    # is the summary's, figure for figure.
    from fluidamp import _fluidamp
    from fluidamp.scenario import Scenario

    arm = sw_load(ROOT / "scenarios" / "hydraulic_2dof_free_load.toml")
    params = {"duration": 1.5}
    row = sw.run_sample(json.loads(json.dumps(arm)), "hydraulic_2dof_free_load.toml", params, rules=Rules(tail_s=0.0))
    sc = Scenario(arm, "hydraulic_2dof_free_load.toml").with_overrides(params)
    summary = json.loads(_fluidamp.run_scenario(sc.to_json(), "json", "arm")[1])
    assert len(summary["axes"]) == 2
    assert row["stability"] == summary["stability"] == STABLE
    assert row["osc_amplitude_n"] == pytest.approx(summary["max_oscillation_n"], rel=1e-12)
    assert row["osc_amplitude_n"] > 0.0
    # One axis' error made to ring is the run's verdict (worst axis).
    cols, _ = _fluidamp.run_scenario(sc.to_json(), "json", "arm")
    ringing = {k: np.asarray(v) for k, v in cols.items()}
    name = summary["axes"][1]["name"]
    ringing[f"tau_a_{name}"] = ringing[f"tau_a_{name}"] + 300.0 * np.sin(2 * np.pi * 90.0 * ringing["t"])
    v = sw.classify_run(ringing, [a["name"] for a in summary["axes"]], t_start=float(sc.data["metric_start"]), rules=Rules(tail_s=0.0))
    # rms of a 300 N sine is 212 N, far above the threshold of a stable run.
    assert v["stability"] != STABLE and v["osc_amplitude_n"] > 150.0, v


def sw_load(path):
    from fluidamp.scenario import load_scenario

    return load_scenario(path).data


# --- specs and sampling ----------------------------------------------------


def write_spec(path: Path, body: str) -> Path:
    path.write_text(body.replace("@FREE@", str(FREE)))
    return path


SMALL = """
name = "small"
[defaults]
duration = 1.0
payload = []
[controllers.coordination]
[controllers.force_tracking]
controller = { kind = "force_tracking" }
[[map]]
name = "delay"
base = "@FREE@"
axes = ["sensors.loop_delay", "controller.rho"]
[map.grid]
"sensors.loop_delay" = [0.0, 3e-4, 1e-3]
"controller.rho" = [2.0, 3.0]
[study]
nominal_map = "delay"
nominal = { "controller.rho" = 3.0 }
"""


def test_spec_errors_name_the_key(tmp_path):
    with pytest.raises(sw.SweepSpecError, match="unknown top-level key.*gird"):
        sw.load_spec(write_spec(tmp_path / "a.toml", "gird = 1\n" + SMALL))
    bad = SMALL.replace('"controller.rho" = [2.0, 3.0]', '"controller.m_v" = [2.0, 3.0]').replace('"controller.rho"]', '"controller.m_v"]')
    spec = sw.load_spec(write_spec(tmp_path / "b.toml", bad.replace('nominal = { "controller.rho" = 3.0 }', "")))
    # m_v is the coordination controller's; the baseline has none
    with pytest.raises(sw.SweepSpecError, match="force_tracking.*controller.m_v"):
        sw.prepare(spec)
    with pytest.raises(sw.SweepSpecError, match="uniform"):
        sw.load_spec(write_spec(tmp_path / "c.toml", SMALL + '[[map]]\nname = "r"\nbase = "@FREE@"\n[map.random]\nsamples = 3\n"controller.rho" = { normal = [1, 2] }\n'))


def test_random_sample_is_seeded_and_quantised(tmp_path):
    body = SMALL + """
[[map]]
name = "rand"
base = "@FREE@"
controllers = ["force_tracking"]
[map.random]
samples = 20
seed = 7
"controller.rho" = { uniform = [1.0, 5.0] }
"plant.fluid.beta" = { loguniform = [3e8, 1.5e9] }
"sensors.loop_delay" = { uniform = [0.0, 2e-3], quantum = 1e-4 }
"""
    spec = sw.load_spec(write_spec(tmp_path / "r.toml", body))
    a = [s for s in sw.samples(spec) if s["map"] == "rand"]
    b = [s for s in sw.samples(sw.load_spec(tmp_path / "r.toml")) if s["map"] == "rand"]
    assert a == b and len(a) == 20
    d = np.array([s["params"]["sensors.loop_delay"] for s in a])
    np.testing.assert_allclose(d / 1e-4, np.round(d / 1e-4), atol=1e-9)
    beta = np.array([s["params"]["plant.fluid.beta"] for s in a])
    assert beta.min() >= 3e8 and beta.max() <= 1.5e9


# --- a localhost Dask cluster started here -----------------------------------


@pytest.fixture
def dask_cluster(tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1, random
    ports (the scheduler picks a free one and writes it to a file)."""
    sched_file = tmp_path / "scheduler.json"
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0", PYTHONUNBUFFERED="1")
    logs = open(tmp_path / "dask.log", "w")
    address = None
    procs = [subprocess.Popen([str(VENV_BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)], env=env, stdout=logs, stderr=logs, start_new_session=True)]
    try:
        for _ in range(300):
            if sched_file.exists() and sched_file.read_text().strip():
                break
            time.sleep(0.05)
        address = json.loads(sched_file.read_text())["address"]
        workers = [
            subprocess.Popen([str(VENV_BIN / "dask"), "worker", address, "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1", "--no-dashboard", "--name", f"w{i}"], env=env, stdout=logs, stderr=logs, start_new_session=True)
            for i in range(2)
        ]
        procs += workers
        from dask.distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        # a scheduler shutdown stops its workers too; signals are the fallback
        try:
            from dask.distributed import Client

            if address:
                with Client(address, timeout="5s") as c:
                    c.shutdown()
        except Exception:  # noqa: BLE001 - the cluster may already be gone
            pass
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        logs.close()


def test_sweep_on_a_running_cluster_and_rows_reproduce(tmp_path, dask_cluster):
    address, _ = dask_cluster
    spec = write_spec(tmp_path / "small.toml", SMALL)
    out = tmp_path / "out"
    r = subprocess.run([str(VENV_BIN / "fluidamp"), "sweep", str(spec), "--out", str(out), "--scheduler", address], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = pd.read_parquet(out / "rows.parquet")
    assert len(rows) == 12 and sorted(rows["sample"]) == list(range(12))
    csv = pd.read_csv(out / "rows.csv")
    assert list(csv.columns) == list(rows.columns) and len(csv) == len(rows)
    np.testing.assert_allclose(csv["force_tracking_rms_ratio"], rows["force_tracking_rms_ratio"], rtol=1e-8)
    assert set(rows["controller"]) == {"coordination", "force_tracking"}
    assert set(rows["stability"]) <= {STABLE, OSCILLATING, UNSTABLE}
    for k in ("sensors.loop_delay", "controller.rho", "seed", "force_tracking_rms_ratio", "passive", "osc_amplitude_n"):
        assert k in rows
    info = json.loads((out / "sweep.json").read_text())
    assert info["workers"] == 2 and info["failed"] == 0 and info["scheduler"] == address
    study = json.loads((out / "study.json").read_text())
    for k in ("delay_margin_ratio", "max_stable_delay_s", "runs_per_s"):
        assert k in study
    assert set(study["max_stable_delay_s"]) == {"coordination", "force_tracking"}
    for png in ("delay_coordination.png", "delay_force_tracking.png", "max_stable_delay.png"):
        assert (out / png).stat().st_size > 1000
    # every row is reproduced from (map, controller, parameters, seed)
    for _, row in rows.iloc[[0, 5, 11]].iterrows():
        again = sw.rerun_row(spec, row.to_dict())
        for k in ("force_tracking_rms_ratio", "supply_energy_min_j", "osc_amplitude_n", "stability", "passive"):
            assert again[k] == row[k], k


def test_worker_killed_mid_sweep_costs_its_chunk_and_resume_reruns_it(tmp_path, dask_cluster):
    # The scheduler allows no retries (ALLOWED_FAILURES=0), so the chunk a
    # killed worker was running fails and is reported instead of rerun; the
    # sweep gives each worker one chunk at a time, so that is all it loses.
    # The worker is stopped (SIGSTOP) and killed only if the scheduler still
    # sees a task on it: then it dies mid-chunk, whatever the machine's speed.
    import signal

    from dask.distributed import Client

    address, workers = dask_cluster
    body = "chunk_size = 1\n" + SMALL.split("[study]")[0]
    body = body.replace("duration = 1.0", "duration = 4.0").replace("[0.0, 3e-4, 1e-3]", "[0.0, 1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4, 7e-4, 8e-4, 9e-4]")
    spec = sw.load_spec(write_spec(tmp_path / "kill.toml", body))
    out = tmp_path / "out"
    partial = out / "rows.partial.jsonl"
    killed = {}

    def killer():
        with Client(address, timeout="30s") as c:
            w0 = next(a for a, w in c.scheduler_info(n_workers=-1)["workers"].items() if w["name"] == "w0")
            for _ in range(2000):
                if partial.exists() and partial.read_text().count("\n") >= 2:
                    os.kill(workers[0].pid, signal.SIGSTOP)
                    time.sleep(0.3)  # a result it sent before the stop has arrived by now
                    if c.processing([w0])[w0]:
                        killed["rows_before"] = [json.loads(ln)["sample"] for ln in partial.read_text().splitlines()]
                        workers[0].kill()
                        return
                    os.kill(workers[0].pid, signal.SIGCONT)
                time.sleep(0.005)

    th = threading.Thread(target=killer)
    th.start()
    res = sw.run_sweep(spec, out, scheduler=address, plots=False)
    th.join()
    n = 2 * 10 * 2
    done = set(res.rows["sample"])
    lost = set(res.failed["sample"])
    assert "rows_before" in killed, "the worker was never caught mid-chunk"
    assert done.isdisjoint(lost) and done | lost == set(range(n))
    assert set(killed["rows_before"]) <= done  # nothing finished was lost
    assert len(lost) == 1, sorted(lost)  # its one chunk (one sample), reported...
    assert all("KilledWorker" in r or "died" in r.lower() for r in res.failed["reason"]), list(res.failed["reason"])
    assert res.info["failed_samples"] == sorted(lost)  # ...by sample id
    assert (out / "failed.csv").exists() and len(pd.read_csv(out / "failed.csv")) == len(lost)
    # a rerun without --resume refuses the folder; with it, only the lost sample runs
    with pytest.raises(OutputError, match="not empty.*--resume"):
        sw.run_sweep(spec, out, scheduler=address, plots=False)
    again = sw.run_sweep(spec, out, scheduler=address, plots=False, resume=True)
    assert again.info["resumed_rows"] == n - 1 and again.info["failed"] == 0
    assert sorted(again.rows["sample"]) == list(range(n))
    old = res.rows.set_index("sample")["run_s"]
    new = again.rows.set_index("sample")["run_s"]
    assert (new[old.index] == old).all()  # the kept rows were not run again


def test_study_reports_each_nominal_point(tmp_path):
    # study.json's headline and its `nominals` from constructed rows: two
    # maps, a margin known by construction in each, and a bad entry named.
    from fluidamp.sweep.study import delay_study

    two = SMALL.replace("[study]", '[[map]]\nname = "other"\nbase = "@FREE@"\naxes = ["sensors.loop_delay", "controller.rho"]\n[map.grid]\n"sensors.loop_delay" = [0.0, 3e-4, 1e-3]\n"controller.rho" = [5.0]\n[study]')
    spec = sw.load_spec(write_spec(tmp_path / "n.toml", two + 'nominals.second = { map = "other", point = { "controller.rho" = 5.0 } }\n'))
    # delay map, rho 3: coordination fails from 1e-3 s, the baseline from 3e-4 s;
    # other map, rho 5: coordination fails from 3e-4 s, the baseline never.
    fails = {("delay", "coordination"): 1e-3, ("delay", "force_tracking"): 3e-4, ("other", "coordination"): 3e-4, ("other", "force_tracking"): 1.0}
    rows = []
    for m, rhos in (("delay", [2.0, 3.0]), ("other", [5.0])):
        for c in ("coordination", "force_tracking"):
            for rho in rhos:
                for d in (0.0, 3e-4, 1e-3):
                    ok = d < fails[(m, c)]
                    amp = 10.0 * (1 + d * 1e3) if ok else 900.0  # grows with delay while stable
                    rows.append({"map": m, "controller": c, "sensors.loop_delay": d, "controller.rho": rho, "stability": STABLE if ok else UNSTABLE, "passive": ok, "osc_amplitude_n": amp, "osc_threshold_n": 50.0})
    info = {"rows": len(rows), "failed": 0, "elapsed_s": 1.0, "runs_per_s": 1.0, "workers": 1}
    st = delay_study(spec, pd.DataFrame(rows), info)
    assert st["max_stable_delay_s"] == {"coordination": 3e-4, "force_tracking": 0.0}
    assert st["delay_margin_ratio"] is None and "zero delay only" in st["delay_margin_note"]
    second = st["nominals"]["second"]
    assert second["nominal"] == {"map": "other", "controller.rho": 5.0}
    assert second["max_stable_delay_s"] == {"coordination": 0.0, "force_tracking": 1e-3}
    assert second["delay_margin_ratio"] == 0.0 and second["first_unstable_delay_s"]["force_tracking"] is None
    # how close to the threshold each delay was, per controller (worst seed)
    osc = st["oscillation_by_delay"]["coordination"]
    assert osc["osc_amplitude_n"] == pytest.approx([10.0, 13.0, 900.0]) and osc["osc_threshold_n"] == [50.0] * 3
    assert second["oscillation_by_delay"]["force_tracking"]["osc_amplitude_n"] == pytest.approx([10.0, 13.0, 20.0])
    # a bad entry is found when the spec is read, before anything runs
    with pytest.raises(sw.SweepSpecError, match="study.nominals.second"):
        sw.load_spec(write_spec(tmp_path / "b.toml", two + 'nominals.second = { mapp = "other" }\n'))


def test_local_cluster_default(tmp_path):
    # no scheduler: a LocalCluster of the requested size, started and stopped here
    spec = write_spec(tmp_path / "small.toml", SMALL.replace("[0.0, 3e-4, 1e-3]", "[0.0]"))
    res = sw.run_sweep(spec, tmp_path / "out", workers=2, plots=False)
    assert len(res.rows) == 4 and res.info["workers"] == 2 and res.info["failed"] == 0
    assert res.study["delay_grid_s"] == [0.0]


def test_shipped_specs_load_and_expand():
    # Every spec under sweeps/ parses, its base scenarios load, and it
    # expands to the sample count its grids imply.
    from fluidamp.sweep import SWEEP_DIR, load_spec, samples

    counts = {p.stem: len(samples(load_spec(p))) for p in sorted(SWEEP_DIR.glob("*.toml"))}
    assert counts["robustness"] == 1584 + (4 + 4 + 3) * 2 * 2 * 14  # hydraulic maps + three pneumatic maps (delay x 4, 4, 3), 2 seeds, 2 controllers
    assert counts["valve_bandwidth"] == 2 * 2 * 10 * 3  # maps x controllers x spool x rate
    assert all(n > 0 for n in counts.values()), counts

"""A run that cannot fit is refused before it starts, Ctrl-C stops a run
at once, and faults are reported in summary.json and on the console line
(docs/cli.md, docs/scenarios.md)."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "fluidamp.cli"]


def _cli(*args, **kw):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=120, **kw)


@pytest.mark.parametrize("duration", ["1e6", "1e9"])
def test_a_trace_beyond_the_limit_is_refused_before_the_run(tmp_path, duration):
    t0 = time.monotonic()
    r = _cli("run", ROOT / "scenarios" / "hydraulic_free_load.toml", "--out", tmp_path, "--set", f"duration={duration}")
    elapsed = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "`duration`" in lines[0] and "above the limit sim.max_trace_mb = 1000 MB" in lines[0], lines[0]
    assert list(tmp_path.iterdir()) == []
    # Refused when read: no simulated second of 1e6 runs (a run is ~10x real time at most).
    assert elapsed < 30, elapsed


def test_the_limit_is_a_scenario_key(tmp_path):
    # 10 s at 1 kHz into trace.csv is at most 10 002 rows x 28 columns x 17 B = 4.76 MB.
    r = _cli("run", ROOT / "scenarios" / "hydraulic_free_load.toml", "--out", tmp_path, "--set", "sim.max_trace_mb=2")
    assert r.returncode == 2 and "x 17 B to trace.csv = 4.76 MB" in r.stderr and "sim.max_trace_mb = 2 MB" in r.stderr, r.stderr
    r = _cli("run", ROOT / "scenarios" / "hydraulic_free_load.toml", "--out", tmp_path, "--set", "sim.max_trace_mb=2.3", "--set", "duration=0.5")
    assert r.returncode == 0, r.stderr


def _foreground():
    # Ctrl-C as a user at a terminal gives it: a job started in the
    # background of a non-interactive shell (as a test runner may be)
    # inherits SIGINT ignored, and Python then rightly keeps ignoring it.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def _long_run(tmp_path):
    """A 2000 s Fig. 5 run through the CLI, under way (its lock taken, 1 s
    in) when it is handed over as (process, --out folder); killed on the
    way out if it still runs."""
    src = (ROOT / "scenarios" / "hydraulic_free_load.toml").read_text()
    long = tmp_path / "long.toml"
    long.write_text(src.replace("duration = ", "duration = 2000.0 #", 1))
    out = tmp_path / "out"
    p = subprocess.Popen([*CLI, "run", str(long), "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_foreground)
    try:
        # The lock is taken just before the simulation starts.
        deadline = time.monotonic() + 60
        while not any(out.glob(".*.lock")) and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert p.poll() is None, p.communicate()
        time.sleep(1.0)
        assert p.poll() is None, "2000 s of simulation finished within 1 s"
        yield p, out
    finally:
        if p.poll() is None:
            p.kill()


def test_ctrl_c_stops_a_long_run_at_once(tmp_path):
    with _long_run(tmp_path) as (p, out):
        t_sig = time.monotonic()
        p.send_signal(signal.SIGINT)
        rc = p.wait(timeout=30)
        latency = time.monotonic() - t_sig
        stdout, stderr = p.communicate()
    print(f"exit {rc} {latency * 1e3:.0f} ms after SIGINT")
    assert rc == 130, stderr
    assert stderr.splitlines() == ["error: interrupted"], stderr
    assert stdout == ""
    # Nothing half-written: no result folder, no temporary one, no lock.
    assert [q.name for q in out.iterdir()] == [], list(out.iterdir())
    assert latency < 1.0, latency


def test_ctrl_c_delivered_to_a_worker_thread_stops_the_run(tmp_path):
    # The kernel hands a process-directed SIGINT to any thread that does not
    # block it. Sent here to every thread but the main one (tgkill), as the
    # kernel may do, it must still stop the run at once: the main thread may
    # not sleep in an untimed wait that only the signal would have woken.
    import ctypes
    import platform

    if platform.system() != "Linux" or platform.machine() != "x86_64":
        pytest.skip("tgkill by syscall number: Linux x86-64")
    libc = ctypes.CDLL(None, use_errno=True)
    with _long_run(tmp_path) as (p, _):
        others = [int(t) for t in os.listdir(f"/proc/{p.pid}/task") if int(t) != p.pid]
        assert others, "the run has no worker thread"
        t_sig = time.monotonic()
        for tid in others:
            libc.syscall(234, p.pid, tid, signal.SIGINT)  # SYS_tgkill
        rc = p.wait(timeout=30)
        latency = time.monotonic() - t_sig
        _, stderr = p.communicate()
    assert rc == 130, stderr
    assert latency < 1.0, latency


def test_faults_in_the_summary_and_on_the_console(tmp_path):
    r = _cli("run", ROOT / "scenarios" / "faults" / "load_cell_nan.toml", "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "fault_load_cell_nan" / "summary.json").read_text())
    (f,) = s["faults"]
    assert f["injected"] == ["sensors.fault[0]"] and f["injected_at_s"] == 1.0
    assert f["cause"] == "nonfinite_input"
    # Caught by the update that read the NaN, the valve closed from the next row on.
    assert 1.0 <= f["detected_at_s"] < 1.0 + 1e-3 + 1e-9 and f["detection_latency_s"] < 1e-3 + 1e-9
    assert f["detected_at_s"] <= f["safe_state_at_s"] <= f["detected_at_s"] + 1e-3 + 1e-9
    assert f["at_rest_at_s"] is not None and f["at_rest_at_s"] < s["sim_time_s"] - 0.5
    assert f["episode_end_s"] == s["sim_time_s"]
    assert 0 <= f["travel_after_m"] < 2e-3 and f["energy_to_operator_j"] >= 0
    assert "fault sensors.fault[0] cause=nonfinite_input detected_at_s=1" in r.stdout, r.stdout
    # A run without faults reports none.
    r = _cli("run", ROOT / "scenarios" / "hydraulic_free_load.toml", "--out", tmp_path, "--set", "duration=0.3")
    assert r.returncode == 0 and "fault" not in r.stdout.split("->")[0]
    assert json.loads((tmp_path / "hydraulic_free_load" / "summary.json").read_text())["faults"] == []

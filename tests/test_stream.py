"""The trace streams to disk in chunks (docs/cli.md, "Memory"): the rows
and the summary are those of the run held in memory, the memory of a run
does not grow with its duration, and a run whose trace file would exceed
``sim.max_trace_mb`` is refused before it starts."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fluidamp
from fluidamp.tracefile import CHUNK_ROWS, FIGURE_BUCKETS, FIGURE_ROWS, FigureTrace

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "fluidamp.cli"]
WALL = ("wall_time_s", "realtime_factor")


def _figures(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in WALL}


@pytest.mark.parametrize("name, fmt", [("hydraulic_wall", "csv"), ("hydraulic_2dof_free_load", "parquet")])
def test_streamed_rows_and_summary_are_the_in_memory_ones(tmp_path, name, fmt):
    sc = fluidamp.load_scenario(ROOT / "scenarios" / f"{name}.toml").with_overrides({"sim.trace_format": fmt})
    whole = fluidamp.simulate(sc)
    assert len(whole.trace) > CHUNK_ROWS  # more than one chunk
    res = fluidamp.simulate(sc, stream_to=tmp_path)
    assert res.streamed and res.trace_file == tmp_path / f"trace.{fmt}"
    assert _figures(res.summary) == _figures(whole.summary)
    if fmt == "csv":
        # The very text trace.csv had when written from the whole trace.
        assert res.trace_file.read_text() == whole.trace.to_csv(index=False, float_format="%.9g")
    # Read back (lazily, on first use): every value of every row.
    pd.testing.assert_frame_equal(res.trace, whole.trace if fmt == "parquet" else pd.read_csv(res.trace_file), check_exact=True)
    if fmt == "parquet":
        assert list(res.trace.columns) == list(whole.trace.columns)
    # A short run's figure is drawn from every row.
    pd.testing.assert_frame_equal(res.figure_trace, whole.trace, check_exact=True)


def test_fluidamp_run_writes_parquet_when_asked(tmp_path):
    r = subprocess.run([*CLI, "run", ROOT / "scenarios" / "hydraulic_free_load.toml", "--out", tmp_path, "--set", "duration=2",
                        "--set", "sim.trace_format=parquet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = tmp_path / "hydraulic_free_load"
    assert sorted(p.name for p in d.iterdir()) == ["figure.png", "scenario.json", "summary.json", "trace.parquet"]
    tr = pd.read_parquet(d / "trace.parquet")
    assert len(tr) == 2001 and tr["t"].iloc[-1] == pytest.approx(2.0)
    # Within the size the limit is checked against: rows x columns x 8 B.
    assert (d / "trace.parquet").stat().st_size < 2001 * 28 * 8
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_long_runs_figure_is_drawn_from_the_envelope():
    n = 7 * FIGURE_ROWS + 123
    t = np.arange(n) * 1e-3
    x = np.sin(2 * np.pi * 96 * t)
    x[n // 3] = 5.0  # a spike one row wide
    f = FigureTrace(n)
    for i in range(0, n, 5000):
        f.add({"t": t[i:i + 5000], "x": x[i:i + 5000]})
    df = f.frame()
    assert len(df) <= 2 * FIGURE_BUCKETS + 2
    assert df["x"].max() == 5.0 and df["x"].min() == x.min()
    assert df["t"].iloc[0] == 0.0 and df["t"].iloc[-1] == t[-1] and (np.diff(df["t"]) >= 0).all()


def _peak_rss_mb(duration: float, out: Path) -> tuple[float, dict]:
    """Peak resident memory [MB] of `fluidamp run` for `duration` s of
    hydraulic_free_load at 1 kHz records into trace.parquet (the child's own
    rusage, os.wait4), and its summary."""
    p = subprocess.Popen([*CLI, "run", str(ROOT / "scenarios" / "hydraulic_free_load.toml"), "--out", str(out),
                          "--set", f"duration={duration}", "--set", "sim.trace_format=parquet", "--set", "sim.max_step=0.0005"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    err = p.stderr.read().decode()
    p.stderr.close()
    assert os.waitstatus_to_exitcode(status) == 0, err
    p.returncode = 0
    return usage.ru_maxrss / 1024, json.loads((out / "hydraulic_free_load" / "summary.json").read_text())


def test_memory_does_not_grow_with_the_duration(tmp_path):
    short, long = 100.0, 1000.0
    rss_short, _ = _peak_rss_mb(short, tmp_path / "a")
    rss_long, s = _peak_rss_mb(long, tmp_path / "b")
    assert s["sim_time_s"] == pytest.approx(long)
    rows = pd.read_parquet(tmp_path / "b" / "hydraulic_free_load" / "trace.parquet", columns=["t"]).shape[0]
    assert rows == 1_000_001
    # Held in memory, the 900 s more would be 900 000 rows x 28 x 8 B = 202 MB
    # of trace alone (and ~4.5 times that resident before); streamed, the
    # difference is noise.
    grown = (long - short) * 1000 * 28 * 8 / 1e6
    print(f"peak RSS {rss_short:.0f} MB at {short:g} s, {rss_long:.0f} MB at {long:g} s (in-memory trace growth {grown:.0f} MB)")
    assert rss_long - rss_short < 0.15 * grown, (rss_short, rss_long)


def test_a_trace_file_beyond_the_limit_is_refused_before_the_run(tmp_path):
    # 1e6 s at 1 kHz into trace.parquet: 1e9 rows x 28 x 8 B = 224 000 MB.
    r = subprocess.run([*CLI, "run", ROOT / "scenarios" / "hydraulic_free_load.toml", "--out", tmp_path, "--set", "duration=1e6",
                        "--set", "sim.trace_format=parquet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    (line,) = r.stderr.splitlines()
    assert line.startswith("error: ") and "`duration`" in line and "x 8 B to trace.parquet = 224000 MB" in line, line
    assert "above the limit sim.max_trace_mb = 1000 MB" in line, line
    assert list(tmp_path.iterdir()) == []

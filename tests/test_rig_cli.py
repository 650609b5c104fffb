"""The rig commands from the command line: `fluidamp plant`, `fluidamp fit`,
`fluidamp export-fmu`, a shipped scenario by name; bad input gets one line
naming the file or option, no traceback, nothing written."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "fluidamp.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def _table(path: Path) -> Path:
    t = np.arange(0, 1001) * 1e-3
    pd.DataFrame({"t": t, "u": 0.05 * np.sin(2 * np.pi * 2 * t), "f_h": 20.0 * np.ones_like(t)}).to_csv(path, index=False)
    return path


def test_plant_writes_trace_summary_figure(tmp_path):
    r = _cli("plant", "hydraulic_free_load", "--input", _table(tmp_path / "in.csv"), "--out", tmp_path / "out", "--measure")
    assert r.returncode == 0, r.stderr
    d = tmp_path / "out" / "hydraulic_free_load"
    tr = pd.read_csv(d / "trace.csv")
    assert {"t", "x_p", "f_a", "p1", "p2", "u", "supply_j", "x_p_meas", "f_a_meas"} <= set(tr.columns)
    assert tr["t"].iloc[-1] == 1.0 and (d / "figure.png").stat().st_size > 10_000
    assert json.loads((d / "summary.json").read_text())["mode"] == "open_loop"


def test_plant_bad_input_is_one_line(tmp_path):
    bad = tmp_path / "bad.csv"
    pd.DataFrame({"time": [0.0, 1.0], "u": [0.0, 0.1]}).to_csv(bad, index=False)
    r = _cli("plant", "hydraulic_free_load", "--input", bad, "--out", tmp_path / "out")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "bad.csv" in r.stderr and "`t`" in r.stderr
    assert not (tmp_path / "out").exists()
    r = _cli("plant", "no_such_rig", "--input", bad, "--out", tmp_path / "out")
    assert r.returncode == 2 and "no shipped scenario" in r.stderr and "hydraulic_wall" in r.stderr


def test_fit_cli_writes_fitted_rig(tmp_path):
    from fluidamp.fit import excitation, measured_log
    from fluidamp.plant import simulate_plant
    import fluidamp

    rig = fluidamp.load_scenario("hydraulic_free_load")
    truth = rig.with_overrides({"plant.fluid.beta": 1.25e9, "payload": []})
    measured_log(simulate_plant(truth, excitation(duration=2.0), measure=True))[["t", "u", "x_p", "f_a"]].to_csv(tmp_path / "log.csv", index=False)
    out = tmp_path / "rig_fitted.toml"
    r = _cli("fit", ROOT / "scenarios" / "hydraulic_free_load.toml", tmp_path / "log.csv", "--params", "plant.fluid.beta", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "plant.fluid.beta" in r.stdout
    fitted = fluidamp.load_scenario(out)
    assert abs(fitted.data["plant"]["fluid"]["beta"] / 1.25e9 - 1) < 0.01
    assert out.with_suffix(".png").exists() and "ci95" in out.with_suffix(".json").read_text()
    r = _cli("fit", "hydraulic_free_load", tmp_path / "log.csv", "--params", "plant.fluid.bta", "--out", tmp_path / "x.toml")
    assert r.returncode == 2 and "plant.fluid.bta" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "x.toml").exists()


def test_export_fmu_cli(tmp_path):
    r = _cli("export-fmu", "hydraulic_wall", "--part", "plant", "--out", tmp_path / "p.fmu")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "p.fmu").stat().st_size > 100_000
    r = _cli("export-fmu", "hydraulic_wall", "--part", "valve", "--out", tmp_path / "v.fmu")
    assert r.returncode == 2 and "--part" in r.stderr and not (tmp_path / "v.fmu").exists()


def test_run_takes_a_shipped_name(tmp_path):
    r = _cli("run", "hydraulic_free_load", "--out", tmp_path, "--set", "duration=0.6", "--set", "payload=[]")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "hydraulic_free_load" / "summary.json").exists()


def test_run_says_when_the_tool_was_held_at_a_virtual_end_stop(tmp_path):
    # The force error of a run held at a virtual stop is large by design
    # (docs/theory.md 4.7): the console line says how long it was held, and
    # a run that never reaches a stop says nothing of it. The pulled case of
    # test_arm_virtual_stops_keep_the_carriage_off_its_end_stop, held 37 %.
    r = _cli("run", "hydraulic_2dof_free_load", "--out", tmp_path, "--set", "human.motion_y.amplitude=0.2")
    assert r.returncode == 0, r.stderr
    held = re.search(r"held at a virtual end stop ([0-9.]+) % of the time", r.stdout)
    assert held and 10.0 < float(held.group(1)) < 90.0, r.stdout
    r = _cli("run", "hydraulic_2dof_free_load", "--out", tmp_path / "quiet", "--set", "duration=2")
    assert r.returncode == 0 and "virtual end stop" not in r.stdout, r.stdout


def test_mistakes_on_the_rig_and_plot_commands_are_one_line_errors(tmp_path):
    """Each a user's mistake (exit 2, one line naming the option or file,
    nothing left behind) where the command used to fail with an internal
    error; and a diverged open-loop run exits 3 as `fluidamp run` does."""
    table = _table(tmp_path / "in.csv")
    folder = tmp_path / "a_folder"
    folder.mkdir()

    def one_line(r, code, pattern):
        assert r.returncode == code and "Traceback" not in r.stderr, (r.returncode, r.stderr)
        assert r.stderr.strip().count("\n") == 0 and re.search(pattern, r.stderr), r.stderr

    one_line(_cli("plant", "hydraulic_free_load", "--input", tmp_path / "none.csv", "--out", tmp_path / "o"), 2, r"--input \S*none\.csv: no such file")
    one_line(_cli("fit", "hydraulic_free_load", tmp_path / "none.csv", "--params", "plant.fluid.beta", "--out", tmp_path / "f.toml"), 2, r"none\.csv: no such file")
    one_line(_cli("fit", "hydraulic_free_load", table, "--params", "plant.fluid.beta", "--out", folder), 2, r"--out \S*a_folder: is a folder")
    one_line(_cli("export-fmu", "hydraulic_free_load", "--part", "controller", "--out", folder), 2, r"--out \S*a_folder: is a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_folder", "in.csv"] and not any(folder.iterdir())
    one_line(_cli("workbench", "--port", "99999", "--no-open"), 2, r"--port.*99999.*0<=x<=65535|--port.*65535")
    # plot: a trace it cannot read, a folder without one, a figure format matplotlib lacks.
    one_line(_cli("plot", ROOT / "scenarios" / "hydraulic_free_load.toml", "--out", tmp_path / "p.png"), 2, r"hydraulic_free_load\.toml: not a (trace CSV|one-axis trace)")
    one_line(_cli("plot", folder), 2, r"a_folder: a folder without trace\.csv")
    one_line(_cli("plot", table, "--out", tmp_path / "p.xyz"), 2, r"--out \S*p\.xyz: unknown figure format '\.xyz'; use one of .*\.png")
    one_line(_cli("plot", table, "--out", tmp_path / "p.png"), 2, r"in\.csv: not a one-axis trace \(missing x_p")
    assert not (tmp_path / "p.png").exists()
    # An end stop of 1e13 N/m struck at full opening: the explicit step diverges.
    stiff = tmp_path / "stiff.toml"
    text = (ROOT / "scenarios" / "hydraulic_free_load.toml").read_text()
    stiff.write_text(re.sub(r"(\[plant\.end_stops\][^\[]*?)stiffness = [^\n]*", r"\1stiffness = 1.0e13", text, count=1, flags=re.S))
    full = tmp_path / "full.csv"
    pd.DataFrame({"t": [0.0, 0.5], "u": [1.0, 1.0]}).to_csv(full, index=False)
    r = _cli("plant", stiff, "--input", full, "--out", tmp_path / "o")
    one_line(r, 3, r"stiff\.toml: the state diverged at t = [0-9.]+ s \(results up to then in ")
    assert (tmp_path / "o" / "hydraulic_free_load" / "trace.csv").is_file()

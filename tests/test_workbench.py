"""The browser workbench (python/fluidamp/workbench/, `fluidamp workbench`):
the committed WebAssembly is the Rust sources' and small; in headless
Chromium (Playwright) the page loads cleanly, a scripted drag gives the
trace the native simulator gives from the same inputs, the controls do
what they say, the recording loads in fluidamp, the results viewer draws,
and the closed loop runs at least 20 times real time at 1 kHz control."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fluidamp
from fluidamp.errors import InputFileError
from fluidamp.workbench import PAGE_DIR, load_trace, replay

ROOT = Path(__file__).resolve().parents[1]
PKG = PAGE_DIR / "pkg"
INSTALL = "browser tests skipped: install Chromium (Debian: apt-get install chromium; or set FLUIDAMP_CHROMIUM) and Playwright (pip install playwright)"


def _build_script():
    spec = importlib.util.spec_from_file_location("build_wasm", ROOT / "scripts" / "build_wasm.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_wasm_is_the_sources():
    # pkg/ is committed so that CI need not install wasm-bindgen and build
    # for wasm32; this is what keeps it honest (`make wasm` rebuilds it).
    b = _build_script()
    assert (PKG / "SOURCE_SHA256").read_text().strip() == b.source_hash(), "python/fluidamp/workbench/pkg is stale: run `make wasm`"


def test_bundle_is_at_most_2_mb():
    size = sum(f.stat().st_size for f in PKG.iterdir() if f.suffix in (".wasm", ".js"))
    assert size <= 2_000_000, f"{size} bytes"


def test_replay_and_trace_errors(tmp_path, free_load_path):
    sc = fluidamp.load_scenario(free_load_path)
    inputs = [{"tick": 10 * k, "x_h": 1e-4 * k, "payload": 0.0, "wall": None} for k in range(1, 101)]
    tr, bound = replay(sc, inputs)
    assert list(tr.columns) == [c for c, _ in fluidamp._fluidamp.trace_columns()]
    assert tr["t"].iloc[-1] == pytest.approx(0.099, abs=1e-12) and tr["x_p"].iloc[-1] > 0
    assert bound["supply_energy_min_j"] >= -bound["initial_storage_j"] - bound["passivity_tolerance_j"]
    with pytest.raises(ValueError, match="workbench inputs"):
        replay(sc, '[{"tick": 1, "x_hh": 0}]')
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(InputFileError, match="not a one-axis trace"):
        load_trace(bad)


def test_cli_rejects_a_two_axis_scenario_in_one_line():
    r = subprocess.run([sys.executable, "-m", "fluidamp.cli", "workbench", "hydraulic_2dof_free_load", "--no-open"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "one-axis" in r.stderr, r.stderr


# --- in the browser -------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip(INSTALL)
    exe = os.environ.get("FLUIDAMP_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip(INSTALL)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True)
        yield b
        b.close()


@pytest.fixture(scope="module")
def server(free_load_path):
    from fluidamp.cli_workbench import serve

    sc = fluidamp.load_scenario(free_load_path)
    srv = serve(sc.to_json(), 0)
    yield f"http://127.0.0.1:{srv.server_address[1]}/index.html?scenario=scenario.json"
    srv.shutdown()


@pytest.fixture(scope="module")
def free_load_path():
    return ROOT / "scenarios" / "hydraulic_free_load.toml"


@pytest.fixture
def page(browser, server):
    pg = browser.new_page(viewport={"width": 1280, "height": 1000}, accept_downloads=True)
    errors = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(server)
    pg.wait_for_selector("body[data-ready='1']", timeout=30_000)
    pg.errors = errors
    yield pg
    pg.close()


def _sim_time(pg) -> float:
    return pg.evaluate("fluidampWorkbench.state.wb.time")


def _wait_sim(pg, seconds: float):
    t0 = _sim_time(pg)
    pg.wait_for_function(f"fluidampWorkbench.state.wb.time >= {t0 + seconds}", timeout=60_000)


def _drag(pg, xs_frac, pause_ms=16):
    box = pg.locator("#track").bounding_box()
    y = box["y"] + box["height"] / 2
    X = lambda f: box["x"] + 20 + f * (box["width"] - 40)  # noqa: E731 - the page's track mapping
    pg.mouse.move(X(xs_frac[0]), y)
    pg.mouse.down()
    for f in xs_frac[1:]:
        pg.mouse.move(X(f), y)
        pg.wait_for_timeout(pause_ms)
    pg.mouse.up()


def test_page_loads_without_console_errors(page):
    _wait_sim(page, 0.6)
    assert page.locator("#error").inner_text() == ""
    assert page.locator("#r-verdict").inner_text().startswith("stable")
    assert page.errors == []


def test_drag_matches_the_native_simulator(page, tmp_path):
    page.locator("#record").click()  # record from here
    fr = np.concatenate([np.linspace(0.5, 0.75, 25), np.linspace(0.75, 0.3, 40), np.linspace(0.3, 0.55, 20)])
    _drag(page, list(fr))
    _wait_sim(page, 0.3)
    page.evaluate("fluidampWorkbench.pause(true)")
    with page.expect_download() as dl:
        page.locator("#record").click()
    path = tmp_path / "rec.csv"
    dl.value.save_as(path)
    inputs = page.evaluate("fluidampWorkbench.inputs()")
    sc_page = fluidamp.Scenario(json.loads(page.evaluate("JSON.stringify(fluidampWorkbench.scenario())")), "page")
    passivity = page.evaluate("Array.from(fluidampWorkbench.state.wb.passivity())")
    assert page.errors == []

    rec = load_trace(path)  # the recording loads in fluidamp: trace.csv's columns
    native, bound = replay(sc_page, inputs)
    k0 = int(np.searchsorted(native["t"].to_numpy(), rec["t"].iloc[0]))
    nat = native.iloc[k0 : k0 + len(rec)].reset_index(drop=True)
    assert len(rec) > 500 and np.array_equal(nat["t"].to_numpy(), rec["t"].to_numpy())
    assert np.ptp(rec["x_p"]) > 0.01 and np.ptp(rec["f_h"]) > 10  # the drag moved the handle
    for name, a, b in [
        ("force error", rec["f_a"] - rec["rho_f_h"], nat["f_a"] - nat["rho_f_h"]),
        ("supply_j", rec["supply_j"], nat["supply_j"]),
        ("x_p", rec["x_p"], nat["x_p"]),
    ]:
        a, b = a.to_numpy(), b.to_numpy()
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b)), name
    w0, tol, smin = passivity
    assert [w0, tol, smin] == pytest.approx([bound["initial_storage_j"], bound["passivity_tolerance_j"], bound["supply_energy_min_j"]], rel=1e-9, abs=1e-12)
    assert smin >= -w0 - tol  # passive, in the browser and natively
    r = subprocess.run([sys.executable, "-m", "fluidamp.cli", "plot", path, "--out", tmp_path / "rec.png"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and (tmp_path / "rec.png").stat().st_size > 10_000, r.stderr


def _set(pg, sel, value):
    pg.locator(sel).fill(str(value))
    pg.locator(sel).dispatch_event("change")


def test_controls_change_what_they_say(page):
    _set(page, "#rho", 5)
    _wait_sim(page, 0.2)
    sc = page.evaluate("fluidampWorkbench.scenario()")
    assert sc["controller"]["rho"] == 5
    ratio = page.evaluate("(() => { const l = fluidampWorkbench.state.live; const n = l.t.length - 1; return l.rho_f_h[n] / l.f_h[n]; })()")
    assert ratio == pytest.approx(5)
    _set(page, "#m_v", 3)
    _set(page, "#spool_bandwidth_hz", 300)
    _set(page, "#loop_delay", 2e-4)
    sc = page.evaluate("fluidampWorkbench.scenario()")
    assert (sc["controller"]["m_v"], sc["plant"]["valve"]["spool_bandwidth_hz"], sc["sensors"]["loop_delay"]) == (3, 300, 2e-4)
    page.locator("#kind").select_option("force_tracking")
    page.locator("#kind").dispatch_event("change")
    sc = page.evaluate("fluidampWorkbench.scenario()")
    assert sc["controller"]["kind"] == "force_tracking" and sc["controller"]["rho"] == 5
    assert not page.locator("#m_v").is_visible()
    page.locator("#kind").select_option("coordination")
    page.locator("#kind").dispatch_event("change")
    # a bad value: one line naming the key, the session keeps running
    _set(page, "#rho", -1)
    err = page.locator("#error").inner_text()
    assert "controller.rho" in err and "\n" not in err.strip()
    _set(page, "#rho", 4)
    assert page.locator("#error").inner_text() == ""
    # payload and wall, live
    page.locator("#payload_on").check()
    _wait_sim(page, 0.1)
    assert page.evaluate("fluidampWorkbench.state.live.m_payload.at(-1)") == float(page.locator("#payload").input_value())
    _set(page, "#wall_x", 0.01)
    page.locator("#wall_on").check()
    _drag(page, list(np.linspace(0.5, 0.9, 30)))
    _wait_sim(page, 0.3)
    f_wall = page.evaluate("Math.min(...fluidampWorkbench.state.live.f_wall)")
    x_max = page.evaluate("Math.max(...fluidampWorkbench.state.live.x_p)")
    assert f_wall < -10 and x_max < 0.012  # pushed hard against the wall at 10 mm, 1e6 N/m
    assert page.errors == []


def test_results_viewer_draws_a_run_and_a_sweep(page, tmp_path):
    r = subprocess.run([sys.executable, "-m", "fluidamp.cli", "run", "hydraulic_free_load", "--set", "duration=1", "--out", tmp_path], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    d = tmp_path / "hydraulic_free_load"
    page.locator("#tab-results").click()
    page.locator("#results-files").set_input_files([d / "summary.json", d / "trace.csv"])
    page.wait_for_function("document.querySelectorAll('#results-charts canvas').length === 5")
    assert "force_tracking_rms_ratio" in page.locator("#summary").inner_text()
    c = page.locator("#results-charts canvas").first.bounding_box()
    page.mouse.move(c["x"] + c["width"] / 2, c["y"] + c["height"] / 2)
    page.mouse.wheel(0, -300)  # zoom
    page.mouse.dblclick(c["x"] + c["width"] / 2, c["y"] + c["height"] / 2)  # reset
    rows = tmp_path / "rows.csv"
    rows.write_text("rho,m_v,force_tracking_rms_ratio,label\n2,1,0.05,stable\n4,1,0.08,stable\n8,1,0.4,oscillating\n")
    page.locator("#results-files").set_input_files([rows])
    page.wait_for_function("document.querySelectorAll('#results-charts canvas').length === 1")
    assert page.locator("#sweep-y").input_value() == "force_tracking_rms_ratio"
    assert page.errors == []


def test_closed_loop_runs_20_times_real_time_at_1_khz(page, record_property):
    page.evaluate("fluidampWorkbench.pause(true)")
    r = page.evaluate("fluidampWorkbench.speed(10)")
    record_property("browser_realtime_factor", r["realtime_factor"])
    print(f"\nbrowser closed loop: {r['sim_s']:.1f} s simulated in {r['wall_s']:.3f} s, {r['realtime_factor']:.1f}x real time at {r['control_rate_hz']:.0f} Hz control")
    assert r["control_rate_hz"] == pytest.approx(1000) and r["realtime_factor"] >= 20

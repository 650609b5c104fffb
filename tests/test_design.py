"""`fluidamp design` and the rig-family study: the rule's answers on rigs
whose outcome is known, the file it writes, and the study's outputs."""

import json
import re
import shutil
from pathlib import Path

import pytest

import fluidamp
from fluidamp.cli import main
from fluidamp.design import design, report
from fluidamp.scenario import SCENARIO_DIR

WALLS = (1e5, 1e6)


def test_ideal_valve_rig_meets_every_load_case_passive_and_stable():
    # The reference rig with an ideal spool at 1 kHz: every load case
    # passive and stable (the one-period plan, H = 1.1 ms, Π = 2.3 against
    # Π* <= 0.38); measured worst force error 0.063 (the 1e7 N/m wall).
    sc = fluidamp.load_scenario(SCENARIO_DIR / "hydraulic_free_load_ideal_valve.toml")
    res = design(sc, 1000.0)
    assert res.passes, res.best.failed
    assert all(r.passive and r.stable for r in res.best.results)
    assert {"free", "payload 9.7 kg", "wall 1e+07 N/m", "operator 500 N/m", "operator 10000 N/m"} <= set(res.case_names)
    assert any(n.startswith("delay +") for n in res.case_names)
    assert res.facts["pi"] > 2.0 and res.facts["plan_periods"] == 1
    # What the operator feels: K H^2 (1 - w)/2 = 1.46 kg at w = 2/3 (fitted 1.3 kg).
    kh2 = res.facts["stiffness_n_per_m"] * res.facts["horizon_s"] ** 2
    assert 0.5 * kh2 * (1 - res.best.settings["accel_weight"]) / 2 < res.felt_inertia_kg < 2.0 * kh2 * (1 - res.best.settings["accel_weight"]) / 2


def test_too_slow_a_controller_is_refused_with_the_rate_that_would_do(tmp_path):
    # The reference rig at 500 Hz: the valve model's horizon is 4.1 ms,
    # Π = 0.16, far below Π*; every candidate rings (measured > 900 N).
    # The report must say so in the rig's terms and name a rate; at that
    # rate the same rig and load cases pass.
    rig = tmp_path / "rig.toml"
    shutil.copy(SCENARIO_DIR / "hydraulic_free_load.toml", rig)
    sc = fluidamp.load_scenario(rig)
    slow = design(sc, 500.0, walls=WALLS)
    assert not slow.passes and slow.why
    assert "K·H²" in slow.why and "moving mass" in slow.why
    m = re.search(r"a controller rate of (\d+) Hz", slow.why)
    assert m, slow.why
    fast = design(sc, float(m.group(1)), walls=WALLS)
    assert fast.passes, fast.best.failed


def test_a_wall_stiffer_than_the_spring_is_explained_by_its_own_mass_ratio():
    # The reference rig's figures at 1 kHz (K = 7.24 MN/m, M = 20 kg,
    # H = 2.1 ms: Π = 0.63, clear of the bound 0.32): free motion passes;
    # pressed on a 1e7 N/m wall the mode is that of K + k_w, Π = 0.26.
    from fluidamp.design import PI_CRIT, REMEDY_PI, why

    f = {"stiffness_n_per_m": 7.24e6, "moving_mass_kg": 20.0, "horizon_s": 2.1e-3, "controller_period_s": 1e-3, "horizon_periods": 2}
    text = why(f, 1000.0, {"best": ["wall 1e+07 N/m"]})
    assert "K·H²" not in text  # free motion clears its bound
    m = re.search(r"1e\+07 N/m wall .* Π = M/\(\(K \+ k_w\)·H²\) = ([0-9.]+), below ([0-9.]+); a controller rate of (\d+) Hz", text)
    assert m, text
    assert float(m.group(1)) == pytest.approx(20.0 / (17.24e6 * 2.1e-3 ** 2), abs=0.006)
    rate = int(m.group(3))
    need = 1.2 * min(PI_CRIT.values())
    assert 20.0 / (17.24e6 * (1e-4 + 2 / rate) ** 2) >= REMEDY_PI  # the named rate brings it to the remedy's Π ...
    assert 20.0 / (17.24e6 * (1e-4 + 2 / 1000) ** 2) < need  # ... the given one does not
    # A 1e6 N/m wall keeps Π = 0.55 above the bound: not blamed on the ratio.
    assert "wall the tool's mode" not in why(f, 1000.0, {"best": ["wall 1e+06 N/m"]})


def test_cli_writes_only_the_controller_table_and_marks_a_refusal(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    shutil.copy(SCENARIO_DIR / "hydraulic_free_load_ideal_valve.toml", rig)
    before = rig.read_text()
    assert main(["design", str(rig), "--rate", "1000", "--walls", "1e5,1e6", "--operators", "2000"]) == 0
    after = rig.read_text()
    head = lambda t: t[: t.index("[controller]")]  # noqa: E731
    tail = lambda t: t[t.index("[sensors]"):]  # noqa: E731
    assert head(after) == head(before) and tail(after) == tail(before)  # comments and the rest kept
    assert "from `fluidamp design --rate 1000`" in after and "meets" in after
    assert fluidamp.load_scenario(rig).data["controller"]["kind"] == "coordination"
    out = capsys.readouterr().out
    assert "wall 1e+05 N/m" in out and "operator 2000 N/m" in out and "Π = M/(K H²)" in out
    assert "end stop pressed" not in out and "end stop pressed" not in after  # only on request
    assert main(["design", str(rig), "--rate", "1000", "--walls", "1e5", "--operators", "2000", "--end-stop", "--out", str(tmp_path / "ends.toml")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"end stop pressed +\(held: n/a\) +True +stable; held \d+ %, lowest x_p -9\d\.\d mm", out), out
    assert "end stop pressed" in (tmp_path / "ends.toml").read_text()  # named among the load cases of the table's comment
    # The 100 Hz spool rig at 500 Hz: nothing passes, exit 6, the rig file
    # untouched, the best found written beside it and marked.
    slow = tmp_path / "slow.toml"
    shutil.copy(SCENARIO_DIR / "hydraulic_free_load.toml", slow)
    before = slow.read_text()
    assert main(["design", str(slow), "--rate", "500", "--walls", "1e5"]) == 6
    assert slow.read_text() == before
    best = tmp_path / "slow_best_500hz.toml"
    assert "does NOT meet" in best.read_text()
    fluidamp.load_scenario(best)


def test_pneumatic_rig_is_designed_too():
    # Fig. 7's rig: the air spring is soft (Π = 145), every load case passes.
    sc = fluidamp.load_scenario(SCENARIO_DIR / "pneumatic_free_load.toml")
    res = design(sc, 1000.0, walls=WALLS, operators=(1000.0,))
    assert res.passes, res.best.failed
    # the passivity controller scaled with the 4.3 kg tool (20 N s/m per kg)
    assert res.best.settings["po_damping"] == pytest.approx(86.0)


def test_arm_with_100hz_spools_is_designed_per_actuator():
    # The 2-DOF arm: the one-axis rule on each actuator, every load case
    # (the file's wall at 1e5-1e7 N/m) passive and stable; measured worst
    # axis 0.045 (the 1e7 N/m wall).
    sc = fluidamp.load_scenario(SCENARIO_DIR / "valves" / "hydraulic_2dof_wall_100hz_spool.toml")
    res = design(sc, 1000.0, operators=(2000.0,))
    assert res.passes, res.best.failed
    assert "wall 1e+07 N/m" in res.case_names
    for ax in ("pitch", "reach"):
        assert res.best.settings[ax]["b"] == 0.0 and res.best.settings[ax]["valve_model"] == {}
    # the report gives each actuator's margin
    text = report(res)
    assert "margin pitch: Π = M/(K H²)" in text and "margin reach: Π = M/(K H²)" in text, text


def test_arm_rule_takes_each_actuators_stiffness_and_joint_ranges():
    # k_E = K/k_f over 1 s per actuator, with K computed here from the
    # file's numbers, independently of the code: the cylinder's
    # beta (A1/(l10 + x) + A2/(l20 - x)) at the linkage's x_a1 = L(theta0) - l_mid,
    # the rack's beta (D_m/r_p)^2 (1/V1 + 1/V2); the virtual end stops 5 %
    # of each joint's range inside it.
    import math

    from fluidamp.design import rule_arm

    sc = fluidamp.load_scenario(SCENARIO_DIR / "hydraulic_2dof_free_load.toml")
    a, p, r = sc.data["arm"], sc.data["pitch"], sc.data["reach"]
    th = a["theta0"]
    x1 = math.hypot(a["a"] * math.cos(th) - a["g_x"], a["a"] * math.sin(th) - a["g_y"]) - a["l_mid"]
    c, beta = p["cylinder"], p["fluid"]["beta"]
    k_pitch = beta * (c["a1"] / (c["l10"] + x1) + c["a2"] / (c["l20"] - x1))
    k_reach = r["beta"] * (r["displacement"] / r["pinion_radius"]) ** 2 * (1.0 / r["v1"] + 1.0 / r["v2"])
    for cand in rule_arm(sc, 1000.0):
        for ax, k in (("pitch", k_pitch), ("reach", k_reach)):
            assert cand[ax]["k_e"] == pytest.approx(k / 50.0, rel=5e-3), (ax, cand[ax]["k_e"], k / 50.0)
        for j, joint in enumerate(("pitch_joint", "reach_joint")):
            lo, hi = a[joint]["min"], a[joint]["max"]
            assert cand["q_v_min"][j] == pytest.approx(lo + 0.05 * (hi - lo), abs=1e-6)
            assert cand["q_v_max"][j] == pytest.approx(hi - 0.05 * (hi - lo), abs=1e-6)
        assert cand["q_v_stop_tau"] == 0.2
    # Each actuator's effective inertia with the other held, [J_a^-T M J_a^-1]_ii,
    # from the file's numbers: the reach rack moves the carriage alone (m_r);
    # the pitch cylinder sees the boom and carriage inertia about the pivot
    # over its moment arm squared, dL/dtheta = a (g_x sin - g_y cos)/L. And
    # Pi = M/(K H^2) with those M and K and the valve model's horizon.
    from fluidamp.design import facts

    f = facts(sc.data, sc.source)
    length = math.hypot(a["a"] * math.cos(th) - a["g_x"], a["a"] * math.sin(th) - a["g_y"])
    arm_len = a["a"] * (a["g_x"] * math.sin(th) - a["g_y"] * math.cos(th)) / length
    i_pivot = a["i_b"] + a["i_r"] + a["m_r"] * (a["r0"] ** 2 + a["d"] ** 2)
    m_want = (i_pivot / arm_len**2, a["m_r"])
    for i, (m, k) in enumerate(zip(m_want, (k_pitch, k_reach))):
        assert f["moving_mass_kg"][i] == pytest.approx(m, rel=1e-9), (i, f["moving_mass_kg"], m)
        h = f["horizon_s"][i]
        assert 0.0 < h < 0.02
        assert f["pi"][i] == pytest.approx(m / (k * h * h), rel=5e-3), (i, f["pi"], m / (k * h * h))


def test_force_tracking_baseline_on_the_same_rig_by_one_override():
    sc = fluidamp.load_scenario(SCENARIO_DIR / "hydraulic_free_load.toml")
    ft = sc.with_overrides({"controller.kind": "force_tracking", "controller.k_p": 50.0})
    c = ft.data["controller"]
    assert c["kind"] == "force_tracking" and c["rate_hz"] == 1000.0 and c["rho"] == 3.0 and c["k_p"] == 50.0
    default = sc.with_overrides({"controller.kind": "force_tracking"}).data["controller"]
    assert default["k_i"] == c["k_i"] and "m_v" not in default


def test_rig_family_study_writes_its_outputs(tmp_path):
    from fluidamp.family import run_family

    spec = tmp_path / "fam.toml"
    spec.write_text(
        f'name = "tiny"\n[family.hydraulic]\nbase = "{SCENARIO_DIR / "hydraulic_free_load.toml"}"\nrigs = 2\nseed = 3\n'
        f'[family.pneumatic]\nbase = "{SCENARIO_DIR / "pneumatic_free_load.toml"}"\nrigs = 2\nseed = 4\n'
    )
    s = run_family(spec, tmp_path / "out", workers=1)
    out = tmp_path / "out"
    assert json.loads((out / "study.json").read_text()) == json.loads(json.dumps(s, default=float))
    for kind in ("hydraulic", "pneumatic"):
        f = s["families"][kind]
        assert f["rigs"] == 2 and f["designed"] + f["invalid"] == 2
        assert 0.0 <= f["passive_and_stable_fraction"] <= 1.0
        assert f["remedies"]["pass_with_it"] <= f["remedies"]["proposed"] <= f["remedies"]["refused"] <= 2
    import pandas as pd

    rows = pd.read_csv(out / "rows.csv")
    assert len(rows) == 4 and set(rows.family) == {"hydraulic", "pneumatic"}
    assert (out / "force_error.png").stat().st_size > 1000 and (out / "pass_vs_pi.png").stat().st_size > 1000
    assert not list(Path(out).glob(".*tmp*"))


def test_shipped_tables_are_the_rules_output():
    # Every shipped hydraulic [controller] table is what `fluidamp design`
    # gives for its rig (no hand tuning left in them).
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, str(root / "scripts" / "design_shipped.py"), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]


def test_end_stop_case_passes_only_when_the_tool_is_held_short_of_the_cylinder_stop():
    # `--end-stop`: the operator presses the tool onto the lower end stop
    # (hand 1 cm past it). On the ideal-valve rig the designed table holds
    # it at its virtual stop (measured: lowest x_p -90.8 mm against the
    # cylinder's -100 mm, 15 N, stable, passive); the force error there is
    # large by design (measured 177 N rms) and does not count in the
    # candidate's worst error. The same table without virtual stops
    # strikes the cylinder's stop and fails the case.
    import copy
    from concurrent.futures import ThreadPoolExecutor

    from fluidamp.design import evaluate, load_cases, report

    sc = fluidamp.load_scenario(SCENARIO_DIR / "hydraulic_free_load_ideal_valve.toml")
    res = design(sc, 1000.0, walls=(1e5,), operators=(), end_stop=True)
    assert res.passes and res.case_names[-1] == "end stop pressed", res.best.failed
    r = res.best.results[-1]
    assert r.ok and r.clear and not r.tracks and r.force_error_n > 100.0, r
    assert res.best.worst_error < 30.0, res.best.worst_error
    assert "lowest x_p -9" in report(res)
    bare = copy.deepcopy(sc.data["controller"])
    for k in ("x_v_min", "x_v_max", "x_v_stop_tau"):
        bare.pop(k)
    with ThreadPoolExecutor(1) as pool:
        c = evaluate(load_cases(sc, 1000.0, walls=(), operators=(), end_stop=True)[-1:], bare, sc.source, pool)
    assert not c.results[0].clear and not c.passes, c.results[0]


def test_a_tool_held_at_its_virtual_stop_is_explained_by_the_spring_there():
    # Held at the lower virtual stop (-90 mm) the reference tool sits on a
    # cap chamber of 30 mm: K = beta (A1/(l10 + x) + A2/(l20 - x)) = 18.17
    # MN/m (computed here from the file) against 7.24 MN/m at mid stroke, so
    # Pi = M/(K H^2) drops from 0.63 to 0.25, below the rule's 0.32, and
    # 2 kHz (H = 1.1 ms) clears it: what `why` says of a failed end-stop case.
    import copy

    from fluidamp.design import facts, why

    sc = fluidamp.load_scenario(SCENARIO_DIR / "hydraulic_free_load.toml")
    d = copy.deepcopy(sc.data)
    f = facts(d, sc.source)
    d["plant"]["x0"], d["wall"], d["payload"] = -0.09, [], []
    c, beta = d["plant"]["cylinder"], d["plant"]["fluid"]["beta"]
    k_stop = beta * (c["a1"] / (c["l10"] - 0.09) + c["a2"] / (c["l20"] + 0.09))
    assert facts(d, sc.source)["stiffness_n_per_m"] == pytest.approx(k_stop, rel=1e-6)
    text = why({**f, "stiffness_at_stop_n_per_m": k_stop, "stop_m": -0.09}, 1000.0, {"best": ["end stop pressed"]})
    hit = re.search(r"held at the virtual end stop \(-90 mm\) .* K = ([0-9.]+) MN/m: Π = ([0-9.]+), below 0\.32; a controller rate of 2000 Hz", text)
    assert hit and float(hit.group(1)) == pytest.approx(k_stop / 1e6, abs=0.006), text
    assert float(hit.group(2)) == pytest.approx(20.0 / (k_stop * f["horizon_s"] ** 2), abs=0.006), text


def test_a_pneumatic_rig_refused_for_its_amplified_grip_is_told_so():
    # Fig. 7's air spring (K = 6.7 kN/m) with a 1.5 kg tool at rho = 9: the
    # file's 1000 N/m operator passes every case, the 10 000 N/m one does not
    # (unstable, 689 N). Its grip amplified, 10 x 10 000 N/m, is 14.9 K; `why`
    # says so, with the rho that would bring it under 5 K (2.4).
    from fluidamp.design import design

    sc = fluidamp.load_scenario(SCENARIO_DIR / "pneumatic_free_load.toml").with_overrides({"controller.rho": 9.0, "plant.m_p": 1.5})
    res = design(sc, 1000.0)
    assert not res.passes and "operator 10000 N/m" in res.best.failed and "free" not in res.best.failed, res.best.failed
    hit = re.search(r"\(1 \+ ρ\)·k_h = 1e\+05 N/m \(k_h = 10000 N/m\), is ([0-9.]+)× the fluid spring's K = .*ρ ≤ ([0-9.]+)", res.why)
    assert hit and float(hit.group(1)) == pytest.approx(1e5 / res.facts["stiffness_n_per_m"], abs=0.06), res.why
    assert float(hit.group(2)) == pytest.approx(5.0 * res.facts["stiffness_n_per_m"] / 1e4 - 1.0, abs=0.06), res.why
    # ... and as a remedy the study can apply, ρ rounded down to a tenth
    [rem] = [r for r in res.remedies if "controller.rho" in r]
    assert float(hit.group(2)) - 0.15 < rem["controller.rho"] <= float(hit.group(2)) + 0.05, (rem, res.why)
    # The same rig at rho = 1: the grip is 3 K, and it passes every case
    # (measured: oscillation at most 2.4 N against 50 N, min S -1.5e-6 J
    # against the -3.8e-3 J bound).
    assert design(sc.with_overrides({"controller.rho": 1.0}), 1000.0).passes


def test_an_arm_refused_for_a_light_carriage_is_told_which_actuator_and_what_rate():
    # A constructed cause: the shipped 100 Hz-spool arm with a 1 kg carriage
    # (was 12 kg). The reach rack then moves 1 kg on a 1.3 MN/m fluid spring
    # behind a 2.1 ms horizon, Π = 0.17, far below the bound; the pitch
    # cylinder's Π stays above 1. At 1 kHz no candidate is passive: `why`
    # names the reach actuator, not the pitch one, and the rate that clears
    # the bound; at that rate the design passes every case (measured there:
    # Π = 0.64, worst force error 0.067).
    import re as _re

    sc = fluidamp.load_scenario(SCENARIO_DIR / "valves" / "hydraulic_2dof_free_load_100hz_spool.toml").with_overrides({"arm.m_r": 1.0})
    res = design(sc, 1000.0, walls=(), operators=(2000.0,))
    assert not res.passes
    assert res.why.startswith("the reach actuator") and "the pitch actuator" not in res.why, res.why
    rate = int(_re.search(r"a controller rate of (\d+) Hz", res.why).group(1))
    assert rate == 2000, res.why
    assert design(sc, float(rate), walls=(), operators=(2000.0,)).passes


def _family_rig(*, m_p, a1, a2, p_s, k_v, spool_hz, delay, rho, k_h, c_h):
    """A rig of the hydraulic family study (python/fluidamp/family.py): the
    reference rig with these [kg, m², Pa, m³/(s·√Pa), Hz, s, -, N/m, N·s/m]."""
    return fluidamp.load_scenario(SCENARIO_DIR / "hydraulic_free_load.toml").with_overrides({
        "plant.m_p": m_p, "plant.cylinder.a1": a1, "plant.cylinder.a2": a2, "plant.valve.p_s": p_s, "plant.valve.k_v": k_v,
        "plant.valve.p2_init": 0.5 * p_s, "plant.valve.spool_bandwidth_hz": spool_hz, "sensors.loop_delay": delay,
        "controller.rho": rho, "human.stiffness": k_h, "human.damping": c_h})


def test_a_slow_spool_at_a_fast_rate_gets_the_gentle_plan():
    # A rig of the family study: 23 kg on a 35 mm bore at 16 MPa, a 177 Hz
    # spool, 0.3 ms of loop delay, 5 kHz. The default plan puts the spool at
    # rest on its target in two periods, with a first command 24 times the
    # target opening: the valve saturates, and every candidate rings in some
    # load case (measured 1.6-3.3 kN, force errors 3-20), although
    # Π = M/(K H²) = 3.4. The rule's fallback plan (6 periods, overdrive 3.4)
    # passes every case.
    from fluidamp.design import GENTLE_OVERDRIVE

    sc = _family_rig(m_p=23.2, a1=9.594e-4, a2=7.196e-4, p_s=1.602e7, k_v=1.017e-7, spool_hz=176.6, delay=3e-4,
                     rho=3.74, k_h=1014.8, c_h=71.2)
    res = design(sc, 5000.0, walls=(9.58e5,), operators=())
    default = [c for c in res.candidates if c.settings["valve_model"] == {}]
    assert len(default) == 24 and not any(c.passes for c in default)
    assert all(max(r.force_error for r in c.results) > 1.0 for c in default)
    assert res.passes, res.best.failed
    assert res.best.settings["valve_model"] == {"plan_periods": 6}
    assert res.facts["overdrive"] <= GENTLE_OVERDRIVE
    assert all(r.passive and r.stable and r.force_error < 0.15 for r in res.best.results)


def test_a_slow_spool_is_told_to_get_a_faster_valve_not_a_faster_loop():
    # A rig of the family study: 11 kg on a 43 mm bore (K = 21.5 MN/m), a
    # 69.5 Hz spool, 0.2 ms of loop delay, 2 kHz. The plan the spool can
    # follow takes 6 periods (H = 3.2 ms, Π = 0.05): every candidate rings.
    # A faster controller does not help, since the slow spool's plan then
    # takes more periods (H stays at 3.1-3.2 ms up to 10 kHz); `why` must not
    # name a rate (the plan's periods held, 10 kHz would seem to clear it)
    # but a valve. With the spool it names, the design passes (measured:
    # ideal, worst force error 0.26, oscillation at most 25 N of 50).
    sc = _family_rig(m_p=10.98, a1=1.4728e-3, a2=1.1046e-3, p_s=8.442e6, k_v=2.1506e-7, spool_hz=69.5, delay=2e-4,
                     rho=4.51, k_h=1504.4, c_h=86.7)
    res = design(sc, 2000.0, walls=(4.23e5,), operators=())
    assert not res.passes
    assert "a controller rate of" not in res.why, res.why
    m = re.search(r"(a spool of ([0-9.]+) Hz or faster|an ideal spool) would bring Π to 0\.6", res.why)
    assert m, res.why
    spool = float(m.group(2)) if m.group(2) else 0.0
    fixed = design(sc.with_overrides({"plant.valve.spool_bandwidth_hz": spool}), 2000.0, walls=(4.23e5,), operators=())
    assert fixed.passes, fixed.best.failed
    assert all(r.max_oscillation_n < 40.0 for r in fixed.best.results)
    # The rig-family study's check of that proposal says the same.
    from fluidamp.family import _try_remedy

    tried = _try_remedy(sc, {"controller.rate_hz": 2000.0, "_wall": 4.23e5}, res)
    assert json.loads(tried["remedy"]) == res.remedies[0] == {"plant.valve.spool_bandwidth_hz": spool} and tried["remedy_passes"]


def test_an_overdriven_plan_that_holds_is_proposed_after_checking_it():
    # The reference rig with 0.8 ms of loop delay at 1 kHz: H = 2.8 ms, every
    # candidate rings (measured at least 1.15 kN in some case). With a plan
    # the 100 Hz spool can follow, a faster rate does not shorten H enough,
    # so `why` alone names no rate; but at 2 kHz the default plan, which
    # overdrives the spool 13-fold, holds on this rig. The design checks that
    # rate by designing there and proposes it first, marked as checked.
    sc = fluidamp.load_scenario(SCENARIO_DIR / "hydraulic_free_load.toml").with_overrides({"sensors.loop_delay": 8e-4})
    res = design(sc, 1000.0)
    assert not res.passes
    assert res.remedies[0] == {"controller.rate_hz": 2000.0} and res.remedy_checked, res.remedies
    assert res.why.startswith("a controller rate of 2000 Hz passes every load case"), res.why
    alone = design(sc, 1000.0, verify_rate=False)
    assert not alone.remedy_checked and not any("controller.rate_hz" in r for r in alone.remedies), alone.remedies

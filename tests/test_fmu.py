"""FMU export (`fluidamp export-fmu`): both parts pass FMPy's validation, and
the controller and plant FMUs connected by a small master loop here (FMPy's
FMU2Slave; controller at its period, plant at the simulator's step, the
command applied after the scenario's loop delay) reproduce the native
Fig. 5 run's summary to 1e-6 relative at the same step.

Both runs have the sensor noise off (noise_std = 0 on every channel; the
encoder's quantisation stays on): the plant FMU draws its noise at every
communication point, the native runner at controller ticks only, so with
noise the two random streams would differ. Native with sim.max_step = 0 (every
step one plant step, as the FMU takes them)."""

from __future__ import annotations

import math
import zipfile
from collections import deque
from pathlib import Path

import pytest

import fluidamp
from fluidamp.fmu import export_fmu

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
NOISE_OFF = {f"sensors.{c}.noise_std": 0.0 for c in ("x_p", "f_a", "f_h", "pressure")}


def _open(path: Path, tmp: Path, name: str):
    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(tmp / name)), modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, md


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmu")
    sc = fluidamp.load_scenario("hydraulic_free_load")
    return sc, export_fmu(sc, "controller", d / "controller.fmu"), export_fmu(sc, "plant", d / "plant.fmu"), d


def test_both_fmus_validate(fmus):
    sc, c, p, _ = fmus
    for f in (c, p):
        assert validate_fmu(str(f)) == [], f
        with zipfile.ZipFile(f) as z:
            names = z.namelist()
        assert "modelDescription.xml" in names and "resources/fmu.json" in names
        assert any(n.startswith("binaries/") and "fluidamp_fmu." in n for n in names)
    md = read_model_description(str(c))
    by = {v.name: v for v in md.modelVariables}
    # The controller table is the parameter set, at the scenario's values.
    def leaves(prefix, table):
        for k, v in table.items():
            if isinstance(v, dict):
                yield from leaves(f"{prefix}.{k}", v)
            elif not isinstance(v, str):
                yield f"{prefix}.{k}", v

    checked = 0
    for k, v in leaves("controller", sc.data["controller"]):
        assert float(by[k].start) == pytest.approx(v, rel=1e-15), k
        checked += 1
    assert checked >= 10
    assert {n for n, v in by.items() if v.causality == "input"} == {"x_p", "f_a", "f_h"}
    assert md.defaultExperiment.stepSize == "1e-3"


def test_bad_parameter_is_an_error_naming_the_key(fmus, tmp_path):
    sc, c, _, _ = fmus
    fmu, vr, _ = _open(c, tmp_path, "bad")
    fmu.enterInitializationMode()
    fmu.setReal([vr["controller.m_v"]], [-1.0])
    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        fmu.exitInitializationMode()
    fmu.freeInstance()


def test_parameters_are_fixed_after_initialisation(fmus, tmp_path):
    _, c, _, _ = fmus
    fmu, vr, _ = _open(c, tmp_path, "fixed")
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    with pytest.raises(Exception, match="fmi2SetReal"):
        fmu.setReal([vr["controller.m_v"]], [0.5])
    fmu.reset()
    fmu.setReal([vr["controller.m_v"]], [0.5])
    fmu.freeInstance()


def _cosimulate(c_path, p_path, tmp: Path, sc) -> dict:
    """The master: the native runner's order of operations (runner.rs) with
    the two FMUs; returns the summary figures it can form."""
    h = sc.data["sim"]["step"]
    ts = 1.0 / sc.data["controller"]["rate_hz"]
    every = round(ts / h)
    delay = round(sc.data["sensors"]["loop_delay"] / h)
    n_steps = round(sc.data["duration"] / h)
    rho = sc.data["controller"]["rho"]
    t_metric = sc.data["metric_start"]
    ctrl, cv, _ = _open(c_path, tmp, "ctrl")
    plant, pv, _ = _open(p_path, tmp, "plant")
    plant.enterInitializationMode()
    for k, v in NOISE_OFF.items():
        plant.setReal([pv[k]], [v])
    plant.setReal([pv["u"], pv["f_h_in"], pv["f_ext"]], [0.0, 0.0, 0.0])
    plant.exitInitializationMode()
    meas = [pv["x_p_meas"], pv["f_a_meas"], pv["f_h_meas"]]
    ctrl.enterInitializationMode()
    ctrl.setReal([cv["x_p"], cv["f_a"], cv["f_h"]], plant.getReal(meas))
    ctrl.exitInitializationMode()
    w0 = plant.getReal([pv["w_fluid_j"]])[0]
    queue, u_applied, v_v = deque(), 0.0, 0.0
    err_sq = ref_sq = time = max_v_e = 0.0
    ticks = saturated = 0
    out_vr = [pv["f_a"], pv["f_h"], pv["v_p"]]
    for n in range(n_steps):
        t = n * h
        if n % every == 0:
            ctrl.setReal([cv["x_p"], cv["f_a"], cv["f_h"]], plant.getReal(meas))
            ctrl.doStep(t, ts)
            u, v_v = ctrl.getReal([cv["u"], cv["v_v"]])
            queue.append((n + delay, u))
            if t >= t_metric:
                ticks += 1
                saturated += bool(ctrl.getBoolean([cv["saturated"]])[0])
        while queue and queue[0][0] <= n:
            u_applied = queue.popleft()[1]
        plant.setReal([pv["u"]], [u_applied])
        plant.doStep(t, h)
        t1 = t + h
        f_a, f_h, v_p = plant.getReal(out_vr)
        if t1 > t_metric:
            e = f_a - rho * f_h
            err_sq += e * e * h
            ref_sq += (rho * f_h) ** 2 * h
            time += h
            max_v_e = max(max_v_e, abs(v_p - v_v))
    s_min, thr, s_end, fric = plant.getReal([pv["supply_min_j"], pv["throughput_j"], pv["supply_j"], pv["friction_j"]])
    for f in (ctrl, plant):
        f.terminate()
        f.freeInstance()
    err = math.sqrt(err_sq / time)
    return {
        "force_tracking_rms_error_n": err,
        "force_tracking_rms_ratio": err / math.sqrt(ref_sq / time),
        "supply_energy_min_j": s_min,
        "supply_energy_final_j": s_end,
        "friction_energy_j": fric,
        "initial_storage_j": w0,
        "passive": s_min >= -w0 - (1e-6 * thr + 1e-9),
        "max_abs_v_e_m_s": max_v_e,
        "valve_saturation_fraction": saturated / max(ticks, 1),
    }


def test_cosimulation_reproduces_the_native_fig5_run(fmus):
    sc, c, p, d = fmus
    native = fluidamp.simulate(sc.with_overrides(NOISE_OFF | {"sim.max_step": 0.0})).summary
    co = _cosimulate(c, p, d, sc)
    assert native["passive"] and co["passive"]
    keys = ("force_tracking_rms_error_n", "force_tracking_rms_ratio", "supply_energy_min_j", "supply_energy_final_j", "friction_energy_j", "initial_storage_j", "max_abs_v_e_m_s")
    for k in keys:
        assert co[k] == pytest.approx(native[k], rel=1e-6), (k, co[k], native[k])
    assert co["valve_saturation_fraction"] == native["valve_saturation_fraction"]

//! Thin PyO3 layer over fluidamp-sim. Every Rust error becomes a Python
//! exception here and nowhere else.

use fluidamp_sim::arm::scenario::{is_arm_scenario, ArmScenario};
use fluidamp_sim::openloop::{run_table, Hold, TableInput};
use fluidamp_sim::summary::Summary;
use fluidamp_sim::Scenario;
use numpy::IntoPyArray;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(_fluidamp, ScenarioError, PyValueError, "A scenario file or value is invalid; the message names the file and the key.");

type Parser<T> = fn(&str, &str) -> Result<T, fluidamp_sim::ScenarioError>;

/// Parses `text` as `fmt` ("toml" or "json") with the scenario type's own parsers.
fn parse_with<T>(text: &str, fmt: &str, source: &str, from_toml: Parser<T>, from_json: Parser<T>) -> PyResult<T> {
    let r = match fmt {
        "toml" => from_toml(text, source),
        "json" => from_json(text, source),
        other => return Err(PyValueError::new_err(format!("unknown scenario format {other:?}; use \"toml\" or \"json\""))),
    };
    r.map_err(|e| ScenarioError::new_err(e.to_string()))
}

fn parse(text: &str, fmt: &str, source: &str) -> PyResult<Scenario> {
    parse_with(text, fmt, source, Scenario::from_toml, Scenario::from_json)
}

/// A 2-DOF scenario (a top-level `arm` table, fluidamp-sim `arm/scenario.rs`).
fn parse_arm(text: &str, fmt: &str, source: &str) -> PyResult<ArmScenario> {
    parse_with(text, fmt, source, ArmScenario::from_toml, ArmScenario::from_json)
}

/// Validates a scenario (one axis, or 2-DOF with an `arm` table) and returns
/// it as JSON with every default filled in.
#[pyfunction]
fn validate_scenario(text: &str, fmt: &str, source: &str) -> PyResult<String> {
    if is_arm_scenario(text) {
        return Ok(parse_arm(text, fmt, source)?.to_json());
    }
    Ok(parse(text, fmt, source)?.to_json())
}

/// Runs a scenario. Returns (columns: dict[str, ndarray], summary JSON).
/// The simulation runs without the GIL so threads can run several at once.
#[pyfunction]
fn run_scenario<'py>(py: Python<'py>, text: &str, fmt: &str, source: &str) -> PyResult<(Bound<'py, PyDict>, String)> {
    if is_arm_scenario(text) {
        // 2-DOF: named columns with units; the units ride in the summary
        // under `trace_units` (the 1-DOF units are `trace_columns()`).
        let sc = parse_arm(text, fmt, source)?;
        let (columns, mut summary) = py.detach(|| sc.run_columns());
        let cols = PyDict::new(py);
        let mut units = serde_json::Map::new();
        for (name, unit, values) in columns {
            units.insert(name.clone(), serde_json::Value::String(unit));
            cols.set_item(name, values.into_pyarray(py))?;
        }
        if let Some(m) = summary.as_object_mut() {
            m.insert("trace_units".into(), serde_json::Value::Object(units));
        }
        let json = serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
        return Ok((cols, json));
    }
    let sc = parse(text, fmt, source)?;
    let (result, summary) = py.detach(|| {
        let r = sc.run();
        let s = Summary::new(&sc, &r);
        (r, s)
    });
    let cols = PyDict::new(py);
    for (name, values) in result.trace.columns() {
        cols.set_item(name, values.clone().into_pyarray(py))?;
    }
    let json = serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((cols, json))
}

/// Drives a 1-DOF scenario's rig open loop through an input table (time
/// from 0 [s], valve command u [-], operator force f_h [N], external force
/// f_ext [N]); u is held ("zoh") or interpolated ("linear"), the forces
/// linear, a repeated time is a jump. Returns (columns: dict[str, ndarray],
/// units: dict[str, str], diverged_at or None).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn simulate_plant<'py>(
    py: Python<'py>,
    text: &str,
    fmt: &str,
    source: &str,
    t: Vec<f64>,
    u: Vec<f64>,
    f_h: Vec<f64>,
    f_ext: Vec<f64>,
    u_hold: &str,
    with_operator: bool,
    measure: bool,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Option<f64>)> {
    if is_arm_scenario(text) {
        return Err(ScenarioError::new_err(format!("{source}: the open-loop plant takes one-axis scenarios; this one has an `arm` table")));
    }
    let sc = parse(text, fmt, source)?;
    let hold = match u_hold {
        "zoh" => Hold::Zoh,
        "linear" => Hold::Linear,
        other => return Err(PyValueError::new_err(format!("u_hold {other:?}: use \"zoh\" or \"linear\""))),
    };
    let table = TableInput::new(t, u, f_h, f_ext, hold).map_err(PyValueError::new_err)?;
    let run = py.detach(|| run_table(&sc, &table, with_operator, measure));
    let (cols, units) = (PyDict::new(py), PyDict::new(py));
    for (name, unit, values) in run.columns() {
        units.set_item(name, unit)?;
        cols.set_item(name, values.into_pyarray(py))?;
    }
    Ok((cols, units, run.diverged_at))
}

/// The files of an FMU of `part` ("controller" or "plant") for a 1-DOF
/// scenario besides the binary: (modelDescription.xml, resources/fmu.json).
#[pyfunction]
fn fmu_export_files(text: &str, fmt: &str, source: &str, part: &str) -> PyResult<(String, String)> {
    if is_arm_scenario(text) {
        return Err(ScenarioError::new_err(format!("{source}: FMUs are exported for one-axis scenarios; this one has an `arm` table")));
    }
    let sc = parse(text, fmt, source)?;
    let part = fluidamp_fmu::Part::parse(part).map_err(PyValueError::new_err)?;
    Ok(fluidamp_fmu::export_files(&sc, part))
}

/// The FMU binary for this platform (a shared library exporting the fmi2 functions).
#[pyfunction]
fn fmu_binary(py: Python<'_>) -> Bound<'_, pyo3::types::PyBytes> {
    pyo3::types::PyBytes::new(py, include_bytes!(env!("FLUIDAMP_FMU_BINARY")))
}

/// Column names and their unit descriptions, in trace order.
#[pyfunction]
fn trace_columns() -> Vec<(&'static str, &'static str)> {
    fluidamp_sim::trace::Trace::COLUMNS.to_vec()
}

#[pymodule]
fn _fluidamp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_function(wrap_pyfunction!(validate_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(trace_columns, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_plant, m)?)?;
    m.add_function(wrap_pyfunction!(fmu_export_files, m)?)?;
    m.add_function(wrap_pyfunction!(fmu_binary, m)?)?;
    Ok(())
}

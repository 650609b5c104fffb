//! Thin PyO3 layer over fluidamp-sim. Every Rust error becomes a Python
//! exception here and nowhere else.

use fluidamp_sim::arm::scenario::{is_arm_scenario, ArmScenario};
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
        // a Ctrl-C that came during the run: raised here as KeyboardInterrupt,
        // not inside numpy's first import below (a panic)
        py.check_signals()?;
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
    py.check_signals()?;
    let cols = PyDict::new(py);
    for (name, values) in result.trace.columns() {
        cols.set_item(name, values.clone().into_pyarray(py))?;
    }
    let json = serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((cols, json))
}

/// Column names and their unit descriptions, in trace order.
#[pyfunction]
fn trace_columns() -> Vec<(&'static str, &'static str)> {
    fluidamp_sim::trace::Trace::COLUMNS.to_vec()
}

#[pymodule]
fn _fluidamp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Load numpy's C API now, at import: loaded lazily by the first result
    // array instead, a Ctrl-C pending from the run aborts it in a panic.
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false);
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_function(wrap_pyfunction!(validate_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(trace_columns, m)?)?;
    Ok(())
}

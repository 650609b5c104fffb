//! Thin PyO3 layer over fluidamp-sim. Every Rust error becomes a Python
//! exception here and nowhere else.

use fluidamp_sim::summary::Summary;
use fluidamp_sim::Scenario;
use numpy::IntoPyArray;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(_fluidamp, ScenarioError, PyValueError, "A scenario file or value is invalid; the message names the file and the key.");

fn parse(text: &str, fmt: &str, source: &str) -> PyResult<Scenario> {
    let r = match fmt {
        "toml" => Scenario::from_toml(text, source),
        "json" => Scenario::from_json(text, source),
        other => return Err(PyValueError::new_err(format!("unknown scenario format {other:?}; use \"toml\" or \"json\""))),
    };
    r.map_err(|e| ScenarioError::new_err(e.to_string()))
}

/// Validates a scenario and returns it as JSON with every default filled in.
#[pyfunction]
fn validate_scenario(text: &str, fmt: &str, source: &str) -> PyResult<String> {
    Ok(parse(text, fmt, source)?.to_json())
}

/// Runs a scenario. Returns (columns: dict[str, ndarray], summary JSON).
/// The simulation runs without the GIL so threads can run several at once.
#[pyfunction]
fn run_scenario<'py>(py: Python<'py>, text: &str, fmt: &str, source: &str) -> PyResult<(Bound<'py, PyDict>, String)> {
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
    Ok(())
}

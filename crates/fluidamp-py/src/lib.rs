//! Thin PyO3 layer over fluidamp-sim. Every Rust error becomes a Python
//! exception here and nowhere else.

use fluidamp_sim::scenario::RigScenario;
use fluidamp_sim::ScenarioError as SimError;
use numpy::IntoPyArray;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

create_exception!(_fluidamp, ScenarioError, PyValueError, "A scenario file or value is invalid; the message names the file and the key.");

/// Parses `text` as `fmt` ("toml" or "json"): a scenario of any rig.
fn parse(text: &str, fmt: &str, source: &str) -> PyResult<RigScenario> {
    let r: Result<RigScenario, SimError> = match fmt {
        "toml" => RigScenario::from_toml(text, source),
        "json" => RigScenario::from_json(text, source),
        other => return Err(PyValueError::new_err(format!("unknown scenario format {other:?}; use \"toml\" or \"json\""))),
    };
    r.map_err(|e| ScenarioError::new_err(e.to_string()))
}

/// Validates a scenario and returns it as JSON with every default filled in.
#[pyfunction]
fn validate_scenario(text: &str, fmt: &str, source: &str) -> PyResult<String> {
    Ok(parse(text, fmt, source)?.to_json())
}

/// Runs a scenario. Returns (columns: dict[str, ndarray], summary JSON);
/// the columns' units ride in the summary under `trace_units`. The
/// simulation runs without the GIL so threads can run several at once.
#[pyfunction]
fn run_scenario<'py>(py: Python<'py>, text: &str, fmt: &str, source: &str) -> PyResult<(Bound<'py, PyDict>, String)> {
    let sc = parse(text, fmt, source)?;
    let (trace, summary) = py.detach(|| sc.run());
    let mut summary = serde_json::to_value(&summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let cols = PyDict::new(py);
    let mut units = serde_json::Map::new();
    for (name, unit, values) in trace.into_columns() {
        units.insert(name.clone(), serde_json::Value::String(unit));
        cols.set_item(name, values.into_pyarray(py))?;
    }
    if let Some(m) = summary.as_object_mut() {
        m.insert("trace_units".into(), serde_json::Value::Object(units));
    }
    let json = serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((cols, json))
}

/// The figures of a 1-DOF rig a controller design rests on (Scenario::facts), as JSON.
#[pyfunction]
fn rig_facts(text: &str, fmt: &str, source: &str) -> PyResult<String> {
    match parse(text, fmt, source)? {
        RigScenario::Axis(sc) => Ok(sc.facts().to_string()),
        RigScenario::Arm(_) => Err(PyValueError::new_err(format!("{source}: rig facts are for one-axis rigs"))),
    }
}

/// The stability verdict (fluidamp-sim stability.rs) of a force-error trace,
/// with the rules given as JSON (`{}` for the defaults); returns it as JSON.
#[pyfunction]
#[pyo3(signature = (t, f_err, rho_f_h, status, diverged, t_start, rules))]
fn stability_verdict(t: Vec<f64>, f_err: Vec<f64>, rho_f_h: Vec<f64>, status: Option<Vec<u32>>, diverged: bool, t_start: f64, rules: &str) -> PyResult<String> {
    let r: fluidamp_sim::stability::Rules = serde_json::from_str(rules).map_err(|e| PyValueError::new_err(format!("classification rules: {e}")))?;
    if let Err((key, what)) = r.validate() {
        return Err(PyValueError::new_err(format!("classification rules: `{key}` must be {what}")));
    }
    let v = fluidamp_sim::stability::classify(&t, &f_err, &rho_f_h, status.as_deref(), diverged, t_start, &r);
    serde_json::to_string(&v).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Column names and their descriptions with units of a one-axis rig, in trace order.
#[pyfunction]
fn trace_columns() -> Vec<(String, String)> {
    fluidamp_sim::trace::Trace::new(&[fluidamp_sim::rig::axis::AXIS], 0).descriptions()
}

#[pymodule]
fn _fluidamp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_function(wrap_pyfunction!(validate_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(trace_columns, m)?)?;
    m.add_function(wrap_pyfunction!(rig_facts, m)?)?;
    m.add_function(wrap_pyfunction!(stability_verdict, m)?)?;
    Ok(())
}

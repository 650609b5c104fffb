//! Thin PyO3 layer over fluidamp-sim. Every Rust error becomes a Python
//! exception here and nowhere else.

use fluidamp_sim::openloop::{run_table, Hold, TableInput};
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
/// `stop_count`: the [`stop_requests`] count noted before the call (default:
/// the count now); a [`request_stop`] after it ends the run at its next
/// controller tick and raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (text, fmt, source, stop_count = None))]
fn run_scenario<'py>(py: Python<'py>, text: &str, fmt: &str, source: &str, stop_count: Option<u64>) -> PyResult<(Bound<'py, PyDict>, String)> {
    let sc = parse(text, fmt, source)?;
    let count = stop_count.unwrap_or_else(fluidamp_sim::interrupt::requests);
    let Some((trace, summary)) = py.detach(|| sc.run_unless_stopped(count)) else {
        return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted"));
    };
    // a Ctrl-C that came during the run: raised here as KeyboardInterrupt,
    // not inside numpy's first import below (a panic)
    py.check_signals()?;
    let json = summary_json(&trace, &summary)?;
    let cols = PyDict::new(py);
    for (name, _, values) in trace.into_columns() {
        cols.set_item(name, values.into_pyarray(py))?;
    }
    Ok((cols, json))
}

/// Runs a scenario with its trace handed out as it is recorded:
/// `on_chunk(columns: dict[str, ndarray])` is called with at least
/// `chunk_rows` rows at a time (the last call fewer), so the run holds a
/// chunk, not the trace (fluidamp-sim runner.rs `run_rows`). Returns the
/// summary JSON (with `trace_units`, as [`run_scenario`]). An exception in
/// `on_chunk` ends the run and is raised here; `stop_count` as for
/// [`run_scenario`].
#[pyfunction]
#[pyo3(signature = (text, fmt, source, chunk_rows, on_chunk, stop_count = None))]
fn run_scenario_streamed(py: Python<'_>, text: &str, fmt: &str, source: &str, chunk_rows: usize, on_chunk: Py<PyAny>, stop_count: Option<u64>) -> PyResult<String> {
    let sc = parse(text, fmt, source)?;
    let count = stop_count.unwrap_or_else(fluidamp_sim::interrupt::requests);
    let mut failed: Option<PyErr> = None;
    let out = py.detach(|| {
        let mut sink = |tr: &fluidamp_sim::trace::Trace, from: usize| -> bool {
            Python::attach(|py| {
                let hand = || -> PyResult<()> {
                    let cols = PyDict::new(py);
                    for (name, _, values) in tr.columns() {
                        cols.set_item(name, values[from..].to_vec().into_pyarray(py))?;
                    }
                    on_chunk.call1(py, (cols,))?;
                    Ok(())
                };
                hand().map_err(|e| failed = Some(e)).is_ok()
            })
        };
        sc.run_rows_unless_stopped(count, fluidamp_sim::runner::Rows::Stream { chunk_rows, keep: false, sink: &mut sink })
    });
    if let Some(e) = failed {
        return Err(e);
    }
    let Some((trace, summary)) = out else {
        return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted"));
    };
    py.check_signals()?;
    summary_json(&trace, &summary)
}

/// The summary as JSON with the trace's units under `trace_units`.
fn summary_json(trace: &fluidamp_sim::trace::Trace, summary: &fluidamp_sim::summary::Summary) -> PyResult<String> {
    let mut summary = serde_json::to_value(summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let units: serde_json::Map<String, serde_json::Value> = trace.columns().map(|(n, u, _)| (n.to_string(), serde_json::Value::String(u.to_string()))).collect();
    if let Some(m) = summary.as_object_mut() {
        m.insert("trace_units".into(), serde_json::Value::Object(units));
    }
    serde_json::to_string(&summary).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Stop requests made so far in this process (fluidamp-sim interrupt.rs).
#[pyfunction]
fn stop_requests() -> u64 {
    fluidamp_sim::interrupt::requests()
}

/// Asks every run in progress in this process to stop (Ctrl-C).
#[pyfunction]
fn request_stop() {
    fluidamp_sim::interrupt::request_stop()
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
    let RigScenario::Axis(sc) = parse(text, fmt, source)? else {
        return Err(ScenarioError::new_err(format!("{source}: the open-loop plant takes one-axis scenarios; this one has an `arm` table")));
    };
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
    let RigScenario::Axis(sc) = parse(text, fmt, source)? else {
        return Err(ScenarioError::new_err(format!("{source}: FMUs are exported for one-axis scenarios; this one has an `arm` table")));
    };
    let part = fluidamp_fmu::Part::parse(part).map_err(PyValueError::new_err)?;
    Ok(fluidamp_fmu::export_files(&sc, part))
}

/// The FMU binary for this platform (a shared library exporting the fmi2 functions).
#[pyfunction]
fn fmu_binary(py: Python<'_>) -> Bound<'_, pyo3::types::PyBytes> {
    pyo3::types::PyBytes::new(py, include_bytes!(env!("FLUIDAMP_FMU_BINARY")))
}

/// The figures of a rig a controller design rests on (Scenario::facts, ArmScenario::facts), as JSON.
#[pyfunction]
fn rig_facts(text: &str, fmt: &str, source: &str) -> PyResult<String> {
    match parse(text, fmt, source)? {
        RigScenario::Axis(sc) => Ok(sc.facts().to_string()),
        RigScenario::Arm(sc) => Ok(sc.facts().to_string()),
    }
}

/// Per row of a run's columns (name → values, as `run_scenario` returns
/// them), whether a wall touches the tool (fluidamp-sim trace.rs `in_contact`).
#[pyfunction]
fn trace_contact(cols: std::collections::BTreeMap<String, numpy::PyReadonlyArray1<'_, f64>>) -> PyResult<Vec<bool>> {
    Ok(contact_of(&column_views(&cols)?))
}

/// The stability verdict of a run from its columns (as `run_scenario`
/// returns them) under the rules given as JSON: each axis' (`axes`, the
/// summary's axis names) and the run's, the worst (fluidamp-sim summary.rs
/// `column_verdicts`). Returns JSON: {"run": verdict, "axes": [verdicts]}.
#[pyfunction]
fn stability_verdict_columns(cols: std::collections::BTreeMap<String, numpy::PyReadonlyArray1<'_, f64>>, axes: Vec<String>, diverged: bool, t_start: f64, rules: &str) -> PyResult<String> {
    let r = stability_rules(rules)?;
    let views = column_views(&cols)?;
    if axes.is_empty() {
        return Err(PyValueError::new_err("axes: at least one axis name"));
    }
    let contact = contact_of(&views);
    let names: Vec<&str> = axes.iter().map(String::as_str).collect();
    let v = fluidamp_sim::summary::column_verdicts(|n| views.get(n).copied(), &names, &contact, diverged, t_start, &r);
    let run = fluidamp_sim::summary::worst(&v);
    serde_json::to_string(&serde_json::json!({"run": run, "axes": v})).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The classification rules from JSON, checked.
fn stability_rules(rules: &str) -> PyResult<fluidamp_sim::stability::Rules> {
    let r: fluidamp_sim::stability::Rules = serde_json::from_str(rules).map_err(|e| PyValueError::new_err(format!("classification rules: {e}")))?;
    if let Err((key, what)) = r.validate() {
        return Err(PyValueError::new_err(format!("classification rules: `{key}` must be {what}")));
    }
    Ok(r)
}

/// Per row of checked columns, whether a wall touches the tool (trace.rs `in_contact`).
fn contact_of(views: &std::collections::BTreeMap<String, &[f64]>) -> Vec<bool> {
    let len = views.values().next().map_or(0, |v| v.len());
    fluidamp_sim::trace::in_contact(views.iter().map(|(n, v)| (n.as_str(), *v)), 0, len)
}

/// Slices of a dict of 1-D float arrays, all of one length.
fn column_views<'a>(cols: &'a std::collections::BTreeMap<String, numpy::PyReadonlyArray1<'_, f64>>) -> PyResult<std::collections::BTreeMap<String, &'a [f64]>> {
    let views = cols.iter().map(|(n, v)| Ok((n.clone(), v.as_slice()?))).collect::<Result<std::collections::BTreeMap<_, _>, numpy::AsSliceError>>().map_err(|e| PyValueError::new_err(e.to_string()))?;
    let len = views.values().next().map_or(0, |v| v.len());
    if let Some((name, _)) = views.iter().find(|(_, v)| v.len() != len) {
        return Err(PyValueError::new_err(format!("column `{name}` has a different length from the others ({len} rows)")));
    }
    Ok(views)
}

/// The stability verdict (fluidamp-sim stability.rs) of a force-error trace,
/// with the rules given as JSON (`{}` for the defaults); `contact`: per
/// row, whether a wall touches the tool (None: unknown). Returns it as JSON.
#[pyfunction]
#[pyo3(signature = (t, f_err, rho_f_h, status, contact, diverged, t_start, rules))]
#[allow(clippy::too_many_arguments)]
fn stability_verdict(t: Vec<f64>, f_err: Vec<f64>, rho_f_h: Vec<f64>, status: Option<Vec<u32>>, contact: Option<Vec<bool>>, diverged: bool, t_start: f64, rules: &str) -> PyResult<String> {
    let r = stability_rules(rules)?;
    let v = fluidamp_sim::stability::classify(&t, &f_err, &rho_f_h, status.as_deref(), contact.as_deref(), diverged, t_start, &r);
    serde_json::to_string(&v).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Replays a workbench session natively (fluidamp-sim workbench.rs): the
/// one-axis scenario under the recorded inputs (JSON, what the page's
/// `inputs_json` gives). Returns (columns: dict[str, ndarray], JSON of
/// [W(0), passivity tolerance, min ∫P_total] in J).
#[pyfunction]
fn workbench_replay<'py>(py: Python<'py>, text: &str, fmt: &str, source: &str, inputs: &str) -> PyResult<(Bound<'py, PyDict>, String)> {
    let RigScenario::Axis(sc) = parse(text, fmt, source)? else {
        return Err(ScenarioError::new_err(format!("{source}: the workbench takes one-axis scenarios; this one has an `arm` table")));
    };
    let inputs: Vec<fluidamp_sim::workbench::Input> = serde_json::from_str(inputs).map_err(|e| PyValueError::new_err(format!("workbench inputs: {e}")))?;
    let (trace, bound) = py.detach(|| {
        let mut b = fluidamp_sim::workbench::start(&sc);
        for i in &inputs {
            b.apply(i);
        }
        let (w0, tol) = b.passivity_bound();
        (b.trace().clone(), [w0, tol, b.supply_min()])
    });
    let cols = PyDict::new(py);
    for (name, _, values) in trace.into_columns() {
        cols.set_item(name, values.into_pyarray(py))?;
    }
    Ok((cols, serde_json::to_string(&bound).map_err(|e| PyValueError::new_err(e.to_string()))?))
}

/// Column names and their descriptions with units of a one-axis rig, in trace order.
#[pyfunction]
fn trace_columns() -> Vec<(String, String)> {
    fluidamp_sim::trace::Trace::new(&[fluidamp_sim::rig::axis::AXIS], 0).descriptions()
}

#[pymodule]
fn _fluidamp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Load numpy's C API now, at import: loaded lazily by the first result
    // array instead, a Ctrl-C pending from the run aborts it in a panic.
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false);
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_function(wrap_pyfunction!(validate_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario_streamed, m)?)?;
    m.add_function(wrap_pyfunction!(stop_requests, m)?)?;
    m.add_function(wrap_pyfunction!(request_stop, m)?)?;
    m.add_function(wrap_pyfunction!(trace_columns, m)?)?;
    m.add_function(wrap_pyfunction!(rig_facts, m)?)?;
    m.add_function(wrap_pyfunction!(stability_verdict, m)?)?;
    m.add_function(wrap_pyfunction!(trace_contact, m)?)?;
    m.add_function(wrap_pyfunction!(stability_verdict_columns, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_plant, m)?)?;
    m.add_function(wrap_pyfunction!(fmu_export_files, m)?)?;
    m.add_function(wrap_pyfunction!(fmu_binary, m)?)?;
    m.add_function(wrap_pyfunction!(workbench_replay, m)?)?;
    Ok(())
}

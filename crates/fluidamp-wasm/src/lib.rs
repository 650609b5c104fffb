//! fluidamp's closed loop in the browser: the workbench session of
//! fluidamp-sim (workbench.rs: the scenario's truth plant and controller on
//! the one runner) behind wasm-bindgen, for python/fluidamp/workbench/.
//! No physics here: parsing, stepping and the verdict are fluidamp-sim's.

use fluidamp_sim::ScenarioText;
use fluidamp_sim::workbench::{self, Bench, Input, WallInput};
use fluidamp_sim::Scenario;
use wasm_bindgen::prelude::*;

/// The scenario the page opens with where none is given.
const DEFAULT_SCENARIO: &str = include_str!("../../../scenarios/hydraulic_free_load.toml");

/// Parses a scenario (TOML or JSON text) and returns it as JSON with every default filled in.
#[wasm_bindgen]
pub fn scenario_json(text: &str, source: &str) -> Result<String, JsError> {
    let t = text.trim_start();
    let sc = if t.starts_with('{') { Scenario::from_json(text, source) } else { Scenario::from_toml(text, source) };
    sc.map(|s| s.to_json()).map_err(|e| JsError::new(&e.to_string()))
}

/// The default scenario (scenarios/hydraulic_free_load.toml) as JSON.
#[wasm_bindgen]
pub fn default_scenario_json() -> String {
    scenario_json(DEFAULT_SCENARIO, "hydraulic_free_load.toml").expect("the shipped scenario is valid")
}

/// One workbench session.
#[wasm_bindgen]
pub struct Workbench {
    bench: Box<dyn Bench>,
    h: f64,
    ctrl_period: f64,
    inputs: Vec<Input>,
}

#[wasm_bindgen]
impl Workbench {
    /// A session of the scenario `json` (one-axis; [`scenario_json`]'s output or any scenario JSON).
    #[wasm_bindgen(constructor)]
    pub fn new(json: &str) -> Result<Workbench, JsError> {
        if json.contains("\"arm\"") && serde_json::from_str::<serde_json::Value>(json).ok().is_some_and(|v| v.get("arm").is_some()) {
            return Err(JsError::new("the workbench takes one-axis scenarios; this one has an `arm` table"));
        }
        let sc = Scenario::from_json(json, "scenario").map_err(|e| JsError::new(&e.to_string()))?;
        Ok(Workbench { bench: workbench::start(&sc), h: sc.sim.step, ctrl_period: sc.controller_period(), inputs: Vec::new() })
    }

    /// Plant step h [s].
    #[wasm_bindgen(getter)]
    pub fn step(&self) -> f64 {
        self.h
    }

    /// Controller period T_s [s].
    #[wasm_bindgen(getter)]
    pub fn controller_period(&self) -> f64 {
        self.ctrl_period
    }

    /// Simulated time reached [s].
    #[wasm_bindgen(getter)]
    pub fn time(&self) -> f64 {
        self.bench.tick() as f64 * self.h
    }

    /// Plant tick reached.
    #[wasm_bindgen(getter)]
    pub fn tick(&self) -> f64 {
        self.bench.tick() as f64
    }

    /// Whether the session has ended (its length reached, or the state diverged).
    #[wasm_bindgen(getter)]
    pub fn done(&self) -> bool {
        self.bench.done()
    }

    /// Time the state diverged [s], or NaN.
    #[wasm_bindgen(getter)]
    pub fn diverged_at(&self) -> f64 {
        self.bench.diverged_at().unwrap_or(f64::NAN)
    }

    /// Steps to tick `tick` with the hand's intended position moving
    /// linearly to `x_h` [m], a payload of `payload` kg (0: none) and the
    /// wall at `wall_position` [m] (NaN: none) with `wall_stiffness` [N/m],
    /// `wall_damping` [N·s/m], standing above the tool if `wall_above`.
    #[allow(clippy::too_many_arguments)]
    pub fn advance(&mut self, tick: f64, x_h: f64, payload: f64, wall_position: f64, wall_stiffness: f64, wall_damping: f64, wall_above: bool) {
        let wall = wall_position.is_finite().then_some(WallInput { position: wall_position, stiffness: wall_stiffness, damping: wall_damping, above: wall_above });
        let input = Input { tick: tick as u64, x_h, payload, wall };
        if input.tick as usize > self.bench.tick() && !self.bench.done() {
            self.bench.apply(&input);
            self.inputs.push(input);
        }
    }

    /// The inputs applied so far, as JSON (fluidamp-sim workbench::Input; what `replay` takes).
    pub fn inputs_json(&self) -> String {
        serde_json::to_string(&self.inputs).expect("inputs serialise")
    }

    /// The trace's column names, comma-separated (`fluidamp run`'s trace.csv).
    pub fn columns(&self) -> String {
        self.bench.trace().columns().map(|(n, _, _)| n).collect::<Vec<_>>().join(",")
    }

    /// The trace's units, comma-separated, in column order.
    pub fn units(&self) -> String {
        self.bench.trace().columns().map(|(_, u, _)| u).collect::<Vec<_>>().join(",")
    }

    /// Rows recorded so far.
    #[wasm_bindgen(getter)]
    pub fn rows(&self) -> usize {
        self.bench.trace().len()
    }

    /// Rows `from..to` (clamped), row-major, every column.
    pub fn rows_between(&self, from: usize, to: usize) -> Vec<f64> {
        let tr = self.bench.trace();
        let to = to.min(tr.len());
        let from = from.min(to);
        let cols: Vec<&[f64]> = tr.columns().map(|(_, _, v)| v).collect();
        let mut out = Vec::with_capacity((to - from) * cols.len());
        for r in from..to {
            out.extend(cols.iter().map(|c| c[r]));
        }
        out
    }

    /// W(0) [J], the passivity tolerance [J] and min ∫P_total so far [J]:
    /// passive while the minimum stays at or above −W(0) − tolerance.
    pub fn passivity(&self) -> Vec<f64> {
        let (w0, tol) = self.bench.passivity_bound();
        vec![w0, tol, self.bench.supply_min()]
    }

    /// The stability verdict of the last `window_s` seconds (fluidamp-sim stability.rs), as JSON.
    pub fn verdict(&self, window_s: f64) -> String {
        serde_json::to_string(&workbench::verdict(self.bench.as_ref(), window_s)).expect("verdict serialises")
    }
}

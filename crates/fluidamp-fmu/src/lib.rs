//! FMI 2.0 co-simulation FMUs of a scenario's controller and of its plant,
//! from the same code as every other fluidamp run.
//!
//! One binary serves every scenario and both parts: the FMU's
//! `resources/fmu.json` holds the part and the full scenario (every default
//! filled in), and its `modelDescription.xml` lists the variables
//! [`variables`] derives from that scenario. The parameters are the
//! scenario's own keys (`controller.m_v`, `plant.fluid.beta`, ...), found by
//! walking the scenario's JSON, so a new key in the schema is a new FMU
//! parameter without a change here; values set by the importer are written
//! back at those keys and the scenario is validated again when
//! initialisation ends (an invalid value is an error naming the key).
//!
//! - Controller: inputs the sensors the controller reads (x_p, f_a, f_h,
//!   and p1, p2, p_s for pneumatic rigs or a supervised controller);
//!   outputs the valve command, the status bits and internal signals;
//!   parameters the `[controller]` (and `[supervisor]`) table. It updates
//!   at every controller tick k T_s (T_s = 1/`controller.rate_hz`) that
//!   falls in a communication step [t, t + H), with the inputs of that step.
//! - Plant: inputs the valve command u, an operator force f_h_in at the
//!   handle (added to the scenario's operator model while the `operator`
//!   parameter is true) and an external force f_ext; outputs the true
//!   signals, what the sensors read (noise drawn at every communication
//!   point from the scenario's seed) and the energy ledger's terms;
//!   parameters the rig's tables. H must be a whole number of plant steps
//!   `sim.step`; the plant integrates with the scenario's integrator.

use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{status, Controller, Output, Reenable, Supervised};
use fluidamp_sim::ScenarioText;
use fluidamp_sim::openloop::{Held, Inputs, PlantSession};
use fluidamp_sim::scenario::ControllerVisitor;
use fluidamp_sim::Scenario;
use serde_json::Value as Json;
use std::ffi::CString;

#[allow(unsafe_code)]
mod fmi2;

/// Model identifier: the binary is `binaries/<platform>/fluidamp_fmu.<ext>`.
pub const MODEL_IDENTIFIER: &str = "fluidamp_fmu";

/// Which part of the loop an FMU is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    Controller,
    Plant,
}

impl Part {
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "controller" => Ok(Part::Controller),
            "plant" => Ok(Part::Plant),
            other => Err(format!("part {other:?}: use \"controller\" or \"plant\"")),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Part::Controller => "controller",
            Part::Plant => "plant",
        }
    }
}

/// FMI type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Real,
    Integer,
    Boolean,
    String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    Input,
    Output,
}

/// A value of a variable.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(CString),
}

/// One scalar variable; its value reference is its index in [`variables`].
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub kind: Kind,
    pub causality: Causality,
    /// Piecewise constant between communication points (the controller's outputs).
    pub discrete: bool,
    pub start: Value,
    pub description: String,
    /// Scenario key a parameter is written back to (None: the FMU's own).
    pub key: Option<String>,
}

fn real(name: &str, causality: Causality, discrete: bool, description: &str) -> Variable {
    Variable { name: name.into(), kind: Kind::Real, causality, discrete, start: Value::Real(0.0), description: description.into(), key: None }
}

/// Controller outputs after the valve command (Real unless noted).
const CONTROLLER_OUTPUTS: &[(&str, &str)] = &[
    ("u", "valve command u in [-1, 1] [-]"),
    ("f_d", "desired force rho F_h from the measured F_h [N]"),
    ("x_v", "virtual-mass position [m]"),
    ("v_v", "virtual-mass velocity [m/s]"),
    ("v_p_hat", "velocity estimate [m/s]"),
];

/// Plant outputs, in order (all Real).
const PLANT_OUTPUTS: &[(&str, &str)] = &[
    ("x_p", "position [m]"),
    ("v_p", "velocity [m/s]"),
    ("f_a", "actuator force [N]"),
    ("f_h", "handle force: the operator model's and f_h_in [N]"),
    ("f_env", "environment force incl. gravity, friction, payloads, walls, stops, f_ext [N]"),
    ("p1", "cap-chamber pressure [Pa]"),
    ("p2", "rod-chamber pressure [Pa]"),
    ("spool", "spool position [-]"),
    ("x_p_meas", "encoder reading [m]"),
    ("f_a_meas", "actuator load-cell reading [N]"),
    ("f_h_meas", "handle load-cell reading [N]"),
    ("p1_meas", "cap-chamber pressure reading [Pa]"),
    ("p2_meas", "rod-chamber pressure reading [Pa]"),
    ("p_s_meas", "supply pressure reading [Pa]"),
    ("supply_j", "integral of the supply rate P_total = ((1 + rho) F_h + F_env) v_p (eq. 3) [J]"),
    ("supply_min_j", "running minimum of supply_j [J]"),
    ("throughput_j", "integral of |P_total| [J]"),
    ("friction_j", "energy removed by friction [J]"),
    ("storage_j", "W - W(0), W = M_p v_p^2/2 + W_fluid [J]"),
    ("w_fluid_j", "fluid-spring storage W_fluid by the controller's actuator model (eq. 24, 28) [J]"),
];

/// Scenario keys (prefixes) each part takes its parameters from.
fn parameter_roots(part: Part) -> &'static [&'static str] {
    match part {
        Part::Controller => &["controller", "supervisor"],
        Part::Plant => &["seed", "plant", "human", "sensors", "wall", "payload", "sim.step", "sim.integrator", "controller.rho"],
    }
}

/// Keys under the roots that are not parameters: the kind tags (they
/// change the schema, not a value), the controller loop's delay and the
/// injected sensor faults (the importer's loop owns both).
fn excluded(key: &str) -> bool {
    key.ends_with(".kind") || key == "kind" || key == "sensors.loop_delay" || key.starts_with("sensors.fault")
}

/// The JSON node at a dotted key (`a.b`, `a[0].b`).
fn node_at<'a>(root: &'a Json, key: &str) -> Option<&'a Json> {
    let mut n = root;
    for seg in segments(key) {
        n = match seg {
            Seg::Key(k) => n.get(k)?,
            Seg::Index(i) => n.get(i)?,
        };
    }
    Some(n)
}

fn node_at_mut<'a>(root: &'a mut Json, key: &str) -> Option<&'a mut Json> {
    let mut n = root;
    for seg in segments(key) {
        n = match seg {
            Seg::Key(k) => n.get_mut(k)?,
            Seg::Index(i) => n.get_mut(i)?,
        };
    }
    Some(n)
}

enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

fn segments(key: &str) -> Vec<Seg<'_>> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, rest) = part.split_once('[').map_or((part, ""), |(a, b)| (a, b));
        out.push(Seg::Key(name));
        for idx in rest.split('[') {
            if let Ok(i) = idx.trim_end_matches(']').parse() {
                out.push(Seg::Index(i));
            }
        }
    }
    out
}

/// Every scalar leaf under `key` in `node`, as parameters.
fn flatten(key: &str, node: &Json, out: &mut Vec<Variable>) {
    if excluded(key) {
        return;
    }
    let param = |kind, start| Variable {
        name: key.to_string(),
        kind,
        causality: Causality::Parameter,
        discrete: false,
        start,
        description: format!("scenario key {key}"),
        key: Some(key.to_string()),
    };
    match node {
        Json::Object(m) => {
            for (k, v) in m {
                flatten(&format!("{key}.{k}"), v, out);
            }
        }
        Json::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                flatten(&format!("{key}[{i}]"), v, out);
            }
        }
        Json::Bool(b) => out.push(param(Kind::Boolean, Value::Boolean(*b))),
        Json::Number(n) => match n.as_i64().and_then(|i| i32::try_from(i).ok()) {
            Some(i) if !n.is_f64() => out.push(param(Kind::Integer, Value::Integer(i))),
            _ => out.push(param(Kind::Real, Value::Real(n.as_f64().unwrap_or(f64::NAN)))),
        },
        Json::String(s) => out.push(param(Kind::String, Value::String(CString::new(s.as_str()).unwrap_or_default()))),
        Json::Null => {}
    }
}

/// Whether the controller reads chamber and supply pressures.
fn reads_pressures(sc: &Scenario) -> bool {
    sc.plant.kind.is_pneumatic() || sc.supervisor.is_some()
}

/// The variables of `part`'s FMU for scenario `sc`: inputs, outputs, then
/// parameters; the value reference of each is its index.
pub fn variables(sc: &Scenario, part: Part) -> Vec<Variable> {
    let json: Json = serde_json::from_str(&sc.to_json()).expect("a scenario serialises");
    let mut v = Vec::new();
    match part {
        Part::Controller => {
            let mut ins = vec![("x_p", "encoder [m]"), ("f_a", "actuator load cell [N]"), ("f_h", "handle load cell [N]")];
            if reads_pressures(sc) {
                ins.extend([("p1", "cap-chamber pressure [Pa]"), ("p2", "rod-chamber pressure [Pa]"), ("p_s", "supply pressure [Pa]")]);
            }
            v.extend(ins.iter().map(|(n, d)| real(n, Causality::Input, false, d)));
            v.push(real(CONTROLLER_OUTPUTS[0].0, Causality::Output, true, CONTROLLER_OUTPUTS[0].1));
            v.push(Variable { kind: Kind::Integer, start: Value::Integer(0), ..real("status", Causality::Output, true, "status bits (fluidamp_core::control::status) [-]") });
            v.push(Variable { kind: Kind::Boolean, start: Value::Boolean(false), ..real("saturated", Causality::Output, true, "the command was clipped this update") });
            v.push(Variable { kind: Kind::Boolean, start: Value::Boolean(false), ..real("fault", Causality::Output, true, "a fault bit is set: the command is the safe one") });
            v.extend(CONTROLLER_OUTPUTS[1..].iter().map(|(n, d)| real(n, Causality::Output, true, d)));
        }
        Part::Plant => {
            v.push(real("u", Causality::Input, false, "valve command [-]"));
            v.push(real("f_h_in", Causality::Input, false, "operator force at the handle, added to the operator model's [N]"));
            v.push(real("f_ext", Causality::Input, false, "external force on the tool, part of F_env [N]"));
            v.extend(PLANT_OUTPUTS.iter().map(|(n, d)| real(n, Causality::Output, false, d)));
            v.push(Variable {
                kind: Kind::Boolean,
                start: Value::Boolean(true),
                ..real("operator", Causality::Parameter, false, "the scenario's operator model ([human]) acts at the handle")
            });
        }
    }
    for root in parameter_roots(part) {
        if let Some(n) = node_at(&json, root) {
            flatten(root, n, &mut v);
        }
    }
    v
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn fmt_real(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "INF".into() } else { "-INF".into() }
    } else {
        format!("{x:e}")
    }
}

/// A stable identifier of (part, scenario): FNV-1a 128 of both, as a GUID.
fn guid(part: Part, scenario_json: &str) -> String {
    let mut h: u128 = 0x6c62272e07bb014262b821756295c58d;
    for b in part.name().bytes().chain([0u8]).chain(scenario_json.bytes()) {
        h ^= b as u128;
        h = h.wrapping_mul(0x0000000001000000000000000000013B);
    }
    let x = format!("{h:032x}");
    format!("{{{}-{}-{}-{}-{}}}", &x[0..8], &x[8..12], &x[12..16], &x[16..20], &x[20..32])
}

/// The two files an FMU of `part` for `sc` needs besides the binary:
/// (`modelDescription.xml`, `resources/fmu.json`).
pub fn export_files(sc: &Scenario, part: Part) -> (String, String) {
    let sj = sc.to_json();
    let id = guid(part, &sj);
    let vars = variables(sc, part);
    let step = match part {
        Part::Controller => sc.controller_period(),
        Part::Plant => sc.sim.step,
    };
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str(&format!(
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{}\" guid=\"{id}\" description=\"{}\" generationTool=\"fluidamp {}\" variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">\n",
        xml_escape(&format!("{}_{}", sc.name, part.name())),
        xml_escape(&format!("fluidamp {} of scenario {}: {}", part.name(), sc.name, sc.description)),
        env!("CARGO_PKG_VERSION"),
    ));
    x.push_str(&format!(
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"true\" canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"false\" canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"false\"/>\n"
    ));
    x.push_str(&format!("  <DefaultExperiment startTime=\"0\" stopTime=\"{}\" stepSize=\"{}\"/>\n", fmt_real(sc.duration), fmt_real(step)));
    x.push_str("  <ModelVariables>\n");
    for (vr, v) in vars.iter().enumerate() {
        let (causality, variability) = match v.causality {
            Causality::Parameter => ("parameter", "fixed"),
            Causality::Input => ("input", if v.kind == Kind::Real { "continuous" } else { "discrete" }),
            Causality::Output => ("output", if v.discrete || v.kind != Kind::Real { "discrete" } else { "continuous" }),
        };
        let initial = if v.causality == Causality::Output { " initial=\"calculated\"" } else { "" };
        x.push_str(&format!(
            "    <ScalarVariable name=\"{}\" valueReference=\"{vr}\" description=\"{}\" causality=\"{causality}\" variability=\"{variability}\"{initial}>",
            xml_escape(&v.name),
            xml_escape(&v.description)
        ));
        let start = match (&v.causality, &v.start) {
            (Causality::Output, _) => String::new(),
            (_, Value::Real(r)) => format!(" start=\"{}\"", fmt_real(*r)),
            (_, Value::Integer(i)) => format!(" start=\"{i}\""),
            (_, Value::Boolean(b)) => format!(" start=\"{b}\""),
            (_, Value::String(s)) => format!(" start=\"{}\"", xml_escape(&s.to_string_lossy())),
        };
        let ty = match v.kind {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
            Kind::String => "String",
        };
        x.push_str(&format!("<{ty}{start}/></ScalarVariable>\n"));
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    let outs: Vec<usize> = vars.iter().enumerate().filter(|(_, v)| v.causality == Causality::Output).map(|(i, _)| i + 1).collect();
    for i in &outs {
        x.push_str(&format!("      <Unknown index=\"{i}\"/>\n"));
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &outs {
        x.push_str(&format!("      <Unknown index=\"{i}\"/>\n"));
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    let res = serde_json::json!({ "part": part.name(), "guid": id, "scenario": serde_json::from_str::<Json>(&sj).expect("json") });
    (x, res.to_string())
}

/// A controller behind one interface, whatever its type.
trait CtrlStep {
    fn init(&mut self, s: &Sensed);
    fn update(&mut self, s: &Sensed, dt: f64) -> Output;
}

struct Ctl<C: Controller> {
    c: C,
    st: Option<C::State>,
}

impl<C: Controller> CtrlStep for Ctl<C> {
    fn init(&mut self, s: &Sensed) {
        self.st = Some(self.c.init(s));
    }
    fn update(&mut self, s: &Sensed, dt: f64) -> Output {
        match self.st.as_mut() {
            Some(st) => self.c.update(st, s, dt),
            None => Output { status: status::NOT_INITIALISED, ..Output::default() },
        }
    }
}

/// Builds the scenario's controller, supervised where it has a `[supervisor]`
/// (as faults::run_supervisable does for a simulated run).
struct Build<'a>(&'a Scenario);

impl ControllerVisitor for Build<'_> {
    type Out = Result<Box<dyn CtrlStep>, String>;
    fn visit<C: Reenable + 'static>(self, c: C) -> Self::Out {
        let sc = self.0;
        match &sc.supervisor {
            None => Ok(Box::new(Ctl { c, st: None })),
            Some(spec) => {
                let p = spec.params(sc.controller_period(), sc.force_check_geometry()).map_err(|e| format!("supervisor: {e}"))?;
                let sup = Supervised::new(c, p).map_err(|e| format!("supervisor: {e}"))?;
                Ok(Box::new(Ctl { c: sup, st: None }))
            }
        }
    }
}

/// What runs after initialisation.
enum Running {
    Controller { ctrl: Box<dyn CtrlStep>, ts: f64 },
    Plant { session: Box<dyn PlantSession> },
}

/// An FMU instance, safe Rust; fmi2.rs puts the C ABI around it.
pub struct Instance {
    pub part: Part,
    base: Json,
    pub vars: Vec<Variable>,
    pub values: Vec<Value>,
    running: Option<Running>,
    /// Scenario name, for messages.
    pub name: String,
}

impl Instance {
    /// From the text of `resources/fmu.json`; checks the GUID.
    pub fn new(resources_json: &str, guid_expected: &str) -> Result<Self, String> {
        let r: Json = serde_json::from_str(resources_json).map_err(|e| format!("resources/fmu.json: {e}"))?;
        let part = Part::parse(r["part"].as_str().unwrap_or(""))?;
        let g = r["guid"].as_str().unwrap_or("");
        if g != guid_expected {
            return Err(format!("GUID {guid_expected} does not match this FMU's resources ({g})"));
        }
        let base = r["scenario"].clone();
        let sc = Scenario::from_json(&base.to_string(), "resources/fmu.json").map_err(|e| e.to_string())?;
        let vars = variables(&sc, part);
        let values = vars.iter().map(|v| v.start.clone()).collect();
        Ok(Self { part, base, vars, values, running: None, name: sc.name })
    }

    fn real(&self, name: &str) -> f64 {
        self.vars.iter().position(|v| v.name == name).and_then(|i| if let Value::Real(x) = self.values[i] { Some(x) } else { None }).unwrap_or(f64::NAN)
    }

    fn set_real(&mut self, name: &str, x: f64) {
        if let Some(i) = self.vars.iter().position(|v| v.name == name) {
            self.values[i] = Value::Real(x);
        }
    }

    fn set(&mut self, name: &str, val: Value) {
        if let Some(i) = self.vars.iter().position(|v| v.name == name) {
            self.values[i] = val;
        }
    }

    /// The scenario with the parameter values written back, validated.
    fn scenario(&self) -> Result<Scenario, String> {
        let mut j = self.base.clone();
        for (v, val) in self.vars.iter().zip(&self.values) {
            let Some(key) = &v.key else { continue };
            let Some(n) = node_at_mut(&mut j, key) else { continue };
            *n = match val {
                Value::Real(x) => serde_json::Number::from_f64(*x).map(Json::Number).ok_or(format!("parameter {key}: {x} is not a finite number"))?,
                Value::Integer(i) => Json::from(*i),
                Value::Boolean(b) => Json::Bool(*b),
                Value::String(s) => Json::String(s.to_string_lossy().into_owned()),
            };
        }
        Scenario::from_json(&j.to_string(), "FMU parameters").map_err(|e| e.to_string())
    }

    fn inputs(&self) -> Inputs {
        Inputs { u: self.real("u"), f_h: self.real("f_h_in"), f_ext: self.real("f_ext") }
    }

    fn sensed(&self) -> Sensed {
        Sensed { x_p: self.real("x_p"), f_a: self.real("f_a"), f_h: self.real("f_h"), p1: self.real("p1"), p2: self.real("p2"), p_s: self.real("p_s") }
    }

    fn put_controller(&mut self, o: &Output) {
        self.set_real("u", o.u);
        self.set("status", Value::Integer(o.status as i32));
        self.set("saturated", Value::Boolean(o.status & status::SATURATED != 0));
        self.set("fault", Value::Boolean(o.status & status::FAULTS != 0));
        self.set_real("f_d", o.f_d);
        self.set_real("x_v", o.x_v);
        self.set_real("v_v", o.v_v);
        self.set_real("v_p_hat", o.v_p_hat);
    }

    fn put_plant(&mut self) {
        let inp = self.inputs();
        let Some(Running::Plant { session }) = self.running.as_mut() else { return };
        let s = session.sample(&inp);
        let m = session.measure(&s);
        let vals = [
            s.x_p, s.v_p, s.f_a, s.f_h, s.f_env, s.p1, s.p2, s.spool, m.x_p, m.f_a, m.f_h, m.p1, m.p2, m.p_s,
            s.supply_j, s.supply_min_j, s.throughput_j, s.friction_j, s.storage_j, s.w_fluid_j,
        ];
        for ((n, _), x) in PLANT_OUTPUTS.iter().zip(vals) {
            self.set_real(n, x);
        }
    }

    /// End of initialisation: build the scenario from the parameters, the
    /// controller or the plant at rest, and the outputs at t = 0.
    pub fn exit_initialization(&mut self) -> Result<(), String> {
        let sc = self.scenario()?;
        match self.part {
            Part::Controller => {
                let mut ctrl = sc.visit_controller(Build(&sc))?;
                ctrl.init(&self.sensed());
                self.put_controller(&Output { x_v: self.real("x_p"), ..Output::default() });
                self.running = Some(Running::Controller { ctrl, ts: sc.controller_period() });
            }
            Part::Plant => {
                let operator = matches!(self.values[self.vars.iter().position(|v| v.name == "operator").expect("a plant FMU has it")], Value::Boolean(true));
                let session = sc.plant_session(operator, &self.inputs());
                self.running = Some(Running::Plant { session });
                self.put_plant();
            }
        }
        Ok(())
    }

    /// One communication step from `t` of length `h`.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        if !(h > 0.0 && h.is_finite() && t.is_finite()) {
            return Err(format!("doStep at t = {t} with step {h}: the step must be positive and finite"));
        }
        let sensed = self.sensed();
        let inp = self.inputs();
        match self.running.as_mut() {
            None => Err("doStep before initialisation ended".into()),
            Some(Running::Controller { ctrl, ts }) => {
                let ts = *ts;
                // Every controller tick k T_s in [t, t + h), inputs held.
                let tol = 1e-9 * ts;
                let mut k = ((t - tol) / ts).ceil();
                let mut last = None;
                while k * ts < t + h - tol {
                    last = Some(ctrl.update(&sensed, ts));
                    k += 1.0;
                }
                if let Some(o) = last {
                    self.put_controller(&o);
                }
                Ok(())
            }
            Some(Running::Plant { session }) => {
                let hp = session.step_size();
                let n = (h / hp).round();
                if n < 1.0 || (n * hp - h).abs() > 1e-9 * h {
                    return Err(format!("communication step {h} s is not a whole number of plant steps sim.step = {hp} s"));
                }
                let now = session.ticks() as f64 * hp;
                if (now - t).abs() > 1e-9 * t.abs().max(hp) {
                    return Err(format!("doStep at t = {t} s, but the plant is at {now} s (no rollback)"));
                }
                for _ in 0..n as u64 {
                    session.step(&Held(inp));
                    if session.diverged() {
                        return Err(format!("the plant state diverged at t = {} s", session.ticks() as f64 * hp));
                    }
                }
                self.put_plant();
                Ok(())
            }
        }
    }

    /// Whether initialisation has ended (parameters are fixed from then on).
    pub fn initialised(&self) -> bool {
        self.running.is_some()
    }

    /// Back to the state after instantiation (start values, not initialised).
    pub fn reset(&mut self) {
        self.values = self.vars.iter().map(|v| v.start.clone()).collect();
        self.running = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fig5() -> Scenario {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/hydraulic_free_load.toml")).unwrap();
        Scenario::from_toml(&text, "hydraulic_free_load.toml").unwrap()
    }

    #[test]
    fn parameters_are_the_scenario_keys() {
        let sc = fig5();
        let c = variables(&sc, Part::Controller);
        let names: Vec<&str> = c.iter().filter(|v| v.causality == Causality::Parameter).map(|v| v.name.as_str()).collect();
        for k in ["controller.rate_hz", "controller.m_v", "controller.po_energy", "controller.discretisation"] {
            assert!(names.contains(&k), "{k} missing from {names:?}");
        }
        assert!(!names.iter().any(|n| n.ends_with(".kind")));
        let p = variables(&sc, Part::Plant);
        let names: Vec<&str> = p.iter().filter(|v| v.causality == Causality::Parameter).map(|v| v.name.as_str()).collect();
        for k in ["plant.fluid.beta", "plant.valve.k_v", "payload[0].mass", "human.motion.amplitude", "sensors.f_a.noise_std", "seed", "controller.rho"] {
            assert!(names.contains(&k), "{k} missing");
        }
        assert!(!names.contains(&"sensors.loop_delay"));
    }

    #[test]
    fn parameters_go_back_into_the_scenario_and_are_validated() {
        let sc = fig5();
        let (_, res) = export_files(&sc, Part::Controller);
        let g = serde_json::from_str::<Json>(&res).unwrap()["guid"].as_str().unwrap().to_string();
        let mut inst = Instance::new(&res, &g).unwrap();
        let i = inst.vars.iter().position(|v| v.name == "controller.m_v").unwrap();
        inst.values[i] = Value::Real(0.7);
        let s2 = inst.scenario().unwrap();
        match s2.controller {
            fluidamp_sim::scenario::ControllerSpec::Coordination(c) => assert_eq!(c.m_v, 0.7),
            _ => panic!(),
        }
        inst.values[i] = Value::Real(-1.0);
        let e = inst.exit_initialization().unwrap_err();
        assert!(e.contains("controller.m_v"), "{e}");
        assert!(Instance::new(&res, "{wrong}").err().unwrap().contains("GUID"));
    }
}

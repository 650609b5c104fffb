//! Fault injection and supervision in scenarios.
//!
//! Three scenario tables (docs/scenarios.md):
//! - `[[sensors.fault]]`: a sensor channel goes NaN, sticks at its value,
//!   or gains an offset from `start` for `duration` seconds (0: to the end);
//!   or a sample arrives late (`kind = "late"`, `value` = lateness [s]).
//! - `[plant.supply_drop]`: the truth plant's supply pressure falls from
//!   `plant.valve.p_s` towards `pressure` with time constant
//!   `time_constant` from `start` (pump trip, burst line); the supply
//!   sensor reads it.
//! - `[supervisor]`: wraps the controller in fluidamp-core's fault
//!   supervisor (control/supervisor.rs), and lets the operator press
//!   re-enable at given times.
//!
//! Order of the signal path: sensors (noise, quantisation) → injected
//! faults → supervisor → control law. The runner is unchanged: faults sit
//! in a [`Controller`] wrapper ([`Injected`]; [`InjectedRig`] on a rig of
//! several axes, the arm, whose channels are [`ArmChannel`]s and whose
//! supervisor is fluidamp-core's `SupervisedN`) that sees every sample and knows the time
//! from the periods it is handed (the first update is at t = 0, each one
//! T_s after the last). A late sample is modelled as what the controller
//! measures (dt = T_s + lateness, then T_s − lateness): its command still
//! reaches the valve on the runner's schedule.

use crate::plant::{ActuatorPlant, ActuatorReadout, HydraulicMotorPlant, HydraulicPlant};
use crate::controller::{Command, RigController, Single};
use crate::rig::AxisRig;
use crate::runner::{run_rows, Rows, RunConfig, RunResult};
use crate::scenario::{Scenario, ScenarioError};
use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{Controller, ForceCheck, Output, Range, Reenable, ReenableN, Supervised, SupervisedN, SupervisorParams};
use fluidamp_core::ParamError;
use serde::{Deserialize, Serialize};

/// Most injected faults and re-enable presses per scenario (fixed arrays:
/// the stepping loop allocates nothing).
pub const MAX_FAULTS: usize = 8;
pub const MAX_REENABLES: usize = 8;

/// A sensor channel, as scenario files spell it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChannelName {
    #[serde(rename = "x_p")]
    XP,
    #[serde(rename = "f_a")]
    FA,
    #[serde(rename = "f_h")]
    FH,
    #[serde(rename = "p1")]
    P1,
    #[serde(rename = "p2")]
    P2,
    #[serde(rename = "p_s")]
    PS,
}

impl ChannelName {
    fn get(self, s: &Sensed) -> f64 {
        match self {
            Self::XP => s.x_p,
            Self::FA => s.f_a,
            Self::FH => s.f_h,
            Self::P1 => s.p1,
            Self::P2 => s.p2,
            Self::PS => s.p_s,
        }
    }
    fn set(self, s: &mut Sensed, y: f64) {
        match self {
            Self::XP => s.x_p = y,
            Self::FA => s.f_a = y,
            Self::FH => s.f_h = y,
            Self::P1 => s.p1 = y,
            Self::P2 => s.p2 = y,
            Self::PS => s.p_s = y,
        }
    }
}

/// A sensor channel of the 2-DOF arm, as its scenario files spell it
/// (`[sensors]` of an arm scenario): the joint encoders, the actuators' load
/// cells and the handle load cell's world components.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmChannel {
    Theta,
    R,
    FAPitch,
    FAReach,
    FHX,
    FHY,
}

impl ArmChannel {
    /// The axis whose sensor bank reads it (0 pitch, 1 reach; rig/polar.rs
    /// `ArmSensors`) and its channel there.
    pub fn axis_channel(self) -> (usize, ChannelName) {
        match self {
            Self::Theta => (0, ChannelName::XP),
            Self::R => (1, ChannelName::XP),
            Self::FAPitch => (0, ChannelName::FA),
            Self::FAReach => (1, ChannelName::FA),
            Self::FHX => (0, ChannelName::FH),
            Self::FHY => (1, ChannelName::FH),
        }
    }
}

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The channel reads NaN (broken wire, ADC error code).
    Nan,
    /// The channel repeats the value it had at `start` (frozen encoder counter, dead bus).
    Stuck,
    /// The channel reads `value` [channel unit] too much (drift, bad calibration).
    Offset,
    /// The sample at `start` arrives `value` seconds late (missed deadline).
    Late,
}

/// One injected sensor or timing fault, on a rig whose channels are `Ch`
/// (a one-axis rig's [`ChannelName`], the arm's [`ArmChannel`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFaultSpec<Ch = ChannelName> {
    pub kind: FaultKind,
    /// One axis: `x_p`, `f_a`, `f_h`, `p1`, `p2` or `p_s`; the arm: `theta`,
    /// `r`, `f_a_pitch`, `f_a_reach`, `f_h_x` or `f_h_y`. Not used by `late`.
    #[serde(default = "none")]
    pub channel: Option<Ch>,
    /// Onset [s].
    pub start: f64,
    /// How long it lasts [s]; 0 = to the end of the run.
    #[serde(default)]
    pub duration: f64,
    /// Offset [channel unit] or lateness [s].
    #[serde(default)]
    pub value: f64,
}

fn none<T>() -> Option<T> {
    None
}

/// Loss of supply pressure in the truth plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupplyDropSpec {
    /// Onset [s].
    pub start: f64,
    /// Pressure the supply falls to [Pa gauge].
    #[serde(default)]
    pub pressure: f64,
    /// Time constant of the fall (accumulator discharging) [s]; 0 = instant.
    #[serde(default)]
    pub time_constant: f64,
}

impl SupplyDropSpec {
    /// Supply pressure at time t [Pa] for a nominal `p_s`.
    #[inline]
    pub fn at(&self, p_s: f64, t: f64) -> f64 {
        if t < self.start {
            p_s
        } else if self.time_constant <= 0.0 {
            self.pressure
        } else {
            self.pressure + (p_s - self.pressure) * libm::exp(-(t - self.start) / self.time_constant)
        }
    }
}

/// The `[supervisor]` table: fluidamp-core's `SupervisorParams` in
/// scenario units, 0 meaning "off" where the core uses +∞ or `None` (JSON,
/// which the Python API speaks, has no infinity).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorSpec {
    /// Valve command while a fault is latched [-].
    pub u_safe: f64,
    /// Largest accepted |dt − T_s| / T_s [-].
    pub deadline_tolerance: f64,
    /// [lo, hi] of position [m], forces [N], chamber pressures [Pa]; absent = no limit.
    pub x_p_range: Option<[f64; 2]>,
    pub f_a_range: Option<[f64; 2]>,
    pub f_h_range: Option<[f64; 2]>,
    pub pressure_range: Option<[f64; 2]>,
    /// Largest plausible rates [m/s, N/s, N/s, Pa/s]; 0 = off.
    pub max_rate_x_p: f64,
    pub max_rate_f_a: f64,
    pub max_rate_f_h: f64,
    pub max_rate_pressure: f64,
    /// Bit-identical repeats that make a noisy channel stale [-]; 0 = off.
    pub stale_samples: u32,
    /// Stuck-encoder residual [m]; 0 = off.
    pub stuck_displacement: f64,
    /// The rig measures the chamber pressures p1, p2.
    pub pressures: bool,
    /// Minimum supply pressure [Pa]; 0 = no supply sensor.
    pub p_s_min: f64,
    /// Load cell vs chamber-pressure force tolerance [N] (0 = off) and samples [-].
    pub force_tolerance: f64,
    pub force_samples: u32,
    /// Re-enable: velocity filter [s], ρ ramp [s], ρ scale at its start [-].
    pub velocity_tau: f64,
    pub ramp_time: f64,
    pub rho_start: f64,
    /// Times the operator presses re-enable [s] (each is refused while a check still fails).
    pub reenable_at: Vec<f64>,
}

impl Default for SupervisorSpec {
    fn default() -> Self {
        let p = SupervisorParams::new(1.0);
        Self {
            u_safe: p.u_safe,
            deadline_tolerance: p.deadline_tolerance,
            x_p_range: None,
            f_a_range: None,
            f_h_range: None,
            pressure_range: None,
            max_rate_x_p: 0.0,
            max_rate_f_a: 0.0,
            max_rate_f_h: 0.0,
            max_rate_pressure: 0.0,
            stale_samples: 0,
            stuck_displacement: 0.0,
            pressures: false,
            p_s_min: 0.0,
            force_tolerance: 0.0,
            force_samples: 3,
            velocity_tau: p.velocity_tau,
            ramp_time: p.ramp_time,
            rho_start: p.rho_start,
            reenable_at: Vec::new(),
        }
    }
}

impl SupervisorSpec {
    /// The core parameters for controller period `ts` and the rig's
    /// cylinder: areas `a1`, `a2` [m²] and the pressure `p_ref` [Pa] the
    /// load-cell check measures from (0 gauge on a hydraulic rig,
    /// atmospheric on a pneumatic one, whose pressures are absolute).
    pub fn params(&self, ts: f64, (a1, a2, p_ref): (f64, f64, f64)) -> Result<SupervisorParams, ParamError> {
        let off = |x: f64| if x == 0.0 { f64::INFINITY } else { x };
        let range = |r: Option<[f64; 2]>| r.map_or(Range::ANY, |[lo, hi]| Range::new(lo, hi));
        let mut p = SupervisorParams::new(ts);
        p.u_safe = self.u_safe;
        p.deadline_tolerance = self.deadline_tolerance;
        p.x_p = range(self.x_p_range);
        p.f_a = range(self.f_a_range);
        p.f_h = range(self.f_h_range);
        p.pressure = range(self.pressure_range);
        p.max_rate_x_p = off(self.max_rate_x_p);
        p.max_rate_f_a = off(self.max_rate_f_a);
        p.max_rate_f_h = off(self.max_rate_f_h);
        p.max_rate_pressure = off(self.max_rate_pressure);
        p.stale_samples = self.stale_samples;
        p.stuck_displacement = off(self.stuck_displacement);
        p.pressures = self.pressures;
        p.p_s_min = (self.p_s_min != 0.0).then_some(self.p_s_min);
        p.force_check = (self.force_tolerance != 0.0)
            .then_some(ForceCheck { a1, a2, p_ref, tolerance: self.force_tolerance, samples: self.force_samples });
        p.velocity_tau = self.velocity_tau;
        p.ramp_time = self.ramp_time;
        p.rho_start = self.rho_start;
        p.validate()?;
        Ok(p)
    }

    /// Checks the table `table` (its key path) for controller period `ts`
    /// and the load-cell check's geometry (see [`SupervisorSpec::params`]).
    pub fn validate(&self, table: &str, ts: f64, geometry: (f64, f64, f64), src: &str) -> Result<(), ScenarioError> {
        let err = |key: String, message: String| Err(ScenarioError { source_name: src.into(), key, message });
        if let Err(e) = self.params(ts, geometry) {
            return err(spec_key(table, e.field), format!("must be {}, got {}", e.requirement, crate::scenario::num(e.value)));
        }
        if self.reenable_at.len() > MAX_REENABLES {
            return err(format!("{table}.reenable_at"), format!("at most {MAX_REENABLES} times"));
        }
        if self.reenable_at.iter().any(|t| !(t.is_finite() && *t >= 0.0)) {
            return err(format!("{table}.reenable_at"), "times must be finite and >= 0".into());
        }
        Ok(())
    }
}

/// Scenario-key name of a core supervisor field, in the table `table`
/// (`supervisor`, or an arm axis' `supervisor.pitch`).
fn spec_key(table: &str, field: &str) -> String {
    let k = match field {
        "x_p" | "f_a" | "f_h" | "pressure" => format!("{field}_range"),
        "force_check.tolerance" => "force_tolerance".into(),
        "force_check.samples" => "force_samples".into(),
        "ts" => return "controller.rate_hz".into(),
        f => f.into(),
    };
    format!("{table}.{k}")
}

/// Checks the fault and supervisor tables (called by `Scenario::validate`).
pub fn validate(sc: &Scenario, src: &str) -> Result<(), ScenarioError> {
    if let Some(s) = &sc.supervisor {
        s.validate("supervisor", sc.controller_period(), sc.force_check_geometry(), src)?;
    }
    validate_sensor_faults(&sc.sensors.fault, "x_p, f_a, f_h, p1, p2 or p_s", src)?;
    if let Some(d) = &sc.plant.supply_drop {
        d.validate("plant.supply_drop", (sc.plant.valve.p_t, sc.plant.valve.p_s), "plant.valve.p_t and below plant.valve.p_s", src)?;
    }
    Ok(())
}

impl SupplyDropSpec {
    /// Checks the table at `key`: the pressure it falls to must lie in
    /// [p_t, p_s) of `(p_t, p_s)`, which `bounds` names for the message.
    pub fn validate(&self, key: &str, (p_t, p_s): (f64, f64), bounds: &str, src: &str) -> Result<(), ScenarioError> {
        let err = |k: &str, message: String| Err(ScenarioError { source_name: src.into(), key: format!("{key}.{k}"), message });
        if !(self.start.is_finite() && self.start >= 0.0) {
            return err("start", format!("must be >= 0, got {}", crate::scenario::num(self.start)));
        }
        if !(self.pressure.is_finite() && self.pressure >= p_t && self.pressure < p_s) {
            return err("pressure", format!("must be at least {bounds}"));
        }
        if !(self.time_constant.is_finite() && self.time_constant >= 0.0) {
            return err("time_constant", "must be >= 0".into());
        }
        Ok(())
    }
}

/// Checks a `[[sensors.fault]]` list (`channels`: the rig's channel names, for the message).
pub fn validate_sensor_faults<Ch>(faults: &[SensorFaultSpec<Ch>], channels: &str, src: &str) -> Result<(), ScenarioError> {
    let err = |key: String, message: String| Err(ScenarioError { source_name: src.into(), key, message });
    if faults.len() > MAX_FAULTS {
        return err("sensors.fault".into(), format!("at most {MAX_FAULTS} faults"));
    }
    for (i, f) in faults.iter().enumerate() {
        let key = |k: &str| format!("sensors.fault[{i}].{k}");
        if !(f.start.is_finite() && f.start >= 0.0) {
            return err(key("start"), format!("must be >= 0, got {}", crate::scenario::num(f.start)));
        }
        if !(f.duration.is_finite() && f.duration >= 0.0) {
            return err(key("duration"), format!("must be >= 0, got {}", crate::scenario::num(f.duration)));
        }
        if !f.value.is_finite() {
            return err(key("value"), "must be finite".into());
        }
        match f.kind {
            FaultKind::Late => {
                if f.channel.is_some() {
                    return err(key("channel"), "a late sample delays every channel: leave `channel` out".into());
                }
                if !(f.value > 0.0) {
                    return err(key("value"), "the lateness must be > 0 s".into());
                }
            }
            _ => {
                if f.channel.is_none() {
                    return err(key("channel"), format!("needed: {channels}"));
                }
            }
        }
    }
    Ok(())
}

/// A fault in the form the stepping loop uses (Copy, no strings).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fault {
    kind: FaultKind,
    /// The axis whose sensor bank the channel is in (0 on one axis).
    axis: usize,
    channel: ChannelName,
    start: f64,
    end: f64,
    value: f64,
}

/// Everything injected between the sensors and the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    faults: [Option<Fault>; MAX_FAULTS],
    supply: Option<(SupplyDropSpec, f64)>,
    reenable_at: [f64; MAX_REENABLES],
    n_reenable: usize,
}

impl Injection {
    /// From a validated scenario.
    pub fn new(sc: &Scenario) -> Self {
        let times = sc.supervisor.as_ref().map_or(&[][..], |s| &s.reenable_at[..]);
        Self::of_sensors(&sc.sensors.fault, |c| (0, c), times).with_supply_drop(sc.plant.supply_drop, sc.plant.valve.p_s)
    }

    /// Sensor and timing faults only (validated), each channel placed by
    /// `place` in an axis' sensor bank, and the operator's re-enable
    /// presses at `reenable_at` [s] (at most MAX_REENABLES, validated).
    pub fn of_sensors<Ch: Copy>(faults: &[SensorFaultSpec<Ch>], place: impl Fn(Ch) -> (usize, ChannelName), reenable_at: &[f64]) -> Self {
        Self { faults: Self::sensor_faults(faults, place), supply: None, reenable_at: Self::presses(reenable_at), n_reenable: reenable_at.len() }
    }

    /// The supply sensor reading a supply that falls from `p_s` [Pa] as `drop` says.
    pub fn with_supply_drop(self, drop: Option<SupplyDropSpec>, p_s: f64) -> Self {
        Self { supply: drop.map(|d| (d, p_s)), ..self }
    }

    fn presses(times: &[f64]) -> [f64; MAX_REENABLES] {
        let mut at = [f64::INFINITY; MAX_REENABLES];
        for (slot, t) in at.iter_mut().zip(times) {
            *slot = *t;
        }
        at
    }

    fn sensor_faults<Ch: Copy>(specs: &[SensorFaultSpec<Ch>], place: impl Fn(Ch) -> (usize, ChannelName)) -> [Option<Fault>; MAX_FAULTS] {
        let mut faults = [None; MAX_FAULTS];
        for (slot, f) in faults.iter_mut().zip(specs) {
            let end = if f.duration > 0.0 { f.start + f.duration } else { f64::INFINITY };
            // `late` has no channel: it delays the whole sample.
            let (axis, channel) = f.channel.map_or((0, ChannelName::XP), &place);
            *slot = Some(Fault { kind: f.kind, axis, channel, start: f.start, end, value: f.value });
        }
        faults
    }

    /// Nothing to inject and nobody pressing re-enable: the wrappers then
    /// pass the readings and the period through untouched, as `apply` would.
    /// Asked at every update, so three comparisons (faults fill the slots
    /// from the first).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.faults[0].is_none() && self.supply.is_none() && self.n_reenable == 0
    }
}

/// What the injection remembers between samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Samples {
    /// Time of the next sample [s].
    pub t: f64,
    /// Values of stuck channels, captured at onset.
    held: [f64; MAX_FAULTS],
    /// Lateness still to be made up at the next sample [s].
    late_debt: f64,
    late_done: [bool; MAX_FAULTS],
}

impl Samples {
    fn new() -> Self {
        Self { t: 0.0, held: [f64::NAN; MAX_FAULTS], late_debt: 0.0, late_done: [false; MAX_FAULTS] }
    }
}

impl Injection {
    /// One update of the wrapped controller (`update` on its state) through
    /// the injection: the readings `s` with this sample's faults, the period
    /// it measures, then the operator's re-enable presses now due (`press`).
    /// Out of line, so that the pass-through the wrappers take without
    /// faults stays small enough to inline into the runner.
    #[inline(never)]
    fn inject<S, O, const N: usize>(&self, st: &mut InjectedState<S>, s: &[Sensed; N], dt: f64, update: impl FnOnce(&mut S, &[Sensed; N], f64) -> O, press: impl Fn(&mut S, &[Sensed; N])) -> O {
        let t = st.samples.t;
        let mut s = *s;
        let dt_seen = self.apply(&mut st.samples, &mut s, dt);
        let out = update(&mut st.inner, &s, dt_seen);
        while st.next_reenable < self.n_reenable && self.reenable_at[st.next_reenable] <= t {
            press(&mut st.inner, &s);
            st.next_reenable += 1;
        }
        out
    }

    /// Applies the faults active at this sample to the axes' readings `s`
    /// and returns the period the controller measures; advances the clock
    /// by the nominal `dt`.
    fn apply(&self, st: &mut Samples, s: &mut [Sensed], dt: f64) -> f64 {
        let t = st.t;
        // The supply sensor reads the truth plant's falling supply (its noise kept).
        if let Some((d, p_s)) = self.supply {
            for x in s.iter_mut() {
                x.p_s += d.at(p_s, t) - p_s;
            }
        }
        let mut dt_seen = dt + st.late_debt;
        st.late_debt = 0.0;
        for (i, f) in self.faults.iter().enumerate() {
            let Some(f) = f else { continue };
            if t < f.start || t >= f.end {
                continue;
            }
            let x = &mut s[f.axis];
            match f.kind {
                FaultKind::Nan => f.channel.set(x, f64::NAN),
                FaultKind::Offset => {
                    let y = f.channel.get(x) + f.value;
                    f.channel.set(x, y);
                }
                FaultKind::Stuck => {
                    if st.held[i].is_nan() {
                        st.held[i] = f.channel.get(x);
                    }
                    f.channel.set(x, st.held[i]);
                }
                FaultKind::Late => {
                    if !st.late_done[i] {
                        // This sample comes `value` late; the next one is back on schedule.
                        st.late_done[i] = true;
                        dt_seen += f.value;
                        st.late_debt = -f.value;
                    }
                }
            }
        }
        st.t = t + dt;
        dt_seen
    }
}

/// Injection state riding along the wrapped controller's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InjectedState<S> {
    pub inner: S,
    pub samples: Samples,
    next_reenable: usize,
}

/// A controller whose samples pass through injected faults first.
#[derive(Debug, Clone, Copy)]
pub struct Injected<C> {
    pub inner: C,
    pub inj: Injection,
}

/// What the operator can do with the wrapped controller: press re-enable.
pub trait Operated: Controller {
    fn press_reenable(&self, _st: &mut Self::State, _s: &Sensed) {}
}

impl<C: Reenable> Operated for Supervised<C> {
    fn press_reenable(&self, st: &mut Self::State, s: &Sensed) {
        // Refused while a check still fails: the operator has to try again.
        let _ = self.reenable(st, s);
    }
}

/// A controller without a supervisor has nothing to re-enable.
#[derive(Debug, Clone, Copy)]
pub struct Bare<C>(pub C);

impl<C: Controller> Controller for Bare<C> {
    type State = C::State;
    fn init(&self, s: &Sensed) -> C::State {
        self.0.init(s)
    }
    #[inline]
    fn update(&self, st: &mut C::State, s: &Sensed, dt: f64) -> Output {
        self.0.update(st, s, dt)
    }
    fn rho(&self) -> f64 {
        self.0.rho()
    }
    fn m_v(&self) -> f64 {
        self.0.m_v()
    }
    fn rho_applied(&self, st: &C::State) -> f64 {
        self.0.rho_applied(st)
    }
    fn fluid_storage(&self, s: &Sensed) -> f64 {
        self.0.fluid_storage(s)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        self.0.gamma_1(u_nonneg, s)
    }
}

impl<C: Controller> Operated for Bare<C> {}

impl<C: Operated> Controller for Injected<C> {
    type State = InjectedState<C::State>;

    fn init(&self, s: &Sensed) -> Self::State {
        InjectedState { inner: self.inner.init(s), samples: Samples::new(), next_reenable: 0 }
    }

    fn update(&self, st: &mut Self::State, s: &Sensed, dt: f64) -> Output {
        if self.inj.is_empty() {
            return self.inner.update(&mut st.inner, s, dt);
        }
        let c = &self.inner;
        self.inj.inject(st, &[*s], dt, |k, s, dt| c.update(k, &s[0], dt), |k, s| c.press_reenable(k, &s[0]))
    }

    fn rho(&self) -> f64 {
        self.inner.rho()
    }
    fn m_v(&self) -> f64 {
        self.inner.m_v()
    }
    fn rho_applied(&self, st: &Self::State) -> f64 {
        self.inner.rho_applied(&st.inner)
    }
    fn fluid_storage(&self, s: &Sensed) -> f64 {
        self.inner.fluid_storage(s)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        self.inner.gamma_1(u_nonneg, s)
    }
}

/// What the operator can do with an N-axis rig's controller: press
/// re-enable (nothing, for a controller without a supervisor).
pub trait OperatedRig<const N: usize>: RigController<N> {
    fn press_reenable(&self, _st: &mut Self::State, _s: &[Sensed; N]) {}
}

impl<const N: usize, C: OperatedRig<N>> OperatedRig<N> for &C {
    fn press_reenable(&self, st: &mut Self::State, s: &[Sensed; N]) {
        (**self).press_reenable(st, s)
    }
}

impl<const N: usize, C: fluidamp_core::control::ControllerN<N>> OperatedRig<N> for crate::controller::Coupled<C> {}

impl<M: fluidamp_core::arm::Mechanism<N>, C: Controller, const N: usize> OperatedRig<N> for crate::controller::PerActuator<M, C, N> {}

impl<const N: usize, C: ReenableN<N>> OperatedRig<N> for SupervisedN<C, N> {
    fn press_reenable(&self, st: &mut Self::State, s: &[Sensed; N]) {
        // Refused while a check still fails, as on one axis.
        let _ = self.reenable(st, s);
    }
}

/// A controller of an N-axis rig whose samples pass through injected
/// sensor and timing faults first, and whose operator presses re-enable
/// at the scenario's times (as [`Injected`] on one axis).
#[derive(Debug, Clone, Copy)]
pub struct InjectedRig<C> {
    pub inner: C,
    pub inj: Injection,
}

impl<C: OperatedRig<N>, const N: usize> RigController<N> for InjectedRig<C> {
    type State = InjectedState<C::State>;
    fn init(&self, s: &[Sensed; N]) -> Self::State {
        InjectedState { inner: self.inner.init(s), samples: Samples::new(), next_reenable: 0 }
    }
    fn update(&self, st: &mut Self::State, s: &[Sensed; N], dt: f64) -> Command<N> {
        if self.inj.is_empty() {
            return self.inner.update(&mut st.inner, s, dt);
        }
        let c = &self.inner;
        self.inj.inject(st, s, dt, |k, s, dt| c.update(k, s, dt), |k, s| c.press_reenable(k, s))
    }
    fn rho(&self) -> f64 {
        self.inner.rho()
    }
    fn m_v(&self) -> [[f64; N]; N] {
        self.inner.m_v()
    }
    fn rho_applied(&self, st: &Self::State) -> f64 {
        self.inner.rho_applied(&st.inner)
    }
    fn fluid_storage(&self, i: usize, s: &Sensed) -> f64 {
        self.inner.fluid_storage(i, s)
    }
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64 {
        self.inner.gamma_1(i, u_nonneg, s)
    }
}

/// A truth plant fed from a supply whose pressure [`SupplyDropPlant`] can change.
pub trait Supplied: ActuatorPlant + Copy {
    /// The same plant at supply pressure `p_s` [Pa].
    fn with_supply(&self, p_s: f64) -> Self;
    /// Its nominal supply pressure [Pa].
    fn supply(&self) -> f64;
}

impl Supplied for HydraulicPlant {
    fn with_supply(&self, p_s: f64) -> Self {
        HydraulicPlant { p_s, ..*self }
    }
    fn supply(&self) -> f64 {
        self.p_s
    }
}

impl Supplied for HydraulicMotorPlant {
    fn with_supply(&self, p_s: f64) -> Self {
        HydraulicMotorPlant { p_s, ..*self }
    }
    fn supply(&self) -> f64 {
        self.p_s
    }
}

/// A hydraulic truth plant (cylinder or motor) with a falling supply. The
/// extra state is the plant's clock (derivative 1), which the
/// ActuatorPlant interface does not pass: it rides in the ODE state after
/// the plant's own states, so the integrator advances it exactly.
#[derive(Debug, Clone, Copy)]
pub struct SupplyDropPlant<P = HydraulicPlant> {
    pub plant: P,
    pub drop: SupplyDropSpec,
}

impl<P: Supplied> SupplyDropPlant<P> {
    /// The plant's own states, before the clock.
    const NH: usize = P::N;

    #[inline]
    fn at(&self, xa: &[f64]) -> P {
        self.plant.with_supply(self.drop.at(self.plant.supply(), xa[Self::NH]))
    }
}

impl<P: Supplied> ActuatorPlant for SupplyDropPlant<P> {
    const N: usize = P::N + 1;

    fn init(&self, x_p: f64, f_a: f64, xa: &mut [f64]) {
        self.plant.init(x_p, f_a, xa);
        xa[Self::NH] = 0.0;
    }
    fn readout(&self, x_p: f64, xa: &[f64], u: f64) -> ActuatorReadout {
        self.at(xa).readout(x_p, &xa[..Self::NH], u)
    }
    #[inline]
    fn force(&self, x_p: f64, xa: &[f64]) -> f64 {
        self.plant.force(x_p, xa)
    }
    #[inline]
    fn derivatives(&self, x_p: f64, v_p: f64, xa: &[f64], u: f64, d: &mut [f64]) {
        self.at(xa).derivatives(x_p, v_p, &xa[..Self::NH], u, &mut d[..Self::NH]);
        d[Self::NH] = 1.0;
    }
    fn project(&self, xa: &mut [f64]) {
        self.plant.project(&mut xa[..Self::NH]);
    }
    /// The hydraulic bound at the supply pressure of this instant.
    fn max_stable_step(&self, x_p: f64, xa: &[f64], u: f64) -> f64 {
        self.at(xa).max_stable_step(x_p, &xa[..Self::NH], u)
    }
}

/// Runs a controller that can be supervised: through the injection of the
/// scenario's faults (none: a pass-through) and, if configured, the
/// supervisor. `a1`, `a2` feed the force-agreement check;
/// the rows go where `rows` says.
pub fn run_supervisable<P: ActuatorPlant, C: Reenable>(sc: &Scenario, rig: AxisRig<P>, ctrl: C, cfg: &RunConfig<1>, rows: Rows) -> RunResult<1> {
    // Always through the injection (a pass-through when it is empty): one
    // runner per controller and plant, not two.
    let inj = Injection::new(sc);
    match &sc.supervisor {
        None => run_rows(rig, &Single(Injected { inner: Bare(ctrl), inj }), cfg, rows),
        Some(spec) => {
            let ts = cfg.ctrl_every as f64 * cfg.h;
            let p = spec.params(ts, sc.force_check_geometry()).expect("validated");
            let sup = Supervised::new(ctrl, p).expect("validated");
            run_rows(rig, &Single(Injected { inner: sup, inj }), cfg, rows)
        }
    }
}

// ---------------------------------------------------------------------------
// What became of each fault: summary.json `faults` (docs/scenarios.md)
// ---------------------------------------------------------------------------

/// Speed below which the tool counts as at rest [m/s].
pub const AT_REST_M_S: f64 = 1e-3;

/// Names of the supervisor's cause bits, as summary.json spells them.
const CAUSES: [(u32, &str); 10] = [
    (fluidamp_core::control::status::NONFINITE_INPUT, "nonfinite_input"),
    (fluidamp_core::control::status::BAD_PERIOD, "bad_period"),
    (fluidamp_core::control::status::OUT_OF_RANGE, "out_of_range"),
    (fluidamp_core::control::status::RATE, "rate"),
    (fluidamp_core::control::status::STUCK, "stuck"),
    (fluidamp_core::control::status::DEADLINE, "deadline"),
    (fluidamp_core::control::status::SUPPLY_LOST, "supply_lost"),
    (fluidamp_core::control::status::FORCE_MISMATCH, "force_mismatch"),
    (fluidamp_core::control::status::INVALID_OUTPUT, "invalid_output"),
    (fluidamp_core::control::status::NOT_INITIALISED, "not_initialised"),
];

/// The cause bits of `bits` by name, joined with "+" ("" for none).
pub fn cause_names(bits: u32) -> String {
    CAUSES.iter().filter(|(b, _)| bits & b != 0).map(|(_, n)| *n).collect::<Vec<_>>().join("+")
}

/// One fault of a run and what followed it, from the trace: a latched
/// supervisor fault (a rising edge of the FAULT status bit) with the
/// injected faults whose onsets led to it, or an injected fault that was
/// never detected. Times are trace rows' [s].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultReport {
    /// Key paths of the injected faults behind it (`sensors.fault[0]`,
    /// `plant.supply_drop`); empty: the supervisor tripped on its own.
    pub injected: Vec<String>,
    /// Onset of the first of them [s], or null.
    pub injected_at_s: Option<f64>,
    /// Supervisor cause bits at detection, by name, joined with "+"; "" if not detected.
    pub cause: String,
    /// First row with the fault latched [s], or null (not detected).
    pub detected_at_s: Option<f64>,
    /// detected_at_s − injected_at_s [s], or null.
    pub detection_latency_s: Option<f64>,
    /// First row from detection on from which the applied valve command is
    /// the supervisor's safe one up to the episode's end [s], or null.
    pub safe_state_at_s: Option<f64>,
    /// First row from which the tool's speed stays below AT_REST_M_S up to
    /// the episode's end [s], or null (still moving at its end).
    pub at_rest_at_s: Option<f64>,
    /// End of the episode: the row the latch was released (re-enable), or the run's end [s].
    pub episode_end_s: f64,
    /// Largest distance of the tool from where it was at the onset (or
    /// detection), up to the episode's end [m].
    pub travel_after_m: f64,
    /// Largest ∫(−F_h · v) dt from the onset on (trapezoid over the trace
    /// rows): energy the tool gave the operator [J].
    pub energy_to_operator_j: f64,
    /// Kinetic energy of the moving mass (payload included) at the onset [J]:
    /// ½ m v² on one axis, ½q̇ᵀM(q)q̇ + ½ m_payload v_handle² on the arm.
    pub kinetic_energy_at_onset_j: f64,
}

/// The columns a fault report reads: time, status bits, the applied valve
/// commands, and per handle coordinate (position, velocity, operator force).
pub struct FaultColumns<'a> {
    pub t: &'a [f64],
    pub status: &'a [f64],
    pub u: Vec<&'a [f64]>,
    pub handle: Vec<(&'a [f64], &'a [f64], &'a [f64])>,
    /// Attached payload mass [kg].
    pub m_payload: &'a [f64],
    /// Kinetic energy of the rig's own inertia [J], payload excluded, where
    /// the trace has it (several axes: ½q̇ᵀM(q)q̇); else the rig's moving mass gives it.
    pub kinetic: Option<&'a [f64]>,
}

impl<'a> FaultColumns<'a> {
    /// Those of a one-axis trace (`x_p`, `v_p`, `f_h`, `u`).
    pub fn of_axis(tr: &'a crate::trace::Trace) -> Option<Self> {
        let c = |n: &str| tr.column(n);
        Some(Self { t: c("t")?, status: c("status")?, u: vec![c("u")?], handle: vec![(c("x_p")?, c("v_p")?, c("f_h")?)], m_payload: c("m_payload")?, kinetic: None })
    }

    /// Those of the 2-DOF arm's trace (`u_pitch`, `u_reach`, the handle's
    /// world x and y, `kinetic_j`).
    pub fn of_arm(tr: &'a crate::trace::Trace) -> Option<Self> {
        let c = |n: &str| tr.column(n);
        let handle = |k: &str| Some((c(&format!("handle_{k}"))?, c(&format!("handle_v_{k}"))?, c(&format!("handle_f_h_{k}"))?));
        Some(Self {
            t: c("t")?,
            status: c("status")?,
            u: vec![c("u_pitch")?, c("u_reach")?],
            handle: vec![handle("x")?, handle("y")?],
            m_payload: c("m_payload")?,
            kinetic: Some(c("kinetic_j")?),
        })
    }
}

/// The fault reports of a run: `injected` = (key path, onset [s]) of every
/// injected fault, `u_safe` the supervisor's safe command of each valve
/// (None: no supervisor), `mass` the rig's own moving mass [kg] (the payload's comes
/// from the trace; for the kinetic energy).
pub fn report(c: &FaultColumns, injected: &[(String, f64)], u_safe: Option<&[f64]>, mass: f64) -> Vec<FaultReport> {
    use fluidamp_core::control::status;
    let n = c.t.len();
    if n == 0 {
        return Vec::new();
    }
    let latched = |i: usize| (c.status[i] as u32) & status::FAULT != 0;
    // Episodes: [rise, end) row ranges of the latched FAULT bit.
    let mut episodes = Vec::new();
    let mut i = 0;
    while i < n {
        if latched(i) {
            let rise = i;
            while i < n && latched(i) {
                i += 1;
            }
            episodes.push((rise, i));
        } else {
            i += 1;
        }
    }
    let row_at = |t: f64| c.t.iter().position(|&x| x >= t).unwrap_or(n - 1);
    let mut order: Vec<&(String, f64)> = injected.iter().collect();
    order.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut out = Vec::new();
    let mut next = 0; // first injected fault not yet accounted for
    let mut from = 0; // first row after the previous episode
    for &(rise, end) in &episodes {
        let mut names = Vec::new();
        let mut onset = None;
        while next < order.len() && row_at(order[next].1) < end {
            names.push(order[next].0.clone());
            onset.get_or_insert(order[next].1);
            next += 1;
        }
        let i0 = onset.map_or(rise, row_at).clamp(from, rise);
        out.push(after(c, names, onset, Some(rise), i0, end, u_safe, mass));
        from = end;
    }
    // Injected faults the supervisor never latched: what followed each, to the run's end.
    for (name, t) in &order[next..] {
        out.push(after(c, vec![name.clone()], Some(*t), None, row_at(*t), n, u_safe, mass));
    }
    out
}

/// The report of rows `i0..end` (`rise`: the detection row, if any).
#[allow(clippy::too_many_arguments)]
fn after(c: &FaultColumns, injected: Vec<String>, onset: Option<f64>, rise: Option<usize>, i0: usize, end: usize, u_safe: Option<&[f64]>, mass: f64) -> FaultReport {
    let t = c.t;
    let speed = |i: usize| c.handle.iter().map(|h| h.1[i] * h.1[i]).sum::<f64>().sqrt();
    let power = |i: usize| c.handle.iter().map(|h| -h.2[i] * h.1[i]).sum::<f64>();
    let (mut e, mut e_max, mut travel) = (0.0, 0.0f64, 0.0f64);
    for i in i0..end {
        if i > i0 {
            e += 0.5 * (t[i] - t[i - 1]) * (power(i) + power(i - 1));
            e_max = e_max.max(e);
        }
        travel = travel.max(c.handle.iter().map(|h| (h.0[i] - h.0[i0]).powi(2)).sum::<f64>().sqrt());
    }
    // First row of the run of rows up to `end` for which `ok` holds.
    let settled = |from: usize, ok: &dyn Fn(usize) -> bool| -> Option<f64> {
        let mut first = None;
        for i in from..end {
            if !ok(i) {
                first = None;
            } else if first.is_none() {
                first = Some(i);
            }
        }
        first.map(|i| t[i])
    };
    let safe = match (rise, u_safe) {
        (Some(r), Some(us)) => settled(r, &|i| c.u.iter().zip(us).all(|(u, us)| u[i] == *us)),
        _ => None,
    };
    let v0 = speed(i0);
    FaultReport {
        cause: rise.map_or(String::new(), |r| cause_names(c.status[r] as u32)),
        detected_at_s: rise.map(|r| t[r]),
        detection_latency_s: rise.zip(onset).map(|(r, o)| t[r] - o),
        injected,
        injected_at_s: onset,
        safe_state_at_s: safe,
        at_rest_at_s: settled(i0, &|i| speed(i) < AT_REST_M_S),
        episode_end_s: t[end.min(t.len() - 1)],
        travel_after_m: travel,
        energy_to_operator_j: e_max,
        kinetic_energy_at_onset_j: c.kinetic.map_or(0.5 * (mass + c.m_payload[i0]) * v0 * v0, |k| k[i0] + 0.5 * c.m_payload[i0] * v0 * v0),
    }
}

/// Every injected fault of a rig, (key path, onset [s]): its
/// `[[sensors.fault]]` in order, then its supply drop under the key
/// `drop_key`; for [`report`].
pub fn injected_faults<Ch>(faults: &[SensorFaultSpec<Ch>], drop: Option<&SupplyDropSpec>, drop_key: &str) -> Vec<(String, f64)> {
    let sensors = faults.iter().enumerate().map(|(i, f)| (format!("sensors.fault[{i}]"), f.start));
    sensors.chain(drop.map(|d| (drop_key.to_string(), d.start))).collect()
}

/// The fault reports of a run of `sc` (one-axis rig).
pub fn scenario_report(sc: &Scenario, tr: &crate::trace::Trace) -> Vec<FaultReport> {
    let Some(c) = FaultColumns::of_axis(tr) else { return Vec::new() };
    let injected = injected_faults(&sc.sensors.fault, sc.plant.supply_drop.as_ref(), "plant.supply_drop");
    report(&c, &injected, sc.supervisor.as_ref().map(|s| std::slice::from_ref(&s.u_safe)), sc.plant.m_p)
}

//! Scenario files: TOML (or JSON) → validated parameters → a runnable rig.
//!
//! Every table rejects unknown keys, every value is checked, and every
//! error names the file and the key path (`plant.valve.k_v`). Omitted keys
//! take the reference rig's values (docs/reference_rig.md); the shipped scenarios write
//! everything out. Units are SI throughout; docs/scenarios.md lists them.

use crate::human::{Human, Motion, MAX_PROFILE};
use crate::integrate::Integrator;
use crate::mechanics::{Axis, Payload, Wall, MAX_PAYLOADS, MAX_WALLS};
use crate::plant::valve::{AnyValve, Spool, ValveParams};
use crate::plant::{ActuatorPlant, HydraulicPlant, IdealHydraulicPlant};
pub use self::pneumatic::{PneumaticSpec, PneumaticValveSpec, ThermalSpec};
use fluidamp_core::actuator::ActuatorModel;
use crate::faults::{SensorFaultSpec, SupervisorSpec, SupplyDropPlant, SupplyDropSpec};
use crate::rig::AxisRig;
use crate::runner::{Rows, RunConfig, RunResult};
use crate::summary::{RigInfo, Summary};
use crate::sensors::{Channel, Sensors};
use fluidamp_core::actuator::Sensed;
use fluidamp_core::config::RigValve;
use fluidamp_core::control::Reenable;
use fluidamp_core::hydraulic::HydraulicModel;
use serde::{Deserialize, Serialize};

mod controllers;
mod pneumatic;
pub use self::controllers::{ControllerKind, ControllerSpec, CoordinationSpec, ForceTrackingSpec};

/// Receives a scenario's one-axis rig, whatever its plant, with the
/// actuator model its controller uses ([`Scenario::visit_rig`]): the pair
/// comes as one, so only the pairs a scenario can build are compiled.
pub trait RigVisitor {
    type Out;
    fn visit<P: ActuatorPlant + 'static, A: ActuatorModel + Copy + 'static>(self, rig: AxisRig<P>, model: A) -> Self::Out;
}

/// Receives a scenario's controller, whatever its type ([`Scenario::visit_controller`]).
pub trait ControllerVisitor {
    type Out;
    fn visit<C: Reenable + 'static>(self, ctrl: C) -> Self::Out;
}

/// A scenario error: the file, the key path and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: `{key}`: {message}")]
pub struct ScenarioError {
    pub source_name: String,
    pub key: String,
    pub message: String,
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short identifier; results go to `<out>/<name>/`.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Simulated time [s].
    pub duration: f64,
    /// Seed of the sensor noise.
    #[serde(default)]
    pub seed: u64,
    /// Metrics ignore the first `metric_start` seconds [s].
    #[serde(default = "default_metric_start")]
    pub metric_start: f64,
    pub plant: PlantSpec,
    pub human: HumanSpec,
    pub controller: ControllerSpec,
    #[serde(default)]
    pub sensors: SensorSpec,
    #[serde(default)]
    pub sim: SimSpec,
    /// Payloads attached and detached during the run.
    #[serde(default)]
    pub payload: Vec<PayloadSpec>,
    /// Walls (one-sided contacts).
    #[serde(default)]
    pub wall: Vec<WallSpec>,
    /// Fault supervision around the controller (faults.rs); absent = none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supervisor: Option<SupervisorSpec>,
}

/// `metric_start` when the file leaves it out [s] (one axis and the arm).
pub(crate) fn default_metric_start() -> f64 {
    0.5
}

/// Which actuator plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// Truth plant: chamber pressures, orifice valve, spool (plant/hydraulic.rs).
    Hydraulic,
    /// The controller's own model, lossless (plant/ideal.rs).
    HydraulicIdeal,
    /// Truth plant: air masses and temperatures, ISO 6358 5/3 valve, spool (plant/pneumatic.rs).
    Pneumatic,
    /// The controller's isothermal air-spring model, lossless (plant/pneumatic.rs).
    PneumaticIdeal,
}

/// Plant: mechanics and actuator of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    pub kind: PlantKind,
    /// Moving mass M_p [kg].
    pub m_p: f64,
    /// Gravity along −x [m/s²]: 9.81 for a vertical axis, 0 for horizontal.
    pub gravity: f64,
    /// Start position [m] (at rest, in equilibrium).
    pub x0: f64,
    pub cylinder: CylinderSpec,
    pub fluid: FluidSpec,
    pub valve: ValveSpec,
    pub friction: FrictionSpec,
    pub end_stops: EndStopSpec,
    /// Cylinder, air and valve of the pneumatic plants (scenario/pneumatic.rs).
    pub pneumatic: PneumaticSpec,
    /// Loss of supply pressure during the run (faults.rs); absent = none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub supply_drop: Option<SupplyDropSpec>,
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            kind: PlantKind::Hydraulic,
            m_p: 20.0,
            gravity: 0.0,
            x0: 0.0,
            cylinder: CylinderSpec::default(),
            fluid: FluidSpec::default(),
            valve: ValveSpec::default(),
            friction: FrictionSpec::default(),
            end_stops: EndStopSpec::default(),
            pneumatic: PneumaticSpec::default(),
            supply_drop: None,
        }
    }
}

/// Cylinder geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CylinderSpec {
    /// Cap-side area A1 [m²].
    pub a1: f64,
    /// Rod-side area A2 [m²].
    pub a2: f64,
    /// Effective chamber lengths at x = 0, dead volume included [m].
    pub l10: f64,
    pub l20: f64,
    /// Usable stroke, centred on x = 0 [m].
    pub stroke: f64,
}

impl Default for CylinderSpec {
    fn default() -> Self {
        Self { a1: 4.91e-4, a2: 3.78e-4, l10: 0.12, l20: 0.12, stroke: 0.2 }
    }
}

/// Oil.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidSpec {
    /// Bulk modulus [Pa].
    pub beta: f64,
    /// Entrained-air volume fraction at atmospheric pressure [-].
    pub air_fraction: f64,
    /// Cavitation floor [Pa gauge].
    pub p_cav: f64,
}

impl Default for FluidSpec {
    fn default() -> Self {
        Self { beta: 1.0e9, air_fraction: 0.0, p_cav: -0.95e5 }
    }
}

/// Servo valve and supply.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValveSpec {
    /// Flow gain per land at full opening [m³/(s·√Pa)].
    pub k_v: f64,
    /// Supply pressure [Pa gauge].
    pub p_s: f64,
    /// Tank pressure [Pa gauge].
    pub p_t: f64,
    /// Spool natural frequency [Hz]; 0 for an ideal spool.
    pub spool_bandwidth_hz: f64,
    /// Spool damping ratio [-].
    pub spool_damping: f64,
    /// Orifice regularisation pressure drop [Pa].
    pub dp_reg: f64,
    /// Rod-chamber pressure at t = 0 [Pa gauge].
    pub p2_init: f64,
    /// Valve model (plant/valve/): "four_way" (default), or any kind
    /// registered there (last, so that the keys above keep their order in
    /// messages and dumps).
    pub kind: String,
}

impl Default for ValveSpec {
    fn default() -> Self {
        Self { k_v: 8.9e-8, p_s: 6.895e6, p_t: 0.0, spool_bandwidth_hz: 100.0, spool_damping: 0.7, dp_reg: 1.0e3, p2_init: 3.5e6, kind: AnyValve::KINDS[0].into() }
    }
}

impl ValveSpec {
    /// The truth plant's valve: its kind with this table's parameters, or
    /// None for a kind not registered (plant/valve/mod.rs).
    pub fn valve(&self) -> Option<AnyValve> {
        AnyValve::new(&self.kind, &ValveParams { k_v: self.k_v, dp_reg: self.dp_reg, spool: Spool::from_hz(self.spool_bandwidth_hz, self.spool_damping) })
    }
}

/// Friction on the moving mass (part of F_env).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionSpec {
    /// Viscous coefficient [N·s/m].
    pub viscous: f64,
    /// Coulomb level [N].
    pub coulomb: f64,
    /// tanh smoothing velocity of the Coulomb term [m/s].
    pub coulomb_velocity: f64,
    /// Stribeck breakaway force in excess of `coulomb` at rest [N] (0: none).
    pub stribeck: f64,
    /// Velocity over which the Stribeck excess decays [m/s].
    pub stribeck_velocity: f64,
}

impl Default for FrictionSpec {
    fn default() -> Self {
        Self { viscous: 50.0, coulomb: 20.0, coulomb_velocity: 1e-3, stribeck: 0.0, stribeck_velocity: 0.01 }
    }
}

/// End stops at ±stroke/2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EndStopSpec {
    /// [N/m]
    pub stiffness: f64,
    /// [N·s/m]
    pub damping: f64,
}

impl Default for EndStopSpec {
    fn default() -> Self {
        Self { stiffness: 1.0e8, damping: 1.0e4 }
    }
}

/// A payload attached over [attach, detach).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadSpec {
    /// [kg]
    pub mass: f64,
    /// [s]
    pub attach: f64,
    /// [s]
    pub detach: f64,
}

/// Which way a wall blocks motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallSide {
    /// The wall stands at +x of the tool and blocks extension.
    Above,
    /// The wall stands at −x of the tool and blocks retraction.
    Below,
}

/// A wall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Surface position [m].
    pub position: f64,
    /// [N/m]
    pub stiffness: f64,
    /// [N·s/m]
    #[serde(default)]
    pub damping: f64,
    pub side: WallSide,
}

/// Human operator: the `[human]` table, its `kind` "impedance" or "force"
/// (read kind first, so that an error names the whole key).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum HumanSpec {
    /// Arm impedance tracking an intended motion.
    Impedance(ImpedanceSpec),
    /// Open-loop force profile, piecewise linear.
    Force(ForceProfileSpec),
}

/// `human.kind = "impedance"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpedanceSpec {
    /// Arm stiffness [N/m].
    pub stiffness: f64,
    /// Arm damping [N·s/m].
    pub damping: f64,
    #[serde(default)]
    pub motion: MotionSpec,
}

/// `human.kind = "force"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceProfileSpec {
    /// [s], increasing
    pub times: Vec<f64>,
    /// [N]
    pub forces: Vec<f64>,
}

impl HumanSpec {
    /// Every `human.kind`.
    pub const KINDS: &'static [&'static str] = &["impedance", "force"];
}

impl<'de> Deserialize<'de> for HumanSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        human_kind(d, |k, v| match k {
            "impedance" => nested(v).map(Self::Impedance),
            _ => nested(v).map(Self::Force),
        })
    }
}

/// A `[human]` table read kind first (one or two axes): `kind` is required
/// and one of [`HumanSpec::KINDS`]; `read` deserializes the rest as that kind.
pub(crate) fn human_kind<'de, D: serde::Deserializer<'de>, T>(d: D, read: impl FnOnce(&str, toml::Value) -> Result<T, D::Error>) -> Result<T, D::Error> {
    use serde::de::Error;
    let (kind, v) = tagged(d)?;
    match kind.as_deref() {
        None => Err(D::Error::custom("missing field `kind`")),
        Some(k) if HumanSpec::KINDS.contains(&k) => read(k, v),
        Some(k) => Err(unknown_kind(k, HumanSpec::KINDS)),
    }
}

/// Intended hand motion: offset + ramp + sine (human.rs).
pub type MotionSpec = Motion;


/// One sensor channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelSpec {
    /// White-noise standard deviation [channel unit].
    pub noise_std: f64,
    /// Quantisation step [channel unit].
    pub quantum: f64,
}

impl ChannelSpec {
    /// The reference rig's channels, the defaults of one axis and the arm
    /// (docs/reference_rig.md): an actuator load cell [N], the handle's [N]
    /// and a pressure transducer [Pa].
    pub(crate) const LOAD_CELL: ChannelSpec = ChannelSpec { noise_std: 0.5, quantum: 0.0 };
    pub(crate) const HANDLE_CELL: ChannelSpec = ChannelSpec { noise_std: 0.2, quantum: 0.0 };
    pub(crate) const PRESSURE: ChannelSpec = ChannelSpec { noise_std: 1.0e3, quantum: 0.0 };
}

/// The reference rig's sampling-to-actuation delay, the default [s].
pub(crate) const LOOP_DELAY: f64 = 1.0e-4;

/// Sensors and loop timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Sampling-to-actuation delay [s]; a whole number of plant steps.
    pub loop_delay: f64,
    /// Encoder [m].
    pub x_p: ChannelSpec,
    /// Actuator load cell [N].
    pub f_a: ChannelSpec,
    /// Handle load cell [N].
    pub f_h: ChannelSpec,
    /// Pressure transducers [Pa].
    pub pressure: ChannelSpec,
    /// Injected sensor and timing faults (faults.rs).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fault: Vec<SensorFaultSpec>,
}

impl Default for SensorSpec {
    fn default() -> Self {
        Self {
            loop_delay: LOOP_DELAY,
            x_p: ChannelSpec { noise_std: 0.0, quantum: 1.0e-6 },
            f_a: ChannelSpec::LOAD_CELL,
            f_h: ChannelSpec::HANDLE_CELL,
            pressure: ChannelSpec::PRESSURE,
            fault: Vec::new(),
        }
    }
}

/// Numerics (docs/numerics.md has the measurements behind the defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSpec {
    /// Plant integration step h [s]; controller period and loop delay must
    /// be whole multiples of it.
    pub step: f64,
    /// "rk4" (default), "rk2" (Heun: half the cost, second order) or
    /// "trapezoid" (implicit, for stiff variants).
    pub integrator: IntegratorSpec,
    /// Trace rows per second of simulated time [Hz].
    pub record_rate_hz: f64,
    /// Longest merged step [s] (0 = every step is `step`): between events —
    /// controller ticks, command due times, trace rows — the runner takes up
    /// to this much as one step where the plant's stiffest mode allows it
    /// (runner.rs, docs/numerics.md). A multiple of `step`, at most 64 of them.
    pub max_step: f64,
    /// Largest trace file a run may write [MB = 1e6 B]: rows × columns ×
    /// the largest size of a value in `trace_format`
    /// ([`TraceFormat::bytes_per_value`]). A longer `duration` (or a higher
    /// `record_rate_hz`) is refused when the scenario is read, before
    /// anything runs. `fluidamp run` streams the trace to the file in
    /// chunks; a run that holds its trace whole (the Python API without a
    /// file, scenarios with fault reports) holds 8 B a value, within the
    /// same limit (docs/cli.md, "Memory").
    pub max_trace_mb: f64,
    /// File the trace is written to: "csv" (trace.csv, default) or
    /// "parquet" (trace.parquet).
    pub trace_format: TraceFormat,
}

/// Format of the trace file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TraceFormat {
    #[default]
    Csv,
    Parquet,
}

impl TraceFormat {
    /// Largest size of one value in the file [B]: `%.9g` text (sign, nine
    /// digits, point, three-digit exponent) and its separator; a float64
    /// uncompressed (compression only shrinks it; page headers aside).
    pub fn bytes_per_value(self) -> f64 {
        match self {
            TraceFormat::Csv => 17.0,
            TraceFormat::Parquet => 8.0,
        }
    }

    pub fn file_name(self) -> &'static str {
        match self {
            TraceFormat::Csv => "trace.csv",
            TraceFormat::Parquet => "trace.parquet",
        }
    }
}

/// Plant integrator (integrate.rs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorSpec {
    #[default]
    Rk4,
    Rk2,
    Trapezoid,
}

impl IntegratorSpec {
    pub fn integrator(self) -> Integrator {
        match self {
            IntegratorSpec::Rk4 => Integrator::Rk4,
            IntegratorSpec::Rk2 => Integrator::Rk2,
            IntegratorSpec::Trapezoid => Integrator::Trapezoid,
        }
    }
}

/// The controller's model of a hydraulic cylinder (eq. 5-10) from its
/// schema tables: one axis' `plant` and the arm's `pitch` actuator.
pub(crate) fn cylinder_model(c: &CylinderSpec, fluid: &FluidSpec, valve: &ValveSpec) -> Result<HydraulicModel, fluidamp_core::ParamError> {
    HydraulicModel::new(c.a1, c.a2, c.l10, c.l20, fluid.beta, valve.p_s, valve.p_t, valve.k_v)
}

/// The truth plant of that cylinder (validated tables).
pub(crate) fn cylinder_plant(c: &CylinderSpec, fluid: &FluidSpec, valve: &ValveSpec) -> HydraulicPlant {
    HydraulicPlant {
        a1: c.a1,
        a2: c.a2,
        l10: c.l10,
        l20: c.l20,
        beta: fluid.beta,
        air_fraction: fluid.air_fraction,
        p_s: valve.p_s,
        p_t: valve.p_t,
        p_cav: fluid.p_cav,
        valve: valve.valve().expect("validated"),
        p2_init: valve.p2_init,
    }
}

impl SimSpec {
    /// Plant steps per controller period at `rate_hz` [Hz].
    pub(crate) fn ctrl_every(&self, rate_hz: f64) -> usize {
        ((1.0 / rate_hz) / self.step).round() as usize
    }

    /// Controller period T_s [s] at `rate_hz`: the whole number of plant
    /// steps nearest 1/`rate_hz`.
    pub(crate) fn controller_period(&self, rate_hz: f64) -> f64 {
        self.ctrl_every(rate_hz) as f64 * self.step
    }

    /// Timing and bookkeeping of a run of `duration` [s] from the joint
    /// coordinates `q0`, with a controller at `rate_hz` [Hz] behind
    /// `loop_delay` [s] (one axis and the arm).
    pub(crate) fn run_config<const N: usize>(&self, duration: f64, seed: u64, metric_start: f64, rate_hz: f64, loop_delay: f64, q0: [f64; N]) -> RunConfig<N> {
        let h = self.step;
        RunConfig {
            duration,
            h,
            integrator: self.integrator.integrator(),
            ctrl_every: self.ctrl_every(rate_hz),
            delay_ticks: (loop_delay / h).round() as usize,
            record_every: ((1.0 / self.record_rate_hz) / h).round().max(1.0) as usize,
            seed,
            metric_start,
            q0,
            max_ticks: self.max_ticks(),
        }
    }

    /// The whole `[sim]` table of a run of `duration` [s] whose trace has
    /// `columns` columns: step, record rate, merged steps, trace size.
    pub(crate) fn validate(&self, v: &mut Validator, duration: f64, columns: usize) -> Result<(), ScenarioError> {
        v.pos("sim.step", self.step)?;
        if self.step > 1e-3 {
            return v.err("sim.step", "must be at most 1e-3 s (the hydraulic mode is near 100 Hz)");
        }
        v.pos("sim.record_rate_hz", self.record_rate_hz)?;
        self.validate_max_step(v)?;
        self.validate_trace_size(v, duration, columns)
    }

    /// `max_step`: ≥ 0, and when set a whole number of steps, at most
    /// [`crate::runner::MAX_TICKS`] of them.
    fn validate_max_step(&self, v: &mut Validator) -> Result<(), ScenarioError> {
        let h = self.step;
        v.nonneg("sim.max_step", self.max_step)?;
        if self.max_step > 0.0 {
            v.whole_ticks("sim.max_step", self.max_step, h)?;
            if self.max_step > crate::runner::MAX_TICKS as f64 * h * (1.0 + 1e-9) {
                let n = crate::runner::MAX_TICKS;
                return v.err("sim.max_step", &format!("must be at most {n} plant steps, {} s with sim.step = {} s, got {} s", num(n as f64 * h), num(h), num(self.max_step)));
            }
        }
        Ok(())
    }

    /// Trace rows a run of `duration` records (what the runner reserves).
    pub fn trace_rows(&self, duration: f64) -> f64 {
        let every = ((1.0 / self.record_rate_hz) / self.step).round().max(1.0);
        ((duration / self.step).round() / every).floor() + 2.0
    }

    /// `max_trace_mb` > 0, and the trace file of a run of `duration` with
    /// `columns` columns within it.
    fn validate_trace_size(&self, v: &mut Validator, duration: f64, columns: usize) -> Result<(), ScenarioError> {
        v.pos("sim.max_trace_mb", self.max_trace_mb)?;
        let rows = self.trace_rows(duration);
        let b = self.trace_format.bytes_per_value();
        let mb = rows * columns as f64 * b / 1e6;
        if mb > self.max_trace_mb {
            let size = if mb < 10.0 { format!("{mb:.2}") } else if mb < 1e7 { format!("{mb:.0}") } else { format!("{mb:.3e}") };
            return v.err(
                "duration",
                &format!(
                    "{} s at sim.record_rate_hz = {} Hz writes {rows:.3e} rows x {columns} columns x {b} B to {} = {size} MB, above the limit sim.max_trace_mb = {} MB; shorten `duration`, lower `sim.record_rate_hz`, or raise the limit (--set sim.max_trace_mb=...)",
                    num(duration),
                    num(self.record_rate_hz),
                    self.trace_format.file_name(),
                    num(self.max_trace_mb)
                ),
            );
        }
        Ok(())
    }

    /// `max_step` in plant ticks (1 = no merging).
    pub(crate) fn max_ticks(&self) -> usize {
        if self.max_step > 0.0 { (self.max_step / self.step).round().max(1.0) as usize } else { 1 }
    }
}

/// Default `sim.max_trace_mb` [MB]: about 35 simulated minutes of a
/// one-axis rig at the default 1 kHz record rate into trace.csv, 74 into
/// trace.parquet (docs/cli.md "Memory").
pub const DEFAULT_MAX_TRACE_MB: f64 = 1000.0;

impl Default for SimSpec {
    fn default() -> Self {
        // 0.1 ms with RK4: ≈ 1 nm and 0.1 µm/s from the converged reference
        // solution (tests/sim/fidelity.rs), and a divisor of the 1 ms control
        // period and of the 0.1 ms loop delay.
        Self { step: 1.0e-4, integrator: IntegratorSpec::Rk4, record_rate_hz: 1000.0, max_step: 0.0, max_trace_mb: DEFAULT_MAX_TRACE_MB, trace_format: TraceFormat::Csv }
    }
}

impl ScenarioText for Scenario {
    fn validate(&self, src: &str) -> Result<(), ScenarioError> {
        let mut v = Validator { src };
        v.header(&self.name, self.duration, self.metric_start)?;
        let p = &self.plant;
        v.pos("plant.m_p", p.m_p)?;
        v.finite("plant.gravity", p.gravity)?;
        v.finite("plant.x0", p.x0)?;
        validate_cylinder(&mut v, "plant.cylinder", &p.cylinder)?;
        if p.x0.abs() >= p.stroke() / 2.0 {
            return v.err("plant.x0", "must lie inside the stroke");
        }
        validate_fluid(&mut v, "plant.fluid", &p.fluid)?;
        validate_valve(&mut v, "plant.valve", &p.valve, p.fluid.p_cav)?;
        v.nonneg("plant.friction.viscous", p.friction.viscous)?;
        v.nonneg("plant.friction.coulomb", p.friction.coulomb)?;
        v.pos("plant.friction.coulomb_velocity", p.friction.coulomb_velocity)?;
        v.nonneg("plant.friction.stribeck", p.friction.stribeck)?;
        v.pos("plant.friction.stribeck_velocity", p.friction.stribeck_velocity)?;
        pneumatic::validate(p, &mut v)?;
        v.pos("plant.end_stops.stiffness", p.end_stops.stiffness)?;
        v.nonneg("plant.end_stops.damping", p.end_stops.damping)?;
        v.payloads(&self.payload)?;
        if self.wall.len() > MAX_WALLS {
            return v.err("wall", "at most 4 walls");
        }
        for (i, w) in self.wall.iter().enumerate() {
            v.finite(&format!("wall[{i}].position"), w.position)?;
            v.pos(&format!("wall[{i}].stiffness"), w.stiffness)?;
            v.nonneg(&format!("wall[{i}].damping"), w.damping)?;
            let s = if w.side == WallSide::Above { 1.0 } else { -1.0 };
            if s * (p.x0 - w.position) >= 0.0 {
                return v.err(&format!("wall[{i}].position"), "the tool would start inside the wall");
            }
        }
        match &self.human {
            HumanSpec::Impedance(ImpedanceSpec { stiffness, damping, motion }) => {
                v.pos("human.stiffness", *stiffness)?;
                v.nonneg("human.damping", *damping)?;
                v.motion("human.motion", motion)?;
            }
            HumanSpec::Force(ForceProfileSpec { times, forces }) => {
                v.profile(times, &[("forces", forces)])?;
            }
        }
        self.sim.validate(&mut v, self.duration, crate::trace::layout(&[crate::rig::axis::AXIS]).len())?;
        let s = &self.sensors;
        // Common to every controller: its rate must give a whole number of plant steps.
        v.loop_timing(self.controller.rate_hz(), s.loop_delay, self.sim.step)?;
        v.channels(&[("x_p", &s.x_p), ("f_a", &s.f_a), ("f_h", &s.f_h), ("pressure", &s.pressure)])?;
        if self.plant.supply_drop.is_some() && self.plant.kind != PlantKind::Hydraulic {
            return v.err("plant.supply_drop", "only supported with plant.kind = \"hydraulic\"");
        }
        crate::faults::validate(self, src)?;
        // The controller's settings are validated where they are defined
        // (fluidamp-core config.rs), by building them for this rig.
        self.controller_params_check().map_err(|e| ScenarioError { source_name: src.into(), key: format!("controller.{}", e.field), message: format!("must be {}, got {}", e.requirement, num(e.value)) })?;
        Ok(())
    }
}

impl Scenario {

    /// The scenario's rig, whatever its plant kind, handed to `v` with the
    /// controller's actuator model (as [`Scenario::visit_controller`] picks
    /// it): plant kind → truth plant (with its supply drop), mechanics,
    /// operator and sensors. A new plant adds one arm here.
    pub fn visit_rig<V: RigVisitor>(&self, v: V) -> V::Out {
        let p = &self.plant;
        let (axis, human, sensors) = self.mechanics();
        match p.kind {
            PlantKind::Hydraulic => {
                let actuator = self.hydraulic_plant();
                match p.supply_drop {
                    Some(drop) => v.visit(AxisRig { axis, actuator: SupplyDropPlant { plant: actuator, drop }, human, sensors, p_s: p.valve.p_s }, self.hydraulic_model()),
                    None => v.visit(AxisRig { axis, actuator, human, sensors, p_s: p.valve.p_s }, self.hydraulic_model()),
                }
            }
            PlantKind::HydraulicIdeal => v.visit(AxisRig { axis, actuator: IdealHydraulicPlant { model: self.hydraulic_model() }, human, sensors, p_s: p.valve.p_s }, self.hydraulic_model()),
            // F_a from the chamber pressures, as on the paper's rig (eq. 11).
            PlantKind::Pneumatic => {
                let sensors = Sensors { f_a_from_pressures: Some(self.pressure_force()), ..sensors };
                v.visit(AxisRig { axis, actuator: self.pneumatic_plant(), human, sensors, p_s: p.pneumatic.valve.p_s }, self.pneumatic_model())
            }
            // The model's spring force is not eq. 11 of its pressures (eq. 19):
            // here F_a is read from a load cell on the model's force.
            PlantKind::PneumaticIdeal => v.visit(AxisRig { axis, actuator: self.pneumatic_ideal_plant(), human, sensors, p_s: p.pneumatic.valve.p_s }, self.pneumatic_model()),
        }
    }

    /// Builds and runs the scenario: its rig ([`Scenario::visit_rig`]) under
    /// its controller ([`Scenario::visit_controller`]; a new controller kind
    /// is a file and a line in scenario/controllers/).
    pub fn run(&self) -> RunResult<1> {
        self.run_rows(Rows::Keep)
    }

    /// [`Scenario::run`] with the rows going where `rows` says; a streamed
    /// run of a scenario with injected faults or a `[supervisor]` keeps its
    /// trace whole besides (its fault reports read it).
    pub fn run_rows(&self, rows: Rows) -> RunResult<1> {
        struct Rig<'a, 'b>(&'a Scenario, Rows<'b>);
        impl RigVisitor for Rig<'_, '_> {
            type Out = RunResult<1>;
            fn visit<P: ActuatorPlant + 'static, A: ActuatorModel + Copy + 'static>(self, rig: AxisRig<P>, model: A) -> RunResult<1> {
                self.0.run_with(rig, model, self.1)
            }
        }
        let rows = rows.keeping(self.has_fault_reports());
        self.visit_rig(Rig(self, rows))
    }

    /// Whether a run can have fault reports: faults injected or a supervisor.
    fn has_fault_reports(&self) -> bool {
        self.supervisor.is_some() || !self.sensors.fault.is_empty() || self.plant.supply_drop.is_some()
    }

    /// The summary of a run of this scenario.
    pub fn summary(&self, r: &RunResult<1>) -> Summary {
        let controller = self.controller.kind();
        let plant = serde_json::to_value(self.plant.kind).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
        let spool = match self.plant.kind {
            PlantKind::Pneumatic | PlantKind::PneumaticIdeal => 0.0,
            _ => self.plant.valve.spool_bandwidth_hz,
        };
        let info = RigInfo {
            scenario: self.name.clone(),
            controller: controller.into(),
            plants: [plant],
            spool_bandwidth_hz: [spool],
            axes: [crate::rig::axis::AXIS],
            metric_start: self.metric_start,
        };
        let mut s = Summary::of(&info, r);
        s.faults = crate::faults::scenario_report(self, &r.trace);
        s
    }

    /// What the supervisor's load-cell check needs of the cylinder: its
    /// areas A1, A2 [m²] and the pressure its chamber pressures are measured
    /// from [Pa] (gauge: 0; a pneumatic rig's absolute ones: p_atm).
    pub fn force_check_geometry(&self) -> (f64, f64, f64) {
        if self.plant.kind.is_pneumatic() {
            let n = &self.plant.pneumatic;
            (n.a1, n.a2, n.p_atm)
        } else {
            (self.plant.cylinder.a1, self.plant.cylinder.a2, 0.0)
        }
    }

    /// The controller's model of the hydraulic actuator (eq. 5-10).
    pub(crate) fn hydraulic_model(&self) -> HydraulicModel {
        let p = &self.plant;
        cylinder_model(&p.cylinder, &p.fluid, &p.valve).expect("validated")
    }

    /// The hydraulic truth plant.
    pub(crate) fn hydraulic_plant(&self) -> HydraulicPlant {
        let p = &self.plant;
        cylinder_plant(&p.cylinder, &p.fluid, &p.valve)
    }

    /// Controller period T_s [s].
    pub fn controller_period(&self) -> f64 {
        self.sim.controller_period(self.controller.rate_hz())
    }

    /// Timing and bookkeeping of the run.
    pub(crate) fn run_config(&self) -> RunConfig<1> {
        self.sim.run_config(self.duration, self.seed, self.metric_start, self.controller.rate_hz(), self.sensors.loop_delay, [self.plant.x0])
    }

    /// Builds the scenario's controller on the actuator model `model` and runs it on `rig`.
    fn run_with<P: ActuatorPlant, A: ActuatorModel + Copy + 'static>(&self, rig: AxisRig<P>, model: A, rows: Rows) -> RunResult<1> {
        struct Run<'a, 'b, P> {
            sc: &'a Scenario,
            rig: AxisRig<P>,
            cfg: RunConfig<1>,
            rows: Rows<'b>,
        }
        impl<P: ActuatorPlant> ControllerVisitor for Run<'_, '_, P> {
            type Out = RunResult<1>;
            fn visit<C: Reenable + 'static>(self, ctrl: C) -> RunResult<1> {
                crate::faults::run_supervisable(self.sc, self.rig, ctrl, &self.cfg, self.rows)
            }
        }
        self.controller_with(model, self.controller_period(), Run { sc: self, rig, cfg: self.run_config(), rows })
    }

    /// The scenario's controller (its `[controller]` table on the actuator
    /// model of its plant kind, period T_s = [`Scenario::controller_period`]),
    /// handed to `v`; without the `[supervisor]`, which
    /// [`crate::faults::run_supervisable`] adds.
    pub fn visit_controller<V: ControllerVisitor>(&self, v: V) -> V::Out {
        let ts = self.controller_period();
        if self.plant.kind.is_pneumatic() {
            self.controller_with(self.pneumatic_model(), ts, v)
        } else {
            self.controller_with(self.hydraulic_model(), ts, v)
        }
    }

    /// The controller for the actuator model `model` at period `ts`, handed to `v`.
    pub(crate) fn controller_with<A: ActuatorModel + Copy + 'static, V: ControllerVisitor>(&self, model: A, ts: f64, v: V) -> V::Out {
        self.controller.visit(model, self.plant.m_p, &self.rig_valve(), ts, v).expect("validated")
    }

    /// The figures of the rig a controller design rests on (docs/theory.md
    /// §4.4): the fluid spring's stiffness K at the start [N/m], the moving
    /// mass [kg], the controller's valve model (horizon H [s], plan length,
    /// overdrive) and Π = M/(K H²), for the coordination controller; the
    /// end stops' positions [m].
    pub fn facts(&self) -> serde_json::Value {
        let ts = self.controller_period();
        let (x0, m_p) = (self.plant.x0, self.plant.m_p);
        let s = Sensed { x_p: x0, f_a: 0.0, f_h: 0.0, p1: f64::NAN, p2: f64::NAN, p_s: f64::NAN };
        let k = match self.plant.kind {
            PlantKind::Pneumatic | PlantKind::PneumaticIdeal => {
                let (p1, p2) = self.pneumatic_initial_pressures();
                ActuatorModel::stiffness(&self.pneumatic_model(), &Sensed { p1, p2, ..s })
            }
            _ => ActuatorModel::stiffness(&self.hydraulic_model(), &s),
        };
        let half = self.plant.stroke() / 2.0;
        let mut out = serde_json::json!({ "stiffness_n_per_m": k, "moving_mass_kg": m_p, "controller_period_s": ts, "end_stops_m": [-half, half] });
        if let ControllerSpec::Coordination(c) = &self.controller {
            if let Ok(vm) = c.valve_model.build(&self.rig_valve(), ts) {
                let h = vm.horizon;
                out["horizon_s"] = h.into();
                out["plan_periods"] = vm.plan_periods.into();
                out["horizon_periods"] = vm.horizon_periods.into();
                out["overdrive"] = vm.overdrive().into();
                out["pi"] = (m_p / (k * h * h)).into();
            }
        }
        out
    }

    /// What the rig says about its valve and loop: the defaults of the
    /// controller's valve model.
    pub fn rig_valve(&self) -> RigValve {
        let (hz, zeta) = match self.plant.kind {
            PlantKind::Pneumatic | PlantKind::PneumaticIdeal => (self.plant.pneumatic.valve.spool_bandwidth_hz, self.plant.pneumatic.valve.spool_damping),
            _ => (self.plant.valve.spool_bandwidth_hz, self.plant.valve.spool_damping),
        };
        RigValve { spool_bandwidth_hz: hz, spool_damping: zeta, loop_delay: self.sensors.loop_delay }
    }

    /// Builds the controller for this rig (and drops it): the scenario's
    /// check of its `[controller]` table.
    fn controller_params_check(&self) -> Result<(), fluidamp_core::ParamError> {
        struct Discard;
        impl ControllerVisitor for Discard {
            type Out = ();
            fn visit<C: Reenable + 'static>(self, _ctrl: C) {}
        }
        let (ts, rv, m_p) = (self.controller_period(), self.rig_valve(), self.plant.m_p);
        if self.plant.kind.is_pneumatic() {
            self.controller.visit(self.pneumatic_model(), m_p, &rv, ts, Discard)
        } else {
            self.controller.visit(self.hydraulic_model(), m_p, &rv, ts, Discard)
        }
    }

    /// The axis mechanics, the operator and the sensors: everything but the actuator.
    pub(crate) fn mechanics(&self) -> (Axis, Human, Sensors) {
        let p = &self.plant;
        let half = p.stroke() / 2.0;
        let mut walls = [None; MAX_WALLS];
        for (slot, w) in walls.iter_mut().zip(&self.wall) {
            let side = if w.side == WallSide::Above { 1.0 } else { -1.0 };
            *slot = Some(Wall { position: w.position, side, stiffness: w.stiffness, damping: w.damping });
        }
        let mut payloads = [None; MAX_PAYLOADS];
        for (slot, pl) in payloads.iter_mut().zip(&self.payload) {
            *slot = Some(Payload { mass: pl.mass, attach: pl.attach, detach: pl.detach });
        }
        let axis = Axis {
            m_p: p.m_p,
            gravity: p.gravity,
            viscous: p.friction.viscous,
            coulomb: p.friction.coulomb,
            coulomb_v: p.friction.coulomb_velocity,
            stribeck: p.friction.stribeck,
            stribeck_v: p.friction.stribeck_velocity,
            x_min: -half,
            x_max: half,
            stop_stiffness: p.end_stops.stiffness,
            stop_damping: p.end_stops.damping,
            walls,
            payloads,
        };
        let human = match &self.human {
            HumanSpec::Impedance(ImpedanceSpec { stiffness, damping, motion: m }) => Human::Impedance {
                stiffness: *stiffness,
                damping: *damping,
                preload: 0.0,
                motion: *m,
            },
            HumanSpec::Force(ForceProfileSpec { times, forces }) => {
                let mut ts = [0.0; MAX_PROFILE];
                let mut fs = [0.0; MAX_PROFILE];
                ts[..times.len()].copy_from_slice(times);
                fs[..forces.len()].copy_from_slice(forces);
                Human::Force { times: ts, forces: fs, n: times.len() }
            }
        };
        let ch = |c: &ChannelSpec| Channel { noise_std: c.noise_std, quantum: c.quantum };
        let sensors = Sensors { x_p: ch(&self.sensors.x_p), f_a: ch(&self.sensors.f_a), f_h: ch(&self.sensors.f_h), pressure: ch(&self.sensors.pressure), f_a_from_pressures: None };
        (axis, human, sensors)
    }
}

/// Checks of a cylinder table under `k` (shared with arm/scenario.rs).
pub(crate) fn validate_cylinder(v: &mut Validator, k: &str, c: &CylinderSpec) -> Result<(), ScenarioError> {
    v.pos(&format!("{k}.a1"), c.a1)?;
    v.pos(&format!("{k}.a2"), c.a2)?;
    v.pos(&format!("{k}.l10"), c.l10)?;
    v.pos(&format!("{k}.l20"), c.l20)?;
    v.pos(&format!("{k}.stroke"), c.stroke)?;
    if c.stroke / 2.0 >= c.l10.min(c.l20) {
        return v.err(&format!("{k}.stroke"), "half the stroke must be shorter than l10 and l20 (the chambers would vanish)");
    }
    Ok(())
}

/// Checks of an oil table under `k`.
pub(crate) fn validate_fluid(v: &mut Validator, k: &str, f: &FluidSpec) -> Result<(), ScenarioError> {
    v.pos(&format!("{k}.beta"), f.beta)?;
    v.range(&format!("{k}.air_fraction"), f.air_fraction, 0.0, 0.5)?;
    v.finite(&format!("{k}.p_cav"), f.p_cav)
}

/// Checks of a servo-valve table under `k`; `p_cav` bounds the initial pressure.
pub(crate) fn validate_valve(v: &mut Validator, k: &str, vs: &ValveSpec, p_cav: f64) -> Result<(), ScenarioError> {
    if vs.valve().is_none() {
        return v.err(&format!("{k}.kind"), &format!("must be one of {}, got {:?}", AnyValve::KINDS.join(", "), vs.kind));
    }
    v.pos(&format!("{k}.k_v"), vs.k_v)?;
    v.pos(&format!("{k}.p_s"), vs.p_s)?;
    v.nonneg(&format!("{k}.p_t"), vs.p_t)?;
    if vs.p_t >= vs.p_s {
        return v.err(&format!("{k}.p_t"), &format!("must be below {k}.p_s"));
    }
    v.nonneg(&format!("{k}.spool_bandwidth_hz"), vs.spool_bandwidth_hz)?;
    v.pos(&format!("{k}.spool_damping"), vs.spool_damping)?;
    v.pos(&format!("{k}.dp_reg"), vs.dp_reg)?;
    v.range(&format!("{k}.p2_init"), vs.p2_init, p_cav, vs.p_s)
}

/// What every scenario schema (one axis here, the arm in arm/scenario.rs)
/// shares: parsing from TOML or JSON with errors that name the key, its own
/// validation, and the round trip to JSON with every default filled in.
pub trait ScenarioText: Sized + serde::Serialize + serde::de::DeserializeOwned {
    /// Checks every value; the first error names its key in `src`.
    fn validate(&self, src: &str) -> Result<(), ScenarioError>;

    /// Parses TOML text; `source_name` (a path) goes into every error.
    fn from_toml(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let s: Self = from_toml_text(text, source_name)?;
        s.validate(source_name)?;
        Ok(s)
    }

    /// Parses JSON text (what the Python API sends after overrides).
    fn from_json(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let s: Self = from_json_text(text, source_name)?;
        s.validate(source_name)?;
        Ok(s)
    }

    /// The scenario with every default filled in, as JSON.
    fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a scenario always serialises")
    }
}

/// Deserialises TOML text into a scenario type, errors naming the key path
/// (validation is the caller's).
pub(crate) fn from_toml_text<T: serde::de::DeserializeOwned>(text: &str, source_name: &str) -> Result<T, ScenarioError> {
    let de = toml::Deserializer::parse(text).map_err(|e| ScenarioError {
        source_name: source_name.into(),
        key: String::from("<file>"),
        message: e.to_string().trim().to_string(),
    })?;
    serde_path_to_error::deserialize(de).map_err(|e| path_error(source_name, e))
}

/// The same for JSON text.
pub(crate) fn from_json_text<T: serde::de::DeserializeOwned>(text: &str, source_name: &str) -> Result<T, ScenarioError> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| path_error(source_name, e))
}

/// Marks the inner key path in the message of an error raised inside a
/// table that is deserialized in two steps (a tagged table: its `kind`
/// first, then the table of that kind), which serde's path tracking does
/// not see into ([`nested_error`], [`path_error`]).
const NESTED: char = '\u{1}';

/// The error of a table deserialized on its own, at `path` inside it,
/// carried out so that [`path_error`] names the whole key.
pub(crate) fn nested_error<E: serde::de::Error>(path: &str, message: &str) -> E {
    // One line: the message's first that says something.
    let line = message.lines().map(str::trim).find(|l| !l.is_empty()).unwrap_or("");
    E::custom(format!("{NESTED}{path}{NESTED}{line}"))
}

/// Deserializes a table value on its own, keeping the key path of its errors
/// (a `toml::Value` holds every number a file can, non-finite ones included).
pub(crate) fn nested<T: serde::de::DeserializeOwned, E: serde::de::Error>(v: toml::Value) -> Result<T, E> {
    serde_path_to_error::deserialize(v).map_err(|e| nested_error(&e.path().to_string(), &e.into_inner().to_string()))
}

/// A tagged table read kind first: its `kind` (None where left out) and the
/// rest of it, for [`nested`] to deserialize as the table of that kind.
pub(crate) fn tagged<'de, D: serde::Deserializer<'de>>(d: D) -> Result<(Option<String>, toml::Value), D::Error> {
    use serde::de::{Deserialize, Error};
    let mut v = toml::Value::deserialize(d)?;
    let Some(table) = v.as_table_mut() else {
        return Err(D::Error::custom("must be a table"));
    };
    let kind = match table.remove("kind") {
        None => None,
        Some(toml::Value::String(k)) => Some(k),
        Some(other) => return Err(nested_error("kind", &format!("must be a string, got {other}"))),
    };
    Ok((kind, v))
}

/// The error of a `kind` that is none of `kinds`, worded as serde words it.
pub(crate) fn unknown_kind<E: serde::de::Error>(kind: &str, kinds: &[&str]) -> E {
    let list = |k: &[&str]| k.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>();
    let expected = match kinds {
        [a, b] => format!("`{a}` or `{b}`"),
        _ => format!("one of {}", list(kinds).join(", ")),
    };
    nested_error("kind", &format!("unknown variant `{kind}`, expected {expected}"))
}

/// A serde path error as a [`ScenarioError`] naming the key.
fn path_error<E: std::fmt::Display>(src: &str, e: serde_path_to_error::Error<E>) -> ScenarioError {
    let mut path = e.path().to_string();
    let inner = e.into_inner().to_string();
    // toml appends the offending line; keep the first line of its message.
    let mut message = inner.lines().find(|l| !l.trim().is_empty()).unwrap_or("").trim().to_string();
    if message.starts_with("TOML parse error") {
        message = inner.lines().last().unwrap_or("").trim().to_string();
    }
    if let Some((sub, m)) = message.strip_prefix(NESTED).and_then(|r| r.split_once(NESTED)) {
        path = match (path.as_str(), sub) {
            (".", s) => s.to_string(),
            (p, ".") => p.to_string(),
            (p, s) => format!("{p}.{s}"),
        };
        message = m.to_string();
    }
    ScenarioError { source_name: src.into(), key: if path == "." { String::from("<top level>") } else { path }, message }
}

/// A number as a message shows it: Rust's shortest form, in exponent
/// notation outside [1e-4, 1e7) (`1e9`, not `1000000000`; `2.2e-308`, not
/// 300 digits).
pub(crate) fn num(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-4..1e7).contains(&x.abs()) { format!("{x:e}") } else { format!("{x}") }
}

/// Range checks that name the key (shared with arm/scenario.rs).
pub(crate) struct Validator<'a> {
    pub(crate) src: &'a str,
}

impl Validator<'_> {
    pub(crate) fn err<T>(&mut self, key: &str, message: &str) -> Result<T, ScenarioError> {
        Err(ScenarioError { source_name: self.src.into(), key: key.into(), message: message.into() })
    }
    pub(crate) fn finite(&mut self, key: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() { Ok(()) } else { self.err(key, &format!("must be a finite number, got {}", num(x))) }
    }
    pub(crate) fn pos(&mut self, key: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() && x > 0.0 { Ok(()) } else { self.err(key, &format!("must be > 0, got {}", num(x))) }
    }
    pub(crate) fn nonneg(&mut self, key: &str, x: f64) -> Result<(), ScenarioError> {
        if x.is_finite() && x >= 0.0 { Ok(()) } else { self.err(key, &format!("must be >= 0, got {}", num(x))) }
    }
    /// A scenario name is the folder `<out>/<name>/` its results go to.
    pub(crate) fn name(&mut self, key: &str, s: &str) -> Result<(), ScenarioError> {
        let ok = (1..=100).contains(&s.len()) && !s.starts_with('.') && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"_.-".contains(&b));
        if ok { Ok(()) } else { self.err(key, &format!("must be 1 to 100 of the characters A-Z a-z 0-9 _ . - and not start with . (it names the folder <out>/<name>), got {s:?}")) }
    }
    pub(crate) fn range(&mut self, key: &str, x: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
        if x.is_finite() && x >= lo && x <= hi { Ok(()) } else { self.err(key, &format!("must be in [{}, {}], got {}", num(lo), num(hi), num(x))) }
    }
    pub(crate) fn whole_ticks(&mut self, key: &str, period: f64, h: f64) -> Result<(), ScenarioError> {
        let n = period / h;
        if (n - n.round()).abs() > 1e-6 * n.max(1.0) {
            return self.err(key, &format!("{} s is not a whole number of plant steps sim.step = {} s", num(period), num(h)));
        }
        Ok(())
    }

    /// The keys every scenario starts with.
    pub(crate) fn header(&mut self, name: &str, duration: f64, metric_start: f64) -> Result<(), ScenarioError> {
        self.name("name", name)?;
        self.pos("duration", duration)?;
        self.nonneg("metric_start", metric_start)
    }

    /// `[[payload]]`: at most [`MAX_PAYLOADS`], each a mass attached before it is detached.
    pub(crate) fn payloads(&mut self, payload: &[PayloadSpec]) -> Result<(), ScenarioError> {
        if payload.len() > MAX_PAYLOADS {
            return self.err("payload", "at most 4 payloads");
        }
        for (i, pl) in payload.iter().enumerate() {
            self.pos(&format!("payload[{i}].mass"), pl.mass)?;
            self.nonneg(&format!("payload[{i}].attach"), pl.attach)?;
            if !(pl.detach > pl.attach) {
                return self.err(&format!("payload[{i}].detach"), "must be after attach");
            }
        }
        Ok(())
    }

    /// An operator's reference motion under `key`.
    pub(crate) fn motion(&mut self, key: &str, m: &Motion) -> Result<(), ScenarioError> {
        for (f, x) in [
            ("offset", m.offset),
            ("ramp_delta", m.ramp_delta),
            ("ramp_start", m.ramp_start),
            ("ramp_end", m.ramp_end),
            ("amplitude", m.amplitude),
            ("frequency_hz", m.frequency_hz),
            ("sine_start", m.sine_start),
        ] {
            self.finite(&format!("{key}.{f}"), x)?;
        }
        if m.ramp_delta != 0.0 && !(m.ramp_end > m.ramp_start) {
            return self.err(&format!("{key}.ramp_end"), "must be after ramp_start");
        }
        Ok(())
    }

    /// A force profile: `human.times`, strictly increasing, 1 to
    /// [`MAX_PROFILE`] points, and as many finite values in each named list.
    pub(crate) fn profile(&mut self, times: &[f64], values: &[(&str, &[f64])]) -> Result<(), ScenarioError> {
        if times.is_empty() || times.len() > MAX_PROFILE || values.iter().any(|(_, f)| f.len() != times.len()) {
            let mut all = vec!["times"];
            all.extend(values.iter().map(|(n, _)| *n));
            let (last, rest) = all.split_last().expect("times is in it");
            return self.err("human.times", &format!("{} and {last} need the same length, 1 to {MAX_PROFILE} points", rest.join(", ")));
        }
        if times.windows(2).any(|w| !(w[1] > w[0])) {
            return self.err("human.times", "must be strictly increasing");
        }
        for (n, f) in values {
            for (i, x) in f.iter().enumerate() {
                self.finite(&format!("human.{n}[{i}]"), *x)?;
            }
        }
        Ok(())
    }

    /// The controller's rate and the loop delay, each a whole number of plant steps `h`.
    pub(crate) fn loop_timing(&mut self, rate_hz: f64, loop_delay: f64, h: f64) -> Result<(), ScenarioError> {
        // The core's bounds first (one definition), then the plant steps.
        if let Err(e) = fluidamp_core::config::check_rate(rate_hz) {
            return self.err("controller.rate_hz", &format!("must be {}, got {}", e.requirement, num(rate_hz)));
        }
        self.whole_ticks("controller.rate_hz", 1.0 / rate_hz, h)?;
        self.nonneg("sensors.loop_delay", loop_delay)?;
        self.whole_ticks("sensors.loop_delay", loop_delay, h)
    }

    /// Sensor channels `sensors.<name>`: noise and quantum ≥ 0.
    pub(crate) fn channels(&mut self, channels: &[(&str, &ChannelSpec)]) -> Result<(), ScenarioError> {
        for (k, c) in channels {
            self.nonneg(&format!("sensors.{k}.noise_std"), c.noise_std)?;
            self.nonneg(&format!("sensors.{k}.quantum"), c.quantum)?;
        }
        Ok(())
    }
}

/// A scenario of any rig: the one-axis schema (a `[plant]` table) or the
/// polar arm's (an `[arm]` table, arm/scenario.rs). The rig kind is told by
/// that table; both run on the one runner and give the one [`Summary`].
#[derive(Debug, Clone)]
pub enum RigScenario {
    Axis(Scenario),
    Arm(crate::arm::ArmScenario),
}

impl RigScenario {
    /// Parses TOML text; `source_name` (a path) goes into every error.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        if crate::arm::is_arm_scenario(text) {
            Ok(Self::Arm(crate::arm::ArmScenario::from_toml(text, source_name)?))
        } else {
            Ok(Self::Axis(Scenario::from_toml(text, source_name)?))
        }
    }

    /// Parses JSON text (what the Python API sends after overrides).
    pub fn from_json(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        if crate::arm::is_arm_scenario(text) {
            Ok(Self::Arm(crate::arm::ArmScenario::from_json(text, source_name)?))
        } else {
            Ok(Self::Axis(Scenario::from_json(text, source_name)?))
        }
    }

    /// The scenario with every default filled in, as JSON.
    pub fn to_json(&self) -> String {
        match self {
            Self::Axis(s) => s.to_json(),
            Self::Arm(s) => s.to_json(),
        }
    }

    /// Name, duration and the `[sim]` table.
    pub fn name(&self) -> &str {
        match self {
            Self::Axis(s) => &s.name,
            Self::Arm(s) => &s.name,
        }
    }

    pub fn sim(&self) -> &SimSpec {
        match self {
            Self::Axis(s) => &s.sim,
            Self::Arm(s) => &s.sim,
        }
    }

    /// Runs it as if started at stop-request count `count`
    /// ([`crate::interrupt`]): the trace and the summary, or None when a stop
    /// was requested since (the run ended early; no summary is computed).
    pub fn run_unless_stopped(&self, count: u64) -> Option<(crate::trace::Trace, Summary)> {
        self.run_rows_unless_stopped(count, Rows::Keep)
    }

    /// [`RigScenario::run_unless_stopped`] with the rows going where `rows`
    /// says (streamed: the trace returned holds the rows kept, if any, and
    /// the columns' names and units).
    pub fn run_rows_unless_stopped(&self, count: u64, rows: Rows) -> Option<(crate::trace::Trace, Summary)> {
        fn done<const N: usize>(r: RunResult<N>, summary: impl FnOnce(&RunResult<N>) -> Summary) -> Option<(crate::trace::Trace, Summary)> {
            if crate::interrupt::Watch::start().stopped() {
                return None;
            }
            let s = summary(&r);
            Some((r.trace, s))
        }
        crate::interrupt::with_count(count, || match self {
            Self::Axis(s) => done(s.run_rows(rows), |r| s.summary(r)),
            Self::Arm(s) => done(s.run_rows(rows), |r| s.summary(r)),
        })
    }

    /// Runs it: the trace and the summary.
    pub fn run(&self) -> (crate::trace::Trace, Summary) {
        match self {
            Self::Axis(s) => {
                let r = s.run();
                let sum = s.summary(&r);
                (r.trace, sum)
            }
            Self::Arm(s) => {
                let r = s.run();
                let sum = s.summary(&r);
                (r.trace, sum)
            }
        }
    }
}

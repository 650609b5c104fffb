//! Scenario files of the 2-DOF rig: TOML (or JSON) → validated parameters →
//! an [`ArmRig`] and its controller: a `CoordinationN<PolarArm,
//! HydraulicDrive, 2>`, or the force-tracking baseline per actuator
//! ([`PerActuator`]).
//!
//! A file is a 2-DOF scenario when it has an `[arm]` table
//! ([`is_arm_scenario`]); the 1-DOF loader (scenario.rs) rejects it by that
//! unknown key. Every table rejects unknown keys, every value is checked,
//! and every error names the source and the key path (`pitch.valve.k_v`),
//! as in scenario.rs (whose `ScenarioError` this returns). SI units
//! throughout: angles in rad, joint-space quantities of the pitch joint in
//! N·m, N·m·s/rad, kg·m², of the reach joint in N, N·s/m, kg; actuator
//! quantities in their own (linear) coordinates. Omitted keys take the
//! reference rig's values (arm.rs tests, docs/reference_rig.md); the shipped scenarios
//! write everything out. The 1-DOF tables reused here (`[pitch.cylinder]`,
//! `[pitch.fluid]`, `[*.valve]`, `[sim]`, `[[payload]]`, sensor channels,
//! motions) take scenario.rs's defaults for omitted keys.

use crate::controller::{Coupled, PerActuator, RigController};
use crate::faults::{ArmChannel, FaultColumns, InjectedRig, Injection, OperatedRig, SensorFaultSpec, SupervisorSpec, SupplyDropPlant, SupplyDropSpec};
use crate::rig::polar::ARM_AXES;
use crate::rig::{ArmRig, ArmSensors, TaskWall, MAX_TASK_WALLS};
use crate::runner::{run_rows, Rows, RunConfig, RunResult};
use crate::summary::{RigInfo, Summary};
use crate::human::{Human, Motion, MAX_PROFILE};
use crate::mechanics::{Axis, Payload, MAX_PAYLOADS, MAX_WALLS};
use crate::plant::{ActuatorPlant, HydraulicMotorPlant, HydraulicPlant, IdealHydraulicPlant, IdealMotorPlant};
use crate::scenario::{cylinder_model, cylinder_plant, validate_cylinder, LOOP_DELAY, ScenarioText, validate_fluid, validate_valve, ChannelSpec, CylinderSpec, FluidSpec, PayloadSpec, ScenarioError, SimSpec, Validator, ValveSpec};
use crate::sensors::{Channel, Sensors};
use fluidamp_core::actuator::{ActuatorModel, Sensed};
use fluidamp_core::arm::{Mechanism, PolarArm};
use fluidamp_core::config::{AxisConfig, ForceTrackingConfig, JointStops, RigValve};
use fluidamp_core::control::{CoordinationN, CoordinationNParams, ForceTracking, SupervisedN, SupervisorParams};
use fluidamp_core::linalg::{quad_form, solve};
use fluidamp_core::motor::{HydraulicDrive, HydraulicMotorModel};
use serde::{Deserialize, Serialize};

/// A 2-DOF scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmScenario {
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
    #[serde(default = "crate::scenario::default_metric_start")]
    pub metric_start: f64,
    /// The polar arm: geometry, inertias, joints, start (the 2-DOF marker).
    pub arm: ArmSpec,
    /// Pitch actuator: a cylinder acting through the linkage L(θ).
    #[serde(default)]
    pub pitch: PitchSpec,
    /// Reach actuator: a hydraulic motor driving the rack through a pinion.
    #[serde(default)]
    pub reach: ReachSpec,
    pub human: ArmHumanSpec,
    pub controller: ArmControllerSpec,
    #[serde(default)]
    pub sensors: ArmSensorSpec,
    #[serde(default)]
    pub sim: SimSpec,
    /// Point payloads at the handle, attached and detached during the run.
    #[serde(default)]
    pub payload: Vec<PayloadSpec>,
    /// Task-space walls (half-planes at the handle).
    #[serde(default)]
    pub wall: Vec<TaskWallSpec>,
    /// Fault supervision of every axis' readings (faults.rs, docs/scenarios.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supervisor: Option<ArmSupervisorSpec>,
    /// The supply both actuators share falls (faults.rs; truth plants only):
    /// each valve's supply from its own `p_s`, the supply sensor from the pitch valve's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supply_drop: Option<SupplyDropSpec>,
}

/// `[supervisor]` of the arm: `[supervisor.pitch]` and `[supervisor.reach]`,
/// each with the one-axis `[supervisor]` table's keys for that axis'
/// readings: its joint encoder (rad for the pitch, m for the reach) as
/// `x_p`, its actuator's load cell as `f_a`, the handle load cell's
/// component along it as `f_h`, its actuator's chamber pressures, the
/// supply; the stuck-encoder residual in the actuator's own coordinate [m].
/// A fault on either axis closes both valves, each at its own `u_safe`.
/// The operator's re-enable and the ρ ramp are the rig's: `reenable_at`,
/// `ramp_time` and `rho_start` must be the same in both tables.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSupervisorSpec {
    pub pitch: SupervisorSpec,
    pub reach: SupervisorSpec,
}

impl ArmSupervisorSpec {
    /// The axes' tables with their key paths.
    fn axes(&self) -> [(&'static str, &SupervisorSpec); 2] {
        [("supervisor.pitch", &self.pitch), ("supervisor.reach", &self.reach)]
    }
}

/// The polar arm of fluidamp-core arm.rs, q = (θ, r).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSpec {
    /// Boom inertia about the pitch pivot [kg·m²].
    pub i_b: f64,
    /// Boom mass [kg] and pivot-to-centre-of-mass distance [m].
    pub m_b: f64,
    pub l_b: f64,
    /// Carriage + handle mass, lumped at the handle [kg].
    pub m_r: f64,
    /// Carriage inertia about the handle point [kg·m²].
    pub i_r: f64,
    /// Offset of the reach axis from the pivot, normal to the boom [m].
    pub d: f64,
    /// Cylinder rod-end distance along the boom [m].
    pub a: f64,
    /// Cylinder ground anchor relative to the pivot, x forward and y up [m].
    pub g_x: f64,
    pub g_y: f64,
    /// Cylinder length at mid stroke, x_a1 = L(θ) − l_mid [m].
    pub l_mid: f64,
    /// Reach at mid stroke of the rack, x_a2 = r − r_mid [m].
    pub r_mid: f64,
    /// Gravity along −y [m/s²] (9.81, or 0).
    pub gravity: f64,
    /// Start configuration, at rest in equilibrium: θ0 [rad], r0 [m].
    pub theta0: f64,
    pub r0: f64,
    /// Hold a joint fixed (q̇ = q̈ = 0; the constraint torque is environment).
    pub lock_pitch: bool,
    pub lock_reach: bool,
    /// Pitch joint [rad, N·m]: range 40°-90° by default.
    pub pitch_joint: JointSpec,
    /// Reach joint [m, N]: r_mid ± 0.2 m by default.
    pub reach_joint: JointSpec,
}

impl Default for ArmSpec {
    fn default() -> Self {
        Self {
            i_b: 1.2,
            m_b: 10.0,
            l_b: 0.35,
            m_r: 12.0,
            i_r: 0.05,
            d: 0.05,
            a: 0.3,
            g_x: 0.25,
            g_y: -0.2,
            l_mid: 0.476,
            r_mid: 0.6,
            gravity: 9.81,
            theta0: 65f64.to_radians(),
            r0: 0.6,
            lock_pitch: false,
            lock_reach: false,
            // The 1-DOF cylinder's 50 N·s/m and 20 N through a ≈ 0.2 m moment arm.
            pitch_joint: JointSpec {
                min: 40f64.to_radians(),
                max: 90f64.to_radians(),
                stop_stiffness: 4.0e6,
                stop_damping: 4.0e2,
                viscous: 2.0,
                coulomb: 4.0,
                coulomb_velocity: 5.0e-3,
                stribeck: 0.0,
                stribeck_velocity: 0.05,
            },
            reach_joint: JointSpec {
                min: 0.4,
                max: 0.8,
                stop_stiffness: 1.0e8,
                stop_damping: 1.0e4,
                viscous: 50.0,
                coulomb: 20.0,
                coulomb_velocity: 1.0e-3,
                stribeck: 0.0,
                stribeck_velocity: 0.01,
            },
        }
    }
}

/// One joint: range, end stops, friction. Units: rad and N·m (pitch), m and N (reach).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Range [rad or m]; end stops act outside it.
    pub min: f64,
    pub max: f64,
    /// End-stop stiffness [N·m/rad or N/m] and damping [N·m·s/rad or N·s/m].
    pub stop_stiffness: f64,
    pub stop_damping: f64,
    /// Viscous friction [N·m·s/rad or N·s/m].
    pub viscous: f64,
    /// Coulomb friction level [N·m or N] and its tanh smoothing velocity [rad/s or m/s].
    pub coulomb: f64,
    pub coulomb_velocity: f64,
    /// Stribeck breakaway excess at rest [N·m or N] (0: none) and its decay velocity [rad/s or m/s].
    #[serde(default)]
    pub stribeck: f64,
    #[serde(default = "default_stribeck_velocity")]
    pub stribeck_velocity: f64,
}

fn default_stribeck_velocity() -> f64 {
    0.01
}

/// Which pitch-actuator plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PitchKind {
    /// Truth cylinder: chamber pressures, orifice valve, spool (plant/hydraulic.rs).
    #[default]
    Hydraulic,
    /// The controller's cylinder model, lossless (plant/ideal.rs).
    HydraulicIdeal,
}

/// The pitch cylinder, in its own coordinate x_a1 = L(θ) − l_mid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PitchSpec {
    pub kind: PitchKind,
    /// The 1-DOF reference cylinder by default (bore 25 mm, rod 12 mm, 0.12 m chambers).
    pub cylinder: CylinderSpec,
    pub fluid: FluidSpec,
    pub valve: ValveSpec,
}

/// Which reach-actuator plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ReachKind {
    /// Truth motor: port pressures, leakage, orifice valve, spool (plant/motor.rs).
    #[default]
    Motor,
    /// The controller's motor model, lossless (plant/motor.rs).
    MotorIdeal,
}

/// The reach motor and rack, in the rack coordinate x_a2 = r − r_mid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReachSpec {
    pub kind: ReachKind,
    /// Motor displacement D_m [m³/rad] (20 cm³/rev = 3.183e-6).
    pub displacement: f64,
    /// Pinion pitch radius r_p [m].
    pub pinion_radius: f64,
    /// Port volumes, lines included [m³].
    pub v1: f64,
    pub v2: f64,
    /// Bulk modulus [Pa].
    pub beta: f64,
    /// Cross-port leakage C_l [m³/(s·Pa)] (truth plant only; the controller's model has none).
    pub leakage: f64,
    /// Cavitation floor [Pa gauge].
    pub p_cav: f64,
    /// Valve and supply (k_v ≈ 3e-8 m³/(s·√Pa) by default).
    pub valve: ValveSpec,
}

impl Default for ReachSpec {
    fn default() -> Self {
        Self {
            kind: ReachKind::Motor,
            displacement: 20e-6 / (2.0 * core::f64::consts::PI),
            pinion_radius: 0.025,
            v1: 25e-6,
            v2: 25e-6,
            beta: 1.0e9,
            leakage: 1.0e-13,
            p_cav: -0.95e5,
            valve: ValveSpec { k_v: 3.0e-8, p2_init: 3.0e6, ..ValveSpec::default() },
        }
    }
}

/// The operator in task space: the `[human]` table, its `kind`
/// "impedance" or "force" (read kind first, as the one-axis table).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ArmHumanSpec {
    /// Arm impedance at the handle (diagonal in world x, y) tracking an
    /// intended handle motion; the preload is set so the run starts at rest
    /// with the static load shared 1 : ρ between operator and actuators.
    Impedance(ArmImpedanceSpec),
    /// Open-loop force on the handle, piecewise linear, world x and y.
    Force(ArmForceProfileSpec),
}

/// `human.kind = "impedance"` on the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmImpedanceSpec {
    /// Stiffness along world x and y [N/m].
    pub stiffness: [f64; 2],
    /// Damping along world x and y [N·s/m].
    pub damping: [f64; 2],
    /// Intended handle x and y relative to the start position [m]
    /// (offset + ramp + sine, human.rs; omitted keys 0).
    #[serde(default)]
    pub motion_x: Motion,
    #[serde(default)]
    pub motion_y: Motion,
}

/// `human.kind = "force"` on the arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmForceProfileSpec {
    /// [s], strictly increasing.
    pub times: Vec<f64>,
    /// [N]
    pub f_x: Vec<f64>,
    /// [N]
    pub f_y: Vec<f64>,
}

impl<'de> Deserialize<'de> for ArmHumanSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        crate::scenario::human_kind(d, |k, v| match k {
            "impedance" => crate::scenario::nested(v).map(Self::Impedance),
            _ => crate::scenario::nested(v).map(Self::Force),
        })
    }
}

/// The controller: the `[controller]` table, its `kind` one of
/// "coordination" (the default) and "force_tracking".
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ArmControllerSpec {
    /// n-DOF virtual coordination (fluidamp-core control/coordination_nd.rs).
    Coordination(ArmCoordinationSpec),
    /// The baseline: the one-axis force-tracking law on each actuator
    /// (controller.rs [`PerActuator`]), every actuator with the same gains;
    /// omitted ones are the one-axis reference tuning (docs/theory.md §6).
    ForceTracking(ForceTrackingConfig),
}

/// The kind first, then the table of that kind, so that an error names its
/// whole key (`controller.pitch.observer_bandwith`), which serde's tagged
/// enums do not.
impl<'de> Deserialize<'de> for ArmControllerSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let (kind, v) = crate::scenario::tagged(d)?;
        match kind.as_deref().unwrap_or("coordination") {
            "coordination" => crate::scenario::nested(v).map(Self::Coordination),
            "force_tracking" => crate::scenario::nested(v).map(Self::ForceTracking),
            k => Err(crate::scenario::unknown_kind(k, Self::KINDS)),
        }
    }
}

impl ArmControllerSpec {
    /// Every `controller.kind` a 2-DOF scenario may name.
    pub const KINDS: &'static [&'static str] = &["coordination", "force_tracking"];

    /// Its `kind`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Coordination(_) => "coordination",
            Self::ForceTracking(_) => "force_tracking",
        }
    }

    /// Controller rate [Hz].
    pub fn rate_hz(&self) -> f64 {
        match self {
            Self::Coordination(c) => c.rate_hz,
            Self::ForceTracking(c) => c.rate_hz,
        }
    }

    /// Amplification ρ [-].
    pub fn rho(&self) -> f64 {
        match self {
            Self::Coordination(c) => c.rho,
            Self::ForceTracking(c) => c.rho,
        }
    }
}

/// Virtual-system discretisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ArmDiscretisation {
    #[default]
    Implicit,
    Explicit,
}

/// The n-DOF coordination controller (`kind = "coordination"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmCoordinationSpec {
    /// Controller rate [Hz]; T_s must be a whole number of plant steps.
    pub rate_hz: f64,
    /// Amplification ρ [-].
    pub rho: f64,
    /// Virtual inertia matrix M_v, joint space, SPD:
    /// [[kg·m², kg·m], [kg·m, kg]].
    pub m_v: [[f64; 2]; 2],
    /// Virtual dampers to ground [N·m·s/rad, N·s/m].
    #[serde(default)]
    pub c_v: [f64; 2],
    #[serde(default)]
    pub discretisation: ArmDiscretisation,
    /// Passivity controller: damping [N·s/m] on every actuator's virtual
    /// speed while the port's energy credit is below `po_energy` [J] (0 = off).
    #[serde(default)]
    pub po_damping: f64,
    #[serde(default = "default_po_energy")]
    pub po_energy: f64,
    /// Crossover of the encoder / fluid-spring position fusion [Hz] (0 = encoders only).
    #[serde(default)]
    pub observer_spring_fusion_hz: f64,
    /// Virtual end stops, joint space [rad, m]: the virtual system's
    /// (θ_v, r_v) is held within [q_v_min, q_v_max] by an inelastic stop,
    /// approached with the time constant `q_v_stop_tau` [s] (docs/theory.md §8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_v_min: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_v_max: Option<[f64; 2]>,
    #[serde(default)]
    pub q_v_stop_tau: f64,
    /// Shape-law gains and valve model of the pitch cylinder and of the reach rack.
    pub pitch: AxisConfig,
    pub reach: AxisConfig,
}

fn default_po_energy() -> f64 {
    1.0
}

/// Sensors and loop timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSensorSpec {
    /// Sampling-to-actuation delay [s]; a whole number of plant steps.
    pub loop_delay: f64,
    /// Pitch encoder [rad].
    pub theta: ChannelSpec,
    /// Reach encoder [m].
    pub r: ChannelSpec,
    /// Load cells on the cylinder rod and on the rack [N].
    pub f_a_pitch: ChannelSpec,
    pub f_a_reach: ChannelSpec,
    /// Handle load cell, each of world x and y [N].
    pub f_h: ChannelSpec,
    /// Pressure transducers [Pa] (read, not used by the hydraulic controller).
    pub pressure: ChannelSpec,
    /// Injected sensor and timing faults (faults.rs), on the channels above.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fault: Vec<SensorFaultSpec<ArmChannel>>,
}

impl Default for ArmSensorSpec {
    fn default() -> Self {
        Self {
            loop_delay: LOOP_DELAY,
            theta: ChannelSpec { noise_std: 0.0, quantum: 5.0e-6 },
            r: ChannelSpec { noise_std: 0.0, quantum: 1.0e-6 },
            f_a_pitch: ChannelSpec::LOAD_CELL,
            f_a_reach: ChannelSpec::LOAD_CELL,
            f_h: ChannelSpec::HANDLE_CELL,
            pressure: ChannelSpec::PRESSURE,
            fault: Vec::new(),
        }
    }
}

/// A half-plane obstacle at the handle: surface n·p = offset, free space
/// n·p ≥ offset (n points out of the obstacle, into free space).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskWallSpec {
    /// Normal n, world x forward and y up [-] (normalised on load).
    pub normal: [f64; 2],
    /// n·p on the surface [m].
    pub offset: f64,
    /// Contact stiffness, at most 1e8 [N/m].
    pub stiffness: f64,
    /// Contact damping [N·s/m].
    #[serde(default)]
    pub damping: f64,
}

/// A run's trace as (name, unit, values) columns.
pub type Columns = Vec<(String, String, Vec<f64>)>;

/// Whether `text` (TOML, or JSON if it starts with `{`) is a 2-DOF scenario:
/// it has a top-level `arm` table.
pub fn is_arm_scenario(text: &str) -> bool {
    if text.trim_start().starts_with('{') {
        serde_json::from_str::<serde_json::Value>(text).ok().is_some_and(|v| v.get("arm").is_some())
    } else {
        text.parse::<toml::Table>().ok().is_some_and(|t| t.get("arm").is_some_and(|a| a.is_table()))
    }
}

/// What the Python binding calls: parses and validates a TOML scenario
/// (`source` names it in errors), runs it, and returns the trace as
/// (name, unit, values) columns and the summary as JSON.
pub fn run_arm_scenario(text: &str, source: &str) -> Result<(Columns, serde_json::Value), ScenarioError> {
    let sc = ArmScenario::from_toml(text, source)?;
    Ok(sc.run_columns())
}

/// [`run_arm_scenario`] for a JSON scenario (what the Python API sends after overrides).
pub fn run_arm_scenario_json(text: &str, source: &str) -> Result<(Columns, serde_json::Value), ScenarioError> {
    let sc = ArmScenario::from_json(text, source)?;
    Ok(sc.run_columns())
}

impl ArmScenario {
    /// The arm's geometry and inertias (truth, and the controller's nominal copy).
    pub fn polar_arm(&self) -> PolarArm {
        let a = &self.arm;
        PolarArm::new(a.i_b, a.m_b, a.l_b, a.m_r, a.i_r, a.d, a.a, a.g_x, a.g_y, a.l_mid, a.r_mid).expect("validated")
    }


    /// The controller's models of the two actuators (no leakage, no spool).
    pub fn actuator_models(&self) -> [HydraulicDrive; 2] {
        let p = &self.pitch;
        [
            HydraulicDrive::Cylinder(cylinder_model(&p.cylinder, &p.fluid, &p.valve).expect("validated")),
            HydraulicDrive::Motor(self.motor_model()),
        ]
    }

    fn motor_model(&self) -> HydraulicMotorModel {
        let r = &self.reach;
        HydraulicMotorModel::new(r.displacement, r.pinion_radius, r.v1, r.v2, r.beta, r.valve.p_s, r.valve.p_t, r.valve.k_v).expect("validated")
    }

    /// The n-DOF coordination controller the scenario describes (None
    /// when its `controller.kind` is another).
    pub fn controller(&self) -> Option<CoordinationN<PolarArm, HydraulicDrive, 2>> {
        match &self.controller {
            ArmControllerSpec::Coordination(c) => Some(CoordinationN::new(self.controller_params(c).expect("validated"))),
            ArmControllerSpec::ForceTracking(_) => None,
        }
    }

    /// The coordination controller's parameters (one validation, in fluidamp-core config.rs).
    fn controller_params(&self, c: &ArmCoordinationSpec) -> Result<CoordinationNParams<PolarArm, HydraulicDrive, 2>, fluidamp_core::ParamError> {
        let ts = self.controller_period();
        let implicit = c.discretisation == ArmDiscretisation::Implicit;
        let stops = JointStops { q_v_min: c.q_v_min, q_v_max: c.q_v_max, q_v_stop_tau: c.q_v_stop_tau };
        fluidamp_core::config::coordination_n(self.polar_arm(), self.actuator_models(), c.rho, c.m_v, c.c_v, [&c.pitch, &c.reach], self.rig_valves(), ts, implicit, c.po_damping, c.po_energy, c.observer_spring_fusion_hz, &stops)
    }

    /// The force-tracking baseline on each actuator, its observer's inertia
    /// the actuator's effective one at the start configuration,
    /// [J_a⁻ᵀ M(q0) J_a⁻¹]_ii [kg].
    fn force_tracking(&self, ft: &ForceTrackingConfig) -> Result<PerActuator<PolarArm, ForceTracking<HydraulicDrive>, 2>, fluidamp_core::ParamError> {
        let m_a = self.effective_inertias()?;
        let models = self.actuator_models();
        let ts = self.controller_period();
        let law = |i: usize| -> Result<_, fluidamp_core::ParamError> { Ok(ForceTracking::new(ft.build(models[i], m_a[i], ts)?)) };
        Ok(PerActuator { mechanism: self.polar_arm(), laws: [law(0)?, law(1)?] })
    }

    /// Each actuator's effective inertia at the start configuration, the
    /// other actuator held: [J_a⁻ᵀ M(q0) J_a⁻¹]_ii [kg, actuator coordinates].
    pub fn effective_inertias(&self) -> Result<[f64; 2], fluidamp_core::ParamError> {
        let arm = self.polar_arm();
        let q0 = [self.arm.theta0, self.arm.r0];
        let (m, j_a) = (arm.inertia(&q0), arm.actuator_jacobian(&q0));
        let mut out = [0.0; 2];
        for (i, m_i) in out.iter_mut().enumerate() {
            let e: [f64; 2] = core::array::from_fn(|k| if k == i { 1.0 } else { 0.0 });
            let col = solve(&j_a, &e).ok_or(fluidamp_core::ParamError { field: "theta0", value: q0[0], requirement: "a start configuration where the actuator Jacobian is regular" })?;
            *m_i = quad_form(&m, &col);
        }
        Ok(out)
    }

    /// What the rig says to the design rule, per actuator (pitch, reach)
    /// at the start configuration in actuator coordinates: the fluid
    /// spring's stiffness K [N/m], the effective inertia M with the other
    /// actuator held [kg] ([`ArmScenario::effective_inertias`]); the joints'
    /// ranges [[rad], [m]] and the controller period [s]; for the
    /// coordination controller each valve model's horizon H [s], plan and
    /// horizon periods, overdrive, and Π = M/(K H²) (docs/theory.md §4.4),
    /// as the one-axis rig's facts give them for its one actuator.
    pub fn facts(&self) -> serde_json::Value {
        let x_a = self.polar_arm().actuator_positions(&[self.arm.theta0, self.arm.r0]);
        let k: Vec<f64> = self.actuator_models().iter().zip(x_a).map(|(m, x)| ActuatorModel::stiffness(m, &Sensed::new(x, 0.0, 0.0))).collect();
        let (pj, rj) = (&self.arm.pitch_joint, &self.arm.reach_joint);
        let ts = self.controller_period();
        let mut out = serde_json::json!({
            "stiffness_n_per_m": k,
            "joint_ranges": [[pj.min, pj.max], [rj.min, rj.max]],
            "controller_period_s": ts,
        });
        let Ok(m) = self.effective_inertias() else { return out };
        out["moving_mass_kg"] = m.to_vec().into();
        if let ArmControllerSpec::Coordination(c) = &self.controller {
            let vm: Vec<_> = [&c.pitch, &c.reach].iter().zip(self.rig_valves()).filter_map(|(a, rig)| a.valve_model.build(&rig, ts).ok()).collect();
            if vm.len() == 2 {
                out["horizon_s"] = vm.iter().map(|v| v.horizon).collect::<Vec<_>>().into();
                out["plan_periods"] = vm.iter().map(|v| v.plan_periods).collect::<Vec<_>>().into();
                out["horizon_periods"] = vm.iter().map(|v| v.horizon_periods).collect::<Vec<_>>().into();
                out["overdrive"] = vm.iter().map(|v| v.overdrive()).collect::<Vec<_>>().into();
                out["pi"] = (0..2).map(|i| m[i] / (k[i] * vm[i].horizon * vm[i].horizon)).collect::<Vec<_>>().into();
            }
        }
        out
    }

    /// Each actuator's valve and the loop delay: the defaults of the controller's valve models.
    pub fn rig_valves(&self) -> [RigValve; 2] {
        let d = self.sensors.loop_delay;
        [
            RigValve { spool_bandwidth_hz: self.pitch.valve.spool_bandwidth_hz, spool_damping: self.pitch.valve.spool_damping, loop_delay: d },
            RigValve { spool_bandwidth_hz: self.reach.valve.spool_bandwidth_hz, spool_damping: self.reach.valve.spool_damping, loop_delay: d },
        ]
    }

    /// Controller period T_s [s].
    pub fn controller_period(&self) -> f64 {
        self.sim.controller_period(self.controller.rate_hz())
    }

    /// Timing and bookkeeping of the run.
    pub fn run_config(&self) -> RunConfig<2> {
        self.sim.run_config(self.duration, self.seed, self.metric_start, self.controller.rate_hz(), self.sensors.loop_delay, [self.arm.theta0, self.arm.r0])
    }

    /// The truth pitch cylinder.
    pub fn pitch_plant(&self) -> HydraulicPlant {
        let p = &self.pitch;
        cylinder_plant(&p.cylinder, &p.fluid, &p.valve)
    }

    /// The truth reach motor.
    pub fn reach_plant(&self) -> HydraulicMotorPlant {
        let r = &self.reach;
        HydraulicMotorPlant {
            d_m: r.displacement,
            r_p: r.pinion_radius,
            v1: r.v1,
            v2: r.v2,
            beta: r.beta,
            leakage: r.leakage,
            p_s: r.valve.p_s,
            p_t: r.valve.p_t,
            p_cav: r.p_cav,
            valve: r.valve.valve().expect("validated"),
            p2_init: r.valve.p2_init,
        }
    }

    /// The rig with the given actuator plants.
    pub fn rig<P1: ActuatorPlant, P2: ActuatorPlant>(&self, pitch: P1, reach: P2) -> ArmRig<P1, P2> {
        let a = &self.arm;
        let arm = self.polar_arm();
        let joint = |j: &JointSpec| Axis {
            m_p: 0.0,
            gravity: 0.0,
            viscous: j.viscous,
            coulomb: j.coulomb,
            coulomb_v: j.coulomb_velocity,
            stribeck: j.stribeck,
            stribeck_v: j.stribeck_velocity,
            x_min: j.min,
            x_max: j.max,
            stop_stiffness: j.stop_stiffness,
            stop_damping: j.stop_damping,
            walls: [None; MAX_WALLS],
            payloads: [None; MAX_PAYLOADS],
        };
        let mut payloads = [None; MAX_PAYLOADS];
        for (slot, pl) in payloads.iter_mut().zip(&self.payload) {
            *slot = Some(Payload { mass: pl.mass, attach: pl.attach, detach: pl.detach });
        }
        let mut walls = [None; MAX_TASK_WALLS];
        for (slot, w) in walls.iter_mut().zip(&self.wall) {
            *slot = Some(task_wall(w));
        }
        let p0 = arm.handle_position(&[a.theta0, a.r0]);
        let human = match &self.human {
            ArmHumanSpec::Impedance(ArmImpedanceSpec { stiffness, damping, motion_x, motion_y }) => {
                let imp = |i: usize, m: &Motion| Human::Impedance {
                    stiffness: stiffness[i],
                    damping: damping[i],
                    preload: 0.0,
                    // Relative to the start: the absolute intended position.
                    motion: Motion { offset: m.offset + p0[i], ..*m },
                };
                [imp(0, motion_x), imp(1, motion_y)]
            }
            ArmHumanSpec::Force(ArmForceProfileSpec { times, f_x, f_y }) => {
                let prof = |fs: &[f64]| {
                    let mut t = [0.0; MAX_PROFILE];
                    let mut f = [0.0; MAX_PROFILE];
                    t[..times.len()].copy_from_slice(times);
                    f[..fs.len()].copy_from_slice(fs);
                    Human::Force { times: t, forces: f, n: times.len() }
                };
                [prof(f_x), prof(f_y)]
            }
        };
        let ch = |c: &ChannelSpec| Channel { noise_std: c.noise_std, quantum: c.quantum };
        let s = &self.sensors;
        let bank = |enc: &ChannelSpec, fa: &ChannelSpec| Sensors { x_p: ch(enc), f_a: ch(fa), f_h: ch(&s.f_h), pressure: ch(&s.pressure), f_a_from_pressures: None };
        ArmRig {
            arm,
            gravity: a.gravity,
            joints: [joint(&a.pitch_joint), joint(&a.reach_joint)],
            payloads,
            walls,
            pose_memo: Default::default(),
            pitch,
            reach,
            human,
            sensors: ArmSensors { joint: [bank(&s.theta, &s.f_a_pitch), bank(&s.r, &s.f_a_reach)] },
            p_s: self.pitch.valve.p_s,
            locked: [a.lock_pitch, a.lock_reach],
        }
    }

    /// Builds and runs the scenario: the plant kinds pick the truth or the
    /// model-consistent actuator plants, `controller.kind` the law.
    pub fn run(&self) -> RunResult<2> {
        self.run_rows(Rows::Keep)
    }

    /// [`ArmScenario::run`] with the rows going where `rows` says.
    pub fn run_rows(&self, rows: Rows) -> RunResult<2> {
        // A streamed run with injected faults keeps its trace whole besides:
        // the fault reports read it.
        let rows = rows.keeping(!self.sensors.fault.is_empty() || self.supervisor.is_some() || self.supply_drop.is_some());
        match &self.controller {
            ArmControllerSpec::Coordination(c) => {
                let law = CoordinationN::new(self.controller_params(c).expect("validated"));
                match self.supervisor_params() {
                    None => self.run_with(&Coupled(law), rows),
                    Some(p) => self.run_with(&SupervisedN::new(law, p).expect("validated"), rows),
                }
            }
            ArmControllerSpec::ForceTracking(ft) => self.run_with(&self.force_tracking(ft).expect("validated"), rows),
        }
    }

    fn run_with<C: OperatedRig<2>>(&self, ctrl: &C, rows: Rows) -> RunResult<2> {
        let presses = self.supervisor.as_ref().map_or(&[][..], |s| &s.pitch.reenable_at[..]);
        let inj = Injection::of_sensors(&self.sensors.fault, ArmChannel::axis_channel, presses).with_supply_drop(self.supply_drop, self.pitch.valve.p_s);
        // Always through the injection (a pass-through when it is empty):
        // one runner per controller and plant, not two.
        self.run_plants(&InjectedRig { inner: ctrl, inj }, rows)
    }

    /// Each axis' supervisor parameters (None without `[supervisor]`), from
    /// tables that validation has accepted.
    pub fn supervisor_params(&self) -> Option<[SupervisorParams; 2]> {
        let sup = self.supervisor.as_ref()?;
        let ts = self.controller_period();
        let geometry = self.force_check_geometry();
        let [(_, pitch), (_, reach)] = sup.axes();
        Some([pitch.params(ts, geometry[0]).expect("validated"), reach.params(ts, geometry[1]).expect("validated")])
    }

    /// What each axis' load-cell check compares with: the pitch cylinder's
    /// areas, the reach motor's equivalent rack area D_m/r_p on both
    /// chambers (F_a = (p1 − p2) D_m/r_p), gauge pressures.
    fn force_check_geometry(&self) -> [(f64, f64, f64); 2] {
        let c = &self.pitch.cylinder;
        let a = self.reach.displacement / self.reach.pinion_radius;
        [(c.a1, c.a2, 0.0), (a, a, 0.0)]
    }

    fn run_plants<C: RigController<2>>(&self, ctrl: &C, rows: Rows) -> RunResult<2> {
        let cfg = self.run_config();
        let ideal_pitch = IdealHydraulicPlant { model: match self.actuator_models()[0] {
            HydraulicDrive::Cylinder(m) => m,
            HydraulicDrive::Motor(_) => unreachable!("pitch is a cylinder"),
        } };
        let ideal_reach = IdealMotorPlant { model: self.motor_model() };
        if let Some(drop) = self.supply_drop {
            // Validated: only on the truth plants.
            return run_rows(self.rig(SupplyDropPlant { plant: self.pitch_plant(), drop }, SupplyDropPlant { plant: self.reach_plant(), drop }), ctrl, &cfg, rows);
        }
        match (self.pitch.kind, self.reach.kind) {
            (PitchKind::Hydraulic, ReachKind::Motor) => run_rows(self.rig(self.pitch_plant(), self.reach_plant()), ctrl, &cfg, rows),
            (PitchKind::Hydraulic, ReachKind::MotorIdeal) => run_rows(self.rig(self.pitch_plant(), ideal_reach), ctrl, &cfg, rows),
            (PitchKind::HydraulicIdeal, ReachKind::Motor) => run_rows(self.rig(ideal_pitch, self.reach_plant()), ctrl, &cfg, rows),
            (PitchKind::HydraulicIdeal, ReachKind::MotorIdeal) => run_rows(self.rig(ideal_pitch, ideal_reach), ctrl, &cfg, rows),
        }
    }

    /// The run's summary.
    pub fn summary(&self, r: &RunResult<2>) -> Summary {
        let name = |v: serde_json::Value| v.as_str().map(String::from).unwrap_or_default();
        let info = RigInfo {
            scenario: self.name.clone(),
            controller: self.controller.kind().into(),
            plants: [name(serde_json::to_value(self.pitch.kind).unwrap_or_default()), name(serde_json::to_value(self.reach.kind).unwrap_or_default())],
            spool_bandwidth_hz: [self.pitch.valve.spool_bandwidth_hz, self.reach.valve.spool_bandwidth_hz],
            axes: ARM_AXES,
            metric_start: self.metric_start,
        };
        let mut s = Summary::of(&info, r);
        s.faults = self.fault_report(&r.trace);
        s
    }

    /// What followed each injected fault and each supervisor fault (faults.rs `report`).
    fn fault_report(&self, tr: &crate::trace::Trace) -> Vec<crate::faults::FaultReport> {
        let Some(c) = FaultColumns::of_arm(tr) else { return Vec::new() };
        let u_safe = self.supervisor.as_ref().map(|s| [s.pitch.u_safe, s.reach.u_safe]);
        let injected = crate::faults::injected_faults(&self.sensors.fault, self.supply_drop.as_ref(), "supply_drop");
        crate::faults::report(&c, &injected, u_safe.as_ref().map(|u| &u[..]), 0.0)
    }

    /// Runs and returns (columns, summary as JSON).
    pub fn run_columns(&self) -> (Columns, serde_json::Value) {
        let r = self.run();
        let s = serde_json::to_value(self.summary(&r)).expect("a summary always serialises");
        (r.trace.into_columns(), s)
    }
}

impl ScenarioText for ArmScenario {
    // `!(a > b)` on purpose: NaN fails every check (as in scenario.rs).
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn validate(&self, src: &str) -> Result<(), ScenarioError> {
        let mut v = Validator { src };
        v.header(&self.name, self.duration, self.metric_start)?;
        let a = &self.arm;
        let arm = PolarArm::new(a.i_b, a.m_b, a.l_b, a.m_r, a.i_r, a.d, a.a, a.g_x, a.g_y, a.l_mid, a.r_mid)
            .or_else(|e| v.err(&format!("arm.{}", e.field), &format!("must be {}, got {}", e.requirement, crate::scenario::num(e.value))))?;
        v.finite("arm.gravity", a.gravity)?;
        for (k, j) in [("pitch_joint", &a.pitch_joint), ("reach_joint", &a.reach_joint)] {
            v.finite(&format!("arm.{k}.min"), j.min)?;
            v.finite(&format!("arm.{k}.max"), j.max)?;
            if !(j.max > j.min) {
                return v.err(&format!("arm.{k}.max"), "must be above min");
            }
            v.pos(&format!("arm.{k}.stop_stiffness"), j.stop_stiffness)?;
            v.nonneg(&format!("arm.{k}.stop_damping"), j.stop_damping)?;
            v.nonneg(&format!("arm.{k}.viscous"), j.viscous)?;
            v.nonneg(&format!("arm.{k}.coulomb"), j.coulomb)?;
            v.pos(&format!("arm.{k}.coulomb_velocity"), j.coulomb_velocity)?;
            v.nonneg(&format!("arm.{k}.stribeck"), j.stribeck)?;
            v.pos(&format!("arm.{k}.stribeck_velocity"), j.stribeck_velocity)?;
        }
        let pj = &a.pitch_joint;
        if !(pj.min > 0.0 && pj.max < core::f64::consts::PI) {
            return v.err("arm.pitch_joint", "the pitch range must lie inside (0, π) rad");
        }
        if !(a.reach_joint.min > 0.0) {
            return v.err("arm.reach_joint.min", "must be > 0 (the handle Jacobian is singular at r = 0)");
        }
        v.range("arm.theta0", a.theta0, pj.min, pj.max)?;
        v.range("arm.r0", a.r0, a.reach_joint.min, a.reach_joint.max)?;

        // Pitch cylinder: the linkage must keep it inside its stroke over the joint range.
        let p = &self.pitch;
        let c = &p.cylinder;
        validate_cylinder(&mut v, "pitch.cylinder", c)?;
        let (x_lo, x_hi) = (arm.cylinder_length(pj.min) - a.l_mid, arm.cylinder_length(pj.max) - a.l_mid);
        if x_lo.abs().max(x_hi.abs()) > c.stroke / 2.0 {
            return v.err("pitch.cylinder.stroke", &format!("the linkage drives the cylinder to x_a1 = {x_lo:.4}..{x_hi:.4} m over the pitch range: outside ±stroke/2"));
        }
        validate_fluid(&mut v, "pitch.fluid", &p.fluid)?;
        validate_valve(&mut v, "pitch.valve", &p.valve, p.fluid.p_cav)?;
        cylinder_model(c, &p.fluid, &p.valve)
            .or_else(|e| v.err(&format!("pitch.{}", e.field), &format!("must be {}, got {}", e.requirement, crate::scenario::num(e.value))))?;

        let r = &self.reach;
        v.pos("reach.displacement", r.displacement)?;
        v.pos("reach.pinion_radius", r.pinion_radius)?;
        v.pos("reach.v1", r.v1)?;
        v.pos("reach.v2", r.v2)?;
        v.pos("reach.beta", r.beta)?;
        v.nonneg("reach.leakage", r.leakage)?;
        v.finite("reach.p_cav", r.p_cav)?;
        validate_valve(&mut v, "reach.valve", &r.valve, r.p_cav)?;
        if r.valve.p_t >= r.valve.p_s {
            return v.err("reach.valve.p_t", "must be below reach.valve.p_s");
        }

        v.payloads(&self.payload)?;
        if self.wall.len() > MAX_TASK_WALLS {
            return v.err("wall", "at most 4 walls");
        }
        let p0 = arm.handle_position(&[a.theta0, a.r0]);
        for (i, w) in self.wall.iter().enumerate() {
            v.finite(&format!("wall[{i}].normal"), w.normal[0])?;
            v.finite(&format!("wall[{i}].normal"), w.normal[1])?;
            if w.normal[0].hypot(w.normal[1]) < 1e-9 {
                return v.err(&format!("wall[{i}].normal"), "must not be zero");
            }
            v.finite(&format!("wall[{i}].offset"), w.offset)?;
            v.pos(&format!("wall[{i}].stiffness"), w.stiffness)?;
            if w.stiffness > 1.0e8 {
                return v.err(&format!("wall[{i}].stiffness"), &format!("must be > 0 and at most 1e8 N/m, got {}", crate::scenario::num(w.stiffness)));
            }
            v.nonneg(&format!("wall[{i}].damping"), w.damping)?;
            let tw = task_wall(w);
            if tw.offset - (tw.normal[0] * p0[0] + tw.normal[1] * p0[1]) >= 0.0 {
                return v.err(&format!("wall[{i}].offset"), "the handle would start inside the wall");
            }
        }
        match &self.human {
            ArmHumanSpec::Impedance(ArmImpedanceSpec { stiffness, damping, motion_x, motion_y }) => {
                for i in 0..2 {
                    v.pos(&format!("human.stiffness[{i}]"), stiffness[i])?;
                    v.nonneg(&format!("human.damping[{i}]"), damping[i])?;
                }
                v.motion("human.motion_x", motion_x)?;
                v.motion("human.motion_y", motion_y)?;
            }
            ArmHumanSpec::Force(ArmForceProfileSpec { times, f_x, f_y }) => v.profile(times, &[("f_x", f_x), ("f_y", f_y)])?,
        }
        self.sim.validate(&mut v, self.duration, crate::trace::layout(&crate::rig::polar::ARM_AXES).len())?;
        let s = &self.sensors;
        v.loop_timing(self.controller.rate_hz(), s.loop_delay, self.sim.step)?;
        v.channels(&[("theta", &s.theta), ("r", &s.r), ("f_a_pitch", &s.f_a_pitch), ("f_a_reach", &s.f_a_reach), ("f_h", &s.f_h), ("pressure", &s.pressure)])?;
        crate::faults::validate_sensor_faults(&s.fault, "theta, r, f_a_pitch, f_a_reach, f_h_x or f_h_y", src)?;
        let ts = self.controller_period();
        let named = |e: fluidamp_core::ParamError| format!("must be {}, got {}", e.requirement, crate::scenario::num(e.value));
        match &self.controller {
            ArmControllerSpec::Coordination(c) => {
                for (k, g, rig) in [("pitch", &c.pitch, self.rig_valves()[0]), ("reach", &c.reach, self.rig_valves()[1])] {
                    g.gains().or_else(|e| v.err(&format!("controller.{k}.{}", e.field), &named(e)))?;
                    g.valve_model.build(&rig, ts).or_else(|e| v.err(&format!("controller.{k}.{}", e.field), &named(e)))?;
                }
                self.controller_params(c).or_else(|e| v.err(&format!("controller.{}", e.field), &named(e)))?;
            }
            ArmControllerSpec::ForceTracking(ft) => {
                let key = |e: &fluidamp_core::ParamError| if e.field == "theta0" { "arm.theta0".to_string() } else { format!("controller.{}", e.field) };
                self.force_tracking(ft).or_else(|e| v.err(&key(&e), &named(e)))?;
            }
        }
        if let Some(d) = &self.supply_drop {
            if (self.pitch.kind, self.reach.kind) != (PitchKind::Hydraulic, ReachKind::Motor) {
                return v.err("supply_drop", "needs the truth plants: pitch.kind = \"hydraulic\" and reach.kind = \"motor\"");
            }
            let (p, r) = (&self.pitch.valve, &self.reach.valve);
            d.validate("supply_drop", (p.p_t.max(r.p_t), p.p_s.min(r.p_s)), "both valves' p_t and below both valves' p_s", src)?;
        }
        if let Some(sup) = &self.supervisor {
            if !matches!(self.controller, ArmControllerSpec::Coordination(_)) {
                return v.err("supervisor", "supervises controller.kind = \"coordination\" on the arm; leave it out for \"force_tracking\"");
            }
            let geometry = self.force_check_geometry();
            for (i, (table, spec)) in sup.axes().into_iter().enumerate() {
                spec.validate(table, ts, geometry[i], src)?;
            }
            // The re-enable is the operator's and the ramp the rig's: one for both axes.
            let (p, r) = (&sup.pitch, &sup.reach);
            for (k, same) in [("reenable_at", p.reenable_at == r.reenable_at), ("ramp_time", p.ramp_time == r.ramp_time), ("rho_start", p.rho_start == r.rho_start)] {
                if !same {
                    return v.err(&format!("supervisor.reach.{k}"), &format!("must equal supervisor.pitch.{k}: it is the rig's, not an axis'"));
                }
            }
        }
        Ok(())
    }
}

fn task_wall(w: &TaskWallSpec) -> TaskWall {
    let n = w.normal[0].hypot(w.normal[1]);
    TaskWall { normal: [w.normal[0] / n, w.normal[1] / n], offset: w.offset, stiffness: w.stiffness, damping: w.damping }
}



//! C ABI for the 2-DOF polar arm: the n-DOF coordination controller
//! (fluidamp-core coordination_nd.rs, docs/theory.md §8) on the arm of
//! fluidamp-core arm.rs, with a hydraulic cylinder on the pitch joint and a
//! hydraulic motor through a rack and pinion on the reach joint.
//!
//! Memory is the caller's, as for the one-axis controller: a
//! [`FaArmController`] is a block of `FLUIDAMP_ARM_CONTROLLER_WORDS` 64-bit
//! words that [`fluidamp_arm_init`] writes. Nothing allocates or panics.
//!
//! The law runs inside the n-axis fault supervisor (fluidamp-core
//! `SupervisedN`): each axis' readings are checked as the one-axis
//! supervisor checks its axis, with that axis' `supervisor` settings, and a
//! fault on any axis sends every valve its `u_safe` and latches FAULT with
//! the cause until [`fluidamp_arm_reenable`], after which ρ ramps up.
//!
//! Every update, at the controller's period:
//! ```c
//! FaArmOutput o = fluidamp_arm_update(&ctrl, &sensed, dt_measured);
//! set_valves(o.u[0], o.u[1]);
//! ```

use fluidamp_core::actuator::Sensed;
use fluidamp_core::arm::PolarArm;
use fluidamp_core::config::{coordination_n, AxisConfig, JointStops, RigValve, ValveModelConfig};
use fluidamp_core::control::{status, ControllerN, CoordinationN, OutputN, SupervisedN, SupervisedNState};
use fluidamp_core::error::ParamError;
use fluidamp_core::hydraulic::HydraulicModel;
use fluidamp_core::motor::{HydraulicDrive, HydraulicMotorModel};

use crate::{at, check_supervisor, supervisor_params, supervisor_rejected, FaSupervisorConfig, Rejected, FLUIDAMP_ERR_NULL, FLUIDAMP_ERR_REFUSED, FLUIDAMP_OK, SUPERVISOR_DEFAULT};

/// Size of an arm controller block in 64-bit words (8 KiB).
pub const FLUIDAMP_ARM_CONTROLLER_WORDS: usize = 1024;

/// Caller-owned arm controller memory. Treat as opaque.
#[repr(C)]
pub struct FaArmController {
    pub opaque: [u64; FLUIDAMP_ARM_CONTROLLER_WORDS],
}

/// One sample of the arm's sensors, SI. Index 0 is the pitch joint, 1 the reach joint.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaArmSensed {
    /// Joint positions q: pitch angle theta [rad], reach r [m].
    pub q: [f64; 2],
    /// Actuator forces F_a: cylinder rod force, rack force of the motor [N].
    pub f_a: [f64; 2],
    /// Handle force f_h, world x (forward) and y (up) [N].
    pub f_h: [f64; 2],
    /// Each actuator's chamber pressures (cylinder cap / rod, motor port 1 /
    /// port 2) and its supply [Pa gauge]; NaN where not measured (checked
    /// only where the axis' supervisor says they are).
    pub p1: [f64; 2],
    pub p2: [f64; 2],
    pub p_s: [f64; 2],
}

/// What one update returns. Per-actuator values in the actuators' own
/// coordinates, virtual-system values in joint coordinates.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaArmOutput {
    /// Valve commands u in [-1, 1] (pitch, reach); always finite.
    pub u: [f64; 2],
    /// FLUIDAMP_STATUS_* bits.
    pub status: u32,
    /// Desired actuator forces F_d,a = J_a^-T rho tau_h [N].
    pub f_d: [f64; 2],
    /// Virtual-system position q_v [rad, m] and velocity [rad/s, m/s].
    pub q_v: [f64; 2],
    pub v_v: [f64; 2],
    /// Estimated joint velocities [rad/s, m/s].
    pub v_hat: [f64; 2],
}

/// The reach motor, through a rack and pinion.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaMotorConfig {
    /// Displacement [m^3/rad] in [1e-9, 1e-2]; pinion radius [m] in [1e-3, 1].
    pub displacement: f64,
    pub pinion_radius: f64,
    /// Port volumes, lines included [m^3], in [1e-8, 1].
    pub v1: f64,
    pub v2: f64,
    /// As for the cylinder.
    pub beta: f64,
    pub p_s: f64,
    pub p_t: f64,
    pub k_v: f64,
}

/// One actuator's gains and valve model (the `[controller.pitch]` and
/// `[controller.reach]` tables of an arm scenario).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaArmAxisConfig {
    /// Coordination damper b [N s/m] and stiffness k_E [N/m], each in
    /// [0, 1e9]; force-loop rate k_f [1/s] in [0, 1e7]; feed-forward share
    /// lambda [-] in [0, 0.999].
    pub b: f64,
    pub k_e: f64,
    pub k_f: f64,
    pub lambda: f64,
    /// Share w of the estimated acceleration in the horizon's prediction
    /// [-] in [0, 1]; the joint velocity observer's bandwidth [rad/s] in
    /// (0, 1e8] and measured-force share [-] in [0, 1].
    pub accel_weight: f64,
    pub observer_bandwidth: f64,
    pub observer_force_weight: f64,
    /// Command on a bad sample [-] in [-1, 1]; bandwidth of the desired
    /// force's rate in the prediction [Hz] in [0, 1/(2 T_s)] (0 = held).
    pub u_safe: f64,
    pub force_rate_hz: f64,
    /// The valve: spool bandwidth [Hz] in [0, 1e5] (0 = ideal), damping
    /// [-] in [0.05, 5], sampling-to-valve delay [s] in [0, 30 T_s]; plan
    /// periods 1..=32 and horizon periods 1..=128 (0 = the rule's).
    pub spool_bandwidth_hz: f64,
    pub spool_damping: f64,
    pub loop_delay: f64,
    pub plan_periods: u32,
    pub horizon_periods: u32,
    /// The fault supervisor's checks on this axis' readings: its joint
    /// encoder, its actuator's load cell and pressures, the handle load
    /// cell's component of the same index. The load-cell check compares
    /// with (p1 - p2) D_m / r_p on the reach motor.
    pub supervisor: FaSupervisorConfig,
}

/// Everything the arm controller needs, SI. Start from
/// `fluidamp_arm_config_default` (the shipped 2-DOF rig) and change what
/// differs; `fluidamp design` on the rig's scenario gives the gains.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaArmConfig {
    /// The controller's model of the arm (fluidamp-core arm.rs): boom
    /// inertia about the pivot [kg m^2] and mass [kg], pivot to boom centre
    /// of mass [m], carriage mass at the handle [kg] and inertia [kg m^2],
    /// reach-axis offset normal to the boom [m], cylinder rod end along the
    /// boom [m], cylinder ground anchor (forward, up) [m], cylinder length
    /// at mid stroke [m] and reach at mid rack [m]. Masses and inertias in
    /// [0, 1e5] (i_b, m_r > 0), lengths within +/-100.
    pub i_b: f64,
    pub m_b: f64,
    pub l_b: f64,
    pub m_r: f64,
    pub i_r: f64,
    pub d: f64,
    pub a: f64,
    pub g_x: f64,
    pub g_y: f64,
    pub l_mid: f64,
    pub r_mid: f64,
    pub pitch_cylinder: crate::FaCylinderConfig,
    pub reach_motor: FaMotorConfig,
    /// Nominal controller period T_s [s] in [1e-6, 1]; amplification rho
    /// [-] in [0, 1000].
    pub ts: f64,
    pub rho: f64,
    /// Virtual inertia matrix M_v, joint space [[kg m^2, kg m], [kg m, kg]],
    /// symmetric positive definite, entries within +/-1e5; virtual dampers
    /// to ground [N m s/rad, N s/m] in [0, 1e9].
    pub m_v: [[f64; 2]; 2],
    pub c_v: [f64; 2],
    /// Passivity controller: damping [N s/m] in [0, 1e9] (0 = off) and
    /// energy credit [J] in (0, 1e6]; crossover of the encoder / fluid-spring
    /// position fusion [Hz] in [0, 1/(2 T_s)] (0 = encoders only).
    pub po_damping: f64,
    pub po_energy: f64,
    pub observer_spring_fusion_hz: f64,
    /// Virtual end stops per joint [rad, m], min < max, each within +/-100
    /// or -INFINITY / +INFINITY (none); approach time constant [s] in [0, 10].
    pub q_v_min: [f64; 2],
    pub q_v_max: [f64; 2],
    pub q_v_stop_tau: f64,
    pub pitch: FaArmAxisConfig,
    pub reach: FaArmAxisConfig,
}

type Law = CoordinationN<PolarArm, HydraulicDrive, 2>;
type Ctrl = SupervisedN<Law, 2>;
type State = SupervisedNState<<Law as ControllerN<2>>::State, 2>;

/// "fluidarm" in ASCII: marks a block that `fluidamp_arm_init` wrote.
const MAGIC: u64 = 0x666c_7569_6461_726d;

#[repr(C)]
struct Slot {
    magic: u64,
    ctrl: Ctrl,
    st: State,
}

// SAFETY: Slot is repr(C) with `magic: u64` first.
unsafe impl crate::Marked for Slot {
    const MAGIC: u64 = MAGIC;
}

/// Each axis' readings: its joint, its actuator, the handle force's component.
fn axes(s: &FaArmSensed) -> [Sensed; 2] {
    core::array::from_fn(|i| Sensed { x_p: s.q[i], f_a: s.f_a[i], f_h: s.f_h[i], p1: s.p1[i], p2: s.p2[i], p_s: s.p_s[i] })
}

fn slot<'a>(c: *mut FaArmController) -> Option<&'a mut Slot> {
    crate::marked(c)
}

/// The default axis: the shipped arm's designed gains, its 100 Hz spool.
const AXIS_DEFAULT: FaArmAxisConfig = FaArmAxisConfig {
    b: 0.0,
    k_e: 0.0,
    k_f: 50.0,
    lambda: 0.0,
    accel_weight: 0.6667,
    observer_bandwidth: 4000.0,
    observer_force_weight: 0.0,
    u_safe: 0.0,
    force_rate_hz: 0.0,
    spool_bandwidth_hz: 100.0,
    spool_damping: 0.7,
    loop_delay: 1e-4,
    plan_periods: 0,
    horizon_periods: 0,
    supervisor: SUPERVISOR_DEFAULT,
};

/// Fills `cfg` with the shipped 2-DOF rig with 100 Hz spools and its
/// designed controller (scenarios/valves/hydraulic_2dof_free_load_100hz_spool.toml;
/// a test keeps the two equal): 25/12 mm pitch cylinder, 20 cm^3/rev reach
/// motor on a 25 mm pinion, 6.895 MPa, rho = 3, 1 kHz. The supervisor
/// checks non-finite values, each joint's range (40-90 deg, 0.4-0.8 m) and
/// the deadline (50 % of T_s); the other checks need rig data and are off.
#[no_mangle]
pub extern "C" fn fluidamp_arm_config_default(cfg: *mut FaArmConfig) {
    crate::fill(cfg, FaArmConfig {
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
        pitch_cylinder: crate::REFERENCE_CYLINDER,
        reach_motor: FaMotorConfig { displacement: 3.183098861837907e-6, pinion_radius: 0.025, v1: 25.0e-6, v2: 25.0e-6, beta: 1.0e9, p_s: 6.895e6, p_t: 0.0, k_v: 3.0e-8 },
        ts: 1e-3,
        rho: 3.0,
        m_v: [[0.3, 0.0], [0.0, 1.5]],
        c_v: [0.2, 5.0],
        // The shipped arm runs without the passivity controller.
        po_damping: 0.0,
        po_energy: 1.0,
        observer_spring_fusion_hz: 0.0,
        // Each joint's range less 5 % at each end (fluidamp design).
        q_v_min: [0.741765, 0.42],
        q_v_max: [1.527163, 0.78],
        q_v_stop_tau: 0.2,
        pitch: FaArmAxisConfig { k_e: 144000.0, supervisor: FaSupervisorConfig { x_p_min: 0.6981317007977318, x_p_max: 1.5707963267948966, ..SUPERVISOR_DEFAULT }, ..AXIS_DEFAULT },
        reach: FaArmAxisConfig { k_e: 25900.0, supervisor: FaSupervisorConfig { x_p_min: 0.4, x_p_max: 0.8, ..SUPERVISOR_DEFAULT }, ..AXIS_DEFAULT },
    });
}

/// The physically plausible range of every field (stated with each),
/// the one-axis ABI's bounds where the quantity is the same.
fn check_physical(c: &FaArmConfig) -> Result<(), Rejected> {
    use crate::bounds::{limit, within};
    let top = at("");
    for (f, v) in [("i_b", c.i_b), ("m_b", c.m_b), ("m_r", c.m_r), ("i_r", c.i_r)] {
        within(f, v, 0.0, 1e5, "in [0, 1e5] kg or kg m^2").map_err(&top)?;
    }
    for (f, v) in [("l_b", c.l_b), ("d", c.d), ("a", c.a), ("g_x", c.g_x), ("g_y", c.g_y), ("l_mid", c.l_mid), ("r_mid", c.r_mid)] {
        within(f, v, -100.0, 100.0, "within +/-100 m").map_err(&top)?;
    }
    crate::check_cylinder(&c.pitch_cylinder).map_err(at("pitch_cylinder."))?;
    let mo = &c.reach_motor;
    let rm = at("reach_motor.");
    within("displacement", mo.displacement, 1e-9, 1e-2, "in [1e-9, 1e-2] m^3/rad").map_err(&rm)?;
    within("pinion_radius", mo.pinion_radius, 1e-3, 1.0, "in [1e-3, 1] m").map_err(&rm)?;
    within("v1", mo.v1, 1e-8, 1.0, "in [1e-8, 1] m^3").map_err(&rm)?;
    within("v2", mo.v2, 1e-8, 1.0, "in [1e-8, 1] m^3").map_err(&rm)?;
    crate::bounds::supply(mo.beta, mo.p_s, mo.p_t, mo.k_v).map_err(&rm)?;
    within("ts", c.ts, 1e-6, 1.0, "in [1e-6, 1] s").map_err(&top)?;
    within("rho", c.rho, 0.0, 1000.0, "in [0, 1000]").map_err(&top)?;
    for v in c.m_v.iter().flatten() {
        within("m_v", *v, -1e5, 1e5, "entries within +/-1e5").map_err(&top)?;
    }
    for v in c.c_v {
        within("c_v", v, 0.0, 1e9, "in [0, 1e9] N m s/rad or N s/m").map_err(&top)?;
    }
    within("po_damping", c.po_damping, 0.0, 1e9, "in [0, 1e9] N s/m").map_err(&top)?;
    within("po_energy", c.po_energy, f64::MIN_POSITIVE, 1e6, "in (0, 1e6] J").map_err(&top)?;
    within("observer_spring_fusion_hz", c.observer_spring_fusion_hz, 0.0, 0.5 / c.ts, "in [0, 1/(2 T_s)] Hz").map_err(&top)?;
    for j in 0..2 {
        limit("q_v_min", c.q_v_min[j], 100.0, f64::NEG_INFINITY, "within +/-100, or -INFINITY").map_err(&top)?;
        limit("q_v_max", c.q_v_max[j], 100.0, f64::INFINITY, "within +/-100, or +INFINITY").map_err(&top)?;
    }
    within("q_v_stop_tau", c.q_v_stop_tau, 0.0, 10.0, "in [0, 10] s").map_err(&top)?;
    axis(&c.pitch, c.ts).map_err(at("pitch."))?;
    axis(&c.reach, c.ts).map_err(at("reach."))?;
    check_supervisor(&c.pitch.supervisor, c.pitch_cylinder.p_s).map_err(at("pitch.supervisor."))?;
    check_supervisor(&c.reach.supervisor, mo.p_s).map_err(at("reach.supervisor."))?;
    Ok(())
}

fn axis(a: &FaArmAxisConfig, ts: f64) -> Result<(), ParamError> {
    crate::bounds::within("u_safe", a.u_safe, -1.0, 1.0, "in [-1, 1]")?;
    crate::bounds::axis(&crate::bounds::Axis { b: a.b, k_e: a.k_e, k_f: a.k_f, observer_bandwidth: a.observer_bandwidth, force_rate_hz: a.force_rate_hz, spool_bandwidth_hz: a.spool_bandwidth_hz, spool_damping: a.spool_damping, loop_delay: a.loop_delay, plan_periods: a.plan_periods, horizon_periods: a.horizon_periods }, ts)
}

/// The axis' settings as the scenario's `[controller.pitch]` table holds them.
fn axis_config(a: &FaArmAxisConfig) -> (AxisConfig, RigValve) {
    let opt = |n: u32| (n != 0).then_some(n as usize);
    let cfg = AxisConfig {
        b: a.b,
        k_e: a.k_e,
        k_f: a.k_f,
        lambda: a.lambda,
        accel_weight: a.accel_weight,
        observer_bandwidth: a.observer_bandwidth,
        observer_force_weight: a.observer_force_weight,
        u_safe: a.u_safe,
        force_rate_hz: a.force_rate_hz,
        valve_model: ValveModelConfig { plan_periods: opt(a.plan_periods), horizon_periods: opt(a.horizon_periods), ..ValveModelConfig::default() },
    };
    (cfg, RigValve { spool_bandwidth_hz: a.spool_bandwidth_hz, spool_damping: a.spool_damping, loop_delay: a.loop_delay })
}

fn build(c: &FaArmConfig) -> Result<Ctrl, Rejected> {
    check_physical(c)?;
    let arm = PolarArm::new(c.i_b, c.m_b, c.l_b, c.m_r, c.i_r, c.d, c.a, c.g_x, c.g_y, c.l_mid, c.r_mid).map_err(at(""))?;
    let y = &c.pitch_cylinder;
    let cylinder = HydraulicModel::new(y.a1, y.a2, y.l10, y.l20, y.beta, y.p_s, y.p_t, y.k_v).map_err(at("pitch_cylinder."))?;
    let m = &c.reach_motor;
    let motor = HydraulicMotorModel::new(m.displacement, m.pinion_radius, m.v1, m.v2, m.beta, m.p_s, m.p_t, m.k_v).map_err(at("reach_motor."))?;
    let ((pitch, pitch_valve), (reach, reach_valve)) = (axis_config(&c.pitch), axis_config(&c.reach));
    // Each axis' own checks first, so that a refusal names its axis.
    for (prefix, a, v) in [("pitch.", &pitch, &pitch_valve), ("reach.", &reach, &reach_valve)] {
        a.gains().map_err(at(prefix))?;
        a.valve_model.build(v, c.ts).map_err(at(prefix))?;
    }
    let stops = JointStops { q_v_min: Some(c.q_v_min), q_v_max: Some(c.q_v_max), q_v_stop_tau: c.q_v_stop_tau };
    // The scenario's own builder (fluidamp-core config.rs), so the ABI and
    // the simulator build one law.
    let p = coordination_n(arm, [HydraulicDrive::Cylinder(cylinder), HydraulicDrive::Motor(motor)], c.rho, c.m_v, c.c_v, [&pitch, &reach], [pitch_valve, reach_valve], c.ts, true, c.po_damping, c.po_energy, c.observer_spring_fusion_hz, &stops)
        .map_err(at(""))?;
    // Each axis' load-cell check: the cylinder's areas, the motor's rack
    // area D_m/r_p on both ports (F_a = (p1 - p2) D_m/r_p).
    let a_m = m.displacement / m.pinion_radius;
    let sup = [supervisor_params(&c.pitch.supervisor, c.ts, c.pitch.u_safe, (y.a1, y.a2, 0.0)), supervisor_params(&c.reach.supervisor, c.ts, c.reach.u_safe, (a_m, a_m, 0.0))];
    SupervisedN::new(CoordinationN::new(p), sup).map_err(|(i, e)| if i == 0 { supervisor_rejected("pitch.", "pitch.supervisor.")(e) } else { supervisor_rejected("reach.", "reach.supervisor.")(e) })
}

fn output(o: &OutputN<2>) -> FaArmOutput {
    FaArmOutput { u: o.u, status: o.status, f_d: o.f_d, q_v: o.q_v, v_v: o.v_v, v_hat: o.v_hat }
}

/// Validates `cfg` and initialises the caller's block `ctrl` for an arm at
/// rest at the first sample `first`. Returns FLUIDAMP_OK, FLUIDAMP_ERR_NULL,
/// or FLUIDAMP_ERR_PARAM with the offending field in `err` (may be null),
/// e.g. "pitch.k_f" or "reach_motor.v1". On error the block is left
/// uninitialised (updates send zero commands with NOT_INITIALISED).
#[no_mangle]
pub extern "C" fn fluidamp_arm_init(ctrl: *mut FaArmController, cfg: *const FaArmConfig, first: *const FaArmSensed, err: *mut crate::FaParamError) -> i32 {
    crate::init_block(ctrl, cfg, first, err, |c, s0| {
        let k = build(c)?;
        let st = k.init(&axes(s0));
        Ok(Slot { magic: MAGIC, ctrl: k, st })
    })
}

/// One control period: `s` sampled now, `dt` the measured time since the
/// previous update [s] (one further from T_s than `deadline_tolerance`, or
/// not finite and positive, is a DEADLINE fault; BAD_PERIOD as well for the
/// latter). Never fails: a null or uninitialised
/// block returns zero commands with FAULT | NOT_INITIALISED; a null sample
/// counts as a non-finite one. A fault (any axis' check, or INVALID_OUTPUT
/// when the law itself could not compute a command) sends each axis its
/// `u_safe` and stays latched, FAULT set with its cause, until
/// `fluidamp_arm_reenable`.
#[no_mangle]
pub extern "C" fn fluidamp_arm_update(ctrl: *mut FaArmController, s: *const FaArmSensed, dt: f64) -> FaArmOutput {
    let Some(sl) = slot(ctrl) else {
        return FaArmOutput { u: [0.0; 2], status: status::FAULT | status::NOT_INITIALISED, f_d: [0.0; 2], q_v: [0.0; 2], v_v: [0.0; 2], v_hat: [0.0; 2] };
    };
    let sensed = if s.is_null() {
        [Sensed::new(f64::NAN, f64::NAN, f64::NAN); 2]
    } else {
        // SAFETY: non-null; the caller passes a readable FaArmSensed.
        axes(unsafe { &*s })
    };
    output(&sl.ctrl.update(&mut sl.st, &sensed, dt))
}

/// Leaves a latched fault (operator action): refused with
/// FLUIDAMP_ERR_REFUSED while the latest update's sample, or `s`, still
/// fails a check of any axis (the failing bits go to `violations`, which
/// may be null). On
/// success the virtual system restarts on the measured joint motion and
/// rho ramps up.
#[no_mangle]
pub extern "C" fn fluidamp_arm_reenable(ctrl: *mut FaArmController, s: *const FaArmSensed, violations: *mut u32) -> i32 {
    let Some(sl) = slot(ctrl) else {
        return FLUIDAMP_ERR_NULL;
    };
    if s.is_null() {
        return FLUIDAMP_ERR_NULL;
    }
    // SAFETY: non-null; the caller passes a readable FaArmSensed.
    let sensed = axes(unsafe { &*s });
    match sl.ctrl.reenable(&mut sl.st, &sensed) {
        Ok(()) => FLUIDAMP_OK,
        Err(v) => {
            crate::fill(violations, v);
            FLUIDAMP_ERR_REFUSED
        }
    }
}

/// The latched cause bits (0 when running, or for a null/uninitialised block).
#[no_mangle]
pub extern "C" fn fluidamp_arm_fault_cause(ctrl: *mut FaArmController) -> u32 {
    slot(ctrl).map_or(0, |sl| sl.st.cause)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FLUIDAMP_ERR_PARAM;
    use fluidamp_sim::arm::ArmScenario;
    use fluidamp_core::control::SensedN;
    use fluidamp_sim::ScenarioText;

    fn default_config() -> FaArmConfig {
        let mut cfg = core::mem::MaybeUninit::<FaArmConfig>::uninit();
        fluidamp_arm_config_default(cfg.as_mut_ptr());
        // SAFETY: written by the call above.
        unsafe { cfg.assume_init() }
    }

    /// The shipped 2-DOF rig with 100 Hz spools, as the simulator reads it.
    fn shipped() -> ArmScenario {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/valves/hydraulic_2dof_free_load_100hz_spool.toml");
        ArmScenario::from_toml(&std::fs::read_to_string(path).unwrap(), path).unwrap()
    }

    /// At rest at the start configuration, then a plausible motion with
    /// noisy load cells, from the seed.
    fn sample(k: usize, seed: &mut u64) -> FaArmSensed {
        let t = k as f64 * 1e-3;
        let mut r = || crate::tests::lcg(seed) - 0.5;
        FaArmSensed {
            q: [1.134 + 0.05 * (3.0 * t).sin(), 0.6 + 0.04 * (2.0 * t).sin()],
            f_a: [2400.0 + 200.0 * r(), 40.0 + 20.0 * r()],
            f_h: [10.0 * (3.0 * t).cos() + 2.0 * r(), 30.0 + 5.0 * r()],
            p1: [f64::NAN; 2],
            p2: [f64::NAN; 2],
            p_s: [f64::NAN; 2],
        }
    }

    fn sensed_n(s: &FaArmSensed) -> SensedN<2> {
        SensedN::of_axes(&axes(s))
    }

    #[test]
    fn the_default_configuration_builds_the_law_of_the_shipped_file() {
        // The whole parameter set (mechanism, drives, gains, valve models,
        // stops, passivity controller) compares equal, not only the fields.
        let from_abi = build(&default_config()).ok().expect("the default builds");
        assert_eq!(*from_abi.inner(), shipped().controller().expect("a coordination file"));
    }

    #[test]
    fn updates_through_the_abi_are_the_simulators_law_bit_for_bit() {
        let law = shipped().controller().unwrap();
        let cfg = default_config();
        let mut seed = 3u64;
        let first = sample(0, &mut seed);
        let mut block = FaArmController { opaque: [0; FLUIDAMP_ARM_CONTROLLER_WORDS] };
        assert_eq!(fluidamp_arm_init(&mut block, &cfg, &first, core::ptr::null_mut()), FLUIDAMP_OK);
        // The default supervisor passes healthy samples through: compare with the bare law.
        let mut st = law.init(&sensed_n(&first));
        let mut moved = 0.0f64;
        for k in 1..2000 {
            let s = sample(k, &mut seed);
            let o = fluidamp_arm_update(&mut block, &s, cfg.ts);
            let r = law.update(&mut st, &sensed_n(&s), cfg.ts);
            for i in 0..2 {
                assert_eq!((o.u[i].to_bits(), o.q_v[i].to_bits(), o.f_d[i].to_bits()), (r.u[i].to_bits(), r.q_v[i].to_bits(), r.f_d[i].to_bits()), "update {k}, axis {i}");
                assert!(o.u[i].is_finite() && o.u[i].abs() <= 1.0);
                moved = moved.max(o.u[i].abs());
            }
            assert_eq!(o.status, r.status, "update {k}");
            assert_eq!(o.status & status::FAULTS, 0, "update {k}: {:#x}", o.status);
        }
        // The samples move the valves (not a comparison of two zeros).
        assert!(moved > 1e-3, "largest |u| {moved}");
    }

    fn field_name(e: &crate::FaParamError) -> String {
        e.field.iter().take_while(|&&c| c != 0).map(|&c| c as u8 as char).collect()
    }

    #[test]
    fn bad_settings_are_refused_naming_the_field() {
        type Set = fn(&mut FaArmConfig);
        let cases: [(Set, &str); 16] = [
            (|c| c.i_b = 0.0, "i_b"),
            (|c| c.g_y = 0.3, "g_y"),
            (|c| c.l_mid = 1e3, "l_mid"),
            (|c| c.pitch_cylinder.a2 = 1e-3, "pitch_cylinder.a2"),
            (|c| c.pitch_cylinder.p_t = c.pitch_cylinder.p_s, "pitch_cylinder.p_t"),
            (|c| c.reach_motor.v1 = 0.0, "reach_motor.v1"),
            (|c| c.reach_motor.k_v = f64::NAN, "reach_motor.k_v"),
            (|c| c.ts = 5e-324, "ts"),
            (|c| c.m_v = [[1.0, 2.0], [2.0, 1.0]], "m_v"),
            (|c| c.c_v[1] = -1.0, "c_v"),
            (|c| c.q_v_max[0] = c.q_v_min[0], "q_v_max"),
            (|c| c.q_v_min[1] = f64::NAN, "q_v_min"),
            (|c| c.pitch.k_f = -1.0, "pitch.k_f"),
            (|c| c.pitch.observer_force_weight = 2.0, "pitch.observer_force_weight"),
            (|c| c.reach.loop_delay = 1.0, "reach.loop_delay"),
            (|c| c.reach.spool_damping = 0.0, "reach.spool_damping"),
        ];
        let first = sample(0, &mut 1);
        for (set, name) in cases {
            let mut cfg = default_config();
            set(&mut cfg);
            let mut block = FaArmController { opaque: [0; FLUIDAMP_ARM_CONTROLLER_WORDS] };
            let mut err = crate::FaParamError { field: [0; 48], value: 0.0 };
            assert_eq!(fluidamp_arm_init(&mut block, &cfg, &first, &mut err), FLUIDAMP_ERR_PARAM, "{name}");
            assert_eq!(field_name(&err), name);
            // Refused means unusable: the safe command, NOT_INITIALISED.
            let o = fluidamp_arm_update(&mut block, &first, 1e-3);
            assert_eq!((o.u, o.status), ([0.0; 2], status::FAULT | status::NOT_INITIALISED), "{name}");
        }
    }

    #[test]
    fn a_bad_sample_latches_the_safe_command_until_reenable() {
        let mut cfg = default_config();
        cfg.reach.u_safe = 0.05;
        let mut seed = 5u64;
        let good = sample(0, &mut seed);
        let mut block = FaArmController { opaque: [0xdead_beef; FLUIDAMP_ARM_CONTROLLER_WORDS] };
        assert_eq!(fluidamp_arm_update(&mut block, &good, 1e-3).status & status::NOT_INITIALISED, status::NOT_INITIALISED);
        assert_eq!(fluidamp_arm_init(core::ptr::null_mut(), &cfg, &good, core::ptr::null_mut()), FLUIDAMP_ERR_NULL);
        assert_eq!(fluidamp_arm_init(&mut block, &cfg, &good, core::ptr::null_mut()), FLUIDAMP_OK);
        for k in 1..100 {
            assert_eq!(fluidamp_arm_update(&mut block, &sample(k, &mut seed), 1e-3).status & status::FAULTS, 0);
        }
        let bad = FaArmSensed { f_h: [f64::NAN, 0.0], ..good };
        let o = fluidamp_arm_update(&mut block, &bad, 1e-3);
        assert_eq!((o.u, o.status), ([0.0, 0.05], status::FAULT | status::NONFINITE_INPUT));
        // Latched: good samples keep the safe command, the cause is told.
        let o = fluidamp_arm_update(&mut block, &good, 1e-3);
        assert_eq!((o.u, o.status), ([0.0, 0.05], status::FAULT | status::NONFINITE_INPUT));
        assert_eq!(fluidamp_arm_fault_cause(&mut block), status::NONFINITE_INPUT);
        let o = fluidamp_arm_update(&mut block, core::ptr::null(), 1e-3);
        assert!(o.status & status::FAULT != 0 && o.u.iter().all(|u| u.is_finite()));
        let mut v = 0;
        assert_eq!(fluidamp_arm_reenable(&mut block, &bad, &mut v), FLUIDAMP_ERR_REFUSED);
        assert_eq!(v, status::NONFINITE_INPUT);
        // Judged on the latest update's checks: the null sample's until a good one.
        assert_eq!(fluidamp_arm_reenable(&mut block, &good, &mut v), FLUIDAMP_ERR_REFUSED);
        fluidamp_arm_update(&mut block, &good, 1e-3);
        assert_eq!(fluidamp_arm_reenable(&mut block, &good, &mut v), FLUIDAMP_OK);
        assert_eq!(fluidamp_arm_fault_cause(&mut block), 0);
        // Running again, rho ramping up over ramp_time (0.5 s), then as before.
        for k in 1..600 {
            let o = fluidamp_arm_update(&mut block, &sample(k, &mut seed), 1e-3);
            assert_eq!(o.status & status::FAULTS, 0, "update {k} after re-enable: {:#x}", o.status);
            // (not judged within 10 updates of the ramp's end, where summing dt rounds)
            if !(490..510).contains(&k) {
                assert_eq!(o.status & status::RAMPING != 0, k < 500, "update {k}: {:#x}", o.status);
            }
            assert!(o.u.iter().all(|u| u.is_finite() && u.abs() <= 1.0));
        }
    }

    /// The ABI's supervisor fields give the core the parameters the
    /// simulator builds from an arm file's `[supervisor.pitch]` and
    /// `[supervisor.reach]` tables (every check of both axes on).
    #[test]
    fn the_supervisor_fields_are_the_scenarios_tables() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/faults/hydraulic_2dof_stuck_reach_encoder.toml");
        let sc = ArmScenario::from_toml(&std::fs::read_to_string(path).unwrap(), path).unwrap();
        let want = sc.supervisor_params().expect("the file supervises both axes");
        let mut cfg = default_config();
        let set = |a: &mut FaArmAxisConfig, x: [f64; 2], f_a: f64, rate_x: f64, stuck: f64, force_tol: f64| {
            a.u_safe = 0.0;
            a.supervisor = FaSupervisorConfig {
                deadline_tolerance: 0.25,
                x_p_min: x[0],
                x_p_max: x[1],
                f_a_min: -f_a,
                f_a_max: f_a,
                f_h_min: -500.0,
                f_h_max: 500.0,
                pressure_min: -1.0e5,
                pressure_max: 8.0e6,
                max_rate_x_p: rate_x,
                max_rate_f_a: 5.0e6,
                max_rate_f_h: 2.0e5,
                max_rate_pressure: 1.0e10,
                stale_samples: 50,
                stuck_displacement: stuck,
                has_pressures: 1,
                p_s_min: 5.0e6,
                force_tolerance: force_tol,
                force_samples: 3,
                ..SUPERVISOR_DEFAULT
            };
        };
        set(&mut cfg.pitch, [0.6981317007977318, 1.5707963267948966], 4000.0, 10.0, 2.0e-4, 200.0);
        set(&mut cfg.reach, [0.4, 0.8], 1500.0, 2.0, 5.0e-4, 100.0);
        let k = build(&cfg).ok().expect("builds");
        for (i, w) in want.iter().enumerate() {
            assert_eq!(k.params(i), w, "axis {i}");
        }
        // The rig's ramp must agree across the axes.
        cfg.reach.supervisor.ramp_time = 0.25;
        assert_eq!(build(&cfg).err().map(|e| format!("{}{}", e.prefix, e.e.field)).as_deref(), Some("reach.supervisor.ramp_time"));
    }

    /// The rig checks of each axis through the ABI: a joint out of its
    /// range, and a pressure of the reach motor out of its transducer's
    /// range, each latch both valves at their `u_safe` with the cause; a
    /// re-enable is refused until the sample is back.
    #[test]
    fn each_axis_rig_checks_latch_both_valves() {
        let mut cfg = default_config();
        cfg.pitch.u_safe = -0.02;
        cfg.reach.u_safe = 0.03;
        cfg.reach.supervisor.has_pressures = 1;
        cfg.reach.supervisor.pressure_min = -1.0e5;
        cfg.reach.supervisor.pressure_max = 8.0e6;
        let mut seed = 17u64;
        let with_p = |mut s: FaArmSensed| {
            s.p1[1] = 2.0e6;
            s.p2[1] = 1.5e6;
            s
        };
        type Spoil = fn(&mut FaArmSensed);
        let cases: [(Spoil, u32); 3] = [(|s| s.q[0] = 1.6, status::OUT_OF_RANGE), (|s| s.q[1] = 0.35, status::OUT_OF_RANGE), (|s| s.p1[1] = 9.0e6, status::OUT_OF_RANGE)];
        for (spoil, cause) in cases {
            let mut block = FaArmController { opaque: [0; FLUIDAMP_ARM_CONTROLLER_WORDS] };
            assert_eq!(fluidamp_arm_init(&mut block, &cfg, &with_p(sample(0, &mut seed)), core::ptr::null_mut()), FLUIDAMP_OK);
            for k in 1..100 {
                let o = fluidamp_arm_update(&mut block, &with_p(sample(k, &mut seed)), 1e-3);
                assert_eq!(o.status & status::FAULTS, 0, "update {k}: {:#x}", o.status);
            }
            let mut bad = with_p(sample(100, &mut seed));
            spoil(&mut bad);
            let o = fluidamp_arm_update(&mut block, &bad, 1e-3);
            assert_eq!((o.u, o.status & (status::FAULT | cause)), ([-0.02, 0.03], status::FAULT | cause), "{:#x}", o.status);
            assert_eq!(fluidamp_arm_fault_cause(&mut block) & cause, cause);
            let mut v = 0;
            assert_eq!(fluidamp_arm_reenable(&mut block, &bad, &mut v), FLUIDAMP_ERR_REFUSED);
            assert_eq!(v & cause, cause);
            let good = with_p(sample(101, &mut seed));
            fluidamp_arm_update(&mut block, &good, 1e-3);
            assert_eq!(fluidamp_arm_reenable(&mut block, &good, &mut v), FLUIDAMP_OK);
            let o = fluidamp_arm_update(&mut block, &with_p(sample(102, &mut seed)), 1e-3);
            assert_eq!(o.status & (status::FAULTS | status::RAMPING), status::RAMPING, "{:#x}", o.status);
        }
    }

    #[test]
    fn absurd_values_are_refused_or_give_finite_commands() {
        // Every f64 field of the configuration set to values no rig has:
        // each is refused naming its field, or accepted and then every
        // update gives finite commands in [-1, 1] and FAULT only with a cause.
        type Field = (&'static str, fn(&mut FaArmConfig) -> &mut f64);
        let fields: Vec<Field> = vec![
            ("i_b", |c| &mut c.i_b), ("m_b", |c| &mut c.m_b), ("l_b", |c| &mut c.l_b), ("m_r", |c| &mut c.m_r), ("i_r", |c| &mut c.i_r),
            ("d", |c| &mut c.d), ("a", |c| &mut c.a), ("g_x", |c| &mut c.g_x), ("g_y", |c| &mut c.g_y), ("l_mid", |c| &mut c.l_mid),
            ("r_mid", |c| &mut c.r_mid), ("pitch_cylinder.a1", |c| &mut c.pitch_cylinder.a1), ("pitch_cylinder.l10", |c| &mut c.pitch_cylinder.l10),
            ("pitch_cylinder.beta", |c| &mut c.pitch_cylinder.beta), ("pitch_cylinder.p_s", |c| &mut c.pitch_cylinder.p_s),
            ("pitch_cylinder.k_v", |c| &mut c.pitch_cylinder.k_v), ("reach_motor.displacement", |c| &mut c.reach_motor.displacement),
            ("reach_motor.pinion_radius", |c| &mut c.reach_motor.pinion_radius), ("reach_motor.v2", |c| &mut c.reach_motor.v2),
            ("reach_motor.beta", |c| &mut c.reach_motor.beta), ("ts", |c| &mut c.ts), ("rho", |c| &mut c.rho), ("m_v", |c| &mut c.m_v[1][1]),
            ("c_v", |c| &mut c.c_v[0]), ("po_damping", |c| &mut c.po_damping), ("po_energy", |c| &mut c.po_energy),
            ("observer_spring_fusion_hz", |c| &mut c.observer_spring_fusion_hz), ("q_v_stop_tau", |c| &mut c.q_v_stop_tau),
            ("pitch.b", |c| &mut c.pitch.b), ("pitch.k_e", |c| &mut c.pitch.k_e), ("pitch.k_f", |c| &mut c.pitch.k_f),
            ("pitch.lambda", |c| &mut c.pitch.lambda), ("pitch.accel_weight", |c| &mut c.pitch.accel_weight),
            ("pitch.observer_bandwidth", |c| &mut c.pitch.observer_bandwidth), ("reach.u_safe", |c| &mut c.reach.u_safe),
            ("reach.force_rate_hz", |c| &mut c.reach.force_rate_hz), ("reach.spool_bandwidth_hz", |c| &mut c.reach.spool_bandwidth_hz),
            ("reach.loop_delay", |c| &mut c.reach.loop_delay),
        ];
        let absurd = [5e-324, -5e-324, 1e308, -1e308, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0, 1e30, 1e-30];
        let mut seed = 9u64;
        let (mut refused, mut accepted) = (0, 0);
        for (name, get) in &fields {
            for &v in &absurd {
                let mut cfg = default_config();
                *get(&mut cfg) = v;
                let first = sample(0, &mut seed);
                let mut block = FaArmController { opaque: [0; FLUIDAMP_ARM_CONTROLLER_WORDS] };
                let mut err = crate::FaParamError { field: [0; 48], value: 0.0 };
                match fluidamp_arm_init(&mut block, &cfg, &first, &mut err) {
                    FLUIDAMP_ERR_PARAM => {
                        // A bad value can also make a later check fail first
                        // (l_mid far from the linkage's geometry); most name themselves.
                        if field_name(&err) == *name {
                            refused += 1;
                        }
                    }
                    FLUIDAMP_OK => {
                        accepted += 1;
                        for k in 1..200 {
                            let o = fluidamp_arm_update(&mut block, &sample(k, &mut seed), cfg.ts);
                            assert!(o.u.iter().all(|u| u.is_finite() && u.abs() <= 1.0), "{name} = {v:e}: {:?}", o.u);
                            let causes = status::FAULTS & !status::FAULT;
                            assert_eq!(o.status & status::FAULT != 0, o.status & causes != 0, "{name} = {v:e}: {:#x}", o.status);
                        }
                    }
                    other => panic!("{name} = {v:e}: {other}"),
                }
            }
        }
        assert!(refused >= 4 * fields.len() && accepted > 10, "{refused} refused by name, {accepted} accepted, of {}", fields.len() * absurd.len());
    }
}

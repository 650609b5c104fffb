//! C ABI over fluidamp-core: the paper's coordination controller for a
//! valve-controlled hydraulic or pneumatic cylinder, wrapped in the fault
//! supervisor; and the n-DOF controller of the 2-DOF polar arm ([`arm`]).
//!
//! Memory is the caller's: a [`FaController`] is a plain block of
//! `FLUIDAMP_CONTROLLER_WORDS` 64-bit words (static, stack or wherever the
//! target keeps its control data); [`fluidamp_hydraulic_init`] (or
//! [`fluidamp_pneumatic_init`]) validates the
//! configuration and writes parameters and state into it. Nothing here
//! allocates, and no call panics or unwinds: a null or uninitialised
//! controller gets the safe command with `FLUIDAMP_STATUS_NOT_INITIALISED`.
//!
//! A typical loop, every T_s:
//! ```c
//! FaOutput o = fluidamp_update(&ctrl, &sensed, dt_measured);
//! set_valve(o.u);
//! if (o.status & FLUIDAMP_STATUS_FAULT) { /* report; re-enable by operator action */ }
//! ```
// The C boundary is raw pointers by nature; each unsafe block says why it holds.
#![allow(unsafe_code)]

use core::mem::{align_of, size_of};
use fluidamp_core::actuator::{ActuatorModel, Sensed};
use fluidamp_core::config::{CoordinationConfig, DiscretisationKind, RigValve, ValveModelConfig};
use fluidamp_core::control::{status, Controller, Coordination, ForceCheck, Range, Reenable, Supervised, SupervisedState, SupervisorParams};
use fluidamp_core::error::ParamError;
use fluidamp_core::hydraulic::HydraulicModel;
use fluidamp_core::pneumatic::{Iso6358, PneumaticModel};

pub mod arm;
pub use arm::*;

/// Version of this interface: bumped whenever `FaHydraulicConfig`, the
/// default configuration or the status bits change, so a caller can check it
/// was built against the header of the library it links (7: the
/// supervisor's fields became `FaSupervisorConfig`, `law.supervisor` and
/// each arm axis' `supervisor`, with the arm's own checks, and
/// `FaArmSensed` gained the actuators' pressures and supply; 6:
/// `FaHydraulicConfig` became `{ cylinder, law }` and refused fields are
/// named with their place, `law.m_v`; the pneumatic rig's
/// `fluidamp_pneumatic_init` and the 2-DOF arm's `fluidamp_arm_*`; 5: the status bit
/// `FLUIDAMP_STATUS_VIRTUAL_STOP`, not a fault; 4: the coordination stiffness
/// `k_e` and the virtual end stops `x_v_min`, `x_v_max`, `x_v_stop_tau`
/// joined the configuration, and the default carries the designed ones; 3:
/// the lead and horizon fields gave way to the controller's valve model,
/// plan and prediction settings and the position fusion).
pub const FLUIDAMP_ABI_VERSION: u32 = 7;

/// The [`FLUIDAMP_ABI_VERSION`] the library was built with.
#[no_mangle]
pub extern "C" fn fluidamp_abi_version() -> u32 {
    FLUIDAMP_ABI_VERSION
}

/// Size of a controller block in 64-bit words (2 KiB: room for the
/// parameters and state to grow without changing the ABI).
pub const FLUIDAMP_CONTROLLER_WORDS: usize = 256;

/// Status bits of [`FaOutput::status`] (same values as fluidamp-core's `status`).
pub const FLUIDAMP_STATUS_SATURATED: u32 = 1 << 0;
pub const FLUIDAMP_STATUS_NONFINITE_INPUT: u32 = 1 << 1;
pub const FLUIDAMP_STATUS_BAD_PERIOD: u32 = 1 << 2;
pub const FLUIDAMP_STATUS_FAULT: u32 = 1 << 3;
pub const FLUIDAMP_STATUS_OUT_OF_RANGE: u32 = 1 << 4;
pub const FLUIDAMP_STATUS_RATE: u32 = 1 << 5;
pub const FLUIDAMP_STATUS_STUCK: u32 = 1 << 6;
pub const FLUIDAMP_STATUS_DEADLINE: u32 = 1 << 7;
pub const FLUIDAMP_STATUS_SUPPLY_LOST: u32 = 1 << 8;
pub const FLUIDAMP_STATUS_FORCE_MISMATCH: u32 = 1 << 9;
pub const FLUIDAMP_STATUS_INVALID_OUTPUT: u32 = 1 << 10;
pub const FLUIDAMP_STATUS_RAMPING: u32 = 1 << 11;
pub const FLUIDAMP_STATUS_NOT_INITIALISED: u32 = 1 << 12;
/// Not a fault: a virtual end stop (`x_v_min`, `x_v_max`) held the virtual mass this update.
pub const FLUIDAMP_STATUS_VIRTUAL_STOP: u32 = 1 << 13;

/// Return codes.
pub const FLUIDAMP_OK: i32 = 0;
/// A pointer argument was null.
pub const FLUIDAMP_ERR_NULL: i32 = -1;
/// A configuration value was rejected; see the [`FaParamError`].
pub const FLUIDAMP_ERR_PARAM: i32 = -2;
/// Re-enable refused: the latest sample still fails a check.
pub const FLUIDAMP_ERR_REFUSED: i32 = -3;

/// Caller-owned controller memory. Treat as opaque.
#[repr(C)]
pub struct FaController {
    pub opaque: [u64; FLUIDAMP_CONTROLLER_WORDS],
}

/// One sample of the rig's sensors, SI. Channels the rig lacks are NaN.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaSensed {
    /// Piston position x_p [m].
    pub x_p: f64,
    /// Actuator force F_a [N].
    pub f_a: f64,
    /// Human (handle) force F_h [N].
    pub f_h: f64,
    /// Cap / rod chamber pressures [Pa gauge; absolute on a pneumatic rig].
    pub p1: f64,
    pub p2: f64,
    /// Supply pressure [Pa gauge; absolute on a pneumatic rig].
    pub p_s: f64,
}

/// What one update returns.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaOutput {
    /// Valve command u in [-1, 1]; always finite.
    pub u: f64,
    /// FLUIDAMP_STATUS_* bits.
    pub status: u32,
    /// Desired actuator force F_d = rho F_h [N].
    pub f_d: f64,
    /// Virtual-mass position [m] and velocity [m/s].
    pub x_v: f64,
    pub v_v: f64,
    /// Estimated plant velocity [m/s].
    pub v_p_hat: f64,
}

/// A hydraulic cylinder behind its servo valve (eq. 5-10), SI: the 1-DOF
/// rig's actuator and the arm's pitch actuator.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaCylinderConfig {
    /// Cap area A1, rod-side area A2 [m^2], each in [1e-6, 1] (a 1.1 mm to
    /// 1.1 m bore) with A2 <= A1; effective chamber lengths at x = 0, dead
    /// volume included, L10, L20 [m], in [1e-4, 10].
    pub a1: f64,
    pub a2: f64,
    pub l10: f64,
    pub l20: f64,
    /// Effective bulk modulus [Pa], in [1e6, 1e10] (oil with much entrained
    /// air to stiffer than any liquid).
    pub beta: f64,
    /// Supply pressure [Pa gauge], in [1e4, 1e8] (0.1 to 1000 bar); tank
    /// pressure [Pa gauge], in [0, p_s).
    pub p_s: f64,
    pub p_t: f64,
    /// Valve flow gain per land at full opening, Q = k_v u sqrt(dp)
    /// [m^3/(s sqrt(Pa))], in [1e-12, 1e-3] (1e-4 to 1e5 L/min at 35 bar).
    pub k_v: f64,
}

/// A pneumatic cylinder behind its proportional valve (eq. 11-16), SI,
/// pressures absolute.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaPneumaticCylinderConfig {
    /// Cap and rod-side areas [m^2], each in [1e-6, 1], a2 <= a1; effective
    /// chamber lengths at x = 0, dead volume included [m], in [1e-4, 10].
    pub a1: f64,
    pub a2: f64,
    pub l10: f64,
    pub l20: f64,
    /// Air temperature [K] in [200, 400]; atmosphere [Pa abs] in [1e4, 2e5];
    /// supply [Pa abs] above it, at most 1e7.
    pub temperature: f64,
    pub p_atm: f64,
    pub p_s: f64,
    /// Valve, each metering edge an ISO 6358 path: sonic conductance at
    /// full opening [m^3/(s Pa)] in [1e-12, 1e-5], critical pressure ratio
    /// [-] in [0, 0.99], and the pressure ratio above which the flow is
    /// linear [-], in (valve_b, 1).
    pub valve_c: f64,
    pub valve_b: f64,
    pub laminar_ratio: f64,
}

/// The fault supervisor's checks on one axis (docs/realtime.md), SI: the
/// one-axis rig's `law.supervisor` and each arm axis' `supervisor`. On the
/// arm, the position is the axis' joint coordinate q (rad or m), the
/// forces its actuator's and the handle's component along the world axis
/// of the same index. +/-INFINITY switches a limit off; pressures are gauge
/// on a hydraulic rig and absolute on a pneumatic one.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaSupervisorConfig {
    /// Deadline tolerance (fraction of T_s) in (0, 1].
    pub deadline_tolerance: f64,
    /// Ranges, min < max, each finite or -INFINITY / +INFINITY (off):
    /// position [m or rad] within +/-100, actuator and human force [N]
    /// within +/-1e8, chamber pressures [Pa] within +/-1e9.
    pub x_p_min: f64,
    pub x_p_max: f64,
    pub f_a_min: f64,
    pub f_a_max: f64,
    pub f_h_min: f64,
    pub f_h_max: f64,
    pub pressure_min: f64,
    pub pressure_max: f64,
    /// Largest plausible rates, > 0 and at most 1e4 m/s (or rad/s),
    /// 1e12 N/s, 1e12 N/s, 1e15 Pa/s, or +INFINITY (off).
    pub max_rate_x_p: f64,
    pub max_rate_f_a: f64,
    pub max_rate_f_h: f64,
    pub max_rate_pressure: f64,
    /// Bit-identical repeats that make a noisy channel stale (0 = off).
    pub stale_samples: u32,
    /// Stuck-encoder residual [m of actuator travel], in (0, 100], or
    /// INFINITY (off).
    pub stuck_displacement: f64,
    /// Nonzero if p1 and p2 are measured (checked for finiteness, range,
    /// rate); required on a pneumatic rig, whose law reads them.
    pub has_pressures: u32,
    /// Minimum supply pressure [Pa], in [0, the actuator's p_s]; 0 = no supply sensor.
    pub p_s_min: f64,
    /// Load cell vs chamber-pressure force: tolerance [N] in [0, 1e8]
    /// (0 = off), consecutive samples.
    pub force_tolerance: f64,
    pub force_samples: u32,
    /// Velocity filter for re-enable [s] in [0, 10]; rho ramp duration [s]
    /// in [0, 100] and starting fraction [-] in [0, 1] (on the arm the
    /// ramp is the rig's: both axes must give the same).
    pub velocity_tau: f64,
    pub ramp_time: f64,
    pub rho_start: f64,
}

/// The controller and its supervisor, for any one-axis actuator, SI. In
/// the supervisor fields, +/-INFINITY switches a limit off. Pressures are
/// gauge on a hydraulic rig and absolute on a pneumatic one.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaLawConfig {
    /// Amplification rho [-] in [0, 1000], virtual inertia M_v [kg] in
    /// [1e-6, 1e5], coordination damper b [N s/m] in [0, 1e9], force-loop
    /// rate k_f [1/s] in [0, 1e7], share lambda of measured velocity in the
    /// feedforward [-] in [0, 0.999].
    pub rho: f64,
    pub m_v: f64,
    pub b: f64,
    /// Coordination stiffness k_E [N/m] in [0, 1e9]: a spring between the
    /// tool and the virtual mass on E = x_p - x_v (0 = none).
    pub k_e: f64,
    pub k_f: f64,
    pub lambda: f64,
    /// Nominal plant inertia for the velocity observer [kg], in [1e-3, 1e5],
    /// and its bandwidth [rad/s], in (0, 1e8].
    pub m_p: f64,
    pub observer_bandwidth: f64,
    /// Nominal controller period T_s [s], in [1e-6, 1] (1 MHz to 1 Hz).
    pub ts: f64,
    /// The controller's model of its valve (docs/theory.md 4): spool
    /// bandwidth [Hz] in [0, 1e5] (0 = an ideal spool), its damping ratio
    /// [-] in [0.05, 5] (unused for an ideal spool), and the sampling-to-valve
    /// delay [s], at most 30 periods T_s.
    pub spool_bandwidth_hz: f64,
    pub spool_damping: f64,
    pub loop_delay: f64,
    /// Periods after the delay in which the valve plan puts the spool at
    /// rest at its target, 1..=32 (0 = the fewest that settle it), and over
    /// which the delivered force is predicted, 1..=128 (0 = the plan's).
    pub plan_periods: u32,
    pub horizon_periods: u32,
    /// Share w of the estimated acceleration in the horizon's prediction [-]
    /// in [0, 1]; bandwidth of the desired force's rate in it [Hz] in
    /// [0, 1/(2 T_s)] (0 = F_d held); crossover of the encoder / fluid-spring
    /// position fusion for the observer [Hz] in [0, 1/(2 T_s)] (0 = encoder only).
    pub accel_weight: f64,
    pub force_rate_hz: f64,
    pub observer_spring_fusion_hz: f64,
    /// Virtual end stops on x_v [m], x_v_min < x_v_max, each within +/-100
    /// or -INFINITY / +INFINITY (none): the tool is brought to rest before
    /// the cylinder's own end stops.
    pub x_v_min: f64,
    pub x_v_max: f64,
    /// Time constant of the approach to a virtual end stop [s] in [0, 10]
    /// (0 = one period).
    pub x_v_stop_tau: f64,
    /// Command on a bad sample or a latched fault [-] in [-1, 1].
    pub u_safe: f64,
    /// The fault supervisor's checks.
    pub supervisor: FaSupervisorConfig,
    /// Share of the measured F_h + F_a fed to the velocity observer as known
    /// acceleration [-], in [0, 1].
    pub observer_force_weight: f64,
    /// Virtual damper to ground c_v [N s/m] in [0, 1e9]; passivity
    /// controller: damping added while the port's energy credit is below
    /// `po_energy` [N s/m] in [0, 1e9] (0 = off), and that credit [J] in
    /// (0, 1e6] (docs/theory.md 4.1).
    pub c_v: f64,
    pub po_damping: f64,
    pub po_energy: f64,
}

/// Everything a hydraulic rig's controller needs. Start from
/// `fluidamp_hydraulic_config_default` (the reference rig) and change what
/// differs. `fluidamp_hydraulic_init` refuses, with FLUIDAMP_ERR_PARAM and
/// the field's name (`cylinder.beta`, `law.m_v`), any value outside the
/// range given with each field: wide enough for any fluid-powered tool a
/// person holds or wears, narrow enough that the update's arithmetic
/// neither overflows nor underflows.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaHydraulicConfig {
    pub cylinder: FaCylinderConfig,
    pub law: FaLawConfig,
}

/// Everything a pneumatic rig's controller needs (the hydraulic one's law
/// on the pneumatic actuator model, docs/theory.md): start from
/// `fluidamp_pneumatic_config_default` (the rig of Figs. 7-8). The law reads
/// both chamber pressures (absolute, `law.supervisor.has_pressures` = 1); on a rig
/// without a load cell pass F_a = p1 a1 - p2 a2 - p_atm (a1 - a2) (eq. 11).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaPneumaticConfig {
    pub cylinder: FaPneumaticCylinderConfig,
    pub law: FaLawConfig,
}

/// Which configuration field was rejected, NUL-terminated, and its value.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaParamError {
    pub field: [core::ffi::c_char; 48],
    pub value: f64,
}

type Hydraulic = Supervised<Coordination<HydraulicModel>>;
type Pneumatic = Supervised<Coordination<PneumaticModel>>;

/// "fluidamp" in ASCII: marks a block that an init wrote.
const MAGIC: u64 = 0x666c_7569_6461_6d70;

/// The supervised law of a block, with its state, for its actuator.
enum Law {
    Hydraulic(Hydraulic, <Hydraulic as Controller>::State),
    Pneumatic(Pneumatic, <Pneumatic as Controller>::State),
}

#[repr(C)]
struct Slot {
    magic: u64,
    law: Law,
}

impl From<&FaSensed> for Sensed {
    fn from(s: &FaSensed) -> Self {
        Sensed { x_p: s.x_p, f_a: s.f_a, f_h: s.f_h, p1: s.p1, p2: s.p2, p_s: s.p_s }
    }
}

fn safe_output() -> FaOutput {
    FaOutput { u: 0.0, status: status::FAULT | status::NOT_INITIALISED, f_d: 0.0, x_v: 0.0, v_v: 0.0, v_p_hat: 0.0 }
}

/// A controller's memory in a caller's block: `#[repr(C)]` with its
/// `u64` marker first.
///
/// # Safety
/// The implementor is `#[repr(C)]` and its first field is the `u64` that
/// holds `MAGIC` once an init wrote it.
unsafe trait Marked {
    const MAGIC: u64;
}

// SAFETY: Slot is repr(C) with `magic: u64` first.
unsafe impl Marked for Slot {
    const MAGIC: u64 = MAGIC;
}

/// Whether a caller's block `B` holds an `S` at its alignment, checked at
/// compile time where `marked` and `write_marked` are used.
struct Holds<B, S>(core::marker::PhantomData<(B, S)>);

impl<B, S> Holds<B, S> {
    const CHECK: () = assert!(size_of::<S>() <= size_of::<B>() && align_of::<S>() <= align_of::<B>(), "the block must hold the slot at its alignment");
}

/// The initialised `S` in a caller's block `B`, if its marker says an init
/// wrote it.
fn marked<'a, B, S: Marked>(c: *mut B) -> Option<&'a mut S> {
    let () = Holds::<B, S>::CHECK;
    if c.is_null() {
        return None;
    }
    // SAFETY: non-null and, per the API contract, points to a block the
    // caller owns, large and aligned enough for an S (checked at compile
    // time). Reading the marker (a u64 at offset 0, `Marked`) is valid for
    // any bit pattern; only a block an init wrote the marker into is used
    // as an S. The reference never outlives the calling C function.
    unsafe {
        let s = c as *mut S;
        if *(s as *const u64) != S::MAGIC {
            return None;
        }
        Some(&mut *s)
    }
}

/// Writes `slot` into the caller's block `c` (non-null, caller-owned).
fn write_marked<B, S: Marked>(c: *mut B, slot: S) {
    let () = Holds::<B, S>::CHECK;
    // SAFETY: the caller passes a non-null block it owns, large and aligned
    // enough for an S (checked at compile time); `write` does not read or
    // drop the previous contents.
    unsafe { (c as *mut S).write(slot) };
}

/// The initialised slot in a caller's block, if it is one.
fn slot<'a>(c: *mut FaController) -> Option<&'a mut Slot> {
    marked(c)
}

/// Non-finite samples and the deadline (50 % of T_s) checked; every
/// check that needs rig data is off.
const SUPERVISOR_DEFAULT: FaSupervisorConfig = {
    let inf = f64::INFINITY;
    FaSupervisorConfig {
        deadline_tolerance: 0.5,
        x_p_min: -inf,
        x_p_max: inf,
        f_a_min: -inf,
        f_a_max: inf,
        f_h_min: -inf,
        f_h_max: inf,
        pressure_min: -inf,
        pressure_max: inf,
        max_rate_x_p: inf,
        max_rate_f_a: inf,
        max_rate_f_h: inf,
        max_rate_pressure: inf,
        stale_samples: 0,
        stuck_displacement: inf,
        has_pressures: 0,
        p_s_min: 0.0,
        force_tolerance: 0.0,
        force_samples: 3,
        velocity_tau: 5e-3,
        ramp_time: 0.5,
        rho_start: 0.0,
    }
};

/// The reference rig's law (scenarios/hydraulic_free_load.toml) and
/// supervisor: non-finite values, the +/-0.1 m stroke and the deadline
/// (50 % of T_s) checked; the other checks need rig data and are off.
fn law_default() -> FaLawConfig {
    FaLawConfig {
        rho: 3.0,
        m_v: 0.2,
        b: 0.0,
        k_e: 145000.0,
        k_f: 50.0,
        lambda: 0.0,
        m_p: 20.0,
        observer_bandwidth: 4000.0,
        ts: 1e-3,
        spool_bandwidth_hz: 100.0,
        spool_damping: 0.7,
        loop_delay: 1e-4,
        plan_periods: 0,
        horizon_periods: 0,
        accel_weight: 0.3333,
        force_rate_hz: 0.0,
        observer_spring_fusion_hz: 0.0,
        // The reference stroke less 5 % at each end (fluidamp design).
        x_v_min: -0.09,
        x_v_max: 0.09,
        x_v_stop_tau: 0.2,
        u_safe: 0.0,
        // The reference stroke: the law's model is meaningless outside it.
        supervisor: FaSupervisorConfig { x_p_min: -0.1, x_p_max: 0.1, ..SUPERVISOR_DEFAULT },
        observer_force_weight: 0.0,
        c_v: 0.0,
        po_damping: 400.0,
        po_energy: 0.5,
    }
}

/// Fills `cfg` with the reference rig (docs/reference_rig.md): 25/12 mm
/// cylinder, 6.895 MPa supply, 100 Hz spool, rho = 3, 1 kHz, and the
/// controller of scenarios/hydraulic_free_load.toml (a test keeps the two
/// equal). For another rig, set its cylinder, supply and valve, and run
/// `fluidamp design` for the gains. The supervisor checks non-finite values,
/// the +/-0.1 m stroke and the deadline (50 % of T_s); the other checks
/// need rig data and are off.
#[no_mangle]
pub extern "C" fn fluidamp_hydraulic_config_default(cfg: *mut FaHydraulicConfig) {
    fill(cfg, FaHydraulicConfig { cylinder: REFERENCE_CYLINDER, law: law_default() });
}

/// The reference rig's cylinder (docs/reference_rig.md), also the arm's pitch cylinder.
const REFERENCE_CYLINDER: FaCylinderConfig = FaCylinderConfig { a1: 4.91e-4, a2: 3.78e-4, l10: 0.12, l20: 0.12, beta: 1.0e9, p_s: 6.895e6, p_t: 0.0, k_v: 8.9e-8 };

/// Writes `value` into the caller's storage `out` (nothing if null).
fn fill<T>(out: *mut T, value: T) {
    if !out.is_null() {
        // SAFETY: non-null; the caller passes storage for one T.
        unsafe { out.write(value) };
    }
}

/// Fills `cfg` with the pneumatic rig of Figs. 7-8 and its controller
/// (scenarios/pneumatic_free_load.toml; a test keeps the two equal): 32/12 mm
/// cylinder, 5.7 bar gauge supply, 100 Hz spool, 4.3 kg, rho = 5, 1 kHz.
/// The supervisor checks as the hydraulic default does, and the two
/// chamber pressures (the law reads them).
#[no_mangle]
pub extern "C" fn fluidamp_pneumatic_config_default(cfg: *mut FaPneumaticConfig) {
    fill(cfg, FaPneumaticConfig {
        cylinder: FaPneumaticCylinderConfig { a1: 8.0425e-4, a2: 6.9115e-4, l10: 0.111, l20: 0.113, temperature: 293.15, p_atm: 101325.0, p_s: 6.71325e5, valve_c: 2.7e-8, valve_b: 0.3, laminar_ratio: 0.999 },
        law: FaLawConfig {
            rho: 5.0,
            m_v: 1.0,
            b: 50.0,
            k_e: 0.0,
            k_f: 100.0,
            m_p: 4.3,
            observer_bandwidth: 300.0,
            observer_force_weight: 0.3,
            accel_weight: 0.0,
            x_v_min: f64::NEG_INFINITY,
            x_v_max: f64::INFINITY,
            x_v_stop_tau: 0.0,
            supervisor: FaSupervisorConfig { has_pressures: 1, ..law_default().supervisor },
            po_damping: 0.0,
            po_energy: 1.0,
            ..law_default()
        },
    });
}

/// Range checks of configuration fields, each naming the field it refuses.
mod bounds {
    use fluidamp_core::error::ParamError;

    /// `v` in [lo, hi]; NaN fails every comparison, so it is refused everywhere.
    pub fn within(field: &'static str, v: f64, lo: f64, hi: f64, requirement: &'static str) -> Result<(), ParamError> {
        if v >= lo && v <= hi { Ok(()) } else { Err(ParamError { field, requirement, value: v }) }
    }
    /// A limit: finite within +/-sane, or the infinity that switches it off.
    pub fn limit(field: &'static str, v: f64, sane: f64, off: f64, requirement: &'static str) -> Result<(), ParamError> {
        if v == off || v.abs() <= sane { Ok(()) } else { Err(ParamError { field, requirement, value: v }) }
    }
    /// A largest plausible rate: in (0, sane], or +INFINITY (off).
    pub fn rate(field: &'static str, v: f64, sane: f64, requirement: &'static str) -> Result<(), ParamError> {
        if v == f64::INFINITY || (v > 0.0 && v <= sane) { Ok(()) } else { Err(ParamError { field, requirement, value: v }) }
    }
    /// One actuator's shape-law gains and valve model, as the checks see them.
    pub struct Axis {
        pub b: f64,
        pub k_e: f64,
        pub k_f: f64,
        pub observer_bandwidth: f64,
        pub force_rate_hz: f64,
        pub spool_bandwidth_hz: f64,
        pub spool_damping: f64,
        pub loop_delay: f64,
        pub plan_periods: u32,
        pub horizon_periods: u32,
    }

    /// An actuator's gains and valve model at period `ts` [s].
    pub fn axis(a: &Axis, ts: f64) -> Result<(), ParamError> {
        within("b", a.b, 0.0, 1e9, "in [0, 1e9] N s/m")?;
        within("k_e", a.k_e, 0.0, 1e9, "in [0, 1e9] N/m")?;
        within("k_f", a.k_f, 0.0, 1e7, "in [0, 1e7] 1/s")?;
        within("observer_bandwidth", a.observer_bandwidth, f64::MIN_POSITIVE, 1e8, "in (0, 1e8] rad/s")?;
        within("force_rate_hz", a.force_rate_hz, 0.0, 0.5 / ts, "in [0, 1/(2 T_s)] Hz")?;
        within("spool_bandwidth_hz", a.spool_bandwidth_hz, 0.0, 1e5, "0 (ideal) or in (0, 1e5] Hz")?;
        if a.spool_bandwidth_hz > 0.0 {
            within("spool_damping", a.spool_damping, 0.05, 5.0, "in [0.05, 5]")?;
        }
        within("loop_delay", a.loop_delay, 0.0, 30.0 * ts, "in [0, 30 T_s] s")?;
        within("plan_periods", a.plan_periods as f64, 0.0, 32.0, "0 (fewest that settle) or 1..=32")?;
        within("horizon_periods", a.horizon_periods as f64, 0.0, 128.0, "0 (the plan's) or 1..=128")
    }

    /// A cylinder's areas (A2 the annulus, at most A1) and chamber lengths.
    pub fn areas(a1: f64, a2: f64, l10: f64, l20: f64) -> Result<(), ParamError> {
        within("a1", a1, 1e-6, 1.0, "in [1e-6, 1] m^2")?;
        within("a2", a2, 1e-6, 1.0, "in [1e-6, 1] m^2")?;
        within("a2", a2, 0.0, a1, "<= a1 (the rod side is the cap side less the rod)")?;
        within("l10", l10, 1e-4, 10.0, "in [1e-4, 10] m")?;
        within("l20", l20, 1e-4, 10.0, "in [1e-4, 10] m")
    }
    /// The fluid and valve of a hydraulic actuator: bulk modulus, supply
    /// above tank, flow gain.
    pub fn supply(beta: f64, p_s: f64, p_t: f64, k_v: f64) -> Result<(), ParamError> {
        within("beta", beta, 1e6, 1e10, "in [1e6, 1e10] Pa")?;
        within("p_s", p_s, 1e4, 1e8, "in [1e4, 1e8] Pa")?;
        if !(p_t >= 0.0 && p_t < p_s) {
            return Err(ParamError { field: "p_t", requirement: "in [0, p_s) Pa", value: p_t });
        }
        within("k_v", k_v, 1e-12, 1e-3, "in [1e-12, 1e-3] m^3/(s sqrt(Pa))")
    }
}

/// A refused field: where it sits (`cylinder.`, `law.`, `pitch.`, ...) and the core's error.
struct Rejected {
    prefix: &'static str,
    e: ParamError,
}

/// Places a field's error under `prefix`.
fn at(prefix: &'static str) -> impl Fn(ParamError) -> Rejected {
    move |e| Rejected { prefix, e }
}

/// The physically plausible range of every field of a hydraulic cylinder
/// (stated with each field of [`FaCylinderConfig`]). The core's
/// constructors check what the model needs (finite, positive); these bounds
/// also refuse values no rig has, with which the update's arithmetic would
/// overflow or underflow (a1 = 1e308) and every update be lost.
fn check_cylinder(c: &FaCylinderConfig) -> Result<(), ParamError> {
    bounds::areas(c.a1, c.a2, c.l10, c.l20)?;
    bounds::supply(c.beta, c.p_s, c.p_t, c.k_v)
}

/// The same for a pneumatic cylinder ([`FaPneumaticCylinderConfig`]).
fn check_pneumatic_cylinder(c: &FaPneumaticCylinderConfig) -> Result<(), ParamError> {
    use bounds::within;
    bounds::areas(c.a1, c.a2, c.l10, c.l20)?;
    within("temperature", c.temperature, 200.0, 400.0, "in [200, 400] K")?;
    within("p_atm", c.p_atm, 1e4, 2e5, "in [1e4, 2e5] Pa abs")?;
    if !(c.p_s > c.p_atm && c.p_s <= 1e7) {
        return Err(ParamError { field: "p_s", requirement: "above p_atm and at most 1e7 Pa abs", value: c.p_s });
    }
    within("valve_c", c.valve_c, 1e-12, 1e-5, "in [1e-12, 1e-5] m^3/(s Pa)")?;
    within("valve_b", c.valve_b, 0.0, 0.99, "in [0, 0.99]")?;
    if !(c.laminar_ratio > c.valve_b && c.laminar_ratio < 1.0) {
        return Err(ParamError { field: "laminar_ratio", requirement: "between valve_b and 1", value: c.laminar_ratio });
    }
    Ok(())
}

/// The plausible range of every field of the law (stated with each field
/// of [`FaLawConfig`]): refuses what the core would accept but not compute
/// with (ts = 5e-324, loop_delay = 1e308).
fn check_law(c: &FaLawConfig) -> Result<(), ParamError> {
    use bounds::{limit, within};
    within("rho", c.rho, 0.0, 1000.0, "in [0, 1000]")?;
    within("m_v", c.m_v, 1e-6, 1e5, "in [1e-6, 1e5] kg")?;
    within("m_p", c.m_p, 1e-3, 1e5, "in [1e-3, 1e5] kg")?;
    within("ts", c.ts, 1e-6, 1.0, "in [1e-6, 1] s")?;
    bounds::axis(&bounds::Axis { b: c.b, k_e: c.k_e, k_f: c.k_f, observer_bandwidth: c.observer_bandwidth, force_rate_hz: c.force_rate_hz, spool_bandwidth_hz: c.spool_bandwidth_hz, spool_damping: c.spool_damping, loop_delay: c.loop_delay, plan_periods: c.plan_periods, horizon_periods: c.horizon_periods }, c.ts)?;
    within("accel_weight", c.accel_weight, 0.0, 1.0, "in [0, 1]")?;
    within("observer_spring_fusion_hz", c.observer_spring_fusion_hz, 0.0, 0.5 / c.ts, "in [0, 1/(2 T_s)] Hz")?;
    limit("x_v_min", c.x_v_min, 100.0, f64::NEG_INFINITY, "within +/-100 m, or -INFINITY")?;
    limit("x_v_max", c.x_v_max, 100.0, f64::INFINITY, "within +/-100 m, or +INFINITY")?;
    within("x_v_stop_tau", c.x_v_stop_tau, 0.0, 10.0, "in [0, 10] s")?;
    within("c_v", c.c_v, 0.0, 1e9, "in [0, 1e9] N s/m")?;
    within("po_damping", c.po_damping, 0.0, 1e9, "in [0, 1e9] N s/m")?;
    within("po_energy", c.po_energy, f64::MIN_POSITIVE, 1e6, "in (0, 1e6] J")?;
    Ok(())
}

/// The plausible range of every field of a supervisor (stated with each
/// field of [`FaSupervisorConfig`]) on an actuator of supply `p_s` [Pa].
fn check_supervisor(c: &FaSupervisorConfig, p_s: f64) -> Result<(), ParamError> {
    use bounds::{limit, rate, within};
    limit("x_p_min", c.x_p_min, 100.0, f64::NEG_INFINITY, "within +/-100 m, or -INFINITY")?;
    limit("x_p_max", c.x_p_max, 100.0, f64::INFINITY, "within +/-100 m, or +INFINITY")?;
    limit("f_a_min", c.f_a_min, 1e8, f64::NEG_INFINITY, "within +/-1e8 N, or -INFINITY")?;
    limit("f_a_max", c.f_a_max, 1e8, f64::INFINITY, "within +/-1e8 N, or +INFINITY")?;
    limit("f_h_min", c.f_h_min, 1e8, f64::NEG_INFINITY, "within +/-1e8 N, or -INFINITY")?;
    limit("f_h_max", c.f_h_max, 1e8, f64::INFINITY, "within +/-1e8 N, or +INFINITY")?;
    limit("pressure_min", c.pressure_min, 1e9, f64::NEG_INFINITY, "within +/-1e9 Pa, or -INFINITY")?;
    limit("pressure_max", c.pressure_max, 1e9, f64::INFINITY, "within +/-1e9 Pa, or +INFINITY")?;
    for (field, lo, hi) in [("x_p_max", c.x_p_min, c.x_p_max), ("f_a_max", c.f_a_min, c.f_a_max), ("f_h_max", c.f_h_min, c.f_h_max), ("pressure_max", c.pressure_min, c.pressure_max)] {
        if !(hi > lo) {
            return Err(ParamError { field, requirement: "above its min", value: hi });
        }
    }
    rate("max_rate_x_p", c.max_rate_x_p, 1e4, "in (0, 1e4] m/s, or +INFINITY")?;
    rate("max_rate_f_a", c.max_rate_f_a, 1e12, "in (0, 1e12] N/s, or +INFINITY")?;
    rate("max_rate_f_h", c.max_rate_f_h, 1e12, "in (0, 1e12] N/s, or +INFINITY")?;
    rate("max_rate_pressure", c.max_rate_pressure, 1e15, "in (0, 1e15] Pa/s, or +INFINITY")?;
    rate("stuck_displacement", c.stuck_displacement, 100.0, "in (0, 100] m, or +INFINITY")?;
    within("p_s_min", c.p_s_min, 0.0, p_s, "in [0, the supply p_s] Pa")?;
    within("force_tolerance", c.force_tolerance, 0.0, 1e8, "in [0, 1e8] N")?;
    within("velocity_tau", c.velocity_tau, 0.0, 10.0, "in [0, 10] s")?;
    within("ramp_time", c.ramp_time, 0.0, 100.0, "in [0, 100] s")?;
    within("rho_start", c.rho_start, 0.0, 1.0, "in [0, 1]")?;
    Ok(())
}

/// The core's supervisor parameters of a configuration: period `ts` [s],
/// safe command `u_safe`, and the load-cell check's areas `a1`, `a2` [m^2]
/// and reference pressure `p_ref` [Pa].
fn supervisor_params(c: &FaSupervisorConfig, ts: f64, u_safe: f64, (a1, a2, p_ref): (f64, f64, f64)) -> SupervisorParams {
    let mut s = SupervisorParams::new(ts);
    s.u_safe = u_safe;
    s.deadline_tolerance = c.deadline_tolerance;
    s.x_p = Range::new(c.x_p_min, c.x_p_max);
    s.f_a = Range::new(c.f_a_min, c.f_a_max);
    s.f_h = Range::new(c.f_h_min, c.f_h_max);
    s.pressure = Range::new(c.pressure_min, c.pressure_max);
    s.max_rate_x_p = c.max_rate_x_p;
    s.max_rate_f_a = c.max_rate_f_a;
    s.max_rate_f_h = c.max_rate_f_h;
    s.max_rate_pressure = c.max_rate_pressure;
    s.stale_samples = c.stale_samples;
    s.stuck_displacement = c.stuck_displacement;
    s.pressures = c.has_pressures != 0;
    s.p_s_min = if c.p_s_min == 0.0 { None } else { Some(c.p_s_min) };
    s.force_check = if c.force_tolerance == 0.0 { None } else { Some(ForceCheck { a1, a2, p_ref, tolerance: c.force_tolerance, samples: c.force_samples }) };
    s.velocity_tau = c.velocity_tau;
    s.ramp_time = c.ramp_time;
    s.rho_start = c.rho_start;
    s
}

/// Places a core supervisor error: the period and safe command are the
/// law's fields (`law`), the rest the supervisor's (`sup`).
fn supervisor_rejected(law: &'static str, sup: &'static str) -> impl Fn(ParamError) -> Rejected {
    move |e| match e.field {
        "ts" | "u_safe" => Rejected { prefix: law, e },
        _ => Rejected { prefix: sup, e },
    }
}

fn build_hydraulic(c: &FaHydraulicConfig) -> Result<Hydraulic, Rejected> {
    check_cylinder(&c.cylinder).map_err(at("cylinder."))?;
    check_law(&c.law).map_err(at("law."))?;
    check_supervisor(&c.law.supervisor, c.cylinder.p_s).map_err(at("law.supervisor."))?;
    assemble_hydraulic(c)
}

/// The supervised hydraulic controller of a configuration, with the core's own checks only.
fn assemble_hydraulic(c: &FaHydraulicConfig) -> Result<Hydraulic, Rejected> {
    let y = &c.cylinder;
    let model = HydraulicModel::new(y.a1, y.a2, y.l10, y.l20, y.beta, y.p_s, y.p_t, y.k_v).map_err(at("cylinder."))?;
    assemble_law(model, &c.law, y.a1, y.a2, 0.0)
}

fn build_pneumatic(c: &FaPneumaticConfig) -> Result<Pneumatic, Rejected> {
    check_pneumatic_cylinder(&c.cylinder).map_err(at("cylinder."))?;
    check_law(&c.law).map_err(at("law."))?;
    let y = &c.cylinder;
    check_supervisor(&c.law.supervisor, y.p_s).map_err(at("law.supervisor."))?;
    if c.law.supervisor.has_pressures == 0 {
        return Err(Rejected { prefix: "law.supervisor.", e: ParamError { field: "has_pressures", requirement: "1 on a pneumatic rig (the law reads both chamber pressures)", value: 0.0 } });
    }
    let valve = Iso6358::new(y.valve_c, y.valve_b, y.laminar_ratio).map_err(|e| Rejected { prefix: "cylinder.", e: ParamError { field: valve_field(e.field), ..e } })?;
    let model = PneumaticModel::new(y.a1, y.a2, y.l10, y.l20, y.temperature, y.p_atm, y.p_s, valve).map_err(at("cylinder."))?;
    // The load-cell check compares with p1 a1 - p2 a2 - p_atm (a1 - a2) (eq. 11).
    assemble_law(model, &c.law, y.a1, y.a2, y.p_atm)
}

/// The config's name of an ISO 6358 field.
fn valve_field(f: &'static str) -> &'static str {
    match f {
        "c" => "valve_c",
        "b" => "valve_b",
        f => f,
    }
}

/// The supervised law on `model`: the scenario's own `[controller]` builder
/// (fluidamp-core config.rs), so that the ABI and the simulator build one
/// law, and the supervisor (force check with areas `a1`, `a2` and reference
/// pressure `p_ref`).
fn assemble_law<A: ActuatorModel + Copy>(model: A, c: &FaLawConfig, a1: f64, a2: f64, p_ref: f64) -> Result<Supervised<Coordination<A>>, Rejected> {
    let opt = |n: u32| (n != 0).then_some(n as usize);
    let cfg = CoordinationConfig {
        rate_hz: 1.0 / c.ts,
        rho: c.rho,
        m_v: c.m_v,
        c_v: c.c_v,
        discretisation: DiscretisationKind::Implicit,
        po_damping: c.po_damping,
        po_energy: c.po_energy,
        b: c.b,
        k_e: c.k_e,
        k_f: c.k_f,
        lambda: c.lambda,
        accel_weight: c.accel_weight,
        observer_bandwidth: c.observer_bandwidth,
        observer_force_weight: c.observer_force_weight,
        u_safe: c.u_safe,
        force_rate_hz: c.force_rate_hz,
        observer_spring_fusion_hz: c.observer_spring_fusion_hz,
        x_v_min: (c.x_v_min != f64::NEG_INFINITY).then_some(c.x_v_min),
        x_v_max: (c.x_v_max != f64::INFINITY).then_some(c.x_v_max),
        x_v_stop_tau: c.x_v_stop_tau,
        valve_model: ValveModelConfig { plan_periods: opt(c.plan_periods), horizon_periods: opt(c.horizon_periods), ..ValveModelConfig::default() },
    };
    let rig = RigValve { spool_bandwidth_hz: c.spool_bandwidth_hz, spool_damping: c.spool_damping, loop_delay: c.loop_delay };
    // The config names keys as a scenario does; the ABI's fields are flat.
    let p = cfg.build(model, c.m_p, &rig, c.ts).map_err(|e| Rejected {
        prefix: "law.",
        e: ParamError {
            field: match e.field {
                "rate_hz" => "ts",
                f => f.strip_prefix("valve_model.").unwrap_or(f),
            },
            ..e
        },
    })?;
    let s = supervisor_params(&c.supervisor, c.ts, c.u_safe, (a1, a2, p_ref));
    Supervised::new(Coordination::new(p), s).map_err(supervisor_rejected("law.", "law.supervisor."))
}

/// Writes the rejected field, named with its place, and its value.
fn write_error(err: *mut FaParamError, r: &Rejected) {
    if err.is_null() {
        return;
    }
    let mut field: [core::ffi::c_char; 48] = [0; 48];
    // Field names are ASCII identifiers; keep the final NUL.
    for (d, b) in field.iter_mut().zip(r.prefix.bytes().chain(r.e.field.bytes()).take(47)) {
        *d = b as core::ffi::c_char;
    }
    // SAFETY: non-null; the caller passes storage for one FaParamError.
    unsafe { err.write(FaParamError { field, value: r.e.value }) };
}

/// An init call: builds the slot `S` from the configuration `cfg` and the
/// first sample `first` with `build`, and writes it into the caller's block
/// `ctrl`, or reports in `err` why it was refused (then the block is left
/// unmarked, so unusable rather than half-written).
fn init_block<B, S: Marked, C: Copy, X>(ctrl: *mut B, cfg: *const C, first: *const X, err: *mut FaParamError, build: impl FnOnce(&C, &X) -> Result<S, Rejected>) -> i32 {
    let () = Holds::<B, S>::CHECK;
    if ctrl.is_null() || cfg.is_null() || first.is_null() {
        return FLUIDAMP_ERR_NULL;
    }
    // SAFETY: non-null; the caller passes a valid, readable configuration and sample.
    let (c, s0) = unsafe { (*cfg, &*first) };
    // SAFETY: non-null, caller-owned block holding an S (checked above),
    // whose marker is the u64 at its start (`Marked`): cleared first.
    unsafe { (ctrl as *mut u64).write(0) };
    match build(&c, s0) {
        Ok(slot) => {
            write_marked(ctrl, slot);
            FLUIDAMP_OK
        }
        Err(r) => {
            write_error(err, &r);
            FLUIDAMP_ERR_PARAM
        }
    }
}

/// Validates `cfg` and initialises the caller's block `ctrl` for a tool at
/// rest at the first sample `first`. Returns FLUIDAMP_OK, FLUIDAMP_ERR_NULL,
/// or FLUIDAMP_ERR_PARAM with the offending field in `err` (may be null).
/// On error the block is left uninitialised (updates send the safe command).
#[no_mangle]
pub extern "C" fn fluidamp_hydraulic_init(ctrl: *mut FaController, cfg: *const FaHydraulicConfig, first: *const FaSensed, err: *mut FaParamError) -> i32 {
    init_block(ctrl, cfg, first, err, |c, s0| build_hydraulic(c).map(|k| Slot { magic: MAGIC, law: Law::Hydraulic(k, k.init(&s0.into())) }))
}

/// The pneumatic counterpart of `fluidamp_hydraulic_init`: the same block,
/// the same update, re-enable and fault calls afterwards. Samples carry
/// absolute chamber pressures.
#[no_mangle]
pub extern "C" fn fluidamp_pneumatic_init(ctrl: *mut FaController, cfg: *const FaPneumaticConfig, first: *const FaSensed, err: *mut FaParamError) -> i32 {
    init_block(ctrl, cfg, first, err, |c, s0| build_pneumatic(c).map(|k| Slot { magic: MAGIC, law: Law::Pneumatic(k, k.init(&s0.into())) }))
}

/// One update of a supervised law. The core's supervisor latches the law's
/// own INVALID_OUTPUT (a non-finite intermediate) as a fault like any other.
fn update_one<C: Reenable>(k: &Supervised<C>, st: &mut SupervisedState<C::State>, s: &Sensed, dt: f64) -> FaOutput {
    let o = k.update(st, s, dt);
    FaOutput { u: o.u, status: o.status, f_d: o.f_d, x_v: o.x_v, v_v: o.v_v, v_p_hat: o.v_p_hat }
}

/// One control period: `s` sampled now, `dt` the measured time since the
/// previous update [s]. Never fails: a null or uninitialised block, or a
/// null sample, returns u = 0 with FAULT | NOT_INITIALISED (resp. NONFINITE_INPUT).
/// Whenever the command is the safe one because of a fault, FAULT is set
/// with its cause bits (INVALID_OUTPUT when the law itself could not
/// compute a command), and stays set until `fluidamp_reenable`.
#[no_mangle]
pub extern "C" fn fluidamp_update(ctrl: *mut FaController, s: *const FaSensed, dt: f64) -> FaOutput {
    let Some(sl) = slot(ctrl) else {
        return safe_output();
    };
    let sensed = if s.is_null() {
        Sensed::new(f64::NAN, f64::NAN, f64::NAN)
    } else {
        // SAFETY: non-null; the caller passes a readable FaSensed.
        Sensed::from(unsafe { &*s })
    };
    match &mut sl.law {
        Law::Hydraulic(k, st) => update_one(k, st, &sensed, dt),
        Law::Pneumatic(k, st) => update_one(k, st, &sensed, dt),
    }
}

/// Leaves a latched fault (operator action): refused with
/// FLUIDAMP_ERR_REFUSED while the latest sample `s` still fails a check
/// (the failing bits go to `violations`, which may be null). On success the
/// virtual mass restarts on the measured motion and rho ramps up.
#[no_mangle]
pub extern "C" fn fluidamp_reenable(ctrl: *mut FaController, s: *const FaSensed, violations: *mut u32) -> i32 {
    let Some(sl) = slot(ctrl) else {
        return FLUIDAMP_ERR_NULL;
    };
    if s.is_null() {
        return FLUIDAMP_ERR_NULL;
    }
    // SAFETY: non-null; the caller passes a readable FaSensed.
    let sensed = Sensed::from(unsafe { &*s });
    let r = match &mut sl.law {
        Law::Hydraulic(k, st) => k.reenable(st, &sensed),
        Law::Pneumatic(k, st) => k.reenable(st, &sensed),
    };
    match r {
        Ok(()) => FLUIDAMP_OK,
        Err(v) => {
            fill(violations, v);
            FLUIDAMP_ERR_REFUSED
        }
    }
}

/// The latched cause bits (0 when running, or for a null/uninitialised block).
#[no_mangle]
pub extern "C" fn fluidamp_fault_cause(ctrl: *mut FaController) -> u32 {
    slot(ctrl).map_or(0, |sl| match &sl.law {
        Law::Hydraulic(_, st) => st.cause,
        Law::Pneumatic(_, st) => st.cause,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_bits_match_the_core() {
        let pairs = [
            (FLUIDAMP_STATUS_SATURATED, status::SATURATED),
            (FLUIDAMP_STATUS_NONFINITE_INPUT, status::NONFINITE_INPUT),
            (FLUIDAMP_STATUS_BAD_PERIOD, status::BAD_PERIOD),
            (FLUIDAMP_STATUS_FAULT, status::FAULT),
            (FLUIDAMP_STATUS_OUT_OF_RANGE, status::OUT_OF_RANGE),
            (FLUIDAMP_STATUS_RATE, status::RATE),
            (FLUIDAMP_STATUS_STUCK, status::STUCK),
            (FLUIDAMP_STATUS_DEADLINE, status::DEADLINE),
            (FLUIDAMP_STATUS_SUPPLY_LOST, status::SUPPLY_LOST),
            (FLUIDAMP_STATUS_FORCE_MISMATCH, status::FORCE_MISMATCH),
            (FLUIDAMP_STATUS_INVALID_OUTPUT, status::INVALID_OUTPUT),
            (FLUIDAMP_STATUS_RAMPING, status::RAMPING),
            (FLUIDAMP_STATUS_NOT_INITIALISED, status::NOT_INITIALISED),
            (FLUIDAMP_STATUS_VIRTUAL_STOP, status::VIRTUAL_STOP),
        ];
        for (a, b) in pairs {
            assert_eq!(a, b);
        }
    }

    #[test]
    fn committed_header_matches_the_generated_one() {
        let generated = include_str!(concat!(env!("OUT_DIR"), "/fluidamp.h"));
        let committed = include_str!("../include/fluidamp.h");
        assert!(
            generated == committed,
            "crates/fluidamp-ffi/include/fluidamp.h is out of date: run `make header` and commit it"
        );
    }

    fn sample() -> FaSensed {
        FaSensed { x_p: 0.0, f_a: 150.0, f_h: 50.0, p1: f64::NAN, p2: f64::NAN, p_s: f64::NAN }
    }

    /// The controller a shipped scenario file gives in the simulator (its
    /// `[controller]` table on its actuator model), unsupervised.
    fn shipped_law<C: 'static + Clone>(file: &str) -> C {
        use fluidamp_sim::scenario::ControllerVisitor;
        use fluidamp_sim::ScenarioText;
        struct Take;
        impl ControllerVisitor for Take {
            type Out = Box<dyn std::any::Any>;
            fn visit<K: Reenable + 'static>(self, ctrl: K) -> Self::Out {
                Box::new(ctrl)
            }
        }
        let path = format!("{}/../../scenarios/{file}", env!("CARGO_MANIFEST_DIR"));
        let sc = fluidamp_sim::Scenario::from_toml(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
        sc.visit_controller(Take).downcast_ref::<C>().expect("the file's controller is the coordination law on its actuator").clone()
    }

    /// The default configurations build the law of the shipped files: the
    /// whole parameter set compares equal (actuator model, valve model and
    /// plan, gains, stops, passivity controller), not only the fields.
    #[test]
    fn default_configs_build_the_law_of_the_shipped_files() {
        let k = build_hydraulic(&default_config()).ok().expect("the default builds");
        assert_eq!(*k.inner(), shipped_law::<Coordination<HydraulicModel>>("hydraulic_free_load.toml"));
        let k = build_pneumatic(&pneumatic_config()).ok().expect("the default builds");
        assert_eq!(*k.inner(), shipped_law::<Coordination<PneumaticModel>>("pneumatic_free_load.toml"));
        // Each field of the law is validated and named with its place.
        for (set, name) in [
            ((|c: &mut FaHydraulicConfig| c.law.loop_delay = -1.0) as fn(&mut FaHydraulicConfig), "law.loop_delay"),
            (|c| c.law.loop_delay = 0.05, "law.loop_delay"),
            (|c| c.law.spool_damping = f64::NAN, "law.spool_damping"),
            (|c| c.law.spool_bandwidth_hz = 1e-3, "law.spool_bandwidth_hz"),
            (|c| c.law.plan_periods = 33, "law.plan_periods"),
            (|c| c.law.horizon_periods = 129, "law.horizon_periods"),
            (|c| c.law.accel_weight = 1.5, "law.accel_weight"),
            (|c| c.law.force_rate_hz = 600.0, "law.force_rate_hz"),
            (|c| c.law.observer_spring_fusion_hz = f64::NAN, "law.observer_spring_fusion_hz"),
            (|c| c.law.x_v_min = f64::NAN, "law.x_v_min"),
            (|c| c.law.x_v_max = c.law.x_v_min, "law.x_v_max"),
            (|c| c.law.x_v_stop_tau = -1.0, "law.x_v_stop_tau"),
            (|c| c.law.po_energy = 0.0, "law.po_energy"),
            (|c| c.law.observer_force_weight = 2.0, "law.observer_force_weight"),
            (|c| c.law.supervisor.p_s_min = 2.0 * c.cylinder.p_s, "law.supervisor.p_s_min"),
            (|c| c.cylinder.a2 = 2.0 * c.cylinder.a1, "cylinder.a2"),
        ] {
            let mut bad = default_config();
            set(&mut bad);
            assert_eq!(name_of(&build_hydraulic(&bad).err().expect(name)), name);
        }
    }

    fn name_of(r: &Rejected) -> String {
        format!("{}{}", r.prefix, r.e.field)
    }

    fn pneumatic_config() -> FaPneumaticConfig {
        let mut cfg = core::mem::MaybeUninit::<FaPneumaticConfig>::uninit();
        fluidamp_pneumatic_config_default(cfg.as_mut_ptr());
        // SAFETY: written by the call above.
        unsafe { cfg.assume_init() }
    }

    /// A pneumatic sample: chamber pressures absolute, F_a from them (eq. 11).
    fn pneumatic_sample(c: &FaPneumaticCylinderConfig, x_p: f64, p1: f64, p2: f64, f_h: f64) -> FaSensed {
        FaSensed { x_p, f_a: p1 * c.a1 - p2 * c.a2 - c.p_atm * (c.a1 - c.a2), f_h, p1, p2, p_s: f64::NAN }
    }

    #[test]
    fn the_pneumatic_law_through_the_abi_is_the_simulators_bit_for_bit() {
        let cfg = pneumatic_config();
        let law = shipped_law::<Coordination<PneumaticModel>>("pneumatic_free_load.toml");
        let mut seed = 21u64;
        let y = cfg.cylinder;
        // At rest near mid stroke holding the tool, then a slow motion with noisy pressures.
        let sample = |k: usize, seed: &mut u64| {
            let t = k as f64 * 1e-3;
            pneumatic_sample(&y, -0.03 + 0.02 * (3.0 * t).sin(), 4.4e5 + 2e4 * (2.0 * t).sin() + 500.0 * (lcg(seed) - 0.5), 5.0e5 + 500.0 * (lcg(seed) - 0.5), 7.0 + 5.0 * (3.0 * t).cos())
        };
        let first = sample(0, &mut seed);
        let mut block = FaController { opaque: [0; FLUIDAMP_CONTROLLER_WORDS] };
        assert_eq!(fluidamp_pneumatic_init(&mut block, &cfg, &first, core::ptr::null_mut()), FLUIDAMP_OK);
        // The supervisor passes healthy samples through: compare with the bare law.
        let mut st = law.init(&Sensed::from(&first));
        let mut moved = 0.0f64;
        for k in 1..2000 {
            let s = sample(k, &mut seed);
            let o = fluidamp_update(&mut block, &s, cfg.law.ts);
            let r = law.update(&mut st, &Sensed::from(&s), cfg.law.ts);
            assert_eq!((o.u.to_bits(), o.x_v.to_bits(), o.f_d.to_bits(), o.status), (r.u.to_bits(), r.x_v.to_bits(), r.f_d.to_bits(), r.status), "update {k}");
            moved = moved.max(o.u.abs());
        }
        assert!(moved > 1e-3, "largest |u| {moved}");
        // A NaN pressure latches the safe command, as on a hydraulic rig.
        let o = fluidamp_update(&mut block, &FaSensed { p2: f64::NAN, ..sample(2000, &mut seed) }, cfg.law.ts);
        assert!(o.status & FLUIDAMP_STATUS_FAULT != 0 && o.u == cfg.law.u_safe, "{:#x}", o.status);
        assert!(fluidamp_fault_cause(&mut block) & FLUIDAMP_STATUS_NONFINITE_INPUT != 0);
        // Its own fields are named with their place; the law needs the pressures.
        for (set, name) in [
            ((|c: &mut FaPneumaticConfig| c.cylinder.p_s = c.cylinder.p_atm) as fn(&mut FaPneumaticConfig), "cylinder.p_s"),
            (|c| c.cylinder.valve_b = 1.2, "cylinder.valve_b"),
            (|c| c.cylinder.laminar_ratio = c.cylinder.valve_b, "cylinder.laminar_ratio"),
            (|c| c.cylinder.temperature = 0.0, "cylinder.temperature"),
            (|c| c.cylinder.valve_c = f64::NAN, "cylinder.valve_c"),
            (|c| c.law.supervisor.has_pressures = 0, "law.supervisor.has_pressures"),
            (|c| c.law.k_f = -1.0, "law.k_f"),
        ] {
            let mut bad = cfg;
            set(&mut bad);
            let mut err = FaParamError { field: [0; 48], value: 0.0 };
            assert_eq!(fluidamp_pneumatic_init(&mut block, &bad, &first, &mut err), FLUIDAMP_ERR_PARAM, "{name}");
            assert_eq!(field_name(&err), name);
        }
    }

    #[test]
    fn init_update_and_errors_through_the_abi() {
        let mut cfg = core::mem::MaybeUninit::<FaHydraulicConfig>::uninit();
        fluidamp_hydraulic_config_default(cfg.as_mut_ptr());
        // SAFETY: written by the call above.
        let mut cfg = unsafe { cfg.assume_init() };
        let mut block = FaController { opaque: [0xdead_beef; FLUIDAMP_CONTROLLER_WORDS] };
        // Uninitialised block: safe command.
        let o = fluidamp_update(&mut block, &sample(), 1e-3);
        assert_eq!((o.u, o.status & FLUIDAMP_STATUS_NOT_INITIALISED != 0), (0.0, true));
        assert_eq!(fluidamp_update(core::ptr::null_mut(), &sample(), 1e-3).u, 0.0);
        // Bad parameter: named.
        cfg.law.m_v = -1.0;
        let mut err = FaParamError { field: [0; 48], value: 0.0 };
        let bytes = |f: &[core::ffi::c_char; 48]| f.iter().take_while(|&&c| c != 0).map(|&c| c as u8).collect::<Vec<u8>>();
        assert_eq!(fluidamp_hydraulic_init(&mut block, &cfg, &sample(), &mut err), FLUIDAMP_ERR_PARAM);
        assert_eq!((bytes(&err.field), err.value), (b"law.m_v".to_vec(), -1.0));
        assert_eq!(fluidamp_update(&mut block, &sample(), 1e-3).status & FLUIDAMP_STATUS_NOT_INITIALISED, FLUIDAMP_STATUS_NOT_INITIALISED);
        // Good: runs; a NaN latches; re-enable works once the sample is good.
        cfg.law.m_v = 2.0;
        assert_eq!(fluidamp_hydraulic_init(&mut block, &cfg, &sample(), core::ptr::null_mut()), FLUIDAMP_OK);
        let o = fluidamp_update(&mut block, &sample(), 1e-3);
        assert!(o.u.is_finite() && o.status & FLUIDAMP_STATUS_FAULT == 0);
        let bad = FaSensed { f_a: f64::NAN, ..sample() };
        let o = fluidamp_update(&mut block, &bad, 1e-3);
        assert_eq!(o.u, 0.0);
        assert!(o.status & FLUIDAMP_STATUS_FAULT != 0 && fluidamp_fault_cause(&mut block) & FLUIDAMP_STATUS_NONFINITE_INPUT != 0);
        let mut v = 0;
        assert_eq!(fluidamp_reenable(&mut block, &bad, &mut v), FLUIDAMP_ERR_REFUSED);
        fluidamp_update(&mut block, &sample(), 1e-3);
        assert_eq!(fluidamp_reenable(&mut block, &sample(), &mut v), FLUIDAMP_OK);
        assert_eq!(fluidamp_fault_cause(&mut block), 0);
    }

    type Get = fn(&FaHydraulicConfig) -> f64;
    type Set = fn(&mut FaHydraulicConfig, f64);

    /// Every f64 field of the configuration, by its name, with a getter and a setter.
    macro_rules! setters {
        ($($part:ident . $f:ident $(. $g:ident)?),* $(,)?) => {
            vec![$((concat!(stringify!($part), ".", stringify!($f) $(, ".", stringify!($g))?), (|c: &FaHydraulicConfig| c.$part.$f $(.$g)?) as Get, (|c: &mut FaHydraulicConfig, v: f64| c.$part.$f $(.$g)? = v) as Set)),*]
        };
    }
    fn f64_fields() -> Vec<(&'static str, Get, Set)> {
        setters!(cylinder.a1, cylinder.a2, cylinder.l10, cylinder.l20, cylinder.beta, cylinder.p_s, cylinder.p_t, cylinder.k_v, law.rho, law.m_v,
            law.b, law.k_e, law.k_f, law.lambda, law.m_p, law.observer_bandwidth, law.ts, law.spool_bandwidth_hz, law.spool_damping, law.loop_delay,
            law.accel_weight, law.force_rate_hz, law.observer_spring_fusion_hz, law.x_v_min, law.x_v_max, law.x_v_stop_tau, law.u_safe,
            law.supervisor.deadline_tolerance, law.supervisor.x_p_min, law.supervisor.x_p_max, law.supervisor.f_a_min, law.supervisor.f_a_max,
            law.supervisor.f_h_min, law.supervisor.f_h_max, law.supervisor.pressure_min, law.supervisor.pressure_max, law.supervisor.max_rate_x_p,
            law.supervisor.max_rate_f_a, law.supervisor.max_rate_f_h, law.supervisor.max_rate_pressure, law.supervisor.stuck_displacement,
            law.supervisor.p_s_min, law.supervisor.force_tolerance, law.supervisor.velocity_tau, law.supervisor.ramp_time, law.supervisor.rho_start,
            law.observer_force_weight, law.c_v, law.po_damping, law.po_energy)
    }

    fn default_config() -> FaHydraulicConfig {
        let mut cfg = core::mem::MaybeUninit::<FaHydraulicConfig>::uninit();
        fluidamp_hydraulic_config_default(cfg.as_mut_ptr());
        // SAFETY: written by the call above.
        unsafe { cfg.assume_init() }
    }

    fn field_name(e: &FaParamError) -> String {
        e.field.iter().take_while(|&&c| c != 0).map(|&c| c as u8 as char).collect()
    }

    /// What every update through the ABI must give: a finite command in
    /// [-1, 1]; FAULT exactly when a cause bit is set (a safe command is
    /// never sent without saying why, nor a cause without the safe command).
    fn check_output(o: &FaOutput, what: &str) {
        let causes = status::FAULTS & !status::FAULT;
        assert!(o.u.is_finite() && (-1.0..=1.0).contains(&o.u), "{what}: u = {}", o.u);
        assert_eq!(o.status & status::FAULT != 0, o.status & causes != 0, "{what}: status {:#x}", o.status);
    }

    fn drive(block: &mut FaController, cfg: &FaHydraulicConfig, seed: &mut u64, n: usize, what: &str) -> u32 {
        let mut seen = 0;
        for k in 0..n {
            // a plausible rig sample most of the time, wild values sometimes
            let r = lcg(seed);
            let wild = r < 0.1;
            let s = FaSensed {
                x_p: if wild { (lcg(seed) - 0.5) * 1e6 } else { 0.05 * (k as f64 * 0.01).sin() },
                f_a: if wild { (lcg(seed) - 0.5) * 1e12 } else { 150.0 + 100.0 * (lcg(seed) - 0.5) },
                f_h: if wild { (lcg(seed) - 0.5) * 1e12 } else { 50.0 + 30.0 * (lcg(seed) - 0.5) },
                p1: f64::NAN,
                p2: f64::NAN,
                p_s: f64::NAN,
            };
            let o = fluidamp_update(block, &s, cfg.law.ts * (0.9 + 0.2 * lcg(seed)));
            check_output(&o, what);
            seen |= o.status;
        }
        seen
    }

    pub(crate) fn lcg(s: &mut u64) -> f64 {
        *s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn absurd_settings_are_refused_at_init_naming_the_field() {
        let base = default_config();
        let absurd = [5e-324, -5e-324, 1e308, -1e308, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -1.0, 1e30, 1e-30];
        let mut seed = 7u64;
        let (mut refused, mut accepted) = (0, 0);
        for (name, _, set) in f64_fields() {
            let mut refused_here = 0;
            for &v in &absurd {
                let mut cfg = base;
                set(&mut cfg, v);
                let mut block = FaController { opaque: [0; FLUIDAMP_CONTROLLER_WORDS] };
                let mut err = FaParamError { field: [0; 48], value: 0.0 };
                match fluidamp_hydraulic_init(&mut block, &cfg, &sample(), &mut err) {
                    FLUIDAMP_ERR_PARAM => {
                        assert_eq!(field_name(&err), name, "{name} = {v:e}");
                        assert!(err.value.to_bits() == v.to_bits() || name.ends_with("_max"), "{name} = {v:e}: reported {}", err.value);
                        refused_here += 1;
                    }
                    FLUIDAMP_OK => {
                        accepted += 1;
                        drive(&mut block, &cfg, &mut seed, 200, &format!("{name} = {v:e}"));
                    }
                    other => panic!("{name} = {v:e}: {other}"),
                }
            }
            assert!(refused_here >= 3, "{name}: only {refused_here} of the absurd values refused");
            refused += refused_here;
        }
        // the settings of the report, each named
        for (name, v) in [("law.ts", 5e-324), ("law.loop_delay", 1e308), ("cylinder.a1", 1e308), ("cylinder.beta", 5e-324), ("cylinder.k_v", 1e308), ("law.m_v", 5e-324)] {
            let mut cfg = base;
            f64_fields().iter().find(|(n, _, _)| *n == name).unwrap().2(&mut cfg, v);
            let e = build_hydraulic(&cfg).err().unwrap_or_else(|| panic!("{name} = {v:e} accepted"));
            assert_eq!(name_of(&e), name);
        }
        assert!(refused > 300 && accepted > 20, "{refused} refused, {accepted} accepted");
    }

    #[test]
    fn no_accepted_setting_gives_a_safe_command_without_fault() {
        // Configurations out to the edges of the accepted ranges: one to four
        // fields of the default scaled by up to 1e6 either way (about half
        // are refused); each accepted one is driven with plausible and wild
        // samples, and no update may send the safe command without FAULT and
        // a cause. (Measured: none of the accepted ones reaches the law's
        // INVALID_OUTPUT guard, which the bounds are there to keep away;
        // `invalid_output_of_the_law_latches_a_fault` covers that path.)
        let base = default_config();
        let fields = f64_fields();
        let mut seed = 11u64;
        let (mut accepted, mut invalid) = (0, 0);
        for i in 0..3000 {
            let mut cfg = base;
            for _ in 0..1 + (lcg(&mut seed) * 4.0) as usize {
                let (_, get, set) = fields[(lcg(&mut seed) * fields.len() as f64) as usize];
                let v = get(&cfg);
                // zero and infinite defaults (limits off) get a finite value to scale
                let v = if v.is_finite() && v != 0.0 { v } else { 1.0 };
                set(&mut cfg, v * 10f64.powf(12.0 * lcg(&mut seed) - 6.0));
            }
            let mut block = FaController { opaque: [0; FLUIDAMP_CONTROLLER_WORDS] };
            if fluidamp_hydraulic_init(&mut block, &cfg, &sample(), core::ptr::null_mut()) != FLUIDAMP_OK {
                continue;
            }
            accepted += 1;
            let seen = drive(&mut block, &cfg, &mut seed, 100, &format!("config #{i}"));
            if seen & FLUIDAMP_STATUS_INVALID_OUTPUT != 0 {
                invalid += 1;
                assert!(fluidamp_fault_cause(&mut block) != 0 || seen & FLUIDAMP_STATUS_FAULT != 0);
            }
        }
        println!("{accepted} of 3000 perturbed configurations accepted; {invalid} of them reached INVALID_OUTPUT");
        assert!(accepted >= 300, "{accepted}");
    }

    #[test]
    fn invalid_output_of_the_law_latches_a_fault() {
        // What the ABI did with a1 = 1e308 before the bounds: the core's own
        // checks pass it, the law's arithmetic overflows on every update and
        // it sends the safe command with INVALID_OUTPUT. The core's
        // supervisor latches that as a fault with its cause, until a
        // re-enable, and the ABI passes it on. (init refuses the config, so
        // the block is written as init would.)
        let mut cfg = default_config();
        cfg.cylinder.a1 = 1e308;
        assert_eq!(build_hydraulic(&cfg).err().map(|e| name_of(&e)).as_deref(), Some("cylinder.a1"));
        let k = assemble_hydraulic(&cfg).ok().expect("the core alone accepts it");
        let (law, s0) = (k.inner(), sample().into_sensed());
        let raw = law.update(&mut law.init(&s0), &s0, cfg.law.ts);
        assert_eq!(raw.status & (status::INVALID_OUTPUT | status::FAULT), status::INVALID_OUTPUT, "the law's guard, no FAULT");
        let mut block = FaController { opaque: [0; FLUIDAMP_CONTROLLER_WORDS] };
        let st = k.init(&sample().into_sensed());
        write_marked(&mut block as *mut FaController, Slot { magic: MAGIC, law: Law::Hydraulic(k, st) });
        let o = fluidamp_update(&mut block, &sample(), cfg.law.ts);
        check_output(&o, "a1 = 1e308");
        assert_eq!(o.status, FLUIDAMP_STATUS_FAULT | FLUIDAMP_STATUS_INVALID_OUTPUT);
        assert_eq!((o.u, fluidamp_fault_cause(&mut block)), (cfg.law.u_safe, FLUIDAMP_STATUS_INVALID_OUTPUT));
        let next = fluidamp_update(&mut block, &sample(), cfg.law.ts);
        assert!(next.status & FLUIDAMP_STATUS_FAULT != 0 && next.u == cfg.law.u_safe, "stays latched: {:#x}", next.status);
        let mut v = 0;
        assert_eq!(fluidamp_reenable(&mut block, &sample(), &mut v), FLUIDAMP_OK);
        let again = fluidamp_update(&mut block, &sample(), cfg.law.ts);
        check_output(&again, "after re-enable");
        assert!(again.status & FLUIDAMP_STATUS_INVALID_OUTPUT != 0, "the same config fails again, and says so");
    }

    impl FaSensed {
        fn into_sensed(self) -> Sensed {
            Sensed::from(&self)
        }
    }
}

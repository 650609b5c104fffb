//! C ABI over fluidamp-core: the paper's coordination controller for a
//! valve-controlled hydraulic cylinder, wrapped in the fault supervisor.
//!
//! Memory is the caller's: a [`FaController`] is a plain block of
//! `FLUIDAMP_CONTROLLER_WORDS` 64-bit words (static, stack or wherever the
//! target keeps its control data); [`fluidamp_hydraulic_init`] validates the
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
use fluidamp_core::actuator::Sensed;
use fluidamp_core::config::{CoordinationConfig, DiscretisationKind, RigValve, ValveModelConfig};
use fluidamp_core::control::{status, Controller, Coordination, ForceCheck, Range, Supervised, SupervisorParams};
use fluidamp_core::error::ParamError;
use fluidamp_core::hydraulic::HydraulicModel;

/// Version of this interface: bumped whenever `FaHydraulicConfig`, the
/// default configuration or the status bits change, so a caller can check it
/// was built against the header of the library it links (5: the status bit
/// `FLUIDAMP_STATUS_VIRTUAL_STOP`, not a fault; 4: the coordination stiffness
/// `k_e` and the virtual end stops `x_v_min`, `x_v_max`, `x_v_stop_tau`
/// joined the configuration, and the default carries the designed ones; 3:
/// the lead and horizon fields gave way to the controller's valve model,
/// plan and prediction settings and the position fusion).
pub const FLUIDAMP_ABI_VERSION: u32 = 5;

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
    /// Cap / rod chamber pressures [Pa gauge].
    pub p1: f64,
    pub p2: f64,
    /// Supply pressure [Pa gauge].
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

/// Everything the controller and its supervisor need, SI. Start from
/// `fluidamp_hydraulic_config_default` (the reference rig) and change what
/// differs. In the supervisor fields, +/-INFINITY switches a limit off.
/// `fluidamp_hydraulic_init` refuses, with FLUIDAMP_ERR_PARAM and the
/// field's name, any value outside the range given with each field: wide
/// enough for any fluid-powered tool a person holds or wears, narrow enough
/// that the update's arithmetic neither overflows nor underflows.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaHydraulicConfig {
    /// Cylinder: cap area A1, rod-side area A2 [m^2], each in [1e-6, 1]
    /// (a 1.1 mm to 1.1 m bore) with A2 <= A1; effective chamber lengths at
    /// x = 0, dead volume included, L10, L20 [m], in [1e-4, 10].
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
    /// Supervisor: safe valve command [-] in [-1, 1] and deadline tolerance
    /// (fraction of T_s) in (0, 1].
    pub u_safe: f64,
    pub deadline_tolerance: f64,
    /// Ranges, min < max, each finite or -INFINITY / +INFINITY (off):
    /// position [m] within +/-100, actuator and human force [N] within
    /// +/-1e8, chamber pressures [Pa] within +/-1e9.
    pub x_p_min: f64,
    pub x_p_max: f64,
    pub f_a_min: f64,
    pub f_a_max: f64,
    pub f_h_min: f64,
    pub f_h_max: f64,
    pub pressure_min: f64,
    pub pressure_max: f64,
    /// Largest plausible rates, > 0 and at most 1e4 m/s, 1e12 N/s, 1e12 N/s,
    /// 1e15 Pa/s, or +INFINITY (off).
    pub max_rate_x_p: f64,
    pub max_rate_f_a: f64,
    pub max_rate_f_h: f64,
    pub max_rate_pressure: f64,
    /// Bit-identical repeats that make a noisy channel stale (0 = off).
    pub stale_samples: u32,
    /// Stuck-encoder residual [m], in (0, 100], or INFINITY (off).
    pub stuck_displacement: f64,
    /// Nonzero if p1 and p2 are measured (checked for finiteness, range, rate).
    pub has_pressures: u32,
    /// Minimum supply pressure [Pa], in [0, p_s]; 0 = no supply sensor.
    pub p_s_min: f64,
    /// Load cell vs chamber-pressure force: tolerance [N] in [0, 1e8]
    /// (0 = off), consecutive samples.
    pub force_tolerance: f64,
    pub force_samples: u32,
    /// Velocity filter for re-enable [s] in [0, 10]; rho ramp duration [s]
    /// in [0, 100] and starting fraction [-] in [0, 1].
    pub velocity_tau: f64,
    pub ramp_time: f64,
    pub rho_start: f64,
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

/// Which configuration field was rejected, NUL-terminated, and its value.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaParamError {
    pub field: [core::ffi::c_char; 48],
    pub value: f64,
}

type Ctrl = Supervised<Coordination<HydraulicModel>>;
type State = <Ctrl as Controller>::State;

/// "fluidamp" in ASCII: marks a block that `fluidamp_hydraulic_init` wrote.
const MAGIC: u64 = 0x666c_7569_6461_6d70;

#[repr(C)]
struct Slot {
    magic: u64,
    ctrl: Ctrl,
    st: State,
}

// The caller's block must hold a Slot at its alignment.
const _: () = assert!(size_of::<Slot>() <= size_of::<FaController>());
const _: () = assert!(align_of::<Slot>() <= align_of::<FaController>());

impl From<&FaSensed> for Sensed {
    fn from(s: &FaSensed) -> Self {
        Sensed { x_p: s.x_p, f_a: s.f_a, f_h: s.f_h, p1: s.p1, p2: s.p2, p_s: s.p_s }
    }
}

fn safe_output() -> FaOutput {
    FaOutput { u: 0.0, status: status::FAULT | status::NOT_INITIALISED, f_d: 0.0, x_v: 0.0, v_v: 0.0, v_p_hat: 0.0 }
}

/// The initialised slot in a caller's block, if it is one.
fn slot<'a>(c: *mut FaController) -> Option<&'a mut Slot> {
    if c.is_null() {
        return None;
    }
    // SAFETY: non-null and, per the API contract, points to a FaController
    // the caller owns, which is large and aligned enough for a Slot (checked
    // at compile time). Reading `magic` (a u64 at offset 0) is valid for
    // any bit pattern; only a block init wrote the magic into is used as a
    // Slot. The reference never outlives the calling C function.
    unsafe {
        let s = c as *mut Slot;
        if (*s).magic != MAGIC {
            return None;
        }
        Some(&mut *s)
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
    if cfg.is_null() {
        return;
    }
    let inf = f64::INFINITY;
    let c = FaHydraulicConfig {
        a1: 4.91e-4,
        a2: 3.78e-4,
        l10: 0.12,
        l20: 0.12,
        beta: 1.0e9,
        p_s: 6.895e6,
        p_t: 0.0,
        k_v: 8.9e-8,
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
        deadline_tolerance: 0.5,
        // The reference stroke: the law's model is meaningless outside it.
        x_p_min: -0.1,
        x_p_max: 0.1,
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
        observer_force_weight: 0.0,
        c_v: 0.0,
        po_damping: 400.0,
        po_energy: 0.5,
    };
    // SAFETY: non-null; the caller passes storage for one FaHydraulicConfig.
    unsafe { cfg.write(c) };
}

/// The physically plausible range of every configuration field (stated
/// with each field of [`FaHydraulicConfig`]). The core's constructors check
/// what the law needs (finite, positive); these bounds also refuse values no
/// rig has, with which the update's arithmetic would overflow or underflow
/// (a1 = 1e308, ts = 5e-324) and every update be lost. A plain function of
/// the config, so that it moves with the parameters if they gain a home.
fn check_physical(c: &FaHydraulicConfig) -> Result<(), ParamError> {
    // NaN fails every comparison, so it is refused everywhere.
    fn within(field: &'static str, v: f64, lo: f64, hi: f64, requirement: &'static str) -> Result<(), ParamError> {
        if v >= lo && v <= hi { Ok(()) } else { Err(ParamError { field, requirement, value: v }) }
    }
    // A supervisor limit: finite within +/-sane, or the infinity that switches it off.
    fn limit(field: &'static str, v: f64, sane: f64, off: f64, requirement: &'static str) -> Result<(), ParamError> {
        if v == off || v.abs() <= sane { Ok(()) } else { Err(ParamError { field, requirement, value: v }) }
    }
    fn rate(field: &'static str, v: f64, sane: f64, requirement: &'static str) -> Result<(), ParamError> {
        if v == f64::INFINITY || (v > 0.0 && v <= sane) { Ok(()) } else { Err(ParamError { field, requirement, value: v }) }
    }
    within("a1", c.a1, 1e-6, 1.0, "in [1e-6, 1] m^2")?;
    within("a2", c.a2, 1e-6, 1.0, "in [1e-6, 1] m^2")?;
    within("a2", c.a2, 0.0, c.a1, "<= a1 (the rod side is the cap side less the rod)")?;
    within("l10", c.l10, 1e-4, 10.0, "in [1e-4, 10] m")?;
    within("l20", c.l20, 1e-4, 10.0, "in [1e-4, 10] m")?;
    within("beta", c.beta, 1e6, 1e10, "in [1e6, 1e10] Pa")?;
    within("p_s", c.p_s, 1e4, 1e8, "in [1e4, 1e8] Pa")?;
    within("p_t", c.p_t, 0.0, c.p_s, "in [0, p_s) Pa")?;
    if c.p_t == c.p_s {
        return Err(ParamError { field: "p_t", requirement: "in [0, p_s) Pa", value: c.p_t });
    }
    within("k_v", c.k_v, 1e-12, 1e-3, "in [1e-12, 1e-3] m^3/(s sqrt(Pa))")?;
    within("rho", c.rho, 0.0, 1000.0, "in [0, 1000]")?;
    within("m_v", c.m_v, 1e-6, 1e5, "in [1e-6, 1e5] kg")?;
    within("b", c.b, 0.0, 1e9, "in [0, 1e9] N s/m")?;
    within("k_e", c.k_e, 0.0, 1e9, "in [0, 1e9] N/m")?;
    within("k_f", c.k_f, 0.0, 1e7, "in [0, 1e7] 1/s")?;
    within("m_p", c.m_p, 1e-3, 1e5, "in [1e-3, 1e5] kg")?;
    within("observer_bandwidth", c.observer_bandwidth, f64::MIN_POSITIVE, 1e8, "in (0, 1e8] rad/s")?;
    within("ts", c.ts, 1e-6, 1.0, "in [1e-6, 1] s")?;
    within("spool_bandwidth_hz", c.spool_bandwidth_hz, 0.0, 1e5, "0 (ideal) or in (0, 1e5] Hz")?;
    if c.spool_bandwidth_hz > 0.0 {
        within("spool_damping", c.spool_damping, 0.05, 5.0, "in [0.05, 5]")?;
    }
    within("loop_delay", c.loop_delay, 0.0, 30.0 * c.ts, "in [0, 30 T_s] s")?;
    within("plan_periods", c.plan_periods as f64, 0.0, 32.0, "0 (fewest that settle) or 1..=32")?;
    within("horizon_periods", c.horizon_periods as f64, 0.0, 128.0, "0 (the plan's) or 1..=128")?;
    within("accel_weight", c.accel_weight, 0.0, 1.0, "in [0, 1]")?;
    within("force_rate_hz", c.force_rate_hz, 0.0, 0.5 / c.ts, "in [0, 1/(2 T_s)] Hz")?;
    within("observer_spring_fusion_hz", c.observer_spring_fusion_hz, 0.0, 0.5 / c.ts, "in [0, 1/(2 T_s)] Hz")?;
    limit("x_v_min", c.x_v_min, 100.0, f64::NEG_INFINITY, "within +/-100 m, or -INFINITY")?;
    limit("x_v_max", c.x_v_max, 100.0, f64::INFINITY, "within +/-100 m, or +INFINITY")?;
    within("x_v_stop_tau", c.x_v_stop_tau, 0.0, 10.0, "in [0, 10] s")?;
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
    within("p_s_min", c.p_s_min, 0.0, c.p_s, "in [0, p_s] Pa")?;
    within("force_tolerance", c.force_tolerance, 0.0, 1e8, "in [0, 1e8] N")?;
    within("velocity_tau", c.velocity_tau, 0.0, 10.0, "in [0, 10] s")?;
    within("ramp_time", c.ramp_time, 0.0, 100.0, "in [0, 100] s")?;
    within("rho_start", c.rho_start, 0.0, 1.0, "in [0, 1]")?;
    within("c_v", c.c_v, 0.0, 1e9, "in [0, 1e9] N s/m")?;
    within("po_damping", c.po_damping, 0.0, 1e9, "in [0, 1e9] N s/m")?;
    within("po_energy", c.po_energy, f64::MIN_POSITIVE, 1e6, "in (0, 1e6] J")?;
    Ok(())
}

fn build(c: &FaHydraulicConfig) -> Result<Ctrl, ParamError> {
    check_physical(c)?;
    assemble(c)
}

/// The supervised controller of a configuration, with the core's own checks only.
fn assemble(c: &FaHydraulicConfig) -> Result<Ctrl, ParamError> {
    let model = HydraulicModel::new(c.a1, c.a2, c.l10, c.l20, c.beta, c.p_s, c.p_t, c.k_v)?;
    // The same settings, validation and defaults as a scenario's [controller]
    // table (fluidamp-core's config), so the ABI and the simulator build one law.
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
    let p = cfg.build(model, c.m_p, &rig, c.ts).map_err(|e| ParamError {
        field: match e.field {
            "rate_hz" => "ts",
            f => f.strip_prefix("valve_model.").unwrap_or(f),
        },
        ..e
    })?;
    let mut s = SupervisorParams::new(c.ts);
    s.u_safe = c.u_safe;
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
    s.force_check = if c.force_tolerance == 0.0 {
        None
    } else {
        Some(ForceCheck { a1: c.a1, a2: c.a2, p_ref: 0.0, tolerance: c.force_tolerance, samples: c.force_samples })
    };
    s.velocity_tau = c.velocity_tau;
    s.ramp_time = c.ramp_time;
    s.rho_start = c.rho_start;
    Supervised::new(Coordination::new(p), s)
}

fn write_error(err: *mut FaParamError, e: &ParamError) {
    if err.is_null() {
        return;
    }
    let mut field: [core::ffi::c_char; 48] = [0; 48];
    // Field names are ASCII identifiers; keep the final NUL.
    for (d, &b) in field.iter_mut().zip(e.field.as_bytes().iter().take(47)) {
        *d = b as core::ffi::c_char;
    }
    // SAFETY: non-null; the caller passes storage for one FaParamError.
    unsafe { err.write(FaParamError { field, value: e.value }) };
}

/// Validates `cfg` and initialises the caller's block `ctrl` for a tool at
/// rest at the first sample `first`. Returns FLUIDAMP_OK, FLUIDAMP_ERR_NULL,
/// or FLUIDAMP_ERR_PARAM with the offending field in `err` (may be null).
/// On error the block is left uninitialised (updates send the safe command).
#[no_mangle]
pub extern "C" fn fluidamp_hydraulic_init(
    ctrl: *mut FaController,
    cfg: *const FaHydraulicConfig,
    first: *const FaSensed,
    err: *mut FaParamError,
) -> i32 {
    if ctrl.is_null() || cfg.is_null() || first.is_null() {
        return FLUIDAMP_ERR_NULL;
    }
    // SAFETY: non-null; the caller passes valid, readable structs.
    let (c, s0) = unsafe { (*cfg, Sensed::from(&*first)) };
    // SAFETY: non-null, caller-owned block; clearing the magic first means a
    // failed init leaves it unusable rather than half-written.
    unsafe { (*ctrl).opaque[0] = 0 };
    match build(&c) {
        Ok(k) => {
            let st = k.init(&s0);
            // SAFETY: the block is large and aligned enough for a Slot
            // (compile-time checks above) and owned by the caller; `write`
            // does not read or drop the previous contents.
            unsafe { (ctrl as *mut Slot).write(Slot { magic: MAGIC, ctrl: k, st }) };
            FLUIDAMP_OK
        }
        Err(e) => {
            write_error(err, &e);
            FLUIDAMP_ERR_PARAM
        }
    }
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
    let o = sl.ctrl.update(&mut sl.st, &sensed, dt);
    if o.status & status::INVALID_OUTPUT != 0 && o.status & status::FAULT == 0 {
        // The law could not compute a command (a non-finite intermediate)
        // and sent the safe one: latch that as a fault like any other, so the
        // caller sees FAULT with its cause and the valve stays safe until a
        // re-enable.
        sl.st.cause = status::INVALID_OUTPUT;
        return FaOutput { u: sl.ctrl.params().u_safe, status: status::FAULT | status::INVALID_OUTPUT, f_d: 0.0, x_v: o.x_v, v_v: o.v_v, v_p_hat: o.v_p_hat };
    }
    FaOutput { u: o.u, status: o.status, f_d: o.f_d, x_v: o.x_v, v_v: o.v_v, v_p_hat: o.v_p_hat }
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
    match sl.ctrl.reenable(&mut sl.st, &sensed) {
        Ok(()) => FLUIDAMP_OK,
        Err(v) => {
            if !violations.is_null() {
                // SAFETY: non-null; the caller passes storage for one u32.
                unsafe { violations.write(v) };
            }
            FLUIDAMP_ERR_REFUSED
        }
    }
}

/// The latched cause bits (0 when running, or for a null/uninitialised block).
#[no_mangle]
pub extern "C" fn fluidamp_fault_cause(ctrl: *mut FaController) -> u32 {
    slot(ctrl).map_or(0, |sl| sl.st.cause)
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

    /// The default configuration is the shipped reference-rig file, value
    /// for value: rig, valve, and every controller gain the ABI carries.
    #[test]
    fn default_config_is_the_reference_rig_file() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/hydraulic_free_load.toml"
        );
        let doc: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
        let get = |sec: &[&str], key: &str| -> f64 {
            let mut t = &doc;
            for s in sec {
                t = t[*s].as_table().unwrap();
            }
            let v = &t[key];
            v.as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .unwrap_or_else(|| panic!("{key}"))
        };
        let get_or = |sec: &[&str], key: &str, or: f64| -> f64 {
            let mut t = &doc;
            for s in sec {
                match t.get(*s).and_then(|v| v.as_table()) {
                    Some(n) => t = n,
                    None => return or,
                }
            }
            t.get(key).map_or(or, |v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).unwrap_or_else(|| panic!("{key}")))
        };
        let c = default_config();
        let ctl = ["controller"];
        let pairs = [
            (c.a1, get(&["plant", "cylinder"], "a1")),
            (c.a2, get(&["plant", "cylinder"], "a2")),
            (c.l10, get(&["plant", "cylinder"], "l10")),
            (c.l20, get(&["plant", "cylinder"], "l20")),
            (c.beta, get(&["plant", "fluid"], "beta")),
            (c.p_s, get(&["plant", "valve"], "p_s")),
            (c.p_t, get(&["plant", "valve"], "p_t")),
            (c.k_v, get(&["plant", "valve"], "k_v")),
            (c.m_p, get(&["plant"], "m_p")),
            (c.ts, 1.0 / get(&ctl, "rate_hz")),
            (c.rho, get(&ctl, "rho")),
            (c.m_v, get(&ctl, "m_v")),
            (c.b, get(&ctl, "b")),
            (c.k_e, get_or(&ctl, "k_e", 0.0)),
            (c.k_f, get(&ctl, "k_f")),
            (c.lambda, get(&ctl, "lambda")),
            (c.observer_bandwidth, get(&ctl, "observer_bandwidth")),
            (c.observer_force_weight, get(&ctl, "observer_force_weight")),
            (c.accel_weight, get_or(&ctl, "accel_weight", 0.0)),
            (c.force_rate_hz, get_or(&ctl, "force_rate_hz", 0.0)),
            (c.observer_spring_fusion_hz, get_or(&ctl, "observer_spring_fusion_hz", 0.0)),
            (c.u_safe, get_or(&ctl, "u_safe", 0.0)),
            (c.x_v_min, get_or(&ctl, "x_v_min", f64::NEG_INFINITY)),
            (c.x_v_max, get_or(&ctl, "x_v_max", f64::INFINITY)),
            (c.x_v_stop_tau, get_or(&ctl, "x_v_stop_tau", 0.0)),
            // The controller's valve model: the rig's own where the file leaves it out.
            (c.spool_bandwidth_hz, get_or(&["controller", "valve_model"], "spool_bandwidth_hz", get(&["plant", "valve"], "spool_bandwidth_hz"))),
            (c.spool_damping, get_or(&["controller", "valve_model"], "spool_damping", get(&["plant", "valve"], "spool_damping"))),
            (c.loop_delay, get_or(&["controller", "valve_model"], "loop_delay", get(&["sensors"], "loop_delay"))),
            (c.plan_periods as f64, get_or(&["controller", "valve_model"], "plan_periods", 0.0)),
            (c.horizon_periods as f64, get_or(&["controller", "valve_model"], "horizon_periods", 0.0)),
            (c.c_v, get(&ctl, "c_v")),
            (c.po_damping, get(&ctl, "po_damping")),
            (c.po_energy, get(&ctl, "po_energy")),
        ];
        for (i, (abi, file)) in pairs.iter().enumerate() {
            assert_eq!(abi, file, "field #{i}");
        }
        // The file's other controller keys are ones the ABI leaves at their
        // defaults (the implicit update).
        let known = ["kind", "rate_hz", "rho", "m_v", "b", "k_e", "k_f", "lambda", "observer_bandwidth", "observer_force_weight", "discretisation",
            "c_v", "po_damping", "po_energy", "accel_weight", "force_rate_hz", "observer_spring_fusion_hz", "u_safe", "x_v_min", "x_v_max", "x_v_stop_tau", "valve_model"];
        for k in doc["controller"].as_table().unwrap().keys() {
            assert!(known.contains(&k.as_str()), "controller.{k} is in the file but not in the ABI");
        }
        assert_eq!(doc["controller"]["discretisation"].as_str(), Some("implicit"));
        // Each new field is validated and named.
        for (set, name) in [
            ((|c: &mut FaHydraulicConfig| c.loop_delay = -1.0) as fn(&mut FaHydraulicConfig), "loop_delay"),
            (|c| c.loop_delay = 0.05, "loop_delay"),
            (|c| c.spool_damping = f64::NAN, "spool_damping"),
            (|c| c.spool_bandwidth_hz = 1e-3, "spool_bandwidth_hz"),
            (|c| c.plan_periods = 33, "plan_periods"),
            (|c| c.horizon_periods = 129, "horizon_periods"),
            (|c| c.accel_weight = 1.5, "accel_weight"),
            (|c| c.force_rate_hz = 600.0, "force_rate_hz"),
            (|c| c.observer_spring_fusion_hz = f64::NAN, "observer_spring_fusion_hz"),
            (|c| c.x_v_min = f64::NAN, "x_v_min"),
            (|c| c.x_v_max = c.x_v_min, "x_v_max"),
            (|c| c.x_v_stop_tau = -1.0, "x_v_stop_tau"),
            (|c| c.po_energy = 0.0, "po_energy"),
            (|c| c.observer_force_weight = 2.0, "observer_force_weight"),
        ] {
            let mut bad = c;
            set(&mut bad);
            let e = build(&bad).err().expect(name);
            assert_eq!(e.field, name);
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
        cfg.m_v = -1.0;
        let mut err = FaParamError { field: [0; 48], value: 0.0 };
        let bytes = |f: &[core::ffi::c_char; 48]| f.iter().take_while(|&&c| c != 0).map(|&c| c as u8).collect::<Vec<u8>>();
        assert_eq!(fluidamp_hydraulic_init(&mut block, &cfg, &sample(), &mut err), FLUIDAMP_ERR_PARAM);
        assert_eq!((bytes(&err.field), err.value), (b"m_v".to_vec(), -1.0));
        assert_eq!(fluidamp_update(&mut block, &sample(), 1e-3).status & FLUIDAMP_STATUS_NOT_INITIALISED, FLUIDAMP_STATUS_NOT_INITIALISED);
        // Good: runs; a NaN latches; re-enable works once the sample is good.
        cfg.m_v = 2.0;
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

    /// Every f64 field of the configuration, with a getter and a setter.
    macro_rules! setters {
        ($($f:ident),* $(,)?) => {
            vec![$((stringify!($f), (|c: &FaHydraulicConfig| c.$f) as Get, (|c: &mut FaHydraulicConfig, v: f64| c.$f = v) as Set)),*]
        };
    }
    fn f64_fields() -> Vec<(&'static str, Get, Set)> {
        setters!(a1, a2, l10, l20, beta, p_s, p_t, k_v, rho, m_v, b, k_e, k_f, lambda, m_p, observer_bandwidth, ts, spool_bandwidth_hz,
            spool_damping, loop_delay, accel_weight, force_rate_hz, observer_spring_fusion_hz, x_v_min, x_v_max, x_v_stop_tau, u_safe,
            deadline_tolerance, x_p_min, x_p_max, f_a_min, f_a_max, f_h_min, f_h_max, pressure_min, pressure_max, max_rate_x_p,
            max_rate_f_a, max_rate_f_h, max_rate_pressure, stuck_displacement, p_s_min, force_tolerance, velocity_tau, ramp_time,
            rho_start, observer_force_weight, c_v, po_damping, po_energy)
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
            let o = fluidamp_update(block, &s, cfg.ts * (0.9 + 0.2 * lcg(seed)));
            check_output(&o, what);
            seen |= o.status;
        }
        seen
    }

    fn lcg(s: &mut u64) -> f64 {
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
        for (name, v) in [("ts", 5e-324), ("loop_delay", 1e308), ("a1", 1e308), ("beta", 5e-324), ("k_v", 1e308), ("m_v", 5e-324)] {
            let mut cfg = base;
            f64_fields().iter().find(|(n, _, _)| *n == name).unwrap().2(&mut cfg, v);
            let e = build(&cfg).err().unwrap_or_else(|| panic!("{name} = {v:e} accepted"));
            assert_eq!(e.field, name);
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
        // it sends the safe command with INVALID_OUTPUT. Through the ABI
        // that is now a latched fault with its cause, until a re-enable.
        // (init refuses the config, so the block is written as init would.)
        let mut cfg = default_config();
        cfg.a1 = 1e308;
        assert_eq!(build(&cfg).err().map(|e| e.field), Some("a1"));
        let k = assemble(&cfg).expect("the core alone accepts it");
        let raw = k.update(&mut k.init(&sample().into_sensed()), &sample().into_sensed(), cfg.ts);
        assert_eq!(raw.status & (status::INVALID_OUTPUT | status::FAULT), status::INVALID_OUTPUT, "the law's guard, no FAULT");
        let mut block = FaController { opaque: [0; FLUIDAMP_CONTROLLER_WORDS] };
        let st = k.init(&sample().into_sensed());
        // SAFETY: as in fluidamp_hydraulic_init: a caller-owned block large and aligned enough for a Slot.
        unsafe { (&mut block as *mut FaController as *mut Slot).write(Slot { magic: MAGIC, ctrl: k, st }) };
        let o = fluidamp_update(&mut block, &sample(), cfg.ts);
        check_output(&o, "a1 = 1e308");
        assert_eq!(o.status, FLUIDAMP_STATUS_FAULT | FLUIDAMP_STATUS_INVALID_OUTPUT);
        assert_eq!((o.u, fluidamp_fault_cause(&mut block)), (cfg.u_safe, FLUIDAMP_STATUS_INVALID_OUTPUT));
        let next = fluidamp_update(&mut block, &sample(), cfg.ts);
        assert!(next.status & FLUIDAMP_STATUS_FAULT != 0 && next.u == cfg.u_safe, "stays latched: {:#x}", next.status);
        let mut v = 0;
        assert_eq!(fluidamp_reenable(&mut block, &sample(), &mut v), FLUIDAMP_OK);
        let again = fluidamp_update(&mut block, &sample(), cfg.ts);
        check_output(&again, "after re-enable");
        assert!(again.status & FLUIDAMP_STATUS_INVALID_OUTPUT != 0, "the same config fails again, and says so");
    }

    impl FaSensed {
        fn into_sensed(self) -> Sensed {
            Sensed::from(&self)
        }
    }
}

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
use fluidamp_core::control::{
    status, Controller, Coordination, CoordinationParams, Discretisation, ForceCheck, Range, Supervised, SupervisorParams,
};
use fluidamp_core::error::ParamError;
use fluidamp_core::estimator::ObserverParams;
use fluidamp_core::hydraulic::HydraulicModel;

/// Version of this interface: bumped whenever `FaHydraulicConfig` or the
/// default configuration changes, so a caller can check it was built against
/// the header of the library it links (2: the horizon, prediction-correction
/// and passivity-controller fields were appended and the default became the
/// shipped reference-rig tuning).
pub const FLUIDAMP_ABI_VERSION: u32 = 2;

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
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct FaHydraulicConfig {
    /// Cylinder: cap area A1, rod-side area A2 [m^2]; effective chamber
    /// lengths at x = 0, dead volume included, L10, L20 [m].
    pub a1: f64,
    pub a2: f64,
    pub l10: f64,
    pub l20: f64,
    /// Effective bulk modulus [Pa].
    pub beta: f64,
    /// Supply and tank pressure [Pa gauge].
    pub p_s: f64,
    pub p_t: f64,
    /// Valve flow gain per land at full opening, Q = k_v u sqrt(dp) [m^3/(s sqrt(Pa))].
    pub k_v: f64,
    /// Amplification rho [-], virtual inertia M_v [kg], coordination damper b [N s/m],
    /// force-loop rate k_f [1/s], share lambda of measured velocity in the feedforward [-].
    pub rho: f64,
    pub m_v: f64,
    pub b: f64,
    pub k_f: f64,
    pub lambda: f64,
    /// Nominal plant inertia for the velocity observer [kg] and its bandwidth [rad/s].
    pub m_p: f64,
    pub observer_bandwidth: f64,
    /// Nominal controller period T_s [s].
    pub ts: f64,
    /// Spool-lag / loop-delay lead time [s].
    pub lead: f64,
    /// Supervisor: safe valve command [-] and deadline tolerance (fraction of T_s).
    pub u_safe: f64,
    pub deadline_tolerance: f64,
    /// Ranges: position [m], actuator and human force [N], chamber pressures [Pa].
    pub x_p_min: f64,
    pub x_p_max: f64,
    pub f_a_min: f64,
    pub f_a_max: f64,
    pub f_h_min: f64,
    pub f_h_max: f64,
    pub pressure_min: f64,
    pub pressure_max: f64,
    /// Largest plausible rates [m/s, N/s, N/s, Pa/s].
    pub max_rate_x_p: f64,
    pub max_rate_f_a: f64,
    pub max_rate_f_h: f64,
    pub max_rate_pressure: f64,
    /// Bit-identical repeats that make a noisy channel stale (0 = off).
    pub stale_samples: u32,
    /// Stuck-encoder residual [m] (INFINITY = off).
    pub stuck_displacement: f64,
    /// Nonzero if p1 and p2 are measured (checked for finiteness, range, rate).
    pub has_pressures: u32,
    /// Minimum supply pressure [Pa]; 0 = no supply sensor.
    pub p_s_min: f64,
    /// Load cell vs chamber-pressure force: tolerance [N] (0 = off), consecutive samples.
    pub force_tolerance: f64,
    pub force_samples: u32,
    /// Velocity filter for re-enable [s]; rho ramp duration [s] and starting fraction [-].
    pub velocity_tau: f64,
    pub ramp_time: f64,
    pub rho_start: f64,
    /// Share of the measured F_h + F_a fed to the velocity observer as known
    /// acceleration [-], in [0, 1].
    pub observer_force_weight: f64,
    /// Low-pass on the lead's acceleration [rad/s] (0 = none).
    pub lead_bandwidth: f64,
    /// Prediction horizon T_p of the implicit update [s] (0 = T_s), and the
    /// bandwidth of its bias correction [Hz] (0 = off; docs/theory.md 4.2).
    pub horizon: f64,
    pub horizon_correction_hz: f64,
    /// Virtual damper to ground c_v [N s/m]; passivity controller: damping
    /// added while the port's energy credit is below `po_energy` [N s/m]
    /// (0 = off), and that credit [J] (> 0; docs/theory.md 4.1).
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

/// Fills `cfg` with the reference rig (DESIGN §5): 25/12 mm cylinder,
/// 6.895 MPa supply, rho = 3, 1 kHz, and the controller tuning of
/// scenarios/hydraulic_free_load.toml for its 100 Hz spool (a test keeps
/// the two equal; on a much faster valve that tuning over-leads, see
/// scenarios/*_ideal_valve.toml). The supervisor checks non-finite values,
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
        b: 6000.0,
        k_f: 50.0,
        lambda: 0.0,
        m_p: 20.0,
        observer_bandwidth: 2000.0,
        ts: 1e-3,
        lead: 2e-3,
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
        lead_bandwidth: 0.0,
        horizon: 2e-3,
        horizon_correction_hz: 1.0,
        c_v: 0.0,
        po_damping: 400.0,
        po_energy: 0.5,
    };
    // SAFETY: non-null; the caller passes storage for one FaHydraulicConfig.
    unsafe { cfg.write(c) };
}

fn build(c: &FaHydraulicConfig) -> Result<Ctrl, ParamError> {
    let model = HydraulicModel::new(c.a1, c.a2, c.l10, c.l20, c.beta, c.p_s, c.p_t, c.k_v)?;
    let obs = ObserverParams::new(c.m_p, c.observer_bandwidth)?.with_force_weight(c.observer_force_weight)?;
    let p = CoordinationParams::new(model, c.rho, c.m_v, c.b, c.k_f, c.lambda, obs, c.ts, Discretisation::Implicit)?
        .with_lead(c.lead, c.lead_bandwidth)?
        .with_horizon(c.horizon)?
        .with_horizon_correction(c.horizon_correction_hz)?
        .with_virtual_damping(c.c_v)?
        .with_passivity_controller(c.po_damping, c.po_energy)?;
    // Above Nyquist the correction's low-pass is no filter (the scenario schema caps it the same way).
    if c.horizon_correction_hz > 0.5 / c.ts {
        return Err(ParamError { field: "horizon_correction_hz", requirement: "<= half the sample rate", value: c.horizon_correction_hz });
    }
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
        let mut cfg = core::mem::MaybeUninit::<FaHydraulicConfig>::uninit();
        fluidamp_hydraulic_config_default(cfg.as_mut_ptr());
        // SAFETY: written by the call above.
        let c = unsafe { cfg.assume_init() };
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
            (c.k_f, get(&ctl, "k_f")),
            (c.lambda, get(&ctl, "lambda")),
            (c.observer_bandwidth, get(&ctl, "observer_bandwidth")),
            (c.observer_force_weight, get(&ctl, "observer_force_weight")),
            (c.lead, get(&ctl, "lead")),
            (c.lead_bandwidth, get(&ctl, "lead_bandwidth")),
            (c.horizon, get(&ctl, "horizon")),
            (c.horizon_correction_hz, get(&ctl, "horizon_correction_hz")),
            (c.c_v, get(&ctl, "c_v")),
            (c.po_damping, get(&ctl, "po_damping")),
            (c.po_energy, get(&ctl, "po_energy")),
        ];
        for (i, (abi, file)) in pairs.iter().enumerate() {
            assert_eq!(abi, file, "field #{i}");
        }
        // The file's other controller keys are ones the ABI leaves at their
        // defaults (implicit update, no resonance damping).
        assert_eq!(
            doc["controller"]["discretisation"].as_str(),
            Some("implicit")
        );
        assert_eq!(get(&ctl, "resonance_gain"), 0.0);
        // Each new field is validated and named.
        for (set, name) in [
            (
                (|c: &mut FaHydraulicConfig| c.horizon = -1.0) as fn(&mut FaHydraulicConfig),
                "horizon",
            ),
            (
                |c| c.horizon_correction_hz = f64::NAN,
                "horizon_correction_hz",
            ),
            (|c| c.horizon_correction_hz = 600.0, "horizon_correction_hz"),
            (|c| c.po_energy = 0.0, "po_energy"),
            (|c| c.observer_force_weight = 2.0, "observer_force_weight"),
            (|c| c.lead_bandwidth = -1.0, "lead_bandwidth"),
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
}

//! Controllers. Each one is parameters (validated once, immutable) plus a
//! state passed `&mut`; `update` never fails and never panics: it always
//! returns a finite command in [−1, 1] and reports trouble in `status`.

pub mod coordination;
pub mod force_tracking;
mod reenable;
pub mod supervisor;

pub use coordination::{Coordination, CoordinationParams, CoordinationState, Discretisation};
pub use force_tracking::{ForceTracking, ForceTrackingParams, ForceTrackingState};
pub use supervisor::{ForceCheck, Range, Reenable, Supervised, SupervisedState, SupervisorParams};

use crate::actuator::Sensed;

/// A sampled controller: state initialised from the first sample, then one
/// `update` per period. Implementations must not allocate or panic.
pub trait Controller {
    type State: Copy;
    /// State for a tool at rest at the first sample.
    fn init(&self, s: &Sensed) -> Self::State;
    /// One control period `dt` [s]: measurements in, command out.
    fn update(&self, st: &mut Self::State, s: &Sensed, dt: f64) -> Output;
    /// Amplification ρ of the supply rate (eq. 3) [-].
    fn rho(&self) -> f64;
    /// Virtual inertia M_v [kg] (0 for a controller without one).
    fn m_v(&self) -> f64;
    /// Fluid-spring storage the controller's model assigns to a state [J] (eq. 24, 28).
    fn fluid_storage(&self, s: &Sensed) -> f64;
    /// γ1 at a state (eq. 27, 31) [m/s per unit command].
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64;
}

/// Fault and condition bits reported with every command.
pub mod status {
    /// Nothing to report.
    pub const OK: u32 = 0;
    /// The valve command was clipped to [−1, 1] this update.
    pub const SATURATED: u32 = 1 << 0;
    /// A measurement was NaN or infinite: the safe command was sent.
    pub const NONFINITE_INPUT: u32 = 1 << 1;
    /// The period `dt` was not finite and positive: the nominal one was used.
    pub const BAD_PERIOD: u32 = 1 << 2;

    // Set by the fault supervisor (supervisor.rs). FAULT means a fault is
    // latched: the safe valve command is being sent and the virtual state is
    // frozen until an explicit re-enable. The cause bits below say why; they
    // stay set, with FAULT, for as long as the fault is latched.
    /// A fault is latched; the command is the configured safe one.
    pub const FAULT: u32 = 1 << 3;
    /// A measurement left its configured range.
    pub const OUT_OF_RANGE: u32 = 1 << 4;
    /// A measurement changed faster than physically plausible.
    pub const RATE: u32 = 1 << 5;
    /// A sensor repeated itself bit for bit (stale), or the encoder stood
    /// still while the commanded actuator motion says it should not (stuck).
    pub const STUCK: u32 = 1 << 6;
    /// The period `dt` was far from the nominal T_s (missed deadline, late sample).
    pub const DEADLINE: u32 = 1 << 7;
    /// The supply pressure fell below its configured minimum.
    pub const SUPPLY_LOST: u32 = 1 << 8;
    /// Load cell and chamber-pressure force disagree (redundant measurements).
    pub const FORCE_MISMATCH: u32 = 1 << 9;
    /// The wrapped controller returned a command that was not finite or not in [−1, 1].
    pub const INVALID_OUTPUT: u32 = 1 << 10;
    /// Not a fault: ρ is ramping up after a re-enable.
    pub const RAMPING: u32 = 1 << 11;
    /// The controller memory was never initialised (C ABI): safe command sent.
    pub const NOT_INITIALISED: u32 = 1 << 12;
    /// Every bit that means the command is the safe one or an input was bad.
    pub const FAULTS: u32 = NONFINITE_INPUT
        | FAULT
        | OUT_OF_RANGE
        | RATE
        | STUCK
        | DEADLINE
        | SUPPLY_LOST
        | FORCE_MISMATCH
        | INVALID_OUTPUT
        | NOT_INITIALISED;
}

/// What a controller update returns: the valve command, status bits and
/// the internal signals a ledger or a plot needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Output {
    /// Valve command u ∈ [−1, 1] (spool opening as a fraction of full).
    pub u: f64,
    /// Bits from [`status`].
    pub status: u32,
    /// Desired actuator force F_d = ρ F_h [N].
    pub f_d: f64,
    /// Virtual-mass position x_v [m] and velocity v_v [m/s] after the update.
    pub x_v: f64,
    pub v_v: f64,
    /// Estimated plant velocity [m/s].
    pub v_p_hat: f64,
    /// Shape-control term u1 [m/s] of u = v_v/γ1 + u1/γ_q (eq. 32).
    pub u1: f64,
    /// γ1/γ_q at this sample (≈ 1; eq. 27).
    pub gamma_ratio: f64,
    /// Fluid-spring stiffness the controller used [N/m].
    pub stiffness: f64,
}

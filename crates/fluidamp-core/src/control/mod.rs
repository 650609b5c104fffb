//! Controllers. Each one is parameters (validated once, immutable) plus a
//! state passed `&mut`; `update` never fails and never panics: it always
//! returns a finite command in [−1, 1] and reports trouble in `status`.

pub mod coordination;
pub mod shape;
pub mod coordination_nd;
pub mod force_tracking;
mod reenable;
pub mod supervisor;

pub use coordination::{Coordination, CoordinationParams, CoordinationState, Discretisation};
pub use coordination_nd::{AxisGains, CoordinationN, CoordinationNParams, CoordinationNState};
pub use force_tracking::{ForceTracking, ForceTrackingParams, ForceTrackingState};
pub use supervisor::{AxisMonitor, ForceCheck, Range, Reenable, ReenableN, Supervised, SupervisedN, SupervisedNState, SupervisedState, SupervisorParams};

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
    /// The amplification the last update applied [-]: ρ, but ρ scaled
    /// by a re-enable ramp and 0 while a supervisor holds the safe
    /// command (what an energy ledger's supply rate (1 + ρ)F_h ẋ_p must use).
    fn rho_applied(&self, _st: &Self::State) -> f64 {
        self.rho()
    }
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
    /// Not a fault: a virtual end stop bounded the virtual system's speed
    /// this update (docs/theory.md §4.1, §8). The law then holds the tool
    /// rather than amplify, so F_a ≠ ρF_h by design; the stability verdict
    /// leaves these samples out of its peak-error rule.
    pub const VIRTUAL_STOP: u32 = 1 << 13;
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
    /// Virtual damping to ground applied in this update [N·s/m]: the
    /// constant c_v plus the passivity controller's share (0 for laws
    /// without a virtual mass).
    pub c_v: f64,
    /// Passivity observer's port energy ∫(ρF_h − F_a) dx_p from the
    /// measurements so far [J] (docs/theory.md §4.1; 0 for laws without one).
    pub e_port: f64,
}

/// One sample of an n-DOF rig, SI. Joint coordinates q (θ [rad], r [m], ...),
/// actuator forces along each actuator's own coordinate, and the handle load
/// cells' reading (mapped to joint space by the mechanism, arm.rs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensedN<const N: usize> {
    /// Joint positions q (encoders) [rad or m].
    pub q: [f64; N],
    /// Actuator forces F_a (load cells on cylinder rod / rack) [N].
    pub f_a: [f64; N],
    /// Handle load cells f_h [N] (world frame for the polar arm).
    pub f_h: [f64; N],
}

impl<const N: usize> SensedN<N> {
    /// From each axis' readings: its encoder in `x_p`, its actuator's load
    /// cell, and its component of the handle load cell.
    #[inline]
    pub fn of_axes(s: &[Sensed; N]) -> Self {
        Self { q: s.map(|a| a.x_p), f_a: s.map(|a| a.f_a), f_h: s.map(|a| a.f_h) }
    }
}

/// What an n-DOF controller update returns. Per-actuator signals are in the
/// actuators' own coordinates; virtual-system signals in joint coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputN<const N: usize> {
    /// Valve commands u ∈ [−1, 1], one per actuator.
    pub u: [f64; N],
    /// Bits from [`status`] (any axis).
    pub status: u32,
    /// Virtual system position q_v and velocity q̇_v after the update (joint space).
    pub q_v: [f64; N],
    pub v_v: [f64; N],
    /// Estimated joint velocities.
    pub v_hat: [f64; N],
    /// Desired actuator forces F_d,a = J_a⁻ᵀ ρ τ_h [N].
    pub f_d: [f64; N],
    /// Shape terms u1 [m/s] of u = v_v,a/γ1 + u1/γ_q per actuator (eq. 32).
    pub u1: [f64; N],
    /// γ1/γ_q per actuator (eq. 27).
    pub gamma_ratio: [f64; N],
    /// Fluid-spring stiffness used per actuator [N/m].
    pub stiffness: [f64; N],
    /// Ideal-actuator speed the command implies per actuator,
    /// γ_q u = u1 + v_v,a/(γ1/γ_q) [m/s] (eq. 32): what the supervisor's
    /// stuck-encoder check integrates.
    pub xd_i: [f64; N],
}

impl<const N: usize> Default for OutputN<N> {
    fn default() -> Self {
        let z = [0.0; N];
        Self { u: z, status: status::OK, q_v: z, v_v: z, v_hat: z, f_d: z, u1: z, gamma_ratio: z, stiffness: z, xd_i: z }
    }
}

/// A sampled n-DOF controller; same contract as [`Controller`]: never
/// allocates, never panics, always returns finite commands in [−1, 1].
pub trait ControllerN<const N: usize> {
    type State: Copy;
    /// State for a tool at rest at the first sample.
    fn init(&self, s: &SensedN<N>) -> Self::State;
    /// One control period `dt` [s].
    fn update(&self, st: &mut Self::State, s: &SensedN<N>, dt: f64) -> OutputN<N>;
    /// Amplification ρ (eq. 3) [-].
    fn rho(&self) -> f64;
    /// Virtual inertia matrix M_v (joint space).
    fn m_v(&self) -> [[f64; N]; N];
    /// Fluid-spring storage of actuator `i` at its own (x_a, F_a) [J] (eq. 24).
    fn fluid_storage(&self, i: usize, s: &Sensed) -> f64;
    /// γ1 of actuator `i` (eq. 27) [m/s per unit command].
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64;
}

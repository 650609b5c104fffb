//! Rigs: the truth mechanics of N axes with their actuators, operator and
//! sensors, as the one runner (runner.rs) steps them.
//!
//! - [`axis`]: one prismatic axis (paper eq. 1; the 1-DOF tool, whose
//!   mechanism is fluidamp-core's `Prismatic`), any actuator plant;
//! - [`polar`]: the paper's 2-DOF polar arm (`PolarArm`), any actuator
//!   plant on either axis.
//!
//! State layout of every rig: x = [q (N), q̇ (N), actuator states..., then
//! the ledger integrals the runner appends]. For one axis q = x_p.

pub mod axis;
pub mod polar;

pub use axis::AxisRig;
pub use polar::{ArmRig, ArmSensors, TaskWall, MAX_TASK_WALLS};

use crate::events::StepEvents;
use crate::human::{Drive, Human};
use crate::plant::ActuatorReadout;
use crate::sensors::Sensors;

/// One evaluation of a rig's dynamics at a state: joint space, each
/// actuator in its own coordinate, and the handle (for one axis the handle
/// is the axis: p = x_p, f_h = F_h).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eval<const N: usize> {
    /// Joint positions and velocities.
    pub q: [f64; N],
    pub qd: [f64; N],
    /// Generalised operator force τ_h = J_hᵀ f_h.
    pub tau_h: [f64; N],
    /// τ_a = J_aᵀ F_a.
    pub tau_a: [f64; N],
    /// Everything but operator and actuators in the rig's own inertia
    /// (gravity, payload, friction, stops, walls: ledger.rs).
    pub tau_env: [f64; N],
    /// Friction part of τ_env.
    pub tau_friction: [f64; N],
    /// Actuator coordinates x_a [m], velocities v_a [m/s], forces F_a [N],
    /// the operator force in actuator coordinates F_h,a = J_a⁻ᵀ τ_h [N] and J_a.
    pub x_a: [f64; N],
    pub v_a: [f64; N],
    pub f_a: [f64; N],
    pub f_h_a: [f64; N],
    pub jac_a: [[f64; N]; N],
    /// Handle position [m], velocity [m/s], operator force [N] and wall
    /// contact force [N] (world frame for the arm).
    pub p: [f64; N],
    pub pd: [f64; N],
    pub f_h: [f64; N],
    pub f_wall: [f64; N],
    /// Attached payload mass [kg].
    pub m_payload: f64,
}

/// Name and kind of one axis: for column names, units and the summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisInfo {
    /// Column suffix on rigs of several axes ("pitch", "reach").
    pub name: &'static str,
    /// A revolute joint (positions in rad, forces in N·m) or a prismatic one.
    pub rotary: bool,
    /// Handle coordinate this axis' operator and load-cell channel acts along ("x", "y").
    pub handle: &'static str,
}

/// What the runner needs of a rig of N axes with a `K`-long ODE state.
pub trait RigModel<const N: usize, const K: usize>: StepEvents<K> {
    /// Plant states (mechanical 2N + actuators'); the ledger integrals follow.
    const N_PLANT: usize;
    /// `st` made the step whose payload switching time is `t_event`, doing
    /// only what changes from step to step (the runner calls it every step).
    #[inline(always)]
    fn next_step(&self, st: &mut Self::Step, t_event: f64) {
        *st = self.step(t_event);
    }
    /// Dynamics at `x` with the operator drives `drive` at this time and the
    /// valve commands `u`; writes dx/dt of the plant states into `d` where given.
    fn eval(&self, st: &Self::Step, drive: &[Drive; N], x: &[f64; K], u: &[f64; N], d: Option<&mut [f64; K]>) -> Eval<N>;
    /// τ_a and τ_h only, for the metrics (default: [`RigModel::eval`]).
    #[inline(always)]
    fn tracking(&self, st: &Self::Step, drive: &[Drive; N], x: &[f64; K], u: &[f64; N]) -> ([f64; N], [f64; N]) {
        let e = self.eval(st, drive, x, u, None);
        (e.tau_a, e.tau_h)
    }
    /// What actuator `i`'s model needs at `x` for its γ1 (x_a, F_a and the
    /// chamber pressures; the handle force is not needed and is NaN).
    /// `x_a` is actuator `i`'s coordinate at `x`, as an evaluation at `x`
    /// gives it or [`RigModel::actuator_position`] (the runner has it from
    /// its stages: on the arm it costs a sine and cosine).
    fn model_view(&self, i: usize, x_a: f64, x: &[f64; K]) -> fluidamp_core::actuator::Sensed;
    /// Actuator `i`'s coordinate x_a at `x` [m].
    fn actuator_position(&self, i: usize, x: &[f64; K]) -> f64;
    /// The operators, one per handle coordinate.
    fn human(&self) -> &[Human; N];
    /// Actuator `i`'s force and readings at `x` with command `u` (x_a from `e`).
    fn readout(&self, i: usize, e: &Eval<N>, x: &[f64; K], u: f64) -> ActuatorReadout;
    /// Spool position of actuator `i` (the command where the plant has no spool state).
    fn spool(&self, i: usize, x: &[f64; K], u: f64) -> f64;
    /// Longest stable explicit step from `x` [s] (0: never merge).
    fn max_stable_step(&self, x: &[f64; K], u: &[f64; N]) -> f64;
    /// Hard limits after each step (cavitation floors).
    fn project(&self, x: &mut [f64; K]);
    /// Sets the operator preloads and the actuator states so the rig starts
    /// at rest at `q0` in equilibrium with F_a = ρ F_h sharing the load.
    fn equilibrium(&mut self, rho: f64, q0: [f64; N]) -> [f64; K];
    /// Kinetic energy of the rig's own inertia (payload excluded) [J].
    fn kinetic(&self, x: &[f64; K]) -> f64;
    /// One sensor bank per axis.
    fn sensors(&self) -> [Sensors; N];
    /// True supply pressure for a supply sensor [Pa] (NaN if none).
    fn p_s(&self) -> f64;
    /// Stroke or range of each joint, the scale of the divergence check.
    fn spans(&self) -> [f64; N];
    fn axes(&self) -> [AxisInfo; N];
}

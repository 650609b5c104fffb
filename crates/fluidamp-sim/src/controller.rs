//! What the runner needs of a controller on a rig of N axes, and the
//! adapters that bring fluidamp-core's controllers to it: [`Single`] for a
//! one-axis [`Controller`] (coordination, force tracking, supervised,
//! fault-injected), [`Coupled`] for an n-DOF [`ControllerN`], and
//! [`PerActuator`] for one one-axis law per actuator of an N-axis
//! mechanism (the force-tracking baseline on the arm).
//!
//! The runner hands every axis' measurements as one [`Sensed`] each (the
//! joint encoder in `x_p`, the actuator's load cell, the handle load
//! cell's component along that axis, the chamber and supply pressures), so a
//! one-axis law sees exactly what it saw before and an n-DOF law gets its
//! [`SensedN`] from the same readings.

use fluidamp_core::actuator::Sensed;
use fluidamp_core::arm::Mechanism;
use fluidamp_core::control::{status, Controller, ControllerN, OutputN, ReenableN, SensedN, SupervisedN};
use fluidamp_core::linalg::{solve, transpose};

/// What one controller update returns, per axis where per axis: what the
/// trace and the ledger read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command<const N: usize> {
    /// Valve commands u ∈ [−1, 1], one per actuator.
    pub u: [f64; N],
    /// Status bits (fluidamp_core::control::status), any axis.
    pub status: u32,
    /// Virtual system position and velocity (joint space).
    pub x_v: [f64; N],
    pub v_v: [f64; N],
    /// The controller's joint velocity estimate.
    pub v_hat: [f64; N],
    /// Desired actuator force the controller computed from the measurements [N].
    pub f_d: [f64; N],
    /// Virtual damping applied [N·s/m] and the passivity observer's port
    /// energy [J] (0 where the law has neither).
    pub c_v: [f64; N],
    pub e_port: [f64; N],
}

impl<const N: usize> Default for Command<N> {
    fn default() -> Self {
        let z = [0.0; N];
        Self { u: z, status: 0, x_v: z, v_v: z, v_hat: z, f_d: z, c_v: z, e_port: z }
    }
}

/// A sampled controller of an N-axis rig, as the runner drives it.
pub trait RigController<const N: usize> {
    type State: Copy;
    /// State for a tool at rest at the first sample.
    fn init(&self, s: &[Sensed; N]) -> Self::State;
    /// One control period `dt` [s].
    fn update(&self, st: &mut Self::State, s: &[Sensed; N], dt: f64) -> Command<N>;
    /// Amplification ρ (eq. 3) [-].
    fn rho(&self) -> f64;
    /// Virtual inertia matrix M_v (joint space; one axis: [[M_v]]).
    fn m_v(&self) -> [[f64; N]; N];
    /// The amplification the last update applied [-] (ρ but for a
    /// supervisor's ramp or hold; fluidamp-core `Controller::rho_applied`):
    /// the ledger's supply rate uses it.
    fn rho_applied(&self, _st: &Self::State) -> f64 {
        self.rho()
    }
    /// Fluid-spring storage of actuator `i` at its own (x_a, F_a) [J] (eq. 24, 28).
    fn fluid_storage(&self, i: usize, s: &Sensed) -> f64;
    /// γ1 of actuator `i` (eq. 27, 31) [m/s per unit command].
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64;
}

/// A borrowed controller drives as the controller itself ([`crate::runner::run`] borrows).
impl<const N: usize, C: RigController<N>> RigController<N> for &C {
    type State = C::State;
    #[inline(always)]
    fn init(&self, s: &[Sensed; N]) -> C::State {
        (**self).init(s)
    }
    #[inline(always)]
    fn update(&self, st: &mut C::State, s: &[Sensed; N], dt: f64) -> Command<N> {
        (**self).update(st, s, dt)
    }
    #[inline(always)]
    fn rho(&self) -> f64 {
        (**self).rho()
    }
    #[inline(always)]
    fn m_v(&self) -> [[f64; N]; N] {
        (**self).m_v()
    }
    #[inline(always)]
    fn rho_applied(&self, st: &C::State) -> f64 {
        (**self).rho_applied(st)
    }
    #[inline(always)]
    fn fluid_storage(&self, i: usize, s: &Sensed) -> f64 {
        (**self).fluid_storage(i, s)
    }
    #[inline(always)]
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64 {
        (**self).gamma_1(i, u_nonneg, s)
    }
}

/// A one-axis [`Controller`] on a one-axis rig.
#[derive(Debug, Clone, Copy)]
pub struct Single<C>(pub C);

impl<C: Controller> RigController<1> for Single<C> {
    type State = C::State;
    #[inline]
    fn init(&self, s: &[Sensed; 1]) -> C::State {
        self.0.init(&s[0])
    }
    #[inline]
    fn update(&self, st: &mut C::State, s: &[Sensed; 1], dt: f64) -> Command<1> {
        let o = self.0.update(st, &s[0], dt);
        Command { u: [o.u], status: o.status, x_v: [o.x_v], v_v: [o.v_v], v_hat: [o.v_p_hat], f_d: [o.f_d], c_v: [o.c_v], e_port: [o.e_port] }
    }
    #[inline]
    fn rho(&self) -> f64 {
        self.0.rho()
    }
    #[inline]
    fn m_v(&self) -> [[f64; 1]; 1] {
        [[self.0.m_v()]]
    }
    #[inline]
    fn rho_applied(&self, st: &C::State) -> f64 {
        self.0.rho_applied(st)
    }
    #[inline]
    fn fluid_storage(&self, _i: usize, s: &Sensed) -> f64 {
        self.0.fluid_storage(s)
    }
    #[inline(always)]
    fn gamma_1(&self, _i: usize, u_nonneg: bool, s: &Sensed) -> f64 {
        self.0.gamma_1(u_nonneg, s)
    }
}

/// An n-DOF [`ControllerN`]: the encoders, actuator load cells and handle
/// load cells of the N axes' readings become its [`SensedN`].
#[derive(Debug, Clone, Copy)]
pub struct Coupled<C>(pub C);

/// What the runner reads of an n-DOF output.
#[inline]
fn command_n<const N: usize>(o: OutputN<N>) -> Command<N> {
    Command { u: o.u, status: o.status, x_v: o.q_v, v_v: o.v_v, v_hat: o.v_hat, f_d: o.f_d, c_v: [0.0; N], e_port: [0.0; N] }
}

impl<const N: usize, C: ControllerN<N>> RigController<N> for Coupled<C> {
    type State = C::State;
    #[inline]
    fn init(&self, s: &[Sensed; N]) -> C::State {
        self.0.init(&SensedN::of_axes(s))
    }
    #[inline]
    fn update(&self, st: &mut C::State, s: &[Sensed; N], dt: f64) -> Command<N> {
        command_n(self.0.update(st, &SensedN::of_axes(s), dt))
    }
    #[inline]
    fn rho(&self) -> f64 {
        self.0.rho()
    }
    #[inline]
    fn m_v(&self) -> [[f64; N]; N] {
        self.0.m_v()
    }
    #[inline]
    fn fluid_storage(&self, i: usize, s: &Sensed) -> f64 {
        self.0.fluid_storage(i, s)
    }
    #[inline(always)]
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64 {
        self.0.gamma_1(i, u_nonneg, s)
    }
}

/// An n-DOF law under fluidamp-core's supervisor: it sees every axis'
/// whole reading (pressures and supply among them), as the one-axis
/// supervisor does.
impl<const N: usize, C: ReenableN<N>> RigController<N> for SupervisedN<C, N> {
    type State = fluidamp_core::control::SupervisedNState<C::State, N>;
    #[inline]
    fn init(&self, s: &[Sensed; N]) -> Self::State {
        SupervisedN::init(self, s)
    }
    #[inline]
    fn update(&self, st: &mut Self::State, s: &[Sensed; N], dt: f64) -> Command<N> {
        command_n(SupervisedN::update(self, st, s, dt))
    }
    fn rho(&self) -> f64 {
        self.inner().rho()
    }
    fn m_v(&self) -> [[f64; N]; N] {
        self.inner().m_v()
    }
    fn rho_applied(&self, st: &Self::State) -> f64 {
        SupervisedN::rho_applied(self, st)
    }
    fn fluid_storage(&self, i: usize, s: &Sensed) -> f64 {
        self.inner().fluid_storage(i, s)
    }
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64 {
        self.inner().gamma_1(i, u_nonneg, s)
    }
}

/// One one-axis law per actuator of an N-axis mechanism `M`. Each law sees
/// its actuator as a one-axis tool: the actuator's own coordinate
/// x_a,i = h_i(q) as its encoder, its load cell, and the operator's force
/// mapped to that coordinate, F_h,a = J_a⁻ᵀ τ_h with τ_h = J_hᵀ f_h. Each
/// law driving F_a,i to ρF_h,a,i gives τ_a = J_aᵀ F_a = ρτ_h, the
/// amplification of eq. 3 in joint space (docs/theory.md §8). For the
/// force-tracking baseline, whose gains are rates [1/s] and so carry over
/// from one actuator to another.
#[derive(Debug, Clone, Copy)]
pub struct PerActuator<M, C, const N: usize> {
    pub mechanism: M,
    pub laws: [C; N],
}

impl<M: Mechanism<N>, C: Controller, const N: usize> PerActuator<M, C, N> {
    /// Each actuator's one-axis reading, J_a, and whether J_a was singular.
    #[inline]
    fn readings(&self, s: &[Sensed; N]) -> ([Sensed; N], [[f64; N]; N], bool) {
        let q = s.map(|a| a.x_p);
        let (x_a, j_a, tau_h) = self.mechanism.kinematics(&q, &s.map(|a| a.f_h));
        let (f_h_a, singular) = match solve(&transpose(&j_a), &tau_h) {
            Some(f) => (f, false),
            None => ([f64::NAN; N], true),
        };
        (core::array::from_fn(|i| Sensed { x_p: x_a[i], f_h: f_h_a[i], ..s[i] }), j_a, singular)
    }
}

impl<M: Mechanism<N>, C: Controller, const N: usize> RigController<N> for PerActuator<M, C, N> {
    type State = [C::State; N];
    fn init(&self, s: &[Sensed; N]) -> Self::State {
        let (a, _, _) = self.readings(s);
        core::array::from_fn(|i| self.laws[i].init(&a[i]))
    }
    fn update(&self, st: &mut Self::State, s: &[Sensed; N], dt: f64) -> Command<N> {
        let (a, j_a, singular) = self.readings(s);
        let mut c = Command::default();
        let mut v_a = [0.0; N];
        for i in 0..N {
            // A singular J_a hands the law NaN for F_h: its own bad-sample path.
            let o = self.laws[i].update(&mut st[i], &a[i], dt);
            c.u[i] = o.u;
            c.status |= o.status | if singular { status::NONFINITE_INPUT } else { 0 };
            c.f_d[i] = o.f_d;
            c.c_v[i] = o.c_v;
            c.e_port[i] = o.e_port;
            v_a[i] = o.v_p_hat;
        }
        // No virtual system: x_v, v_v carry the joints' measured position
        // and estimated velocity q̇ = J_a⁻¹ ẋ_a, as the one-axis law's do.
        let qd = solve(&j_a, &v_a).unwrap_or([f64::NAN; N]);
        c.x_v = s.map(|a| a.x_p);
        c.v_v = qd;
        c.v_hat = qd;
        c
    }
    fn rho(&self) -> f64 {
        self.laws[0].rho()
    }
    fn m_v(&self) -> [[f64; N]; N] {
        core::array::from_fn(|r| core::array::from_fn(|k| if r == k { self.laws[r].m_v() } else { 0.0 }))
    }
    fn fluid_storage(&self, i: usize, s: &Sensed) -> f64 {
        self.laws[i].fluid_storage(s)
    }
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64 {
        self.laws[i].gamma_1(u_nonneg, s)
    }
}

//! What the runner needs of a controller on a rig of N axes, and the two
//! adapters that bring fluidamp-core's controllers to it: [`Single`] for a
//! one-axis [`Controller`] (coordination, force tracking, supervised,
//! fault-injected), [`Coupled`] for an n-DOF [`ControllerN`].
//!
//! The runner hands every axis' measurements as one [`Sensed`] each (the
//! joint encoder in `x_p`, the actuator's load cell, the handle load
//! cell's component along that axis, the chamber and supply pressures), so a
//! one-axis law sees exactly what it saw before and an n-DOF law gets its
//! [`SensedN`] from the same readings.

use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{Controller, ControllerN, SensedN};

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

#[inline]
fn sensed_n<const N: usize>(s: &[Sensed; N]) -> SensedN<N> {
    SensedN { q: s.map(|a| a.x_p), f_a: s.map(|a| a.f_a), f_h: s.map(|a| a.f_h) }
}

impl<const N: usize, C: ControllerN<N>> RigController<N> for Coupled<C> {
    type State = C::State;
    #[inline]
    fn init(&self, s: &[Sensed; N]) -> C::State {
        self.0.init(&sensed_n(s))
    }
    #[inline]
    fn update(&self, st: &mut C::State, s: &[Sensed; N], dt: f64) -> Command<N> {
        let o = self.0.update(st, &sensed_n(s), dt);
        Command { u: o.u, status: o.status, x_v: o.q_v, v_v: o.v_v, v_hat: o.v_hat, f_d: o.f_d, c_v: [0.0; N], e_port: [0.0; N] }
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

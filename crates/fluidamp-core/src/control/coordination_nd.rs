//! The virtual-coordination controller on n degrees of freedom
//! (docs/theory.md §8): the paper's eq. 32-49 with the passive decomposition
//! of its refs. [3]-[5] in the M(q) metric.
//!
//! A virtual mechanical system of constant inertia matrix M_v (joint space)
//! is pushed by ρ τ_h and pulled back by the actuator torques:
//!   M_v q̈_v = ρ τ_h − J_aᵀ F_a − C_v q̇_v,   τ_h = J_hᵀ f_h,
//! so with q_v = q the locked system is the tool M_L(q) = M(q) + M_v driven
//! by (1 + ρ) τ_h + τ_env. Each actuator runs the per-actuator shape law of
//! shape.rs (the one the 1-DOF controller runs) in its own coordinate, on
//! the actuator-space coordination error v_E,a = J_a (q̇ − q̇_v):
//!   ẋ_I,i = (γ_q/γ1)_i (J_a q̇_v)_i + u1_i,
//!   u1_i = λ v_E,a,i − (k_f/K_i)(F_a,i − F*_a,i),  F*_a = J_a⁻ᵀ ρ τ_h − b v_E,a,
//! planned through each valve's model. The storage ½q̇ᵀM(q)q̇ + ½q̇_vᵀM_v q̇_v
//! + Σ z_i²/(2K_i(1−λ_i)) then obeys the 1-DOF inequality term by term
//! (theory.md §8): passive w.r.t. q̇ᵀ((1 + ρ) τ_h + τ_env).
//!
//! Sampled as in 1-DOF: the virtual system is pushed by the forces the
//! valves will deliver at the end of their models' horizons, implicitly (one
//! n×n solve), |virtual speed| is clipped at the valves' reach by scaling
//! q̇_v (only removes virtual kinetic energy), and the passivity observer sums
//! the port energy of every actuator.

// Index loops over the N×N arrays read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use super::shape::{AxisLaw, ForceRate, ShapeGains, Terms};
use super::{status, ControllerN, OutputN, SensedN};
use crate::actuator::{ActuatorModel, Sensed};
use crate::arm::Mechanism;
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::estimator::{ObserverParams, ObserverState};
use crate::linalg::{is_spd, mat_t_vec, mat_vec, solve, transpose};
use crate::valve::{SpoolModel, ValveModel, ValveState};

/// Per-actuator gains: the shape law's and the joint observer's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisGains {
    /// Coordination damper b [N·s/m] (actuator coordinate).
    pub b: f64,
    /// Coordination stiffness k_E [N/m] (actuator coordinate).
    pub k_e: f64,
    /// Force-loop rate k_f [1/s].
    pub k_f: f64,
    /// Feed-forward share λ ∈ [0, 0.999] [-].
    pub lambda: f64,
    /// Velocity observer bandwidth of the joint [rad/s] and measured-force share [0, 1].
    pub observer_bandwidth: f64,
    pub force_weight: f64,
    /// Share of the estimated acceleration in the horizon's prediction [-].
    pub accel_weight: f64,
    /// Command on a bad sample [-].
    pub u_safe: f64,
    /// Bandwidth of the desired force's rate in the horizon's prediction [Hz] (0 = held).
    pub force_rate_hz: f64,
}

impl AxisGains {
    /// Validates the gains (b, k_f ≥ 0, 0 ≤ λ ≤ 0.999, bandwidth > 0, ...).
    pub fn validated(self) -> Result<Self, ParamError> {
        self.shape().validated()?;
        positive("observer_bandwidth", self.observer_bandwidth)?;
        in_range("observer_force_weight", self.force_weight, 0.0, 1.0, "in [0, 1]")?;
        Ok(self)
    }

    fn shape(&self) -> ShapeGains {
        ShapeGains { b: self.b, k_e: self.k_e, k_f: self.k_f, lambda: self.lambda, accel_weight: self.accel_weight, u_safe: self.u_safe, force_rate_hz: self.force_rate_hz }
    }
}

/// Parameters of the n-DOF coordination controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationNParams<M, A, const N: usize> {
    /// The controller's model of the mechanism (nominal inertia, linkage).
    pub mechanism: M,
    /// One actuator per joint: fluid model, shape gains, valve model.
    pub axes: [AxisLaw<A>; N],
    /// Joint observers' bandwidth [rad/s] and force share, per joint.
    pub observers: [(f64, f64); N],
    /// Amplification ρ [-].
    pub rho: f64,
    /// Virtual inertia matrix M_v, symmetric positive definite (joint space).
    pub m_v: [[f64; N]; N],
    /// Virtual dampers to ground, one per joint (joint space) [N·m·s/rad, N·s/m].
    pub c_v: [f64; N],
    /// Nominal period T_s [s].
    pub ts: f64,
    /// Implicit (true) or explicit virtual-system update.
    pub implicit: bool,
    /// Passivity controller: damping [N·s/m] added on every actuator's
    /// virtual speed while the port energy credit is below `po_energy` [J].
    pub po_damping: f64,
    pub po_energy: f64,
    /// Crossover [Hz] of the encoder / fluid-spring position fusion (0 = encoders only).
    pub spring_fusion_hz: f64,
    /// Virtual end stops per joint [rad or m]: q_v,j is held within
    /// [lo_j, hi_j] by an inelastic stop (docs/theory.md §8); ±∞ = none.
    pub q_v_range: [(f64, f64); N],
    /// Time constant τ_s [s] of the approach to a virtual end stop (as the 1-DOF law's).
    pub stop_tau: f64,
}

impl<M: Mechanism<N>, A: ActuatorModel + Copy, const N: usize> CoordinationNParams<M, A, N> {
    /// Validates ρ ≥ 0, M_v SPD, c_v ≥ 0, each axis' gains, T_s > 0, and
    /// that every actuator's γ1/γ_q is sign-independent (hydraulic; an air
    /// spring would need the 1-DOF controller's per-direction re-plan, which
    /// does not decouple across axes). Valves ideal and immediate until
    /// [`Self::with_valves`].
    #[allow(clippy::too_many_arguments)]
    pub fn new(mechanism: M, actuators: [A; N], rho: f64, m_v: [[f64; N]; N], c_v: [f64; N], gains: [AxisGains; N], ts: f64, implicit: bool) -> Result<Self, ParamError> {
        non_negative("rho", rho)?;
        if !is_spd(&m_v) {
            return Err(ParamError { field: "m_v", requirement: "symmetric positive definite", value: m_v[0][0] });
        }
        for c in c_v.iter() {
            non_negative("c_v", *c)?;
        }
        positive("ts", ts)?;
        for a in actuators.iter() {
            if a.gamma_ratio_depends_on_sign() {
                return Err(ParamError { field: "actuators", requirement: "with a sign-independent γ1/γ_q (hydraulic)", value: 0.0 });
            }
        }
        let ideal = ValveModel::new(SpoolModel::Ideal, 0.0, ts, 1, 0.0)?;
        let mut observers = [(0.0, 0.0); N];
        for (o, g) in observers.iter_mut().zip(gains.iter()) {
            g.validated()?;
            *o = (g.observer_bandwidth, g.force_weight);
        }
        let axes = core::array::from_fn(|i| AxisLaw::new(actuators[i], gains[i].shape(), ideal));
        Ok(Self {
            mechanism,
            axes,
            observers,
            rho,
            m_v,
            c_v,
            ts,
            implicit,
            po_damping: 0.0,
            po_energy: 1.0,
            spring_fusion_hz: 0.0,
            q_v_range: [(f64::NEG_INFINITY, f64::INFINITY); N],
            stop_tau: 0.0,
        })
    }

    /// Sets each actuator's valve model (built for this T_s).
    pub fn with_valves(mut self, valves: [ValveModel; N]) -> Result<Self, ParamError> {
        for (a, v) in self.axes.iter_mut().zip(valves) {
            if libm::fabs(v.ts - self.ts) > 1e-12 * self.ts {
                return Err(ParamError { field: "valve", requirement: "built for the controller period", value: v.ts });
            }
            let g = a.gains;
            a.set(g, v);
        }
        Ok(self)
    }

    /// Sets the crossover [Hz] of the encoder / fluid-spring position fusion (≥ 0, 0 = off).
    pub fn with_spring_fusion(mut self, hz: f64) -> Result<Self, ParamError> {
        self.spring_fusion_hz = non_negative("observer_spring_fusion_hz", hz)?;
        Ok(self)
    }

    /// Sets the virtual end stops per joint [rad or m]: q_v,j is held within
    /// [lo_j, hi_j] (lo_j < hi_j, not NaN; ±∞ = no stop on that side),
    /// approached with the time constant `tau` [s] (≥ 0; below T_s, one period).
    pub fn with_virtual_stops(mut self, lo: [f64; N], hi: [f64; N], tau: f64) -> Result<Self, ParamError> {
        self.stop_tau = non_negative("q_v_stop_tau", tau)?;
        for j in 0..N {
            if lo[j].is_nan() || lo[j] == f64::INFINITY {
                return Err(ParamError { field: "q_v_min", requirement: "a number below q_v_max", value: lo[j] });
            }
            if hi[j].is_nan() || hi[j] <= lo[j] {
                return Err(ParamError { field: "q_v_max", requirement: "a number above q_v_min", value: hi[j] });
            }
            self.q_v_range[j] = (lo[j], hi[j]);
        }
        Ok(self)
    }

    /// Sets the passivity observer/controller (damping ≥ 0 [N·s/m], 0 = off; credit > 0 [J]).
    pub fn with_passivity_controller(mut self, po_damping: f64, po_energy: f64) -> Result<Self, ParamError> {
        self.po_damping = non_negative("po_damping", po_damping)?;
        self.po_energy = positive("po_energy", po_energy)?;
        Ok(self)
    }
}

/// Controller state: virtual system, one observer and one valve model per
/// joint, the passivity observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationNState<const N: usize> {
    pub q_v: [f64; N],
    pub v_v: [f64; N],
    pub obs: [ObserverState; N],
    pub valve: [ValveState; N],
    /// Port energy Σ_i ∫(F_d,a − F_a)_i dx_a,i [J], and the previous sample's
    /// actuator positions [m] and F_d,a − F_a [N].
    pub e_port: f64,
    pub po_x: [f64; N],
    pub po_f: [f64; N],
    /// The desired forces' rate estimates.
    pub f_d_rate: [ForceRate; N],
    /// Fused actuator positions [m] and the previous sample's actuator forces [N].
    pub x_f: [f64; N],
    pub f_a_prev: [f64; N],
}

/// The n-DOF controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationN<M, A, const N: usize> {
    pub p: CoordinationNParams<M, A, N>,
}

impl<M: Mechanism<N>, A: ActuatorModel, const N: usize> CoordinationN<M, A, N> {
    pub fn new(p: CoordinationNParams<M, A, N>) -> Self {
        Self { p }
    }

    /// The joint observer of axis j: inertia 1, fed the known joint
    /// acceleration M̂(q)⁻¹(τ_h + τ_a) as its "force".
    fn observer(&self, j: usize) -> ObserverParams {
        let (bandwidth, force_weight) = self.p.observers[j];
        ObserverParams { m_p: 1.0, bandwidth, force_weight }
    }

    /// Known joint acceleration M̂(q)⁻¹(τ_h + J_aᵀ F_a) (zero where M̂ is singular).
    fn known_accel(&self, q: &[f64; N], tau_h: &[f64; N], jac: &[[f64; N]; N], f_a: &[f64; N]) -> [f64; N] {
        let tau_a = mat_t_vec(jac, f_a);
        let mut tau = [0.0; N];
        for j in 0..N {
            tau[j] = tau_h[j] + tau_a[j];
        }
        solve(&self.p.mechanism.inertia(q), &tau).unwrap_or([0.0; N])
    }

    /// The safe commands, as sent (the valve models follow them).
    fn safe(&self, st: &mut CoordinationNState<N>, bits: u32) -> OutputN<N> {
        let mut u = [0.0; N];
        for i in 0..N {
            u[i] = self.p.axes[i].safe(&mut st.valve[i]);
        }
        OutputN { u, status: bits, q_v: st.q_v, v_v: st.v_v, ..OutputN::default() }
    }
}

/// Virtual end stops on the joints (docs/theory.md §8): joint j's speed
/// must lie in [c_lo,j, c_hi,j] (c_lo ≤ 0 ≤ c_hi: towards a stop at
/// distance d at most d/τ_s). A joint past its bound takes an inelastic
/// impulse along its own axis, q̇_v ← q̇_v − μ M_v⁻¹e_j with the least μ that
/// brings it to the bound: the M_v-metric projection onto {c_lo,j ≤ q̇_v,j ≤
/// c_hi,j}, a convex set that holds 0, so ½q̇_vᵀM_v q̇_v never grows and
/// the coupled joints move as the virtual inertia makes them. One joint's
/// impulse can push another past its bound again: what is left after two
/// passes is removed by a common scale s ∈ [0, 1] (every bound set holds 0
/// and is star-shaped about it, so the scale keeps those already met).
/// False where M_v cannot be solved (not for a validated SPD M_v).
fn virtual_stops<const N: usize>(v: &mut [f64; N], m_v: &[[f64; N]; N], bounds: &[(f64, f64); N]) -> bool {
    let excess = |v: &[f64; N], j: usize| {
        let (lo, hi) = bounds[j];
        if v[j] > hi {
            v[j] - hi
        } else if v[j] < lo {
            v[j] - lo
        } else {
            0.0
        }
    };
    if (0..N).all(|j| excess(v, j) == 0.0) {
        return true;
    }
    for _ in 0..2 {
        for j in 0..N {
            let d = excess(v, j);
            if d == 0.0 {
                continue;
            }
            let mut e = [0.0; N];
            e[j] = 1.0;
            let Some(col) = solve(m_v, &e) else { return false };
            let mu = d / col[j];
            for k in 0..N {
                v[k] -= mu * col[k];
            }
            v[j] = if d > 0.0 { bounds[j].1 } else { bounds[j].0 };
        }
    }
    let mut scale = 1.0f64;
    for j in 0..N {
        let (lo, hi) = bounds[j];
        if v[j] > hi {
            scale = scale.min(hi / v[j]);
        } else if v[j] < lo {
            scale = scale.min(lo / v[j]);
        }
    }
    if scale < 1.0 {
        for x in v.iter_mut() {
            *x *= scale;
        }
    }
    true
}

fn finite<const N: usize>(v: &[f64; N]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl<M: Mechanism<N>, A: ActuatorModel, const N: usize> ControllerN<N> for CoordinationN<M, A, N> {
    type State = CoordinationNState<N>;

    fn rho(&self) -> f64 {
        self.p.rho
    }
    fn m_v(&self) -> [[f64; N]; N] {
        self.p.m_v
    }
    fn fluid_storage(&self, i: usize, s: &Sensed) -> f64 {
        self.p.axes[i].actuator.storage(s)
    }
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64 {
        self.p.axes[i].actuator.gamma_1(u_nonneg, s)
    }

    /// At rest at the first sample: q_v = q, q̇_v = 0, valves at rest at
    /// null; non-finite readings taken as 0.
    fn init(&self, s: &SensedN<N>) -> CoordinationNState<N> {
        let fin = |v: &[f64; N]| {
            let mut o = [0.0; N];
            for i in 0..N {
                o[i] = if v[i].is_finite() { v[i] } else { 0.0 };
            }
            o
        };
        let (q, f_a, f_h) = (fin(&s.q), fin(&s.f_a), fin(&s.f_h));
        let m = &self.p.mechanism;
        let (po_x, jac, tau_h) = m.kinematics(&q, &f_h);
        let acc = self.known_accel(&q, &tau_h, &jac, &f_a);
        let mut obs = [ObserverState::default(); N];
        for j in 0..N {
            obs[j] = ObserverState::at_rest(&self.observer(j), q[j], acc[j]);
        }
        let f_h_a = solve(&transpose(&jac), &tau_h).unwrap_or([0.0; N]);
        let mut po_f = [0.0; N];
        for i in 0..N {
            let v = self.p.rho * f_h_a[i] - f_a[i];
            po_f[i] = if v.is_finite() { v } else { 0.0 };
        }
        let valve = core::array::from_fn(|i| self.p.axes[i].valve.at_rest(0.0));
        let f_d_rate = core::array::from_fn(|i| ForceRate { prev: self.p.rho * f_h_a[i], rate: 0.0 });
        CoordinationNState { q_v: q, v_v: [0.0; N], obs, valve, e_port: 0.0, po_x, po_f, f_d_rate, x_f: po_x, f_a_prev: f_a }
    }

    fn update(&self, st: &mut CoordinationNState<N>, s: &SensedN<N>, dt: f64) -> OutputN<N> {
        let p = &self.p;
        let m = &p.mechanism;
        if !(finite(&s.q) && finite(&s.f_a) && finite(&s.f_h)) {
            return self.safe(st, status::NONFINITE_INPUT);
        }
        let entry = *st;
        let mut flags = status::OK;
        let ts = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            flags |= status::BAD_PERIOD;
            p.ts
        };

        // Kinematics at the measured configuration.
        let (x_a, jac, tau_h) = m.kinematics(&s.q, &s.f_h);
        // Human force in actuator coordinates, J_aᵀ F_h,a = τ_h: the desired
        // actuator forces are F_d,a = ρ F_h,a (so that J_aᵀ F_d,a = ρ τ_h).
        let Some(f_h_a) = solve(&transpose(&jac), &tau_h) else {
            return self.safe(st, status::INVALID_OUTPUT);
        };

        // The positions the observers measure: the encoders, or, with the
        // spring fusion, each actuator's position below the crossover from
        // its encoder and above it from its load cell through the fluid
        // spring and the valve model (as coordination.rs), mapped to the
        // joints by J_a⁻¹.
        let mut x_f = x_a;
        let mut q_meas = s.q;
        if p.spring_fusion_hz > 0.0 {
            let gain = 1.0 - libm::exp(-2.0 * core::f64::consts::PI * p.spring_fusion_hz * ts);
            let mut dx = [0.0; N];
            for i in 0..N {
                x_f[i] = p.axes[i].fused_position(&st.valve[i], &Sensed::new(x_a[i], s.f_a[i], f_h_a[i]), st.x_f[i], st.f_a_prev[i], gain);
                dx[i] = x_f[i] - x_a[i];
            }
            if let Some(dq) = solve(&jac, &dx) {
                for j in 0..N {
                    q_meas[j] += dq[j];
                }
            }
        }
        // Joint velocity observers, then actuator-space velocity and acceleration.
        let acc = self.known_accel(&s.q, &tau_h, &jac, &s.f_a);
        let mut v_hat = [0.0; N];
        let mut a_p = [0.0; N];
        for j in 0..N {
            v_hat[j] = self.observer(j).update(&mut st.obs[j], q_meas[j], acc[j], ts);
            a_p[j] = st.obs[j].a_known + st.obs[j].bias;
        }
        let v_hat_a = mat_vec(&jac, &v_hat);
        let a_p_a = mat_vec(&jac, &a_p);

        // Passivity observer: the port energy of all actuators together.
        let mut e_port = st.e_port;
        let mut po_f = [0.0; N];
        for i in 0..N {
            po_f[i] = p.rho * f_h_a[i] - s.f_a[i];
            e_port += 0.5 * (po_f[i] + st.po_f[i]) * (x_a[i] - st.po_x[i]);
        }
        let c_po = if p.po_damping > 0.0 { p.po_damping * ((p.po_energy - e_port) / p.po_energy).clamp(0.0, 1.0) } else { 0.0 };

        // Per actuator: ẋ_I* = c0 + c1 v_a and the delivered force F_a + pred0 + pred1 v_a (shape.rs).
        // Coordination errors in actuator coordinates, x_a(q̂) − x_a(q_v).
        let x_va = m.actuator_positions(&st.q_v);
        let mut f_d_rate = st.f_d_rate;
        let terms: [Terms; N] = core::array::from_fn(|i| {
            let si = Sensed::new(x_a[i], s.f_a[i], f_h_a[i]);
            let f_d = p.rho * f_h_a[i];
            let ahead = p.axes[i].force_ahead(&mut f_d_rate[i], f_d, ts);
            p.axes[i].terms(&st.valve[i], &si, f_d, ahead, v_hat_a[i], a_p_a[i], x_f[i] - x_va[i], true)
        });

        // Virtual system: (M_v + T C_v + T J_aᵀ diag(pred1 + c_po) J_a) q̇_v⁺
        //   = M_v q̇_v + T(ρτ_h − J_aᵀ[F_a + pred0]) (explicit: pred = 0).
        let mut lhs = p.m_v;
        let mut rhs_a = [0.0; N];
        let mut diag = [0.0; N];
        for i in 0..N {
            rhs_a[i] = s.f_a[i] + if p.implicit { terms[i].pred0 } else { 0.0 };
            diag[i] = c_po + if p.implicit { terms[i].pred1 } else { 0.0 };
        }
        let back = mat_t_vec(&jac, &rhs_a);
        let mv_v = mat_vec(&p.m_v, &st.v_v);
        let mut rhs = [0.0; N];
        for j in 0..N {
            rhs[j] = mv_v[j] + ts * (p.rho * tau_h[j] - back[j]);
            lhs[j][j] += ts * p.c_v[j];
        }
        for a in 0..N {
            for b in 0..N {
                let mut sum = 0.0;
                for i in 0..N {
                    sum += jac[i][a] * diag[i] * jac[i][b];
                }
                lhs[a][b] += ts * sum;
            }
        }
        let Some(mut v_v) = solve(&lhs, &rhs) else {
            *st = entry;
            return self.safe(st, status::INVALID_OUTPUT);
        };

        // Virtual end stops (before the anti-windup scale, which keeps them).
        let stop_tau = p.stop_tau.max(ts);
        let bounds: [(f64, f64); N] = core::array::from_fn(|j| {
            let (lo, hi) = p.q_v_range[j];
            (((lo - st.q_v[j]) / stop_tau).min(0.0), ((hi - st.q_v[j]) / stop_tau).max(0.0))
        });
        let unstopped = v_v;
        if !virtual_stops(&mut v_v, &p.m_v, &bounds) {
            *st = entry;
            return self.safe(st, status::INVALID_OUTPUT);
        }
        if v_v != unstopped {
            flags |= status::VIRTUAL_STOP;
        }

        // Anti-windup: scale q̇_v so no actuator is asked to outrun its valve
        // at full opening. A common scale s ≤ 1 keeps the direction the
        // operator pushes and lowers ½q̇_vᵀM_v q̇_v by s² (never adds energy).
        let mut v_a = mat_vec(&jac, &v_v);
        let mut scale = 1.0f64;
        for i in 0..N {
            let (lo, hi) = AxisLaw::<A>::reach(&terms[i]);
            let lim = if v_a[i] >= 0.0 { hi } else { lo };
            let lim = if lim.is_finite() { lim.max(0.0) } else { 0.0 };
            if v_a[i].abs() > lim {
                scale = scale.min(lim / v_a[i].abs());
            }
        }
        if scale < 1.0 {
            for j in 0..N {
                v_v[j] *= scale;
            }
            v_a = mat_vec(&jac, &v_v);
        }

        let mut out = OutputN::<N> { status: flags, v_hat, ..OutputN::default() };
        let mut saturated = false;
        for i in 0..N {
            let (u, u1) = p.axes[i].command(&terms[i], v_a[i], &mut saturated);
            if !(AxisLaw::<A>::finite(u, &st.valve[i]) && u1.is_finite()) {
                *st = entry;
                return self.safe(st, status::INVALID_OUTPUT);
            }
            p.axes[i].send(&mut st.valve[i], u);
            (out.u[i], out.u1[i]) = (u, u1);
            (out.f_d[i], out.stiffness[i], out.gamma_ratio[i]) = (terms[i].f_d, terms[i].k, terms[i].ratio);
            out.xd_i[i] = u1 + v_a[i] / terms[i].ratio;
        }
        if saturated {
            out.status |= status::SATURATED;
        }
        if !(finite(&v_v) && finite(&x_f) && st.obs.iter().all(|o| o.v.is_finite()) && e_port.is_finite()) {
            *st = entry;
            return self.safe(st, status::INVALID_OUTPUT);
        }
        st.v_v = v_v;
        for j in 0..N {
            st.q_v[j] += ts * v_v[j];
        }
        (st.e_port, st.po_x, st.po_f) = (e_port, x_a, po_f);
        st.f_d_rate = f_d_rate;
        (st.x_f, st.f_a_prev) = (x_f, s.f_a);
        out.q_v = st.q_v;
        out.v_v = v_v;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::{PolarArm, Prismatic};
    use crate::control::{Controller, Coordination, CoordinationParams, Discretisation};
    use crate::valve::{SpoolModel, ValveModel};
    use crate::hydraulic::HydraulicModel;
    use crate::motor::{HydraulicDrive, HydraulicMotorModel};

    fn cylinder() -> HydraulicModel {
        HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1.0e9, 6.895e6, 0.0, 8.9e-8).unwrap()
    }

    fn gains() -> AxisGains {
        AxisGains { b: 500.0, k_e: 0.0, k_f: 75.0, lambda: 0.6, observer_bandwidth: 1000.0, force_weight: 0.3, accel_weight: 0.5, u_safe: 0.0, force_rate_hz: 50.0 }
    }

    /// A 100 Hz spool behind a 0.1 ms loop delay, planned over two periods.
    fn spool() -> ValveModel {
        ValveModel::new(SpoolModel::from_hz(100.0, 0.7).unwrap(), 1e-4, 1e-3, 2, 0.0).unwrap()
    }

    /// The 1-DOF controller with the same gains (m_p the observer's inertia).
    fn one_dof(m_p: f64, m_v: f64, c_v: f64) -> Coordination<HydraulicModel> {
        let g = gains();
        let obs = crate::estimator::ObserverParams::new(m_p, g.observer_bandwidth).unwrap().with_force_weight(g.force_weight).unwrap();
        let p = CoordinationParams::new(cylinder(), 3.0, m_v, g.b, g.k_f, g.lambda, obs, 1e-3, Discretisation::Implicit)
            .and_then(|p| p.with_virtual_damping(c_v))
            .and_then(|p| p.with_valve(spool()))
            .and_then(|p| p.with_accel_weight(g.accel_weight))
            .and_then(|p| p.with_force_rate(g.force_rate_hz))
            .and_then(|p| p.with_passivity_controller(400.0, 0.5))
            .unwrap();
        Coordination::new(p)
    }

    /// A deterministic, rig-like sample sequence: a pushed tool that moves,
    /// with an actuator force that lags the demand (k: sample index).
    fn sample(k: usize) -> (f64, f64, f64) {
        let t = k as f64 * 1e-3;
        let x = 0.03 * libm::sin(2.0 * t) + 0.002 * libm::sin(37.0 * t);
        let f_h = 40.0 * libm::sin(2.0 * t + 0.3) + 5.0 * libm::cos(11.0 * t);
        let f_a = 3.0 * 40.0 * libm::sin(2.0 * t + 0.25) + 30.0 * libm::sin(60.0 * t);
        (x, f_a, f_h)
    }

    #[test]
    fn one_axis_is_the_1dof_controller() {
        // Mechanism = one prismatic axis: the n-DOF law must reproduce
        // coordination.rs command for command (to rounding), saturation
        // included, without and with virtual end stops (the sample swings
        // x over ±0.03 m, so stops at [−0.01, 0.02] m both act).
        for stops in [None, Some((-0.01, 0.02, 0.05))] {
            let (m_p, m_v, c_v) = (20.0, 2.0, 30.0);
            let mut c1 = one_dof(m_p, m_v, c_v);
            let g = gains();
            let mut p = CoordinationNParams::new(Prismatic { m_p }, [cylinder()], 3.0, [[m_v]], [c_v], [g], 1e-3, true).and_then(|p| p.with_valves([spool()])).and_then(|p| p.with_passivity_controller(400.0, 0.5)).unwrap();
            if let Some((lo, hi, tau)) = stops {
                c1.p = c1.p.with_virtual_stops(lo, hi, tau).unwrap();
                p = p.with_virtual_stops([lo], [hi], tau).unwrap();
            }
            one_axis_matches(&c1, &CoordinationN::new(p), stops.is_some());
        }
    }

    fn one_axis_matches(c1: &Coordination<HydraulicModel>, cn: &CoordinationN<Prismatic, HydraulicModel, 1>, stops: bool) {
        let (x0, fa0, fh0) = sample(0);
        let mut s1 = c1.init(&Sensed::new(x0, fa0, fh0));
        let mut sn = cn.init(&SensedN { q: [x0], f_a: [fa0], f_h: [fh0] });
        let (mut saturated, mut held, mut outside) = (0, 0, 0);
        let (mut lo_seen, mut hi_seen) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 1..3000 {
            let (x, f_a, mut f_h) = sample(k);
            if (1500..1600).contains(&k) {
                f_h = 3.0e4; // a shove (no plant motion follows) that saturates the valve
            }
            let o1 = c1.update(&mut s1, &Sensed::new(x, f_a, f_h), 1e-3);
            let on = cn.update(&mut sn, &SensedN { q: [x], f_a: [f_a], f_h: [f_h] }, 1e-3);
            assert!((o1.u - on.u[0]).abs() <= 1e-9 * (1.0 + o1.u.abs()), "k={k}: {} vs {}", o1.u, on.u[0]);
            assert!((o1.v_v - on.v_v[0]).abs() <= 1e-9 * (1.0 + o1.v_v.abs()), "k={k}");
            assert!((o1.u1 - on.u1[0]).abs() <= 1e-9 * (1.0 + o1.u1.abs()), "k={k}");
            assert_eq!(o1.status, on.status, "k={k}");
            saturated += (o1.status & status::SATURATED != 0) as u32;
            held += (s1.x_v <= -0.01 + 1e-3 || s1.x_v >= 0.02 - 1e-3) as u32;
            (lo_seen, hi_seen) = (lo_seen.min(s1.x_v), hi_seen.max(s1.x_v));
            outside += (s1.x_v < -0.01 - 1e-4 || s1.x_v > 0.02 + 1e-4) as u32;
        }
        assert!(saturated > 5, "the shove must exercise the anti-windup ({saturated})");
        // With stops the virtual mass waits at them; without, it runs past.
        assert!(held > 100, "updates within 1 mm of a stop or past it: {held}, x_v in [{lo_seen}, {hi_seen}]");
        assert_eq!(outside == 0, stops, "updates past a stop: {outside}");
    }

    /// The joint stops' impulse (docs/theory.md §8): from random virtual
    /// speeds, inertias (SPD, coupled) and bounds (each holding 0), the
    /// result meets every bound and never has more virtual kinetic energy.
    #[test]
    fn joint_stops_meet_every_bound_and_only_remove_virtual_energy() {
        let mut z: u64 = 0x2545_F491_4F6C_DD1D;
        let mut uni = || {
            z ^= z << 13;
            z ^= z >> 7;
            z ^= z << 17;
            (z >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut acted = 0;
        for _ in 0..20000 {
            let (a, d, c) = (0.1 + 3.0 * uni(), 0.1 + 3.0 * uni(), 0.95 * (2.0 * uni() - 1.0));
            let m_v = [[a, c * libm::sqrt(a * d)], [c * libm::sqrt(a * d), d]];
            let mut v = [4.0 * uni() - 2.0, 4.0 * uni() - 2.0];
            let bounds = [(-uni(), uni()), (-uni(), uni())];
            let ke = |v: &[f64; 2]| 0.5 * crate::linalg::quad_form(&m_v, v);
            let before = ke(&v);
            let v0 = v;
            assert!(virtual_stops(&mut v, &m_v, &bounds));
            for j in 0..2 {
                assert!(v[j] >= bounds[j].0 - 1e-12 && v[j] <= bounds[j].1 + 1e-12, "{v0:?} -> {v:?} in {bounds:?}");
            }
            assert!(ke(&v) <= before * (1.0 + 1e-12), "{v0:?} -> {v:?}: {before} -> {}", ke(&v));
            acted += (v != v0) as u32;
        }
        assert!(acted > 10000, "the bounds acted on {acted} draws only");
    }

    /// On the arm, pushed hard along the reach towards its upper stop: the
    /// virtual reach never passes its stop, and the virtual system ends at
    /// rest there (with the stop off it runs on past it).
    #[test]
    fn arm_virtual_stops_hold_the_virtual_reach() {
        let hi = 0.65;
        let free = rig_controller(0.05);
        let held = CoordinationN::new(free.p.with_virtual_stops([0.5, 0.4], [1.5, hi], 0.05).unwrap());
        let q = [1.0, 0.6];
        let e = [libm::cos(q[0]), libm::sin(q[0])];
        let push = SensedN { q, f_a: [0.0; 2], f_h: [20.0 * e[0], 20.0 * e[1]] };
        let (mut st, mut st_free) = (held.init(&push), free.init(&push));
        for k in 0..3000 {
            held.update(&mut st, &push, 1e-3);
            free.update(&mut st_free, &push, 1e-3);
            assert!(st.q_v[1] <= hi + 1e-12, "k={k}: {}", st.q_v[1]);
        }
        assert!(hi - st.q_v[1] < 1e-3 && st.v_v[1].abs() < 1e-3, "{:?} {:?}", st.q_v, st.v_v);
        assert!(st_free.q_v[1] > hi + 0.04, "without the stop: {:?}", st_free.q_v);
        assert!(free.p.with_virtual_stops([0.0, 1.0], [1.0, 0.5], 0.0).is_err() && free.p.with_virtual_stops([f64::NAN, 0.0], [1.0, 1.0], 0.0).is_err());
        assert!(free.p.with_virtual_stops([0.0, 0.0], [1.0, 1.0], -1.0).is_err());
    }

    fn arm(d: f64) -> PolarArm {
        PolarArm::new(1.2, 10.0, 0.35, 12.0, 0.05, d, 0.3, 0.25, -0.2, 0.476, 0.6).unwrap()
    }

    #[test]
    fn pitch_locked_reduces_to_the_1dof_controller_on_reach() {
        // d = 0 and a diagonal M_v decouple the axes; with the boom held at
        // θ0, no pitch force and a purely radial handle force, the reach
        // command must be the 1-DOF controller's on the rack coordinate.
        let a = arm(0.0);
        let theta0 = 1.0;
        let (m_v_r, c_v) = (2.0, 30.0);
        let g = gains();
        let drives = [HydraulicDrive::Cylinder(cylinder()), HydraulicDrive::Cylinder(cylinder())];
        let p = CoordinationNParams::new(a, drives, 3.0, [[0.5, 0.0], [0.0, m_v_r]], [5.0, c_v], [g, g], 1e-3, true).and_then(|p| p.with_valves([spool(), spool()])).and_then(|p| p.with_passivity_controller(400.0, 0.5)).unwrap();
        let cn = CoordinationN::new(p);
        let c1 = one_dof(a.m_r, m_v_r, c_v);
        let e = [libm::cos(theta0), libm::sin(theta0)];
        let to_n = |k: usize| {
            let (x, f_a, f_h) = sample(k);
            (SensedN { q: [theta0, a.r_mid + x], f_a: [0.0, f_a], f_h: [f_h * e[0], f_h * e[1]] }, Sensed::new(x, f_a, f_h))
        };
        let (sn0, s10) = to_n(0);
        let mut stn = cn.init(&sn0);
        let mut st1 = c1.init(&s10);
        for k in 1..3000 {
            let (sn, s1) = to_n(k);
            let on = cn.update(&mut stn, &sn, 1e-3);
            let o1 = c1.update(&mut st1, &s1, 1e-3);
            assert!((o1.u - on.u[1]).abs() <= 1e-9 * (1.0 + o1.u.abs()), "k={k}: {} vs {}", o1.u, on.u[1]);
            assert!((o1.v_v - on.v_v[1]).abs() <= 1e-9 * (1.0 + o1.v_v.abs()), "k={k}");
            // The locked pitch axis stays put: no force, no virtual motion.
            assert!(on.v_v[0].abs() < 1e-12 && on.u[0].abs() < 1e-12, "k={k}: {:?}", on);
        }
    }

    fn rig_controller(d: f64) -> CoordinationN<PolarArm, HydraulicDrive, 2> {
        let motor = HydraulicMotorModel::new(20e-6 / (2.0 * core::f64::consts::PI), 0.025, 25e-6, 25e-6, 1.0e9, 6.895e6, 0.0, 3.0e-8).unwrap();
        let drives = [HydraulicDrive::Cylinder(cylinder()), HydraulicDrive::Motor(motor)];
        let m_v = [[0.6, -0.05], [-0.05, 3.0]];
        CoordinationN::new(CoordinationNParams::new(arm(d), drives, 3.0, m_v, [2.0, 20.0], [gains(), gains()], 1e-3, true).and_then(|p| p.with_valves([spool(), spool()])).unwrap())
    }

    #[test]
    fn virtual_system_is_pushed_by_rho_tau_h_minus_actuator_torque() {
        // Explicit update, no damping: M_v Δq̇_v = T_s (ρ τ_h − J_aᵀ F_a) exactly (eq. 32 in n DOF).
        let mut c = rig_controller(0.05);
        c.p.implicit = false;
        c.p.c_v = [0.0, 0.0];
        let q = [1.1, 0.62];
        let s = SensedN { q, f_a: [300.0, -40.0], f_h: [12.0, -20.0] };
        let mut st = c.init(&s);
        let o = c.update(&mut st, &s, 1e-3);
        let m = &c.p.mechanism;
        let tau_h = m.human_generalized_force(&q, &s.f_h);
        let tau_a = mat_t_vec(&m.actuator_jacobian(&q), &s.f_a);
        let lhs = mat_vec(&c.p.m_v, &o.v_v);
        for j in 0..2 {
            assert!((lhs[j] - 1e-3 * (3.0 * tau_h[j] - tau_a[j])).abs() < 1e-12, "{j}");
        }
        // F_d,a maps back to ρ τ_h.
        let back = mat_t_vec(&m.actuator_jacobian(&q), &o.f_d);
        for j in 0..2 {
            assert!((back[j] - 3.0 * tau_h[j]).abs() < 1e-9);
        }
    }

    #[test]
    fn anti_windup_only_removes_virtual_energy() {
        // A shove far beyond what the valves can follow: q̇_v is scaled, the
        // virtual kinetic energy after the clip is at most the unclipped one,
        // and the commanded valves saturate rather than wind up.
        let c = rig_controller(0.05);
        let q = [1.0, 0.6];
        let s0 = SensedN { q, f_a: [0.0; 2], f_h: [0.0; 2] };
        let mut st = c.init(&s0);
        let push = SensedN { q, f_a: [0.0; 2], f_h: [4000.0, 3000.0] };
        let mut unclipped = c;
        for a in unclipped.p.axes.iter_mut() {
            a.actuator = HydraulicDrive::Cylinder(HydraulicModel { k_v: 1.0, ..cylinder() });
        }
        let mut st_u = unclipped.init(&s0);
        let o = c.update(&mut st, &push, 1e-3);
        let ou = unclipped.update(&mut st_u, &push, 1e-3);
        let ke = |v: &[f64; 2]| 0.5 * crate::linalg::quad_form(&c.p.m_v, v);
        assert!(ke(&o.v_v) < ke(&ou.v_v), "{} vs {}", ke(&o.v_v), ke(&ou.v_v));
        // Clipped velocity is parallel to the unclipped one in the c = c_u case of equal gains,
        // and each actuator's virtual speed is within its valve's reach.
        let v_a = mat_vec(&c.p.mechanism.actuator_jacobian(&q), &o.v_v);
        for i in 0..2 {
            let si = Sensed::new(c.p.mechanism.actuator_positions(&q)[i], 0.0, 0.0);
            let act = &c.p.axes[i].actuator;
            let reach = act.gamma_q(v_a[i] >= 0.0, &si) * act.gamma_1(true, &si) / act.gamma_q(true, &si);
            assert!(v_a[i].abs() <= reach * (1.0 + 1e-12), "{i}: {} > {reach}", v_a[i]);
        }
    }

    #[test]
    fn bad_samples_give_the_safe_command_and_keep_state() {
        let c = rig_controller(0.05);
        let s = SensedN { q: [1.0, 0.6], f_a: [100.0, 10.0], f_h: [5.0, 5.0] };
        let mut st = c.init(&s);
        c.update(&mut st, &s, 1e-3);
        let before = st;
        for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY] {
            for field in 0..3 {
                let mut b = s;
                match field {
                    0 => b.q[1] = bad,
                    1 => b.f_a[0] = bad,
                    _ => b.f_h[1] = bad,
                }
                // Everything is kept but the valve models, which follow the
                // safe command actually sent.
                let mut expect = before;
                for i in 0..2 {
                    c.p.axes[i].valve.sent(&mut expect.valve[i], 0.0);
                }
                let o = c.update(&mut st, &b, 1e-3);
                assert_eq!(o.u, [0.0, 0.0]);
                assert_ne!(o.status & status::NONFINITE_INPUT, 0);
                assert_eq!(st, expect);
                st = before;
            }
        }
        // A singular actuator Jacobian (cylinder aligned with the boom) cannot be inverted: safe, state kept.
        let mut flat = c;
        flat.p.mechanism.g_x = 0.0;
        flat.p.mechanism.g_y = -0.2;
        let o = flat.update(&mut st, &SensedN { q: [core::f64::consts::FRAC_PI_2, 0.6], ..s }, 1e-3);
        assert!(o.u.iter().all(|u| u.is_finite() && u.abs() <= 1.0));
    }

    #[test]
    fn wild_sequences_never_leave_the_command_range() {
        // A cheap deterministic fuzz (the proptest suite covers the 1-DOF law).
        let c = rig_controller(0.05);
        let mut st = c.init(&SensedN { q: [1.0, 0.6], f_a: [0.0; 2], f_h: [0.0; 2] });
        let mut z: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            z ^= z << 13;
            z ^= z >> 7;
            z ^= z << 17;
            let e = ((z >> 52) as i32 - 2048) as f64 / 40.0;
            f64::from_bits(z & 0x800F_FFFF_FFFF_FFFF | 0x3FF0_0000_0000_0000) * libm::exp2(e)
        };
        for _ in 0..20000 {
            let s = SensedN { q: [next(), next()], f_a: [next(), next()], f_h: [next(), next()] };
            let o = c.update(&mut st, &s, 1e-3);
            assert!(o.u.iter().all(|u| u.is_finite() && u.abs() <= 1.0), "{o:?}");
            assert!(st.v_v.iter().all(|v| v.is_finite()));
        }
    }
}

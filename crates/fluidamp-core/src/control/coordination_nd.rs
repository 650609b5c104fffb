//! The virtual-coordination controller on n degrees of freedom
//! (docs/theory.md §8): the paper's eq. 32-49 with the passive decomposition
//! of its refs. [3]-[5] in the M(q) metric.
//!
//! A virtual mechanical system of constant inertia matrix M_v (joint space)
//! is pushed by ρ τ_h and pulled back by the measured actuator torques:
//!   M_v q̈_v = ρ τ_h − J_aᵀ F_a − C_v q̇_v,   τ_h = J_hᵀ f_h,
//! so with q_v = q the locked system is the tool M_L(q) = M(q) + M_v driven
//! by (1 + ρ) τ_h + τ_env. Each actuator i then runs the 1-DOF shape law of
//! coordination.rs in its own coordinate, on the actuator-space coordination
//! error v_E,a = J_a (q̇ − q̇_v):
//!   ẋ_I,i = (γ_q/γ1)_i (J_a q̇_v)_i + u1_i,
//!   u1_i = λ v_E,a,i − (k_f/K_i)(F_a,i − F*_a,i),  F*_a = J_a⁻ᵀ ρ τ_h − b v_E,a.
//! The storage ½q̇ᵀM(q)q̇ + ½q̇_vᵀM_v q̇_v + Σ z_i²/(2K_i(1−λ_i)) then obeys the
//! 1-DOF inequality term by term (theory.md §8): passive w.r.t.
//! q̇ᵀ((1 + ρ) τ_h + τ_env).
//!
//! Sampled as in 1-DOF: the virtual system is advanced implicitly together
//! with the fluid springs it drives (one n×n solve), |virtual speed| is
//! clipped at the valves' reach by scaling q̇_v (only removes virtual kinetic
//! energy), and each valve gets the filtered lead of coordination.rs.

use super::{status, ControllerN, OutputN, SensedN};
use crate::actuator::{ActuatorModel, Sensed};
use crate::arm::Mechanism;
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::estimator::{ObserverParams, ObserverState};
use crate::linalg::{is_spd, mat_t_vec, mat_vec, solve};

/// Per-actuator gains of the shape law (meanings as in coordination.rs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisGains {
    /// Coordination damper b [N·s/m] (actuator coordinate).
    pub b: f64,
    /// Force-loop rate k_f [1/s].
    pub k_f: f64,
    /// Feed-forward share λ ∈ [0, 0.999] [-].
    pub lambda: f64,
    /// Velocity observer bandwidth of the joint [rad/s] and measured-force share [0, 1].
    pub observer_bandwidth: f64,
    pub force_weight: f64,
    /// Lead time [s] and its low-pass bandwidth [rad/s] (0 = unfiltered).
    pub lead: f64,
    pub lead_bandwidth: f64,
    /// Command on a bad sample [-].
    pub u_safe: f64,
}

impl AxisGains {
    /// Validates the gains (b, k_f ≥ 0, 0 ≤ λ ≤ 0.999, bandwidth > 0, ...).
    pub fn validated(self) -> Result<Self, ParamError> {
        non_negative("b", self.b)?;
        non_negative("k_f", self.k_f)?;
        in_range("lambda", self.lambda, 0.0, 0.999, "in [0, 0.999]")?;
        positive("observer_bandwidth", self.observer_bandwidth)?;
        in_range("observer_force_weight", self.force_weight, 0.0, 1.0, "in [0, 1]")?;
        non_negative("lead", self.lead)?;
        non_negative("lead_bandwidth", self.lead_bandwidth)?;
        in_range("u_safe", self.u_safe, -1.0, 1.0, "in [-1, 1]")?;
        Ok(self)
    }
}

/// Parameters of the n-DOF coordination controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationNParams<M, A, const N: usize> {
    /// The controller's model of the mechanism (nominal inertia, linkage).
    pub mechanism: M,
    /// One fluid actuator model per joint, in the actuator's own coordinate.
    pub actuators: [A; N],
    /// Amplification ρ [-].
    pub rho: f64,
    /// Virtual inertia matrix M_v, symmetric positive definite (joint space).
    pub m_v: [[f64; N]; N],
    /// Virtual dampers to ground, one per joint (joint space) [N·m·s/rad, N·s/m].
    pub c_v: [f64; N],
    /// Shape-law gains per actuator.
    pub gains: [AxisGains; N],
    /// Nominal period T_s [s] and implicit-update horizon T_p [s] (0 = T_s).
    pub ts: f64,
    pub horizon: f64,
    /// Implicit (true) or explicit virtual-system update.
    pub implicit: bool,
}

impl<M: Mechanism<N>, A: ActuatorModel, const N: usize> CoordinationNParams<M, A, N> {
    /// Validates ρ ≥ 0, M_v SPD, c_v ≥ 0, each axis' gains, T_s > 0, and
    /// that every actuator's γ1/γ_q is sign-independent (hydraulic; an air
    /// spring would need the 1-DOF controller's per-direction re-plan, which
    /// does not decouple across axes).
    #[allow(clippy::too_many_arguments)]
    pub fn new(mechanism: M, actuators: [A; N], rho: f64, m_v: [[f64; N]; N], c_v: [f64; N], gains: [AxisGains; N], ts: f64, horizon: f64, implicit: bool) -> Result<Self, ParamError> {
        non_negative("rho", rho)?;
        if !is_spd(&m_v) {
            return Err(ParamError { field: "m_v", requirement: "symmetric positive definite", value: m_v[0][0] });
        }
        for c in c_v.iter() {
            non_negative("c_v", *c)?;
        }
        for g in gains.iter() {
            g.validated()?;
        }
        positive("ts", ts)?;
        non_negative("horizon", horizon)?;
        for a in actuators.iter() {
            if a.gamma_ratio_depends_on_sign() {
                return Err(ParamError { field: "actuators", requirement: "with a sign-independent γ1/γ_q (hydraulic)", value: 0.0 });
            }
        }
        Ok(Self { mechanism, actuators, rho, m_v, c_v, gains, ts, horizon, implicit })
    }
}

/// Controller state: virtual system, one observer per joint, lead filters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationNState<const N: usize> {
    pub q_v: [f64; N],
    pub v_v: [f64; N],
    pub obs: [ObserverState; N],
    pub lead_acc: [f64; N],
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
        let g = &self.p.gains[j];
        ObserverParams { m_p: 1.0, bandwidth: g.observer_bandwidth, force_weight: g.force_weight }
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

    fn safe(&self, st: &CoordinationNState<N>, bits: u32) -> OutputN<N> {
        let mut u = [0.0; N];
        for i in 0..N {
            u[i] = self.p.gains[i].u_safe;
        }
        OutputN { u, status: bits, q_v: st.q_v, v_v: st.v_v, ..OutputN::default() }
    }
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
        self.p.actuators[i].storage(s)
    }
    fn gamma_1(&self, i: usize, u_nonneg: bool, s: &Sensed) -> f64 {
        self.p.actuators[i].gamma_1(u_nonneg, s)
    }

    /// At rest at the first sample: q_v = q, q̇_v = 0; non-finite readings taken as 0.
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
        let acc = self.known_accel(&q, &m.human_generalized_force(&q, &f_h), &m.actuator_jacobian(&q), &f_a);
        let mut obs = [ObserverState::default(); N];
        for j in 0..N {
            obs[j] = ObserverState::at_rest(&self.observer(j), q[j], acc[j]);
        }
        CoordinationNState { q_v: q, v_v: [0.0; N], obs, lead_acc: [0.0; N] }
    }

    fn update(&self, st: &mut CoordinationNState<N>, s: &SensedN<N>, dt: f64) -> OutputN<N> {
        let p = &self.p;
        let m = &p.mechanism;
        let entry = *st;
        if !(finite(&s.q) && finite(&s.f_a) && finite(&s.f_h)) {
            return self.safe(st, status::NONFINITE_INPUT);
        }
        let mut flags = status::OK;
        let ts = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            flags |= status::BAD_PERIOD;
            p.ts
        };
        let tp = if p.horizon > 0.0 { p.horizon } else { ts };

        // Kinematics at the measured configuration.
        let x_a = m.actuator_positions(&s.q);
        let jac = m.actuator_jacobian(&s.q);
        let tau_h = m.human_generalized_force(&s.q, &s.f_h);
        // Human force in actuator coordinates, J_aᵀ F_h,a = τ_h: the desired
        // actuator forces are F_d,a = ρ F_h,a (so that J_aᵀ F_d,a = ρ τ_h).
        let Some(f_h_a) = solve(&transpose(&jac), &tau_h) else {
            return self.safe(st, status::INVALID_OUTPUT);
        };

        // Joint velocity observers, then actuator-space velocities.
        let acc = self.known_accel(&s.q, &tau_h, &jac, &s.f_a);
        let mut v_hat = [0.0; N];
        let mut a_p = [0.0; N];
        for j in 0..N {
            v_hat[j] = self.observer(j).update(&mut st.obs[j], s.q[j], acc[j], ts);
            a_p[j] = st.obs[j].a_known + st.obs[j].bias;
        }
        let v_hat_a = mat_vec(&jac, &v_hat);
        let a_p_a = mat_vec(&jac, &a_p);

        // Per actuator: ẋ_I,i = c0_i + c1_i (J_a q̇_v⁺)_i (the 1-DOF affine form).
        let (mut f_d, mut k, mut gq_pos, mut gq_neg, mut ratio) = ([0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N]);
        let (mut c0, mut c1, mut c_g) = ([0.0; N], [0.0; N], [0.0; N]);
        for i in 0..N {
            let g = &p.gains[i];
            let si = Sensed::new(x_a[i], s.f_a[i], f_h_a[i]);
            let act = &p.actuators[i];
            f_d[i] = p.rho * f_h_a[i];
            k[i] = act.stiffness(&si).max(1.0);
            gq_pos[i] = act.gamma_q(true, &si);
            gq_neg[i] = act.gamma_q(false, &si);
            ratio[i] = act.gamma_1(true, &si) / gq_pos[i];
            c_g[i] = 1.0 / ratio[i];
            let kk = g.k_f / k[i];
            c0[i] = g.lambda * v_hat_a[i] - kk * (s.f_a[i] - f_d[i] + g.b * v_hat_a[i]);
            c1[i] = c_g[i] - g.lambda + kk * g.b;
        }

        // Virtual system, implicit with the springs it drives:
        // M_v(v⁺ − v) = T_s(ρτ_h − J_aᵀ[F_a + K T_p(c0 + c1∘(J_a v⁺) − v̂_a)] − C_v v⁺).
        let mut lhs = p.m_v;
        let mut rhs_a = [0.0; N]; // actuator-space force acting on the virtual system
        for i in 0..N {
            rhs_a[i] = s.f_a[i] + if p.implicit { k[i] * tp * (c0[i] - v_hat_a[i]) } else { 0.0 };
        }
        let back = mat_t_vec(&jac, &rhs_a);
        let mv_v = mat_vec(&p.m_v, &st.v_v);
        let mut rhs = [0.0; N];
        for j in 0..N {
            rhs[j] = mv_v[j] + ts * (p.rho * tau_h[j] - back[j]);
            lhs[j][j] += ts * p.c_v[j];
        }
        if p.implicit {
            // + T_s T_p J_aᵀ diag(K c1) J_a
            for a in 0..N {
                for b in 0..N {
                    let mut sum = 0.0;
                    for i in 0..N {
                        sum += jac[i][a] * k[i] * c1[i] * jac[i][b];
                    }
                    lhs[a][b] += ts * tp * sum;
                }
            }
        }
        let Some(mut v_v) = solve(&lhs, &rhs) else {
            *st = entry;
            return self.safe(st, status::INVALID_OUTPUT);
        };

        // Anti-windup: scale q̇_v so no actuator is asked to outrun its valve
        // at full opening. A common scale s ≤ 1 keeps the direction the
        // operator pushes and lowers ½q̇_vᵀM_v q̇_v by s² (never adds energy).
        let mut v_a = mat_vec(&jac, &v_v);
        let mut scale = 1.0f64;
        for i in 0..N {
            let lim = if v_a[i] >= 0.0 { gq_pos[i] / c_g[i] } else { gq_neg[i] / c_g[i] };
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

        // Per actuator: ideal-actuator speed, lead, command.
        let mut dv = [0.0; N];
        for j in 0..N {
            dv[j] = (v_v[j] - st.v_v[j]) / ts;
        }
        let a_v_a = mat_vec(&jac, &dv);
        let mut out = OutputN::<N> { status: flags, f_d, v_hat, stiffness: k, gamma_ratio: ratio, ..OutputN::default() };
        let mut lead_acc = [0.0; N];
        for i in 0..N {
            let g = &p.gains[i];
            let xdot_i = c0[i] + c1[i] * v_a[i];
            let xddot_i = (c_g[i] - g.lambda) * a_v_a[i] + g.lambda * a_p_a[i];
            lead_acc[i] = if g.lead_bandwidth > 0.0 {
                let a = 1.0 - libm::exp(-g.lead_bandwidth * ts);
                st.lead_acc[i] + a * (xddot_i - st.lead_acc[i])
            } else {
                xddot_i
            };
            let cmd = xdot_i + g.lead * lead_acc[i];
            let gq = if cmd >= 0.0 { gq_pos[i] } else { gq_neg[i] };
            let mut u = cmd / gq;
            if !u.is_finite() {
                *st = entry;
                return self.safe(st, status::INVALID_OUTPUT);
            }
            if !(-1.0..=1.0).contains(&u) {
                out.status |= status::SATURATED;
                u = u.clamp(-1.0, 1.0);
            }
            out.u[i] = u;
            out.u1[i] = gq * u - c_g[i] * v_a[i];
        }
        if !(finite(&v_v) && finite(&lead_acc) && st.obs.iter().all(|o| o.v.is_finite())) {
            *st = entry;
            return self.safe(st, status::INVALID_OUTPUT);
        }
        st.lead_acc = lead_acc;
        st.v_v = v_v;
        for j in 0..N {
            st.q_v[j] += ts * v_v[j];
        }
        out.q_v = st.q_v;
        out.v_v = v_v;
        out
    }
}

fn transpose<const N: usize>(a: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut t = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..N {
            t[i][j] = a[j][i];
        }
    }
    t
}

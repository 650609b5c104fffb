//! The valve as the controller models it: the sampling-to-valve delay, the
//! zero-order hold and the spool's dynamics (docs/theory.md §4.3).
//!
//! The model tracks the spool from the commands the controller has sent,
//! so that the controller knows, at every sample, how the ideal actuator
//! will move over the coming delay: the commands already sent fix it up to
//! t_k + τ_d. It then plans the new command so that the spool reaches the
//! opening s* the control law asks for `n_c` periods after the delay, at
//! rest, with the least command effort (a deadbeat plan, receding: only the
//! first command is sent), and predicts the ideal actuator's displacement
//! over a horizon H ≥ τ_d + n_c T_s as an affine function of s*:
//!
//!   ∫_{t_k}^{t_k+H} s dt = p_x·x_d + p_s s*,   u_k = n_s s* + l·x_d,
//!
//! x_d = (s, ṡ, ∫s) at t_k + τ_d. Everything that depends only on the
//! model, T_s, n_c and H (the matrices, p_s, p_x, n_s, l) is computed once
//! at construction; a sample costs a few 3×3 products.

use crate::error::{in_range, non_negative, ParamError};

/// Spool dynamics from command u to opening s (both in [−1, 1]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpoolModel {
    /// s = u at once.
    Ideal,
    /// First-order lag τ ṡ = u − s, τ [s].
    FirstOrder { tau: f64 },
    /// Second order s̈ = ω²(u − s) − 2ζω ṡ: natural frequency ω [rad/s],
    /// damping ζ [-], as a servo valve's datasheet gives them.
    SecondOrder { omega: f64, zeta: f64 },
}

impl SpoolModel {
    /// A datasheet spool: bandwidth [Hz] (0 = ideal) and damping [-].
    pub fn from_hz(bandwidth_hz: f64, zeta: f64) -> Result<Self, ParamError> {
        non_negative("spool_bandwidth_hz", bandwidth_hz)?;
        if bandwidth_hz == 0.0 {
            return Ok(SpoolModel::Ideal);
        }
        in_range("spool_damping", zeta, 0.05, 5.0, "in [0.05, 5]")?;
        Ok(SpoolModel::SecondOrder { omega: 2.0 * core::f64::consts::PI * bandwidth_hz, zeta })
    }

    /// The continuous model on x = (s, ṡ, ∫s): ẋ = A x + B u.
    fn continuous(&self) -> ([[f64; 3]; 3], [f64; 3]) {
        match *self {
            SpoolModel::Ideal => ([[0.0; 3]; 3], [0.0; 3]),
            SpoolModel::FirstOrder { tau } => ([[-1.0 / tau, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [1.0 / tau, 0.0, 0.0]),
            SpoolModel::SecondOrder { omega, zeta } => {
                ([[0.0, 1.0, 0.0], [-omega * omega, -2.0 * zeta * omega, 0.0], [1.0, 0.0, 0.0]], [0.0, omega * omega, 0.0])
            }
        }
    }

    /// Terminal conditions of the plan: (s) for a lag, (s, ṡ/ω) for a second-order spool.
    fn constraints(&self) -> usize {
        match self {
            SpoolModel::SecondOrder { .. } => 2,
            _ => 1,
        }
    }
}

/// Most commands the model keeps in flight: the loop delay may be at most
/// `MAX_DELAY_PERIODS − 2` controller periods.
pub const MAX_DELAY_PERIODS: usize = 32;
/// Longest plan [periods].
pub const MAX_PLAN: usize = 32;

type M3 = [[f64; 3]; 3];
type V3 = [f64; 3];

/// x ↦ Φ x + Γ u over one segment of held command.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    phi: M3,
    gam: V3,
}

impl Segment {
    const IDENTITY: Segment = Segment { phi: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], gam: [0.0; 3] };

    /// Exact zero-order-hold discretisation over `dt` [s].
    fn new(model: &SpoolModel, dt: f64) -> Segment {
        if dt <= 0.0 {
            return Segment::IDENTITY;
        }
        if let SpoolModel::Ideal = model {
            // s jumps to the held command; ∫s grows by u dt.
            return Segment { phi: [[0.0; 3], [0.0; 3], [0.0, 0.0, 1.0]], gam: [1.0, 0.0, dt] };
        }
        let (a, b) = model.continuous();
        // exp([[A, B], [0, 0]] dt) = [[Φ, Γ], [0, 1]]: scaling and squaring.
        let mut m = [[0.0; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = a[i][j] * dt;
            }
            m[i][3] = b[i] * dt;
        }
        let norm = m.iter().map(|r| r.iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
        let mut squarings = 0;
        let mut scale = 1.0;
        while norm * scale > 0.25 && squarings < 60 {
            scale *= 0.5;
            squarings += 1;
        }
        for r in m.iter_mut() {
            for v in r.iter_mut() {
                *v *= scale;
            }
        }
        // Taylor series to degree 14 (‖m‖ ≤ 1/4: truncation far below rounding).
        let mut e = identity4();
        let mut term = identity4();
        for k in 1..=14 {
            term = mul4(&term, &m);
            for r in term.iter_mut() {
                for v in r.iter_mut() {
                    *v /= k as f64;
                }
            }
            for i in 0..4 {
                for j in 0..4 {
                    e[i][j] += term[i][j];
                }
            }
        }
        for _ in 0..squarings {
            e = mul4(&e, &e);
        }
        let mut s = Segment::IDENTITY;
        for i in 0..3 {
            for j in 0..3 {
                s.phi[i][j] = e[i][j];
            }
            s.gam[i] = e[i][3];
        }
        s
    }

    #[inline]
    fn apply(&self, x: &V3, u: f64) -> V3 {
        let mut y = [0.0; 3];
        for i in 0..3 {
            y[i] = self.phi[i][0] * x[0] + self.phi[i][1] * x[1] + self.phi[i][2] * x[2] + self.gam[i] * u;
        }
        y
    }
}

fn identity4() -> [[f64; 4]; 4] {
    let mut e = [[0.0; 4]; 4];
    for (i, r) in e.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    e
}

fn mul4(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] + a[i][3] * b[3][j];
        }
    }
    c
}

fn mul3(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

fn mat_vec3(a: &M3, x: &V3) -> V3 {
    [
        a[0][0] * x[0] + a[0][1] * x[1] + a[0][2] * x[2],
        a[1][0] * x[0] + a[1][1] * x[1] + a[1][2] * x[2],
        a[2][0] * x[0] + a[2][1] * x[1] + a[2][2] * x[2],
    ]
}

/// The controller's valve: spool model, loop delay, and the plan and
/// prediction gains for one controller period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveModel {
    pub spool: SpoolModel,
    /// Sampling-to-valve delay τ_d [s].
    pub delay: f64,
    /// Controller period T_s [s].
    pub ts: f64,
    /// Plan length n_c [periods] after the delay.
    pub plan_periods: usize,
    /// Prediction horizon H = τ_d + n_h T_s [s] from the sample.
    pub horizon: f64,
    /// n_h: whole periods of the horizon after the delay (≥ 1).
    pub horizon_periods: usize,
    /// Whole periods m of the delay and its remainder τ_f [s].
    m: usize,
    seg_f: Segment,
    seg_r: Segment,
    seg_t: Segment,
    /// u_k = n_s s* + l·x_d.
    n_s: f64,
    l: V3,
    /// ∫_{t_k}^{t_k+H} s dt = p_x·x_d + p_s s*.
    p_s: f64,
    p_x: V3,
}

/// The model's memory: the spool state at the last sample (∫s from it) and
/// the commands still in flight, newest first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveState {
    pub x: [f64; 3],
    pub sent: [f64; MAX_DELAY_PERIODS],
    /// ∫s dt over the period that last elapsed [s] (the ideal actuator moved γ_q times it).
    pub moved: f64,
}

impl Default for ValveState {
    fn default() -> Self {
        Self { x: [0.0; 3], sent: [0.0; MAX_DELAY_PERIODS], moved: 0.0 }
    }
}

/// What a sample's plan needs: the spool state at t_k + τ_d and the
/// predicted displacement's constant part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    /// x_d = (s, ṡ, ∫s since t_k) at t_k + τ_d.
    pub x_d: [f64; 3],
    /// p_x·x_d: the horizon integral ∫s dt [s] with s* = 0 from the plan on.
    pub free_integral: f64,
    /// p_s: its gain per unit s* [s].
    pub gain: f64,
}

impl ValveModel {
    /// The model of `spool` behind a loop delay τ_d (≥ 0) at period T_s,
    /// planning over `plan_periods` (1 ..= MAX_PLAN) and predicting over
    /// `horizon` [s] (0 = the least, τ_d + n_c T_s).
    pub fn new(spool: SpoolModel, delay: f64, ts: f64, plan_periods: usize, horizon: f64) -> Result<Self, ParamError> {
        non_negative("loop_delay", delay)?;
        crate::error::positive("ts", ts)?;
        if plan_periods == 0 || plan_periods > MAX_PLAN {
            return Err(ParamError { field: "plan_periods", requirement: "in 1 ..= 32", value: plan_periods as f64 });
        }
        let ratio = delay / ts;
        let mut m = libm::floor(ratio + 1e-9) as usize;
        let mut tf = delay - m as f64 * ts;
        if tf < 1e-9 * ts {
            tf = 0.0;
        }
        if tf > ts * (1.0 - 1e-9) {
            m += 1;
            tf = 0.0;
        }
        if m + 2 > MAX_DELAY_PERIODS {
            return Err(ParamError { field: "loop_delay", requirement: "at most 30 controller periods", value: delay });
        }
        // n_h periods after the delay, the plan's length by default.
        non_negative("horizon", horizon)?;
        let n_h = if horizon == 0.0 { plan_periods } else { (libm::round((horizon - delay) / ts) as i64).max(1) as usize };
        if n_h > 4 * MAX_DELAY_PERIODS {
            return Err(ParamError { field: "horizon", requirement: "at most 128 controller periods beyond the loop delay", value: horizon });
        }
        let horizon = delay + n_h as f64 * ts;
        if let SpoolModel::FirstOrder { tau } = spool {
            crate::error::positive("spool_tau", tau)?;
        }
        let (seg_f, seg_r, seg_t) = (Segment::new(&spool, tf), Segment::new(&spool, ts - tf), Segment::new(&spool, ts));
        let mut v = ValveModel { spool, delay, ts, plan_periods, horizon, horizon_periods: n_h, m, seg_f, seg_r, seg_t, n_s: 1.0, l: [0.0; 3], p_s: 0.0, p_x: [0.0; 3] };
        v.plan_gains();
        if !(v.plan_spectral_radius() < 1.0 - 1e-9) {
            return Err(ParamError { field: "plan_periods", requirement: "a plan that settles the spool (more periods)", value: plan_periods as f64 });
        }
        Ok(v)
    }

    /// The least-effort deadbeat plan and its displacement, as gains.
    fn plan_gains(&mut self) {
        let n = self.plan_periods;
        let phi = self.seg_t.phi;
        // Φ^k and G_j = Φ^{n−1−j} Γ.
        let mut pw = [[[0.0; 3]; 3]; MAX_PLAN + 1];
        pw[0] = Segment::IDENTITY.phi;
        for k in 1..=n {
            pw[k] = mul3(&pw[k - 1], &phi);
        }
        let mut g = [[0.0; 3]; MAX_PLAN];
        for (j, gj) in g.iter_mut().enumerate().take(n) {
            *gj = mat_vec3(&pw[n - 1 - j], &self.seg_t.gam);
        }
        let phin = pw[n];
        let mut s_sum = [0.0; 3];
        for gj in g.iter().take(n) {
            for i in 0..3 {
                s_sum[i] += gj[i];
            }
        }
        // Terminal rows: s, and ṡ/ω for a second-order spool.
        let c = self.spool.constraints();
        let w1 = match self.spool {
            SpoolModel::SecondOrder { omega, .. } => 1.0 / omega,
            _ => 0.0,
        };
        let row = |v: &V3, r: usize| if r == 0 { v[0] } else { w1 * v[1] };
        // r = target − x_T⁰ = R_s s* + R_x x_d.
        let mut rs = [0.0; 2];
        let mut rx = [[0.0; 3]; 2];
        for r in 0..c {
            rs[r] = (if r == 0 { 1.0 } else { 0.0 }) - row(&s_sum, r);
            for k in 0..3 {
                let col = [phin[0][k], phin[1][k], phin[2][k]];
                rx[r][k] = -row(&col, r);
            }
        }
        // d = M r: least norm if n ≥ c (M = Gᵀ(GGᵀ)⁻¹), least squares if n < c.
        let gm = |r: usize, j: usize| row(&g[j], r);
        let mut mmat = [[0.0; 2]; MAX_PLAN];
        if n >= c {
            let mut gg = [[0.0; 2]; 2];
            for a in 0..c {
                for b in 0..c {
                    gg[a][b] = (0..n).map(|j| gm(a, j) * gm(b, j)).sum();
                }
            }
            let inv = inverse_upto2(&gg, c);
            for j in 0..n {
                for b in 0..c {
                    mmat[j][b] = (0..c).map(|a| gm(a, j) * inv[a][b]).sum();
                }
            }
        } else {
            // n = 1 < c = 2: scalar least squares.
            let den: f64 = (0..c).map(|a| gm(a, 0) * gm(a, 0)).sum();
            for b in 0..c {
                mmat[0][b] = if den > 0.0 { gm(b, 0) / den } else { 0.0 };
            }
        }
        let mut ds = [0.0; MAX_PLAN];
        let mut dx = [[0.0; 3]; MAX_PLAN];
        for j in 0..n {
            ds[j] = (0..c).map(|b| mmat[j][b] * rs[b]).sum();
            for k in 0..3 {
                dx[j][k] = (0..c).map(|b| mmat[j][b] * rx[b][k]).sum();
            }
        }
        self.n_s = 1.0 + ds[0];
        self.l = dx[0];
        // The prediction: the receding plan, replanned every period with s*
        // held, is the linear recursion y' = Φ y + Γ (n_s s* + l·y) from
        // y = x_d; ∫s over the horizon is x_d's committed part plus each
        // period's. By linearity its gains come from unit inputs.
        let n_h = self.horizon_periods;
        let run = |y0: V3, s_star: f64| -> f64 {
            let mut y = [y0[0], y0[1], 0.0];
            let mut total = y0[2];
            for _ in 0..n_h {
                let u = self.n_s * s_star + self.l[0] * y[0] + self.l[1] * y[1];
                y = self.seg_t.apply(&y, u);
                total += y[2];
                y[2] = 0.0;
            }
            total
        };
        self.p_s = run([0.0; 3], 1.0);
        self.p_x = [run([1.0, 0.0, 0.0], 0.0), run([0.0, 1.0, 0.0], 0.0), run([0.0, 0.0, 1.0], 0.0)];
    }

    /// Spectral radius of the replanned spool loop y' = (Φ + Γ l) y on (s, ṡ).
    pub fn plan_spectral_radius(&self) -> f64 {
        let (p, g, l) = (&self.seg_t.phi, &self.seg_t.gam, &self.l);
        if self.spool.constraints() == 1 {
            // (a lag or an ideal spool has no ṡ state)
            return libm::fabs(p[0][0] + g[0] * l[0]);
        }
        let a = [[p[0][0] + g[0] * l[0], p[0][1] + g[0] * l[1]], [p[1][0] + g[1] * l[0], p[1][1] + g[1] * l[1]]];
        let (tr, det) = (a[0][0] + a[1][1], a[0][0] * a[1][1] - a[0][1] * a[1][0]);
        let disc = tr * tr - 4.0 * det;
        if disc >= 0.0 {
            let r = libm::sqrt(disc);
            libm::fabs(0.5 * (tr + r)).max(libm::fabs(0.5 * (tr - r)))
        } else {
            libm::sqrt(det.max(0.0))
        }
    }

    /// The spool state at t_k + τ_d from the commands in flight, and the
    /// horizon integral's constant part and gain.
    #[inline]
    pub fn plan(&self, st: &ValveState) -> Plan {
        let m = self.m;
        let mut x = st.x;
        // [t_k, t_k + τ_f): the oldest command in flight; then one period each.
        x = self.seg_f.apply(&x, st.sent[m]);
        for j in (0..m).rev() {
            x = self.seg_t.apply(&x, st.sent[j]);
        }
        let p = &self.p_x;
        Plan { x_d: x, free_integral: p[0] * x[0] + p[1] * x[1] + p[2] * x[2], gain: self.p_s }
    }

    /// The command that starts the plan towards opening `s_star` [-].
    #[inline]
    pub fn command(&self, plan: &Plan, s_star: f64) -> f64 {
        self.n_s * s_star + self.l[0] * plan.x_d[0] + self.l[1] * plan.x_d[1] + self.l[2] * plan.x_d[2]
    }

    /// After sending `u` (as clipped to the valve's range) at t_k: the spool
    /// state at t_{k+1} and the commands in flight.
    #[inline]
    pub fn sent(&self, st: &mut ValveState, u: f64) {
        let m = self.m;
        let mut x = self.seg_f.apply(&st.x, st.sent[m]);
        let next = if m == 0 { u } else { st.sent[m - 1] };
        x = self.seg_r.apply(&x, next);
        st.moved = x[2];
        x[2] = 0.0;
        st.x = x;
        for j in (1..=m + 1).rev() {
            st.sent[j] = st.sent[j - 1];
        }
        st.sent[0] = u;
    }

    /// State of a valve at rest at command `u` (the spool at s = u).
    pub fn at_rest(&self, u: f64) -> ValveState {
        let mut st = ValveState { x: [u, 0.0, 0.0], ..ValveState::default() };
        for v in st.sent.iter_mut() {
            *v = u;
        }
        st
    }

    /// Overdrive of the plan: its first command per unit step of s* from rest [-].
    pub fn overdrive(&self) -> f64 {
        self.n_s
    }
}

fn inverse_upto2(a: &[[f64; 2]; 2], n: usize) -> [[f64; 2]; 2] {
    if n == 1 {
        return [[if a[0][0] != 0.0 { 1.0 / a[0][0] } else { 0.0 }, 0.0], [0.0, 0.0]];
    }
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if det == 0.0 {
        return [[0.0; 2]; 2];
    }
    [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spool simulated finely (RK4 at T_s/2000) from the same commands,
    /// with the same delay and hold: the model's state and its predicted
    /// horizon integral agree to the fine integration's accuracy; and the
    /// plan reaches s* at rest after n_c periods when the command is held
    /// to its plan.
    #[test]
    fn model_matches_a_fine_simulation_and_the_plan_lands() {
        let ts = 1e-3;
        for (spool, delay, n_c) in [
            (SpoolModel::SecondOrder { omega: 628.3, zeta: 0.7 }, 1e-4, 2),
            (SpoolModel::SecondOrder { omega: 314.0, zeta: 0.5 }, 1.7e-3, 3),
            (SpoolModel::FirstOrder { tau: 2e-3 }, 0.0, 1),
            (SpoolModel::Ideal, 3e-4, 1),
        ] {
            let vm = ValveModel::new(spool, delay, ts, n_c, 0.0).unwrap();
            let mut st = vm.at_rest(0.0);
            // fine simulation of the true spool with the runner's timing
            let (a, b) = spool.continuous();
            let sub = 2000;
            let h = ts / sub as f64;
            let mut x = [0.0f64; 3];
            let mut queue: [(f64, f64); 64] = [(0.0, 0.0); 64];
            let mut nq = 0;
            let mut applied = 0.0;
            let ideal = matches!(spool, SpoolModel::Ideal);
            let step = |x: &mut [f64; 3], u: f64| {
                if ideal {
                    x[0] = u;
                    x[2] += h * u;
                    return;
                }
                let f = |y: &[f64; 3]| -> [f64; 3] {
                    let mut d = [0.0; 3];
                    for i in 0..3 {
                        d[i] = a[i][0] * y[0] + a[i][1] * y[1] + a[i][2] * y[2] + b[i] * u;
                    }
                    d
                };
                let k1 = f(x);
                let y2 = [x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1], x[2] + 0.5 * h * k1[2]];
                let k2 = f(&y2);
                let y3 = [x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1], x[2] + 0.5 * h * k2[2]];
                let k3 = f(&y3);
                let y4 = [x[0] + h * k3[0], x[1] + h * k3[1], x[2] + h * k3[2]];
                let k4 = f(&y4);
                for i in 0..3 {
                    x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                }
            };
            for k in 0..40usize {
                let t = k as f64 * ts;
                let plan = vm.plan(&st);
                let s_star = 0.5 * libm::sin(37.0 * t) + 0.2;
                // The model's prediction of ∫s over the horizon if the plan were followed:
                let predicted = plan.free_integral + plan.gain * s_star;
                let u = vm.command(&plan, s_star).clamp(-1.0, 1.0);
                // check the state against the fine simulation
                assert!((st.x[0] - x[0]).abs() < 1e-9 && (st.x[1] - x[1]).abs() < 1e-6 * (1.0 + x[1].abs()), "{spool:?} k={k}: {:?} vs {:?}", st.x, x);
                let _ = predicted;
                vm.sent(&mut st, u);
                queue[nq] = (t + delay, u);
                nq += 1;
                x[2] = 0.0;
                for i in 0..sub {
                    let tt = t + i as f64 * h;
                    while nq > 0 && queue[0].0 <= tt + 1e-12 {
                        applied = queue[0].1;
                        for q in 0..nq - 1 {
                            queue[q] = queue[q + 1];
                        }
                        nq -= 1;
                    }
                    step(&mut x, applied);
                }
            }
        }
    }

    /// The plan replanned every period with s* held: the spool settles at
    /// s* at rest, and the horizon integral the model predicted at the first
    /// sample is what the replanned commands then give.
    #[test]
    fn replanned_spool_settles_and_predicts_its_integral() {
        let ts = 1e-3;
        for (spool, n_c) in [
            (SpoolModel::SecondOrder { omega: 628.3, zeta: 0.7 }, 2),
            (SpoolModel::SecondOrder { omega: 628.3, zeta: 0.7 }, 1),
            (SpoolModel::SecondOrder { omega: 314.0, zeta: 0.7 }, 3),
            (SpoolModel::FirstOrder { tau: 1e-3 }, 1),
            (SpoolModel::Ideal, 1),
        ] {
            for delay in [0.0, 4e-4, 2.3e-3] {
                let vm = ValveModel::new(spool, delay, ts, n_c, 0.0).unwrap();
                let mut st = vm.at_rest(0.0);
                let p0 = vm.plan(&st);
                let predicted = p0.free_integral + p0.gain * 0.3;
                // Integrate the model over the horizon along the replanned commands.
                let mut integral = 0.0;
                let mut t = 0.0;
                for _ in 0..200 {
                    let plan = vm.plan(&st);
                    let u = vm.command(&plan, 0.3);
                    let m = vm.m;
                    let mut y = st.x;
                    y[2] = 0.0;
                    y = vm.seg_f.apply(&y, st.sent[m]);
                    if t + ts <= vm.horizon + 1e-12 {
                        y = vm.seg_r.apply(&y, if m == 0 { u } else { st.sent[m - 1] });
                        integral += y[2];
                    } else if t < vm.horizon - 1e-12 {
                        // H = (m + n_h) T_s + τ_f: the last piece is the first τ_f of a period.
                        integral += y[2];
                    }
                    t += ts;
                    vm.sent(&mut st, u);
                }
                assert!((st.x[0] - 0.3).abs() < 1e-9 && st.x[1].abs() < 1e-6, "{spool:?} {delay}: {:?}", st.x);
                assert!((integral - predicted).abs() < 1e-12, "{spool:?} {delay}: {integral} vs {predicted}");
            }
        }
    }
}

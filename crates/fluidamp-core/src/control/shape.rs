//! The per-actuator shape law every coordination controller uses (the 1-DOF
//! one in coordination.rs and the n-DOF one in coordination_nd.rs): the
//! paper's command u = v_v/γ1 + u1/γ_q (eq. 32) with the backstepping shape
//! term of docs/theory.md §3, planned through the controller's model of the
//! valve (valve.rs, theory.md §4).
//!
//! For one actuator with virtual speed v (its coordinate), at a sample:
//!
//!   ẋ_I* = c_g v + λ(v̂ − v) − (k_f/K)(F_a − F_d + b(v̂ − v) + k_E E⁺) = c0 + c1 v,
//!
//! E⁺ = E − T_s v the coordination error x̂ − x_v at the end of the period
//! (taken implicitly, like the damper b),
//! c_g = γ_q/γ1 (eq. 33), and the force the valve will deliver at the end of
//! the model's horizon H, if the spool is planned towards s* = ẋ_I*/γ_q:
//!
//!   F̂_a(t_k + H) = F_a + K[γ_q (∫s)_free + p_s ẋ_I* − H v̂ − w H²/2 â],
//!
//! and the desired force then, F_d + H Ḟ_d (Ḟ_d low-passed), so that the
//! virtual system is pushed by F_d + H Ḟ_d − F̂_a = F_d − F_a − pred0 − pred1 v,
//!
//! the commands already in flight fixing (∫s)_free, the plan's gain p_s, and
//! the plant's motion over H extrapolated from the observer (held velocity,
//! plus a share w of its acceleration). The controller pushes its virtual
//! system with F̂_a (implicitly, since pred1 depends on the new v) and sends
//! the command that starts the plan.

use crate::actuator::{ActuatorModel, Sensed};
use crate::error::{in_range, non_negative, ParamError};
use crate::valve::{Plan, ValveModel, ValveState};

/// Gains of the shape law for one actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeGains {
    /// Coordination damper b of F_a* = F_d − b v_E − k_E E [N·s/m].
    pub b: f64,
    /// Coordination stiffness k_E of F_a* [N/m]: a spring between the tool
    /// and the virtual mass, E = x_p − x_v, so that the coordination error
    /// cannot drift (docs/theory.md §3; its storage is ½ k_E E²).
    pub k_e: f64,
    /// Force-loop rate k_f of the backstepping step [1/s].
    pub k_f: f64,
    /// Share λ of the measured velocity in the feed-forward [-], 0 ≤ λ < 1.
    pub lambda: f64,
    /// Share w of the estimated acceleration in the horizon's prediction of
    /// the plant's motion [-], 0..1 (docs/theory.md §4.3: 2/3 is the largest
    /// share that keeps the delayed loop passive at low frequency).
    pub accel_weight: f64,
    /// Command sent on a bad sample [-].
    pub u_safe: f64,
    /// Bandwidth [Hz] of the low-pass on the rate of F_d with which the
    /// desired force is predicted over the horizon, F_d + H Ḟ_d (the
    /// rate feed-forward of the storage argument, docs/theory.md §3-4);
    /// 0 = F_d held.
    pub force_rate_hz: f64,
}

impl ShapeGains {
    /// Validates b, k_E, k_f ≥ 0, 0 ≤ λ ≤ 0.999, w in [0, 1], |u_safe| ≤ 1, the
    /// force-rate bandwidth ≥ 0.
    pub fn validated(self) -> Result<Self, ParamError> {
        non_negative("b", self.b)?;
        non_negative("k_e", self.k_e)?;
        non_negative("k_f", self.k_f)?;
        in_range("lambda", self.lambda, 0.0, 0.999, "in [0, 0.999]")?;
        in_range("accel_weight", self.accel_weight, 0.0, 1.0, "in [0, 1]")?;
        in_range("u_safe", self.u_safe, -1.0, 1.0, "in [-1, 1]")?;
        non_negative("force_rate_hz", self.force_rate_hz)?;
        Ok(self)
    }
}

/// One actuator: its fluid model, gains and valve model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisLaw<A> {
    pub actuator: A,
    pub gains: ShapeGains,
    pub valve: ValveModel,
    /// The force-rate low-pass's gain per period, 1 − exp(−2π f T_s) (0 = off).
    fd_gain: f64,
}

/// The desired force's rate estimate of one actuator [N], [N/s].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceRate {
    pub prev: f64,
    pub rate: f64,
}

/// The affine terms of one actuator at a sample (see the module header).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// Fluid-spring stiffness K [N/m] (floored at 1 N/m).
    pub k: f64,
    pub gq_pos: f64,
    pub gq_neg: f64,
    /// c_g = γ_q/γ1 and γ1/γ_q of the direction the terms are for.
    pub c_g: f64,
    pub ratio: f64,
    /// ẋ_I* = c0 + c1 v [m/s].
    pub c0: f64,
    pub c1: f64,
    /// F̂_a(t_k + H) − F_a = pred0 + pred1 v [N], [N·s/m].
    pub pred0: f64,
    pub pred1: f64,
    /// The valve plan for this sample.
    pub plan: Plan,
    /// F_d = ρF_h of the axis [N].
    pub f_d: f64,
}

impl<A> AxisLaw<A> {
    /// An axis from its parts (the force-rate filter follows the valve model's period).
    pub fn new(actuator: A, gains: ShapeGains, valve: ValveModel) -> Self {
        let f = gains.force_rate_hz;
        let fd_gain = if f > 0.0 { 1.0 - libm::exp(-2.0 * core::f64::consts::PI * f * valve.ts) } else { 0.0 };
        Self { actuator, gains, valve, fd_gain }
    }

    /// Gives the axis other gains or another valve model.
    pub fn set(&mut self, gains: ShapeGains, valve: ValveModel) {
        let f = gains.force_rate_hz;
        self.fd_gain = if f > 0.0 { 1.0 - libm::exp(-2.0 * core::f64::consts::PI * f * valve.ts) } else { 0.0 };
        (self.gains, self.valve) = (gains, valve);
    }

    /// F_d's predicted change over the horizon, H Ḟ_d [N], after updating
    /// the rate estimate with this sample's `f_d` [N] (period `ts` [s]).
    #[inline]
    pub fn force_ahead(&self, fr: &mut ForceRate, f_d: f64, ts: f64) -> f64 {
        if self.fd_gain == 0.0 {
            fr.prev = f_d;
            return 0.0;
        }
        let raw = (f_d - fr.prev) / ts;
        fr.rate += self.fd_gain * (raw - fr.rate);
        fr.prev = f_d;
        self.valve.horizon * fr.rate
    }
}

impl<A: ActuatorModel> AxisLaw<A> {
    /// The position the observer is fed (docs/theory.md §4.3): `x_f`, the
    /// previous one, moved by what the valve model says the ideal actuator
    /// did over the last period less the fluid spring's change of length
    /// (ΔF_a/K), then pulled towards the encoder reading `s.x_p` with the
    /// complementary filter's `gain` per period: the encoder below the
    /// crossover, the spring, a finer position sensor, above it.
    #[inline]
    pub fn fused_position(&self, vs: &ValveState, s: &Sensed, x_f: f64, f_a_prev: f64, gain: f64) -> f64 {
        let g = self.actuator.gains(s);
        let dx_i = vs.moved * if vs.moved >= 0.0 { g.gamma_q_pos } else { g.gamma_q_neg };
        let y = x_f + dx_i - (s.f_a - f_a_prev) / g.k.max(1.0);
        y + gain * (s.x_p - y)
    }

    /// The terms at a sample: measurements `s` (in the actuator's own
    /// coordinate), desired force `f_d` and its predicted change over the
    /// horizon `f_d_ahead` (which pred0 carries: the virtual system is
    /// pushed by F_d + f_d_ahead − F̂_a), estimated actuator-coordinate
    /// velocity `v_hat` and acceleration `a_hat`, coordination error `e` =
    /// x̂ − x_v at the sample [m]; `u_nonneg` picks the γ1/γ_q of the
    /// direction (the hydraulic ratio is the same either way).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn terms(&self, vs: &ValveState, s: &Sensed, f_d: f64, f_d_ahead: f64, v_hat: f64, a_hat: f64, e: f64, u_nonneg: bool) -> Terms {
        let g = self.actuator.gains(s);
        let k = g.k.max(1.0);
        let (ratio, c_g) = if u_nonneg {
            (g.gamma_1_pos / g.gamma_q_pos, g.gamma_q_over_1_pos)
        } else {
            let r = self.actuator.gamma_1(false, s) / g.gamma_q_neg;
            (r, 1.0 / r)
        };
        let p = &self.gains;
        let kk = p.k_f / k;
        // F_a − F_a* = e_f − (b + k_E T_s) v: the spring on E⁺ = e − T_s v.
        let e_f = s.f_a - f_d + p.b * v_hat + p.k_e * e;
        let b_eff = p.b + p.k_e * self.valve.ts;
        let c0 = p.lambda * v_hat - kk * e_f;
        let c1 = c_g - p.lambda + kk * b_eff;
        let plan = self.valve.plan(vs);
        let h = self.valve.horizon;
        let gq_free = if plan.x_d[0] >= 0.0 { g.gamma_q_pos } else { g.gamma_q_neg };
        // K(c0 − ·) without dividing by K: K c0 = K λ v̂ − k_f e_f.
        let k_c0 = k * p.lambda * v_hat - p.k_f * e_f;
        let k_c1 = k * (c_g - p.lambda) + p.k_f * b_eff;
        let pred0 = k * gq_free * plan.free_integral + plan.gain * k_c0 - k * h * (v_hat + p.accel_weight * 0.5 * h * a_hat) - f_d_ahead;
        Terms { k, gq_pos: g.gamma_q_pos, gq_neg: g.gamma_q_neg, c_g, ratio, c0, c1, pred0, pred1: plan.gain * k_c1, plan, f_d }
    }

    /// The virtual speed the valve can follow at full opening, both ways [m/s].
    #[inline]
    pub fn reach(t: &Terms) -> (f64, f64) {
        (t.gq_neg / t.c_g, t.gq_pos / t.c_g)
    }

    /// Desired ideal-actuator speed ẋ_I* = c0 + c1 v for virtual speed `v`.
    #[inline]
    pub fn speed(t: &Terms, v: f64) -> f64 {
        t.c0 + t.c1 * v
    }

    /// The command that starts the plan towards ẋ_I*, clipped to [−1, 1]
    /// (`saturated` set if it was), and the shape term u1 = γ_q u − c_g v of
    /// the command (eq. 32, for the ledger). The valve model is not told:
    /// [`AxisLaw::send`] does that once the caller keeps the command, so
    /// that a rejected update needs no copy of the model's state.
    #[inline]
    pub fn command(&self, t: &Terms, v: f64, saturated: &mut bool) -> (f64, f64) {
        let xdot = Self::speed(t, v);
        let gq = if xdot >= 0.0 { t.gq_pos } else { t.gq_neg };
        let mut u = self.valve.command(&t.plan, xdot / gq);
        if !(-1.0..=1.0).contains(&u) {
            *saturated = true;
            u = u.clamp(-1.0, 1.0);
        }
        let gq_u = if u >= 0.0 { t.gq_pos } else { t.gq_neg };
        (u, gq_u * u - t.c_g * v)
    }

    /// Tells the valve model the command `u` was sent.
    #[inline]
    pub fn send(&self, vs: &mut ValveState, u: f64) {
        self.valve.sent(vs, u);
    }

    /// The safe command, as sent (the valve model follows it).
    #[inline]
    pub fn safe(&self, vs: &mut ValveState) -> f64 {
        self.valve.sent(vs, self.gains.u_safe);
        self.gains.u_safe
    }

    /// Whether a finished command is usable: finite, and the plan's state finite.
    #[inline]
    pub fn finite(u: f64, vs: &ValveState) -> bool {
        u.is_finite() && vs.x.iter().all(|v| v.is_finite())
    }
}

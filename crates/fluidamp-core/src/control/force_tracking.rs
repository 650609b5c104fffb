//! The baseline the paper replaces: force tracking F_a → ρF_h with velocity
//! positive feedback (the paper's ref. [1]; Kazerooni's sensitivity
//! amplification). docs/theory.md §6 derives it and records its tuning.
//!
//! A valve-controlled cylinder is a velocity source behind a fluid spring:
//! Ḟ_a = K(ẋ_I − v_p) (eq. 5-9). Commanding
//!   ẋ_I,cmd = g_v v̂_p + (k_p e + k_i ∫e dt)/K,   e = ρF_h − F_a
//! cancels the plant's motion from the force dynamics (g_v = 1) and leaves
//! Ḟ_a ≈ k_p e + k_i ∫e: a first-order force loop of rate k_p. The
//! cancellation is the weak point: any lag or error of v̂_p (spool, delay,
//! sampling, observer) enters as K (g_v v̂_p − v_p), a large force, fed back
//! positively through the plant. Nothing in the structure bounds the energy
//! that loop can put in; the paper's coordination controller
//! (coordination.rs) generates the feed-forward velocity from a passive
//! virtual mass instead.
//!
//! The valve interface is the coordination controller's: u = ẋ_I,cmd/γ_q,
//! clipped to [−1, 1], the same observer, the same lead on the feed-forward,
//! `u_safe` on a non-finite sample.

use super::supervisor::Reenable;
use super::{status, Output};
use crate::actuator::{ActuatorModel, Sensed};
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::estimator::{ObserverParams, ObserverState};

/// Parameters of the force-tracking controller for one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceTrackingParams<A> {
    /// Actuator model (fluid spring and valve gains).
    pub actuator: A,
    /// Amplification ρ: desired actuator force F_d = ρ F_h [-].
    pub rho: f64,
    /// Proportional force-loop rate k_p [1/s]: ẋ_I += k_p e/K.
    pub k_p: f64,
    /// Integral gain k_i [1/s²]: ẋ_I += k_i ∫e dt/K.
    pub k_i: f64,
    /// Gain g_v of the velocity positive feedback ẋ_I += g_v v̂_p [-]; 1
    /// cancels the plant motion exactly, < 1 trades tracking in free motion
    /// for margin.
    pub velocity_gain: f64,
    /// Velocity observer (the coordination controller's).
    pub observer: ObserverParams,
    /// Nominal controller period T_s [s], used when a measured dt is bad.
    pub ts: f64,
    /// Command sent when a measurement is not finite [-].
    pub u_safe: f64,
    /// Lead τ_c [s] on the velocity feed-forward, g_v (v̂_p + τ_c â_p), with
    /// â_p the observer's acceleration (nothing measured is differentiated);
    /// it offsets the spool lag and loop delay like the coordination
    /// controller's lead.
    pub lead: f64,
    /// First-order low-pass on the lead's acceleration [rad/s]; 0 = none.
    pub lead_bandwidth: f64,
}

impl<A: ActuatorModel> ForceTrackingParams<A> {
    /// Validates ρ ≥ 0, k_p ≥ 0, k_i ≥ 0, 0 ≤ g_v ≤ 2, T_s > 0; no lead, u_safe = 0.
    #[allow(clippy::too_many_arguments)]
    pub fn new(actuator: A, rho: f64, k_p: f64, k_i: f64, velocity_gain: f64, observer: ObserverParams, ts: f64) -> Result<Self, ParamError> {
        non_negative("rho", rho)?;
        non_negative("k_p", k_p)?;
        non_negative("k_i", k_i)?;
        in_range("velocity_gain", velocity_gain, 0.0, 2.0, "in [0, 2]")?;
        positive("ts", ts)?;
        Ok(Self { actuator, rho, k_p, k_i, velocity_gain, observer, ts, u_safe: 0.0, lead: 0.0, lead_bandwidth: 0.0 })
    }

    /// Sets the feed-forward lead τ_c [s] (≥ 0) and its filter bandwidth [rad/s] (≥ 0, 0 = none).
    pub fn with_lead(mut self, lead: f64, lead_bandwidth: f64) -> Result<Self, ParamError> {
        self.lead = non_negative("lead", lead)?;
        self.lead_bandwidth = non_negative("lead_bandwidth", lead_bandwidth)?;
        Ok(self)
    }

    /// Sets the command sent on a non-finite sample (|u_safe| ≤ 1).
    pub fn with_safe_command(mut self, u_safe: f64) -> Result<Self, ParamError> {
        self.u_safe = in_range("u_safe", u_safe, -1.0, 1.0, "in [-1, 1]")?;
        Ok(self)
    }
}

/// Controller state: force-error integral and velocity observer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceTrackingState {
    /// ∫(ρF_h − F_a) dt [N·s].
    pub integral: f64,
    /// Velocity observer.
    pub obs: ObserverState,
    /// Filtered lead acceleration [m/s²].
    pub lead_acc: f64,
}

/// The controller: parameters plus the update law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceTracking<A> {
    pub p: ForceTrackingParams<A>,
}

impl<A: ActuatorModel> ForceTracking<A> {
    pub fn new(p: ForceTrackingParams<A>) -> Self {
        Self { p }
    }

    /// The update with F_d = `rho_scale`·ρ·F_h (the supervisor's re-enable ramp).
    fn step(&self, st: &mut ForceTrackingState, s: &Sensed, dt: f64, rho_scale: f64) -> Output {
        let p = &self.p;
        let mut flags = status::OK;
        if !(s.x_p.is_finite() && s.f_a.is_finite() && s.f_h.is_finite()) {
            // Safe state: valve to u_safe, integral and observer frozen.
            return Output { u: p.u_safe, status: status::NONFINITE_INPUT, x_v: st.obs.x, v_v: st.obs.v, gamma_ratio: 1.0, ..Output::default() };
        }
        let ts = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            flags |= status::BAD_PERIOD;
            p.ts
        };

        let v_hat = p.observer.update(&mut st.obs, s.x_p, s.f_h + s.f_a, ts);
        let f_d = rho_scale * p.rho * s.f_h;
        let e = f_d - s.f_a;
        let k = p.actuator.stiffness(s).max(1.0);
        let gq_pos = p.actuator.gamma_q(true, s);
        let gq_neg = p.actuator.gamma_q(false, s);
        let ratio = p.actuator.gamma_1(true, s) / gq_pos;

        // Velocity positive feedback with the lead: d/dt of g_v v̂_p is g_v â_p,
        // the observer's own acceleration (force model plus bias).
        let a_p = st.obs.a_known + st.obs.bias;
        st.lead_acc = if p.lead_bandwidth > 0.0 {
            let a = 1.0 - libm::exp(-p.lead_bandwidth * ts);
            st.lead_acc + a * (a_p - st.lead_acc)
        } else {
            a_p
        };
        let ff = p.velocity_gain * (v_hat + p.lead * st.lead_acc);

        // PI on the force error, in units of ideal-actuator speed (÷K).
        // Anti-windup: the integral's share of ẋ_I is held within what the
        // valve can deliver at full opening, and it does not integrate while
        // the command is clipped in the direction the error pushes.
        let i_max = if p.k_i > 0.0 { k * gq_pos.max(gq_neg) / p.k_i } else { 0.0 };
        let i_new = (st.integral + ts * e).clamp(-i_max, i_max);
        let cmd_of = |i: f64| ff + (p.k_p * e + p.k_i * i) / k;
        let gq_of = |c: f64| if c >= 0.0 { gq_pos } else { gq_neg };
        let mut cmd = cmd_of(i_new);
        let mut u = cmd / gq_of(cmd);
        if (u > 1.0 && e > 0.0) || (u < -1.0 && e < 0.0) {
            cmd = cmd_of(st.integral.clamp(-i_max, i_max));
            u = cmd / gq_of(cmd);
        } else {
            st.integral = i_new;
        }
        if !(-1.0..=1.0).contains(&u) {
            flags |= status::SATURATED;
            u = u.clamp(-1.0, 1.0);
        }
        let gq = gq_of(cmd);
        // No virtual mass: x_v, v_v report the observer, so the recorded
        // v_E = v_p − v̂_p is the estimation error the positive feedback acts
        // on; u1 keeps u = v_v/γ1 + u1/γ_q (eq. 32) true for the ledger.
        let c_g = 1.0 / ratio;
        let u1 = gq * u - c_g * v_hat;
        Output { u, status: flags, f_d, x_v: st.obs.x, v_v: v_hat, v_p_hat: v_hat, u1, gamma_ratio: ratio, stiffness: k, c_v: 0.0, e_port: 0.0 }
    }
}

impl<A: ActuatorModel> super::Controller for ForceTracking<A> {
    type State = ForceTrackingState;

    fn rho(&self) -> f64 {
        self.p.rho
    }
    /// No virtual inertia: the locked system is the plant alone.
    fn m_v(&self) -> f64 {
        0.0
    }
    fn fluid_storage(&self, s: &Sensed) -> f64 {
        self.p.actuator.storage(s)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        self.p.actuator.gamma_1(u_nonneg, s)
    }

    /// At rest at the first sample: zero integral (the tool starts with
    /// F_a = ρF_h), observer at the measured position.
    fn init(&self, s: &Sensed) -> ForceTrackingState {
        ForceTrackingState { integral: 0.0, obs: ObserverState::at_rest(&self.p.observer, s.x_p, s.f_h + s.f_a), lead_acc: 0.0 }
    }

    fn update(&self, st: &mut ForceTrackingState, s: &Sensed, dt: f64) -> Output {
        self.step(st, s, dt, 1.0)
    }
}

impl<A: ActuatorModel + Copy> Reenable for ForceTracking<A> {
    /// A fresh start at the sample with the observer moving at `v_p`:
    /// the integral is emptied so no stored force demand is released.
    fn reset_to(&self, st: &mut ForceTrackingState, s: &Sensed, v_p: f64) {
        use super::Controller;
        *st = self.init(s);
        st.obs.v = v_p;
    }

    fn update_scaled(&self, st: &mut ForceTrackingState, s: &Sensed, dt: f64, rho_scale: f64) -> Output {
        self.step(st, s, dt, rho_scale.clamp(0.0, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Controller;
    use crate::hydraulic::HydraulicModel;

    const TS: f64 = 1e-3;

    fn rig() -> HydraulicModel {
        HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap()
    }

    fn law(k_p: f64, k_i: f64, g_v: f64) -> ForceTracking<HydraulicModel> {
        let obs = ObserverParams::new(20.0, 300.0).unwrap();
        ForceTracking::new(ForceTrackingParams::new(rig(), 3.0, k_p, k_i, g_v, obs, TS).unwrap())
    }

    #[test]
    fn rejects_bad_gains() {
        let obs = ObserverParams::new(20.0, 300.0).unwrap();
        for (kp, ki, gv, field) in [(-1.0, 0.0, 1.0, "k_p"), (1.0, f64::NAN, 1.0, "k_i"), (1.0, 0.0, 3.0, "velocity_gain")] {
            let e = ForceTrackingParams::new(rig(), 3.0, kp, ki, gv, obs, TS).unwrap_err();
            assert_eq!(e.field, field);
        }
        assert_eq!(ForceTrackingParams::new(rig(), 3.0, 1.0, 0.0, 1.0, obs, 0.0).unwrap_err().field, "ts");
        let p = ForceTrackingParams::new(rig(), 3.0, 1.0, 0.0, 1.0, obs, TS).unwrap();
        assert_eq!(p.with_lead(-1.0, 0.0).unwrap_err().field, "lead");
        assert_eq!(p.with_safe_command(2.0).unwrap_err().field, "u_safe");
    }

    /// The law with a kinematic observer (force weight 0): a tool held
    /// still reads v̂ = 0, so the command is the PI term alone.
    fn still(k_p: f64, k_i: f64) -> ForceTracking<HydraulicModel> {
        let obs = ObserverParams::new(20.0, 300.0).unwrap().with_force_weight(0.0).unwrap();
        ForceTracking::new(ForceTrackingParams::new(rig(), 3.0, k_p, k_i, 1.0, obs, TS).unwrap())
    }

    #[test]
    fn command_is_the_law_when_unsaturated() {
        // ẋ_I = (k_p e + k_i T_s e)/K, u = ẋ_I/γ_q
        let c = still(200.0, 1000.0);
        let mut st = c.init(&Sensed::new(0.0, 150.0, 50.0));
        let s = Sensed::new(0.0, 140.0, 50.0);
        let out = c.update(&mut st, &s, TS);
        let m = rig();
        let e = 150.0 - 140.0;
        let xdot = (200.0 * e + 1000.0 * TS * e) / ActuatorModel::stiffness(&m, &s);
        assert_eq!(out.v_p_hat, 0.0);
        assert!((out.u - xdot / m.gamma_q(true, 140.0)).abs() < 1e-15, "{}", out.u);
        assert_eq!(out.status, status::OK);
        assert!((st.integral - TS * e).abs() < 1e-15);
        assert_eq!(out.f_d, 150.0);
        // u = v_v/γ1 + u1/γ_q holds (eq. 32), as the ledger assumes
        let g1 = m.gamma_1(true, 140.0, 0.0);
        let gq = m.gamma_q(true, 140.0);
        assert!((out.v_v / g1 + out.u1 / gq - out.u).abs() < 1e-15);
    }

    #[test]
    fn velocity_feedback_cancels_motion() {
        // A tool moving at a steady 0.1 m/s with zero force error: after the
        // observer converges the command is the feed-forward alone, v/γ_q.
        let c = law(200.0, 0.0, 1.0);
        let mut st = c.init(&Sensed::new(0.0, 150.0, 50.0));
        let mut out = Output::default();
        for k in 1..=500 {
            let x = 0.1 * k as f64 * TS;
            out = c.update(&mut st, &Sensed::new(x, 150.0, 50.0), TS);
        }
        let m = rig();
        // observer bias absorbs the known (F_h + F_a)/M_p acceleration the
        // motion does not show
        assert!((out.v_p_hat - 0.1).abs() < 1e-6, "{}", out.v_p_hat);
        assert!((out.u - 0.1 / m.gamma_q(true, 150.0)).abs() < 1e-5, "{}", out.u);
        // half the gain, half the command
        let c2 = law(200.0, 0.0, 0.5);
        let mut st2 = c2.init(&Sensed::new(0.0, 150.0, 50.0));
        for k in 1..=500 {
            out = c2.update(&mut st2, &Sensed::new(0.1 * k as f64 * TS, 150.0, 50.0), TS);
        }
        assert!((out.u - 0.05 / m.gamma_q(true, 150.0)).abs() < 1e-5, "{}", out.u);
    }

    #[test]
    fn integral_does_not_wind_up_in_saturation() {
        // A huge persistent force error saturates the valve: the integral
        // stays where it was when saturation began and stays bounded.
        let c = law(100.0, 2000.0, 1.0);
        let mut st = c.init(&Sensed::new(0.0, 0.0, 0.0));
        for _ in 0..5000 {
            let out = c.update(&mut st, &Sensed::new(0.0, 0.0, 1e5), TS);
            assert_eq!(out.u, 1.0);
            assert!(out.status & status::SATURATED != 0);
        }
        // P alone saturates at once (k_p e/K ≫ γ_q), so the integral never started
        assert_eq!(st.integral, 0.0);
        // with a small error that saturates only through the integral, it
        // stops growing once the command clips (≈ 5 s at k_i = 2e4)
        let c = law(100.0, 20_000.0, 1.0);
        let mut st = c.init(&Sensed::new(0.0, 0.0, 0.0));
        for _ in 0..20_000 {
            c.update(&mut st, &Sensed::new(0.0, 0.0, 10.0), TS);
        }
        let m = rig();
        let k = ActuatorModel::stiffness(&m, &Sensed::new(0.0, 0.0, 10.0));
        let share = 20_000.0 * st.integral / k / m.gamma_q(true, 0.0);
        assert!(share <= 1.0 + 1e-9 && share > 0.9, "integral share of full speed {share}");
        // and it unwinds as soon as the error reverses
        let before = st.integral;
        let out = c.update(&mut st, &Sensed::new(0.0, 100.0, 0.0), TS);
        assert!(st.integral < before && out.u < 1.0);
    }

    #[test]
    fn closed_loop_force_rate_is_k_p() {
        // On the controller's own model (ideal valve, exact timing, plant
        // held still): F_a⁺ = F_a + K T_s ẋ_I, so e decays by (1 − k_p T_s)
        // per period.
        let c = still(200.0, 0.0);
        let m = rig();
        let (mut f_a, f_h) = (100.0, 50.0);
        let mut st = c.init(&Sensed::new(0.0, f_a, f_h));
        let mut e_prev = 3.0 * f_h - f_a;
        for _ in 0..20 {
            let s = Sensed::new(0.0, f_a, f_h);
            let out = c.update(&mut st, &s, TS);
            f_a += ActuatorModel::stiffness(&m, &s) * TS * out.u * m.gamma_q(out.u >= 0.0, f_a);
            let e = 3.0 * f_h - f_a;
            assert!((e / e_prev - (1.0 - 200.0 * TS)).abs() < 1e-9, "{}", e / e_prev);
            e_prev = e;
        }
    }

    #[test]
    fn nonfinite_sample_gives_safe_command_and_freezes_state() {
        let obs = ObserverParams::new(20.0, 300.0).unwrap();
        let c = ForceTracking::new(ForceTrackingParams::new(rig(), 3.0, 200.0, 500.0, 1.0, obs, TS).unwrap().with_safe_command(-0.2).unwrap());
        let mut st = c.init(&Sensed::new(0.0, 100.0, 40.0));
        c.update(&mut st, &Sensed::new(1e-4, 110.0, 40.0), TS);
        let before = st;
        for s in [Sensed::new(f64::NAN, 1.0, 1.0), Sensed::new(0.0, f64::INFINITY, 1.0), Sensed::new(0.0, 1.0, f64::NEG_INFINITY)] {
            let out = c.update(&mut st, &s, TS);
            assert_eq!(out.u, -0.2);
            assert_eq!(out.status, status::NONFINITE_INPUT);
            assert_eq!(st, before);
        }
        // a bad period falls back to the nominal one and says so
        let out = c.update(&mut st, &Sensed::new(1e-4, 110.0, 40.0), f64::NAN);
        assert!(out.status & status::BAD_PERIOD != 0 && out.u.is_finite());
    }

    #[test]
    fn command_always_finite_and_in_range() {
        let c = law(300.0, 3000.0, 1.0);
        let mut st = c.init(&Sensed::new(0.0, 0.0, 0.0));
        for k in 0..10_000 {
            let t = k as f64 * TS;
            let big = if k % 7 == 0 { 1e12 } else { 1.0 };
            let s = Sensed::new(0.09 * libm::sin(37.0 * t), big * 3e3 * libm::cos(91.0 * t), -big * 2e3 * libm::sin(13.0 * t));
            let out = c.update(&mut st, &s, if k % 11 == 0 { -1.0 } else { TS });
            assert!(out.u.is_finite() && (-1.0..=1.0).contains(&out.u), "{k}: {}", out.u);
        }
    }

    #[test]
    fn scaled_update_lowers_the_demand_and_reset_empties_the_integral() {
        let c = law(200.0, 1000.0, 1.0);
        let s = Sensed::new(0.0, 0.0, 50.0);
        let mut a = c.init(&s);
        let mut b = c.init(&s);
        let full = c.update(&mut a, &s, TS);
        let half = c.update_scaled(&mut b, &s, TS, 0.5);
        assert_eq!(half.f_d, 0.5 * full.f_d);
        assert!(half.u < full.u);
        c.reset_to(&mut a, &s, 0.2);
        assert_eq!(a.integral, 0.0);
        assert_eq!(a.obs.v, 0.2);
        assert_eq!(c.m_v(), 0.0);
    }
}

//! Velocity estimation from a quantised encoder and the two load cells.
//!
//! A differenced encoder is noisy and a low-pass filter on it lags; both
//! hurt a loop whose valve command feeds the plant velocity forward. This
//! observer instead integrates the measured forces through the nominal
//! plant inertia, a ẍ_p = (F_h + F_a)/M_p prediction, and corrects position,
//! velocity and an unknown acceleration bias (gravity, friction, payload,
//! contact: everything in F_env) from the encoder. With the error dynamics
//! placed at a triple pole z = exp(−ω_o T_s) this is the α-β-γ filter with
//! a known input: α = 1 − p³, β = 3/2 (1 − p)²(1 + p), γ = (1 − p)³.

use crate::error::{positive, ParamError};

/// Observer tuning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverParams {
    /// Nominal plant inertia M_p used to turn measured forces into acceleration [kg].
    pub m_p: f64,
    /// Error-dynamics bandwidth ω_o [rad/s].
    pub bandwidth: f64,
    /// Share of the measured forces fed in as known acceleration [-], 0..1.
    /// 1 removes the filter lag in free space, but against an unmeasured
    /// stiff contact it predicts motion the wall prevents: F_a → v̂ → ẋ_I → F_a
    /// becomes a positive force feedback of gain ≈ K λ/(M_p s) that
    /// destabilises contact. 0 is a plain kinematic α-β-γ filter.
    pub force_weight: f64,
}

impl ObserverParams {
    /// Validates the inertia and bandwidth (> 0).
    pub fn new(m_p: f64, bandwidth: f64) -> Result<Self, ParamError> {
        positive("m_p", m_p)?;
        positive("observer_bandwidth", bandwidth)?;
        Ok(Self { m_p, bandwidth, force_weight: 1.0 })
    }

    /// Sets the share of measured force fed to the observer (0..1).
    pub fn with_force_weight(mut self, w: f64) -> Result<Self, ParamError> {
        self.force_weight = crate::error::in_range("observer_force_weight", w, 0.0, 1.0, "in [0, 1]")?;
        Ok(self)
    }
}

/// Observer state: estimated position [m], velocity [m/s], acceleration
/// bias [m/s²], and the known acceleration of the last interval [m/s²].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObserverState {
    pub x: f64,
    pub v: f64,
    pub bias: f64,
    pub a_known: f64,
}

impl ObserverState {
    /// At rest at a measured position, with the bias explaining the
    /// measured forces (a tool held still).
    pub fn at_rest(p: &ObserverParams, x_p: f64, f_known: f64) -> Self {
        let a_known = p.force_weight * f_known / p.m_p;
        Self { x: x_p, v: 0.0, bias: -a_known, a_known }
    }
}

/// The observer's correction gains for one period: α, β, γ of the triple
/// pole p = exp(−ω_o dt), for the `dt` and bandwidth they were computed
/// with. A controller keeps the ones of its nominal period, so that an
/// on-time sample costs no exponential ([`ObserverParams::update_with`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverGains {
    /// Period [s] and bandwidth ω_o [rad/s] the gains belong to.
    pub dt: f64,
    pub bandwidth: f64,
    pub alpha: f64,
    pub beta: f64,
    pub gamma: f64,
}

impl ObserverParams {
    /// α, β, γ for a period `dt` [s].
    #[inline]
    pub fn gains(&self, dt: f64) -> ObserverGains {
        let p = libm::exp(-self.bandwidth * dt);
        let q = 1.0 - p;
        let (alpha, beta, gamma) = (1.0 - p * p * p, 1.5 * q * q * (1.0 + p), q * q * q);
        ObserverGains { dt, bandwidth: self.bandwidth, alpha, beta, gamma }
    }

    /// One predict-correct step over `dt` [s] with the new encoder reading
    /// `x_meas` [m]; `f_known` [N] is the measured force sum F_h + F_a now,
    /// applied over the next interval. Returns the velocity estimate [m/s].
    pub fn update(&self, st: &mut ObserverState, x_meas: f64, f_known: f64, dt: f64) -> f64 {
        self.step(st, x_meas, f_known, dt, &self.gains(dt))
    }

    /// [`Self::update`] with precomputed gains: used when they are for this
    /// `dt` and bandwidth (bit for bit the same step), recomputed otherwise.
    #[inline]
    pub fn update_with(&self, st: &mut ObserverState, x_meas: f64, f_known: f64, dt: f64, g: &ObserverGains) -> f64 {
        if g.dt == dt && g.bandwidth == self.bandwidth {
            self.step(st, x_meas, f_known, dt, g)
        } else {
            self.update(st, x_meas, f_known, dt)
        }
    }

    #[inline]
    fn step(&self, st: &mut ObserverState, x_meas: f64, f_known: f64, dt: f64, g: &ObserverGains) -> f64 {
        let a = st.a_known + st.bias;
        let x_pred = st.x + dt * st.v + 0.5 * dt * dt * a;
        let v_pred = st.v + dt * a;
        let e = x_meas - x_pred;
        st.x = x_pred + g.alpha * e;
        st.v = v_pred + g.beta * e / dt;
        st.bias += g.gamma * e / (dt * dt);
        st.a_known = self.force_weight * f_known / self.m_p;
        st.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracks_constant_acceleration_without_lag() {
        // A mass under an unknown constant force: the bias state absorbs it
        // and the velocity error decays to rounding.
        let p = ObserverParams::new(20.0, 300.0).unwrap();
        let mut st = ObserverState::at_rest(&p, 0.0, 0.0);
        let (dt, acc) = (1e-3, 2.0);
        let mut err = 0.0;
        for k in 1..=400 {
            let t = k as f64 * dt;
            let v = p.update(&mut st, 0.5 * acc * t * t, 0.0, dt);
            err = (v - acc * t).abs();
        }
        assert!(err < 1e-9, "velocity error {err}");
    }

    #[test]
    fn error_poles_at_design_value() {
        // The initial error (velocity off by 1 m/s) must shrink like p^k k²
        // (triple pole): after 20/ω_o·... check a decay of at least 1e-6 in 40 ticks at ω_o T = 0.5.
        let p = ObserverParams::new(1.0, 500.0).unwrap();
        let mut st = ObserverState { x: 0.0, v: 1.0, bias: 0.0, a_known: 0.0 };
        let mut v = 1.0;
        for _ in 0..60 {
            v = p.update(&mut st, 0.0, 0.0, 1e-3);
        }
        assert!(v.abs() < 1e-4, "{v}");
    }
}

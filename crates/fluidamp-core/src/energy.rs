//! Supply rate, storage functions and the passivity ledger
//! (paper eq. 3-4, 24, 28, 34-36).
//!
//! Along the coupled system (33) with u = v_v/γ1 + u1/γ_q,
//!   dW/dt = P_total + (γ1/γ_q) F_a u1 − F_d v_E,
//! W = ½M_p ẋ_p² + ½M_v ẋ_v² + W_fluid (eq. 34), so
//!   ∫P_total = W(t) − W(0) − D(t),  D(t) = ∫[(γ1/γ_q) F_a u1 − F_d v_E] dτ.
//! The closed loop is passive w.r.t. the amplified supply (eq. 4) iff D
//! stays bounded above (eq. 36).

/// Amplified mechanical supply rate, eq. 3: ((1 + ρ) F_h + F_env) ẋ_p [W].
pub fn supply_rate(rho: f64, f_h: f64, f_env: f64, v_p: f64) -> f64 {
    ((1.0 + rho) * f_h + f_env) * v_p
}

/// Controller power term of eq. 35/36: (γ1/γ_q) F_a u1 − F_d v_E [W].
pub fn controller_rate(gamma_ratio: f64, f_a: f64, u1: f64, f_d: f64, v_e: f64) -> f64 {
    gamma_ratio * f_a * u1 - f_d * v_e
}

/// Total storage of the coupled system, eq. 34 [J].
pub fn total_storage(m_p: f64, v_p: f64, m_v: f64, v_v: f64, w_fluid: f64) -> f64 {
    0.5 * m_p * v_p * v_p + 0.5 * m_v * v_v * v_v + w_fluid
}

/// Running integral of a power with the trapezoidal rule, and its minimum
/// over time: what eq. 4 asks about ∫P_total. Heap-free so a target can run
/// it online as a passivity monitor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PowerIntegral {
    /// ∫ P dτ so far [J].
    pub energy: f64,
    /// min over τ ≤ t of ∫_0^τ P [J].
    pub min_energy: f64,
    last_power: f64,
    started: bool,
}

impl PowerIntegral {
    /// Adds the interval of length `dt` [s] ending at power `p` [W].
    pub fn push(&mut self, p: f64, dt: f64) {
        if self.started {
            self.energy += 0.5 * (self.last_power + p) * dt;
        }
        self.started = true;
        self.last_power = p;
        if self.energy < self.min_energy {
            self.min_energy = self.energy;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn trapezoid_integrates_linear_power_exactly() {
        let mut i = PowerIntegral::default();
        for k in 0..=100 {
            i.push(-1.0 + 0.02 * k as f64, 0.01); // P(t) = -1 + 2t on [0, 1]
        }
        assert_relative_eq!(i.energy, 0.0, epsilon = 1e-12);
        assert_relative_eq!(i.min_energy, -0.25, epsilon = 1e-12); // min of t² − t at t = ½
    }

    #[test]
    fn supply_rate_scales_only_the_human_port() {
        assert_eq!(supply_rate(3.0, 10.0, 0.0, 2.0), 80.0);
        assert_eq!(supply_rate(3.0, 0.0, 10.0, 2.0), 20.0);
    }
}

//! `valve.kind = "laminar"`: the 4-way valve with laminar lands, q_i =
//! g_i·Δp_i/√p_ref with p_ref = (p_s − p_t)/2, the flow of the turbulent
//! valve (four_way.rs) at half the supply drop across each land; an ideal
//! spool (the opening is the command).

use super::four_way::ports;
use super::{Pressures, Valve, ValveParams};

/// A critically lapped 4-way valve whose lands pass flow in proportion to
/// their pressure drop [SI].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Laminar {
    /// Flow gain per land at full opening at Δp = p_ref [m³/(s·√Pa)].
    pub k_v: f64,
}

impl Laminar {
    /// The conductance per unit opening, k_v/√p_ref [m³/(s·Pa)].
    #[inline(always)]
    fn per_pa(&self, p: &Pressures) -> f64 {
        self.k_v / (0.5 * (p.p_s - p.p_t)).sqrt()
    }
}

impl Valve for Laminar {
    const N: usize = 0;

    fn from_params(p: &ValveParams) -> Self {
        Self { k_v: p.k_v }
    }

    fn init(&self, _xv: &mut [f64]) {}

    #[inline(always)]
    fn opening(&self, _xv: &[f64], u: f64) -> f64 {
        u
    }

    #[inline(always)]
    fn derivatives(&self, _xv: &[f64], _u: f64, _d: &mut [f64]) {}

    #[inline(always)]
    fn flows_weighted(&self, s: f64, p: &Pressures, w1: f64, w2: f64) -> (f64, f64) {
        let (g1, dp1, g2, dp2) = ports(self.per_pa(p), s, p);
        (w1 * g1 * dp1, w2 * g2 * dp2)
    }

    /// ∂ṗ_i/∂p_i = −(β/V_i)·k_v|s|/√p_ref, everywhere.
    fn max_stable_step(&self, beta_over_v: f64, s: f64, u: f64, p: &Pressures, extra_rate: f64) -> f64 {
        let lambda = beta_over_v * self.per_pa(p) * s.abs().max(u.abs()).min(1.0) + extra_rate;
        if lambda > 0.0 { 2.0 / lambda } else { f64::INFINITY }
    }
}

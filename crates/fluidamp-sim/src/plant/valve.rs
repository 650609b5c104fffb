//! Servo-valve models: turbulent orifice flow and second-order spool.

/// Turbulent orifice flow q = k·sgn(Δp)·√|Δp| [m³/s], exact for
/// |Δp| ≥ `dp_reg` [Pa]; below it a cubic x(5 − x²)/4 in x = Δp/dp_reg
/// that joins the square-root law with the same value and slope (C¹) and
/// has a finite slope 1.25 k/√dp_reg at Δp = 0, as a real orifice that
/// turns laminar there. One square root on the usual path: the orifice is
/// on the critical path of every derivative evaluation (docs/numerics.md).
/// It is `k` times [`orifice_root`].
#[inline(always)]
pub fn orifice(k: f64, dp: f64, dp_reg: f64) -> f64 {
    k * orifice_root(dp, dp_reg)
}

/// The orifice law per unit gain, q/k: sgn(Δp)·√|Δp| for |Δp| ≥ `dp_reg`,
/// √dp_reg · x(5 − x²)/4 with x = Δp/dp_reg below. Branches on the sign
/// instead of a copysign after the root, so that on the usual path (a
/// port with more than `dp_reg` across it, the branch predicted) only the
/// square root lies between Δp and the flow.
#[inline(always)]
pub fn orifice_root(dp: f64, dp_reg: f64) -> f64 {
    if dp >= dp_reg {
        dp.sqrt()
    } else if dp <= -dp_reg {
        -(-dp).sqrt()
    } else {
        let x = dp / dp_reg;
        dp_reg.sqrt() * x * (5.0 - x * x) * 0.25
    }
}

/// The two ports of a matched, symmetric, critically lapped 4-way valve at
/// spool opening `s`: (g1, Δp1, g2, Δp2) such that the flows into the cap
/// and rod chambers are q_i = g_i · [`orifice_root`](Δp_i).
#[inline(always)]
pub fn ports(k_v: f64, s: f64, p1: f64, p2: f64, p_s: f64, p_t: f64) -> (f64, f64, f64, f64) {
    if s >= 0.0 {
        let k = k_v * s;
        (k, p_s - p1, -k, p2 - p_t)
    } else {
        let k = -k_v * s;
        (-k, p1 - p_t, k, p_s - p2)
    }
}

/// Flows into the cap (q1) and rod (q2) chambers of a matched, symmetric,
/// critically lapped 4-way valve at spool opening `s` ∈ [−1, 1] [m³/s].
/// s > 0 connects supply→cap and rod→tank; s < 0 the other way round.
#[inline(always)]
pub fn four_way(k_v: f64, s: f64, p1: f64, p2: f64, p_s: f64, p_t: f64, dp_reg: f64) -> (f64, f64) {
    let (g1, dp1, g2, dp2) = ports(k_v, s, p1, p2, p_s, p_t);
    (g1 * orifice_root(dp1, dp_reg), g2 * orifice_root(dp2, dp_reg))
}

/// Second-order spool: s̈ = ω²(u − s) − 2ζω ṡ, position limited to ±1 by
/// the sleeve (the command is already within ±1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spool {
    /// Natural frequency ω [rad/s]; `None` is an ideal spool (s = u).
    pub omega: Option<f64>,
    /// Damping ratio ζ [-].
    pub zeta: f64,
}

impl Spool {
    /// A spool of bandwidth `hz` [Hz] (ω = 2π·hz; 0 = ideal) and damping `zeta`,
    /// as the scenario files give it.
    pub fn from_hz(hz: f64, zeta: f64) -> Self {
        Self { omega: (hz > 0.0).then_some(2.0 * core::f64::consts::PI * hz), zeta }
    }

    /// (ṡ, s̈) for spool position `s`, velocity `sd`, command `u`.
    #[inline(always)]
    pub fn derivatives(&self, s: f64, sd: f64, u: f64) -> (f64, f64) {
        match self.omega {
            Some(w) => (sd, w * w * (u - s) - 2.0 * self.zeta * w * sd),
            None => (0.0, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orifice_is_sqrt_law_away_from_zero_and_odd() {
        let (k, reg) = (8.9e-8, 1e3);
        for &dp in &[1e5, 2e6, 6.8e6] {
            let q = orifice(k, dp, reg);
            assert!((q / (k * dp.sqrt()) - 1.0).abs() < 1e-4);
            assert_eq!(orifice(k, -dp, reg), -q);
        }
        assert_eq!(orifice(k, 0.0, reg), 0.0);
    }

    #[test]
    fn orifice_regularisation_is_c1_and_monotone() {
        let (k, reg) = (8.9e-8, 1e3);
        // value and slope meet at the joint
        let below = orifice(k, reg * (1.0 - 1e-9), reg);
        let above = orifice(k, reg, reg);
        assert!((below / above - 1.0).abs() < 1e-8);
        let slope = |dp: f64| (orifice(k, dp + 1e-3, reg) - orifice(k, dp - 1e-3, reg)) / 2e-3;
        let exact = 0.5 * k / reg.sqrt();
        assert!((slope(reg - 0.01) / exact - 1.0).abs() < 1e-4);
        assert!((slope(reg + 0.01) / exact - 1.0).abs() < 1e-4);
        assert!((slope(0.0) / (1.25 * k / reg.sqrt()) - 1.0).abs() < 1e-6);
        let mut last = f64::NEG_INFINITY;
        for i in -300..=300 {
            let q = orifice(k, i as f64 * 10.0, reg);
            assert!(q > last);
            last = q;
        }
    }

    #[test]
    fn valve_signs() {
        // Opening positively feeds the cap and drains the rod side.
        let (q1, q2) = four_way(8.9e-8, 0.5, 3e6, 3e6, 6.9e6, 0.0, 1e3);
        assert!(q1 > 0.0 && q2 < 0.0);
        let (q1, q2) = four_way(8.9e-8, -0.5, 3e6, 3e6, 6.9e6, 0.0, 1e3);
        assert!(q1 < 0.0 && q2 > 0.0);
        assert_eq!(four_way(8.9e-8, 0.0, 3e6, 3e6, 6.9e6, 0.0, 1e3), (0.0, 0.0));
    }
}

/// The longest step [s] an explicit integrator can take against the
/// stiffest pressure mode of a 4-way valve's chambers: ∂ṗ_i/∂p_i =
/// −(β/V_i)·k_v|s|·d root/dΔp, with the orifice slope 1/(2√Δp), or
/// 1.25/√dp_reg in its laminar band (`orifice_root`). The bound takes the
/// largest β/V_i (`beta_over_v`), the spool opening or the command if larger
/// (+10 % for the spool's overshoot), and the slope at a quarter of the
/// smallest pressure drop across any of the four lands, so that the
/// pressure may close a good part of that gap during the step; `extra_rate`
/// [1/s] adds any other rate of the same chambers (leakage). h ≤ 2/λ
/// (RK4's real-axis limit is 2.79).
#[allow(clippy::too_many_arguments)]
pub fn port_stable_step(beta_over_v: f64, k_v: f64, spool: f64, u: f64, p1: f64, p2: f64, p_s: f64, p_t: f64, dp_reg: f64, extra_rate: f64) -> f64 {
    let s = (1.1 * spool.abs().max(u.abs())).min(1.0);
    let dp = 0.25 * (p_s - p1).min(p1 - p_t).min(p_s - p2).min(p2 - p_t);
    let slope = if dp > dp_reg { 0.5 / dp.sqrt() } else { 1.25 / dp_reg.sqrt() };
    let lambda = beta_over_v * k_v * s * slope + extra_rate;
    if lambda > 0.0 { 2.0 / lambda } else { f64::INFINITY }
}

//! The reference rig's servo valve: a matched, symmetric, critically lapped
//! 4-way valve with turbulent orifices ([`orifice_root`], laminar below
//! `dp_reg`) and a second-order or ideal spool ([`Spool`]). `valve.kind =
//! "four_way"`, the default.

use super::{orifice_root, Pressures, Spool, Valve, ValveParams};

/// Critically lapped matched 4-way valve [SI].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FourWay {
    /// Flow gain per land at full opening [m³/(s·√Pa)].
    pub k_v: f64,
    /// Pressure drop below which orifice flow turns laminar [Pa].
    pub dp_reg: f64,
    /// Spool dynamics.
    pub spool: Spool,
}

impl Valve for FourWay {
    // spool position, spool velocity (both stay 0 with an ideal spool)
    const N: usize = 2;

    fn from_params(p: &ValveParams) -> Self {
        Self { k_v: p.k_v, dp_reg: p.dp_reg, spool: p.spool }
    }

    fn init(&self, xv: &mut [f64]) {
        xv[0] = 0.0;
        xv[1] = 0.0;
    }

    /// The spool position, limited to ±1 by the sleeve (ideal spool: the command).
    #[inline(always)]
    fn opening(&self, xv: &[f64], u: f64) -> f64 {
        match self.spool.omega {
            Some(_) => xv[0].clamp(-1.0, 1.0),
            None => u,
        }
    }

    #[inline(always)]
    fn derivatives(&self, xv: &[f64], u: f64, d: &mut [f64]) {
        let (ds, dsd) = self.spool.derivatives(xv[0], xv[1], u);
        d[0] = ds;
        d[1] = dsd;
    }

    /// q_i = g_i·root(Δp_i) ([`ports`]) as (w_i g_i)·root(Δp_i): the
    /// weight meets the conductance before the root is ready.
    #[inline(always)]
    fn flows_weighted(&self, s: f64, p: &Pressures, w1: f64, w2: f64) -> (f64, f64) {
        let (g1, dp1, g2, dp2) = ports(self.k_v, s, p);
        ((w1 * g1) * orifice_root(dp1, self.dp_reg), (w2 * g2) * orifice_root(dp2, self.dp_reg))
    }

    /// ∂ṗ_i/∂p_i = −(β/V_i)·k_v|s|·d root/dΔp, with the orifice slope
    /// 1/(2√Δp), or 1.25/√dp_reg in its laminar band ([`orifice_root`]).
    /// The bound takes the opening or the command if larger (+10 % for the
    /// spool's overshoot), and the slope at a quarter of the smallest
    /// pressure drop across any of the four lands, so that the pressure may
    /// close a good part of that gap during the step.
    fn max_stable_step(&self, beta_over_v: f64, s: f64, u: f64, p: &Pressures, extra_rate: f64) -> f64 {
        let s = (1.1 * s.abs().max(u.abs())).min(1.0);
        let dp = 0.25 * (p.p_s - p.p1).min(p.p1 - p.p_t).min(p.p_s - p.p2).min(p.p2 - p.p_t);
        let slope = if dp > self.dp_reg { 0.5 / dp.sqrt() } else { 1.25 / self.dp_reg.sqrt() };
        let lambda = beta_over_v * self.k_v * s * slope + extra_rate;
        let pressure = if lambda > 0.0 { 2.0 / lambda } else { f64::INFINITY };
        pressure.min(self.spool.max_step())
    }
}

/// The two ports at spool opening `s`: (g1, Δp1, g2, Δp2) such that the
/// flows into the cap and rod chambers are q_i = g_i · [`orifice_root`](Δp_i).
/// s > 0 connects supply→cap and rod→tank; s < 0 the other way round.
#[inline(always)]
pub fn ports(k_v: f64, s: f64, p: &Pressures) -> (f64, f64, f64, f64) {
    if s >= 0.0 {
        let k = k_v * s;
        (k, p.p_s - p.p1, -k, p.p2 - p.p_t)
    } else {
        let k = -k_v * s;
        (-k, p.p1 - p.p_t, k, p.p_s - p.p2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valve() -> FourWay {
        FourWay { k_v: 8.9e-8, dp_reg: 1e3, spool: Spool::from_hz(0.0, 0.7) }
    }

    #[test]
    fn valve_signs() {
        // Opening positively feeds the cap and drains the rod side.
        let p = Pressures { p1: 3e6, p2: 3e6, p_s: 6.9e6, p_t: 0.0 };
        let (q1, q2) = valve().flows(0.5, &p);
        assert!(q1 > 0.0 && q2 < 0.0);
        let (q1, q2) = valve().flows(-0.5, &p);
        assert!(q1 < 0.0 && q2 > 0.0);
        assert_eq!(valve().flows(0.0, &p), (0.0, 0.0));
    }

    #[test]
    fn flows_are_the_orifice_law_through_the_open_lands() {
        let v = valve();
        let p = Pressures { p1: 2e6, p2: 4e6, p_s: 6.9e6, p_t: 1e5 };
        let (q1, q2) = v.flows(0.3, &p);
        assert_eq!(q1, v.k_v * 0.3 * orifice_root(p.p_s - p.p1, v.dp_reg));
        assert_eq!(q2, -v.k_v * 0.3 * orifice_root(p.p2 - p.p_t, v.dp_reg));
        // Weights multiply the flows (to rounding).
        let (w1, w2) = v.flows_weighted(0.3, &p, 7.0, -3.0);
        assert!((w1 / (7.0 * q1) - 1.0).abs() < 1e-15 && (w2 / (-3.0 * q2) - 1.0).abs() < 1e-15);
    }
}

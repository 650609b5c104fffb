//! Hydraulic actuator as an ideal kinematic actuator plus a fluid spring
//! (paper eq. 5-10 and 24-27).
//!
//! The cylinder has cap area `a1` and rod-side area `a2`; `x_i` is where the
//! piston would be if the oil were incompressible, `x_p` where it is, and
//! the compression `delta = x_i - x_p` (eq. 5) stores the actuator force
//! `f_a = K(x_i) delta` (eq. 8).

use crate::actuator::{ActuatorModel, Gains, Sensed};
use crate::error::{non_negative, positive, ParamError};

/// Parameters of a valve-controlled hydraulic cylinder as the controller
/// sees it. Construct with [`HydraulicModel::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HydraulicModel {
    /// Cap-side piston area A1 [m²].
    pub a1: f64,
    /// Rod-side annulus area A2 [m²].
    pub a2: f64,
    /// Effective cap-chamber length at x = 0, dead volume included, L10 = V10/A1 [m].
    pub l10: f64,
    /// Effective rod-chamber length at x = 0, dead volume included, L20 = V20/A2 [m].
    pub l20: f64,
    /// Effective bulk modulus β [Pa].
    pub beta: f64,
    /// Supply pressure P_s [Pa].
    pub p_s: f64,
    /// Tank pressure P_t [Pa] (the paper takes 0).
    pub p_t: f64,
    /// Valve flow gain per land at full opening, Q = k_v u √Δp [m³/(s·√Pa)]
    /// (the paper's area gradient `w` with the orifice coefficient folded in).
    pub k_v: f64,
}

impl HydraulicModel {
    /// Validates every field (areas, lengths, bulk modulus, valve gain > 0;
    /// supply above tank).
    #[allow(clippy::too_many_arguments)]
    pub fn new(a1: f64, a2: f64, l10: f64, l20: f64, beta: f64, p_s: f64, p_t: f64, k_v: f64) -> Result<Self, ParamError> {
        positive("a1", a1)?;
        positive("a2", a2)?;
        positive("l10", l10)?;
        positive("l20", l20)?;
        positive("beta", beta)?;
        positive("p_s", p_s)?;
        non_negative("p_t", p_t)?;
        positive("k_v", k_v)?;
        if p_t >= p_s {
            return Err(ParamError { field: "p_t", requirement: "below the supply pressure p_s", value: p_t });
        }
        Ok(Self { a1, a2, l10, l20, beta, p_s, p_t, k_v })
    }

    /// Area ratio r = A1/A2.
    pub fn r(&self) -> f64 {
        self.a1 / self.a2
    }

    /// Position-dependent fluid-spring stiffness, eq. 7:
    /// K(x_I) = β (A1/(L10 + x_I) + A2/(L20 − x_I)) [N/m].
    pub fn stiffness(&self, x_i: f64) -> f64 {
        let (c1, c2) = self.chamber_lengths(x_i);
        self.beta * (self.a1 / c1 + self.a2 / c2)
    }

    /// ∂K/∂x_I [N/m²], used by γ1 (eq. 27).
    pub fn dstiffness_dx(&self, x_i: f64) -> f64 {
        let (c1, c2) = self.chamber_lengths(x_i);
        self.beta * (-self.a1 / (c1 * c1) + self.a2 / (c2 * c2))
    }

    /// Chamber lengths L10 + x, L20 − x, kept at least 1 % of their nominal
    /// value so that a wild sample cannot divide by zero.
    fn chamber_lengths(&self, x: f64) -> (f64, f64) {
        let c1 = (self.l10 + x).max(0.01 * self.l10);
        let c2 = (self.l20 - x).max(0.01 * self.l20);
        (c1, c2)
    }

    /// Ideal actuator position x_I that explains a measured force at a
    /// measured position: solves f_a = K(x_I)(x_I − x_p) (eq. 5, 8).
    ///
    /// With chamber lengths A = L10 + x_p, B = L20 − x_p and δ = x_I − x_p,
    /// eq. 7 times (A + δ)(B − δ) turns it into a quadratic,
    ///   [β(A2 − A1) + f] δ² + [β(A1 B + A2 A) − f(B − A)] δ − f A B = 0,
    /// whose small root, in the cancellation-free form
    /// δ = 2fAB / (q_b + sgn(q_b)·√(q_b² + 4 q_a f A B)), costs one square
    /// root and one division (once per controller update, in `gains`).
    /// Where the chambers would come within 1 % of vanishing (a wild
    /// sample), the floored stiffness of [`Self::stiffness`] applies and
    /// Newton's method from δ = f/K(x_p) solves that instead.
    #[inline]
    pub fn x_i_from(&self, f_a: f64, x_p: f64) -> f64 {
        let (a, b) = (self.l10 + x_p, self.l20 - x_p);
        let qa = self.beta * (self.a2 - self.a1) + f_a;
        let qb = self.beta * (self.a1 * b + self.a2 * a) - f_a * (b - a);
        let fab = f_a * a * b;
        let disc = qb * qb + 4.0 * qa * fab;
        let den = qb + libm::copysign(libm::sqrt(disc), qb);
        let delta = if den != 0.0 { 2.0 * fab / den } else { 0.0 };
        let (lo1, lo2) = (0.01 * self.l10, 0.01 * self.l20);
        if disc >= 0.0 && delta.is_finite() && a >= lo1 && b >= lo2 && a + delta >= lo1 && b - delta >= lo2 {
            return x_p + delta;
        }
        self.x_i_newton(f_a, x_p)
    }

    /// Newton's method on f_a = K(x_I)(x_I − x_p) with the floored chamber
    /// lengths, from x_I = x_p + f_a/K(x_p): the fallback of [`Self::x_i_from`].
    fn x_i_newton(&self, f_a: f64, x_p: f64) -> f64 {
        let mut x_i = x_p + f_a / self.stiffness(x_p);
        for _ in 0..3 {
            let k = self.stiffness(x_i);
            let g = k * (x_i - x_p) - f_a;
            let dg = k + self.dstiffness_dx(x_i) * (x_i - x_p);
            x_i -= g / dg;
        }
        x_i
    }

    /// Loaded velocity gain γ_q(sgn u, F_a), eq. 10, generalised to a tank
    /// pressure P_t: the steady piston speed per unit command of a matched,
    /// critically lapped 4-way valve. Derivation: Q1 = A1 v = k_v u √(P_s − p1),
    /// Q2 = A2 v = k_v u √(p2 − P_t) and F_a = p1 A1 − p2 A2 give
    /// v = k_v u √((A1 P_s − A2 P_t − F_a)/(A1³ + A2³)) for u ≥ 0, which is the
    /// paper's (w/A1)(r³/(r³+1))^½ (P_s − F_a/A1)^½ when P_t = 0; the u < 0
    /// branch follows the same way. [m/s per unit u]. The argument is floored
    /// at 1 % of the unloaded value so that a stalled actuator still has a
    /// finite, positive gain (the command then saturates instead of dividing
    /// by zero).
    pub fn gamma_q(&self, u_nonneg: bool, f_a: f64) -> f64 {
        let a1 = self.a1;
        let a2 = self.a2;
        let den = a1 * a1 * a1 + a2 * a2 * a2;
        let (load, unloaded) = if u_nonneg {
            (a1 * self.p_s - a2 * self.p_t - f_a, a1 * self.p_s - a2 * self.p_t)
        } else {
            (a2 * self.p_s - a1 * self.p_t + f_a, a2 * self.p_s - a1 * self.p_t)
        };
        let arg = load.max(0.01 * unloaded.abs());
        self.k_v * libm::sqrt(arg / den)
    }

    /// γ1 = [1 + Δ/(2K) ∂K/∂x_I] γ_q, eq. 27: the valve-port gain of the fluid
    /// spring's power balance dW/dt = F_a(γ1 u − v_p).
    pub fn gamma_1(&self, u_nonneg: bool, f_a: f64, x_p: f64) -> f64 {
        let x_i = self.x_i_from(f_a, x_p);
        // K and ∂K/∂x_I from shared reciprocals of the chamber lengths.
        let (c1, c2) = self.chamber_lengths(x_i);
        let (r1, r2) = (1.0 / c1, 1.0 / c2);
        let k = self.beta * (self.a1 * r1 + self.a2 * r2);
        let dk = self.beta * (self.a2 * r2 * r2 - self.a1 * r1 * r1);
        let delta = x_i - x_p;
        (1.0 + delta / (2.0 * k) * dk) * self.gamma_q(u_nonneg, f_a)
    }

    /// Fluid-spring storage W_hyd = ½ K(x_I) Δ², eq. 24 [J].
    pub fn storage(&self, f_a: f64, x_p: f64) -> f64 {
        let x_i = self.x_i_from(f_a, x_p);
        0.5 * self.stiffness(x_i) * (x_i - x_p) * (x_i - x_p)
    }
}

impl ActuatorModel for HydraulicModel {
    fn stiffness(&self, s: &Sensed) -> f64 {
        HydraulicModel::stiffness(self, self.x_i_from(s.f_a, s.x_p))
    }
    fn gamma_q(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        HydraulicModel::gamma_q(self, u_nonneg, s.f_a)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        HydraulicModel::gamma_1(self, u_nonneg, s.f_a, s.x_p)
    }
    fn storage(&self, s: &Sensed) -> f64 {
        HydraulicModel::storage(self, s.f_a, s.x_p)
    }
    /// The gains from one solve of x_I. K is [`Self::stiffness`]'s, bit for
    /// bit; γ1/γ_q = 1 + Δ/(2K) ∂K/∂x_I (eq. 27) is taken over the common
    /// denominator of K and ∂K/∂x_I, with chamber lengths c1 = L10 + x_I,
    /// c2 = L20 − x_I:
    ///   γ1/γ_q = 1 + Δ (A2 c1² − A1 c2²) / (2 c1 c2 (A1 c2 + A2 c1)),
    /// so that it and its reciprocal each cost one division straight from
    /// the chamber lengths (equal to [`Self::gamma_1`] up to rounding).
    #[inline]
    fn gains(&self, s: &Sensed) -> Gains {
        let x_i = self.x_i_from(s.f_a, s.x_p);
        let gamma_q_pos = HydraulicModel::gamma_q(self, true, s.f_a);
        let gamma_q_neg = HydraulicModel::gamma_q(self, false, s.f_a);
        let (c1, c2) = self.chamber_lengths(x_i);
        let k = self.beta * (self.a1 / c1 + self.a2 / c2);
        let n = (x_i - s.x_p) * (self.a2 * c1 * c1 - self.a1 * c2 * c2);
        let m = 2.0 * c1 * c2 * (self.a1 * c2 + self.a2 * c1);
        Gains { k, gamma_q_pos, gamma_q_neg, gamma_1_pos: (m + n) / m * gamma_q_pos, gamma_q_over_1_pos: m / (m + n) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn rig() -> HydraulicModel {
        HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1.0e9, 6.895e6, 0.0, 8.9e-8).unwrap()
    }

    #[test]
    fn stiffness_mid_stroke_matches_hand_value() {
        // β (A1 + A2)/L at mid stroke = 1e9 · 8.69e-4 / 0.12 = 7.242e6 N/m (docs/reference_rig.md: ≈ 7.2 MN/m).
        assert_relative_eq!(rig().stiffness(0.0), 1.0e9 * (4.91e-4 + 3.78e-4) / 0.12, max_relative = 1e-12);
    }

    #[test]
    fn dk_dx_matches_finite_difference() {
        let m = rig();
        for &x in &[-0.08, -0.02, 0.0, 0.05, 0.09] {
            let h = 1e-6;
            let fd = (m.stiffness(x + h) - m.stiffness(x - h)) / (2.0 * h);
            assert_relative_eq!(m.dstiffness_dx(x), fd, max_relative = 1e-6);
        }
    }

    #[test]
    fn x_i_recovers_force() {
        let m = rig();
        for &(f, x) in &[(2000.0, 0.03), (-1500.0, -0.07), (0.0, 0.01), (3300.0, 0.095)] {
            let x_i = m.x_i_from(f, x);
            assert_relative_eq!(m.stiffness(x_i) * (x_i - x), f, epsilon = 1e-9, max_relative = 1e-12);
        }
    }

    #[test]
    fn closed_form_x_i_matches_newton() {
        // The quadratic's root and Newton's iteration agree to rounding
        // over the stroke and well past stall in both directions.
        let m = rig();
        for i in 0..=40 {
            let x = -0.1 + 0.2 * i as f64 / 40.0;
            for j in 0..=40 {
                let f = -2e4 + 4e4 * j as f64 / 40.0;
                let (q, n) = (m.x_i_from(f, x), m.x_i_newton(f, x));
                assert!((q - n).abs() <= 1e-15 * (1.0 + x.abs()), "x={x} f={f}: {q} vs {n}");
            }
        }
        // Zero force: no compression, exactly.
        assert_eq!(m.x_i_from(0.0, 0.03), 0.03);
    }

    #[test]
    fn gamma_q_reduces_to_paper_eq10_with_zero_tank() {
        let m = rig();
        let r: f64 = m.r();
        let f = 800.0;
        let paper_pos = m.k_v / m.a1 * libm::sqrt(r.powi(3) / (r.powi(3) + 1.0)) * libm::sqrt(m.p_s - f / m.a1);
        let paper_neg = m.k_v / m.a1 * libm::sqrt(r.powi(2) / (r.powi(3) + 1.0)) * libm::sqrt(m.p_s + r * f / m.a1);
        assert_relative_eq!(m.gamma_q(true, f), paper_pos, max_relative = 1e-12);
        assert_relative_eq!(m.gamma_q(false, f), paper_neg, max_relative = 1e-12);
    }

    #[test]
    fn gamma_q_falls_with_opposing_load() {
        let m = rig();
        // Pushing against a load (F_a > 0) slows extension and speeds retraction.
        assert!(m.gamma_q(true, 1000.0) < m.gamma_q(true, 0.0));
        assert!(m.gamma_q(false, 1000.0) > m.gamma_q(false, 0.0));
        // Beyond stall the gain stays finite and positive.
        assert!(m.gamma_q(true, 1e9) > 0.0);
    }

    #[test]
    fn gains_are_the_methods_one_by_one() {
        // K bit for bit; γ1 and γ_q/γ1 (a different but equivalent formula)
        // to rounding, over the stroke and well past stall.
        let m = rig();
        for i in 0..=40 {
            let x_p = -0.1 + 0.2 * i as f64 / 40.0;
            for j in 0..=40 {
                let s = Sensed::new(x_p, -2e4 + 4e4 * j as f64 / 40.0, 0.0);
                let g = ActuatorModel::gains(&m, &s);
                assert_eq!(g.k, ActuatorModel::stiffness(&m, &s));
                assert_eq!(g.gamma_q_pos, ActuatorModel::gamma_q(&m, true, &s));
                assert_eq!(g.gamma_q_neg, ActuatorModel::gamma_q(&m, false, &s));
                let g1 = ActuatorModel::gamma_1(&m, true, &s);
                assert_relative_eq!(g.gamma_1_pos, g1, max_relative = 1e-14);
                assert_relative_eq!(g.gamma_q_over_1_pos, g.gamma_q_pos / g1, max_relative = 1e-14);
            }
        }
    }

    #[test]
    fn gamma_1_is_gamma_q_at_zero_compression() {
        let m = rig();
        assert_relative_eq!(m.gamma_1(true, 0.0, 0.02), m.gamma_q(true, 0.0), max_relative = 1e-12);
    }

    #[test]
    fn storage_derivative_is_eq25() {
        // d/dt ½KΔ² along ẋ_I, ẋ_p equals eq. 25; check by finite differences.
        let m = rig();
        let (x_i0, x_p0, vi, vp, dt) = (0.0302, 0.03, 0.1, 0.05, 1e-7);
        let w = |xi: f64, xp: f64| 0.5 * m.stiffness(xi) * (xi - xp) * (xi - xp);
        let fd = (w(x_i0 + vi * dt, x_p0 + vp * dt) - w(x_i0 - vi * dt, x_p0 - vp * dt)) / (2.0 * dt);
        let d = x_i0 - x_p0;
        let f_a = m.stiffness(x_i0) * d;
        let eq25 = f_a * (vi - vp) + 0.5 * m.dstiffness_dx(x_i0) * d * d * vi;
        assert_relative_eq!(fd, eq25, max_relative = 1e-5);
    }
}

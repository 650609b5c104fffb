//! Pneumatic actuator as an ideal kinematic actuator plus an air spring
//! (paper eq. 11-23 and 28-31), and the ISO 6358 valve flow it is fed by.
//!
//! The controller's model is isothermal at the air temperature T. From the
//! measured absolute chamber pressures p1, p2 and position x_p it recovers
//! the air masses m_i = p_i V_i/(R T), V1 = A1(L10 + x_p), V2 = A2(L20 − x_p),
//! and from the masses alone the ideal actuator position x_I(m) and the
//! spring stiffness K(m) (eq. 12, 16, 19): the masses play the part x_I
//! plays in the hydraulic model ("substitute m for x_I", docs/theory.md §7).
//! The valve moves air, not volume: ṁ = γ_m(sgn u, p) u (the paper's γ_q,
//! eq. 23), and the ideal actuator then moves at ẋ_I = (∂x_I/∂m)·ṁ = γ_I u
//! (eq. 22). [`ActuatorModel::gamma_q`] returns γ_I, the speed gain, so the
//! same controller serves both fluids.

use crate::actuator::{ActuatorModel, Sensed};
use crate::error::{in_range, positive, ParamError};

/// Specific gas constant of dry air R [J/(kg·K)].
pub const R_AIR: f64 = 287.05;
/// ISO 8778 reference atmosphere (ANR) density ρ0 [kg/m³] and temperature T0 [K]:
/// the conditions a sonic conductance C is quoted at (ISO 6358).
pub const RHO_ANR: f64 = 1.185;
pub const T_ANR: f64 = 293.15;

/// Share of its choked flow a port is credited with in the controller's
/// model when the pressures across it are (nearly) equal: a stalled
/// actuator keeps a finite, positive gain, so the command saturates instead
/// of dividing by zero (the hydraulic model floors its gain the same way).
const PHI_FLOOR: f64 = 0.01;

/// One ISO 6358 flow path: sonic conductance C at full opening and critical
/// pressure ratio b. Mass flow from p_up (temperature T_up) to p_dn:
///   ṁ = C p_up ρ0 √(T0/T_up)                       for p_dn/p_up ≤ b (choked),
///   ṁ = C p_up ρ0 √(T0/T_up) √(1 − ((r − b)/(1 − b))²)  for b < r = p_dn/p_up < 1.
/// The subsonic law has an infinite slope at r = 1, which a real valve does
/// not (the flow turns laminar) and an explicit integrator cannot step
/// through; above `laminar_ratio` the flow is taken linear in the pressure
/// difference, continuous with the ISO law at `laminar_ratio` and zero at r = 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iso6358 {
    /// Sonic conductance at full opening C [m³/(s·Pa)].
    pub c: f64,
    /// Critical pressure ratio b [-], 0 ≤ b < 1.
    pub b: f64,
    /// Pressure ratio above which the flow is linear in Δp [-], b < r_lam < 1.
    pub laminar_ratio: f64,
}

impl Iso6358 {
    /// Validates C > 0, 0 ≤ b < 1, b < laminar_ratio < 1.
    pub fn new(c: f64, b: f64, laminar_ratio: f64) -> Result<Self, ParamError> {
        positive("c", c)?;
        in_range("b", b, 0.0, 0.99, "in [0, 0.99]")?;
        if !(laminar_ratio.is_finite() && laminar_ratio > b && laminar_ratio < 1.0) {
            return Err(ParamError { field: "laminar_ratio", requirement: "above b and below 1", value: laminar_ratio });
        }
        Ok(Self { c, b, laminar_ratio })
    }

    /// The subsonic ISO 6358 factor √(1 − ((r − b)/(1 − b))²).
    #[inline]
    fn subsonic(&self, r: f64) -> f64 {
        let z = (r - self.b) / (1.0 - self.b);
        libm::sqrt((1.0 - z * z).max(0.0))
    }

    /// Flow relative to the choked flow at pressure ratio r = p_dn/p_up [-]:
    /// 1 up to b, the ISO ellipse to `laminar_ratio`, then linear to 0 at r = 1.
    #[inline]
    pub fn flow_function(&self, r: f64) -> f64 {
        if r <= self.b {
            1.0
        } else if r >= 1.0 {
            0.0
        } else if r <= self.laminar_ratio {
            self.subsonic(r)
        } else {
            self.subsonic(self.laminar_ratio) * (1.0 - r) / (1.0 - self.laminar_ratio)
        }
    }

    /// Mass flow from `p_up` [Pa abs] at `t_up` [K] to `p_dn` [Pa abs]
    /// through `opening`·C (opening ≥ 0, 1 = full) [kg/s]; 0 unless p_up > p_dn.
    #[inline]
    pub fn mass_flow(&self, opening: f64, p_up: f64, t_up: f64, p_dn: f64) -> f64 {
        if !(p_up > p_dn) || !(opening > 0.0) {
            return 0.0;
        }
        let r = (p_dn / p_up).max(0.0);
        opening * self.c * p_up * RHO_ANR * libm::sqrt(T_ANR / t_up) * self.flow_function(r)
    }

    /// Signed mass flow from side a to side b [kg/s]; negative when air
    /// runs from b to a (then at b's temperature).
    #[inline]
    pub fn port_flow(&self, opening: f64, p_a: f64, t_a: f64, p_b: f64, t_b: f64) -> f64 {
        if p_a >= p_b {
            self.mass_flow(opening, p_a, t_a, p_b)
        } else {
            -self.mass_flow(opening, p_b, t_b, p_a)
        }
    }
}

/// Parameters of a valve-controlled pneumatic cylinder as the controller
/// sees it (isothermal). Pressures absolute. Construct with [`PneumaticModel::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PneumaticModel {
    /// Cap-side piston area A1 [m²].
    pub a1: f64,
    /// Rod-side annulus area A2 [m²].
    pub a2: f64,
    /// Effective chamber lengths at x = 0, dead volume included, L_i0 = V_i0/A_i [m].
    pub l10: f64,
    pub l20: f64,
    /// Gas constant R [J/(kg·K)].
    pub r_gas: f64,
    /// Air temperature T of the isothermal model, also the supply's [K].
    pub temperature: f64,
    /// Atmospheric (exhaust) pressure P_atm [Pa abs].
    pub p_atm: f64,
    /// Supply pressure P_s [Pa abs].
    pub p_s: f64,
    /// Valve: each metering edge is an ISO 6358 path of conductance |u|·C.
    pub valve: Iso6358,
}

impl PneumaticModel {
    /// Validates areas, lengths, temperature, pressures (> 0, supply above
    /// atmosphere); the gas is dry air (R = 287.05 J/(kg·K)).
    #[allow(clippy::too_many_arguments)]
    pub fn new(a1: f64, a2: f64, l10: f64, l20: f64, temperature: f64, p_atm: f64, p_s: f64, valve: Iso6358) -> Result<Self, ParamError> {
        positive("a1", a1)?;
        positive("a2", a2)?;
        positive("l10", l10)?;
        positive("l20", l20)?;
        positive("temperature", temperature)?;
        positive("p_atm", p_atm)?;
        positive("p_s", p_s)?;
        if p_s <= p_atm {
            return Err(ParamError { field: "p_s", requirement: "above the atmospheric pressure p_atm (absolute)", value: p_s });
        }
        Ok(Self { a1, a2, l10, l20, r_gas: R_AIR, temperature, p_atm, p_s, valve })
    }

    /// L_o = L10 + L20 [m] (eq. 12).
    #[inline]
    pub fn l_o(&self) -> f64 {
        self.l10 + self.l20
    }

    /// Chamber lengths L10 + x, L20 − x [m], kept at least 1 % of their
    /// nominal value so that a wild sample cannot divide by zero.
    #[inline]
    pub fn chamber_lengths(&self, x: f64) -> (f64, f64) {
        ((self.l10 + x).max(0.01 * self.l10), (self.l20 - x).max(0.01 * self.l20))
    }

    /// Air masses m_i = p_i V_i/(R T) from absolute pressures [Pa] and the
    /// position [m] (isothermal model) [kg]. Pressures are floored at 1 % of
    /// atmospheric so a bad sample cannot make a mass vanish.
    #[inline]
    pub fn masses(&self, p1: f64, p2: f64, x_p: f64) -> (f64, f64) {
        let (c1, c2) = self.chamber_lengths(x_p);
        let rt = self.r_gas * self.temperature;
        let floor = 0.01 * self.p_atm;
        (p1.max(floor) * self.a1 * c1 / rt, p2.max(floor) * self.a2 * c2 / rt)
    }

    /// Inverse of [`Self::masses`]: chamber pressures of masses at x_p [Pa abs].
    #[inline]
    pub fn pressures(&self, m1: f64, m2: f64, x_p: f64) -> (f64, f64) {
        let (c1, c2) = self.chamber_lengths(x_p);
        let rt = self.r_gas * self.temperature;
        (m1 * rt / (self.a1 * c1), m2 * rt / (self.a2 * c2))
    }

    /// Actuator force from chamber pressures, eq. 11:
    /// F_a = p1 A1 − p2 A2 − P_atm(A1 − A2) [N] (the rod area sees the atmosphere).
    #[inline]
    pub fn force_from_pressures(&self, p1: f64, p2: f64) -> f64 {
        p1 * self.a1 - p2 * self.a2 - self.p_atm * (self.a1 - self.a2)
    }

    /// Where the piston would stand if F_a = −P_atm(A1 − A2), eq. 12:
    /// x'_I = m1/(m1 + m2) L_o − L10 [m].
    #[inline]
    pub fn x_i_prime(&self, m1: f64, m2: f64) -> f64 {
        m1 / (m1 + m2) * self.l_o() - self.l10
    }

    /// Position-dependent stiffness, eq. 15:
    /// K̄(m, x_p) = R T (m1 + m2)/((L10 + x_p)(L20 − x_p)) [N/m].
    #[inline]
    pub fn k_bar(&self, m1: f64, m2: f64, x_p: f64) -> f64 {
        let (c1, c2) = self.chamber_lengths(x_p);
        self.r_gas * self.temperature * (m1 + m2) / (c1 * c2)
    }

    /// Mass-only stiffness, eq. 19: K(m) = K̄(m, x'_I). With
    /// L10 + x'_I = m1 L_o/M and L20 − x'_I = m2 L_o/M (M = m1 + m2) this is
    /// K(m) = R T M³/(m1 m2 L_o²) [N/m].
    #[inline]
    pub fn stiffness_m(&self, m1: f64, m2: f64) -> f64 {
        let m = m1 + m2;
        let lo = self.l_o();
        self.r_gas * self.temperature * m * m * m / (m1 * m2 * lo * lo)
    }

    /// Ideal actuator position, eq. 16 with K(m) for K̄ (eq. 19-21):
    /// x_I(m) = x'_I(m) − P_atm(A1 − A2)/K(m) [m], a function of the masses only.
    #[inline]
    pub fn x_i(&self, m1: f64, m2: f64) -> f64 {
        self.x_i_prime(m1, m2) - self.p_atm * (self.a1 - self.a2) / self.stiffness_m(m1, m2)
    }

    /// Eq. 16 exactly, with K̄(m, x_p): the x_I for which eq. 18
    /// F_a = K̄(m, x_p)(x_I − x_p) reproduces eq. 11 without approximation [m].
    #[inline]
    pub fn x_i_bar(&self, m1: f64, m2: f64, x_p: f64) -> f64 {
        self.x_i_prime(m1, m2) - self.p_atm * (self.a1 - self.a2) / self.k_bar(m1, m2, x_p)
    }

    /// The model's spring force, eq. 20-21: F_a = K(m)(x_I(m) − x_p) [N].
    /// It differs from the pressure force (eq. 11) by eq. 19's approximation,
    /// second order in the compression when L10 ≈ L20.
    #[inline]
    pub fn force(&self, m1: f64, m2: f64, x_p: f64) -> f64 {
        self.stiffness_m(m1, m2) * (self.x_i(m1, m2) - x_p)
    }

    /// ∂x_I/∂m [m/kg] (eq. 30): ∂x'_I/∂m1 = L_o m2/M², ∂x'_I/∂m2 = −L_o m1/M²,
    /// plus P_atm(A1 − A2)/K² ∂K/∂m_i from the atmospheric shift of eq. 16.
    #[inline]
    pub fn dx_i_dm(&self, m1: f64, m2: f64) -> (f64, f64) {
        let m = m1 + m2;
        let lo = self.l_o();
        let shift = self.p_atm * (self.a1 - self.a2) / self.stiffness_m(m1, m2);
        (lo * m2 / (m * m) + shift * (3.0 / m - 1.0 / m1), -lo * m1 / (m * m) + shift * (3.0 / m - 1.0 / m2))
    }

    /// ∂K/∂m [N/(m·kg)] (eq. 30): K ∝ M³/(m1 m2), so ∂K/∂m_i = K(3/M − 1/m_i).
    #[inline]
    pub fn dstiffness_dm(&self, m1: f64, m2: f64) -> (f64, f64) {
        let k = self.stiffness_m(m1, m2);
        let m = m1 + m2;
        (k * (3.0 / m - 1.0 / m1), k * (3.0 / m - 1.0 / m2))
    }

    /// Mass-flow gains γ_m (the paper's γ_q of eq. 23): ṁ = γ_m(sgn u, p) u
    /// [kg/s per unit u]. A matched, critically lapped 5/3 valve whose edges
    /// are ISO 6358 paths of conductance |u| C: u ≥ 0 feeds the cap from the
    /// supply and vents the rod side, u < 0 the other way round; the
    /// nozzle flows are linear in the opening. The air leaving a chamber is
    /// at the model's temperature. Each port is credited at least 1 % of its
    /// choked flow (`PHI_FLOOR`), so that a stalled actuator keeps a gain.
    pub fn gamma_m(&self, u_nonneg: bool, p1: f64, p2: f64) -> (f64, f64) {
        let g = self.valve.c * RHO_ANR * libm::sqrt(T_ANR / self.temperature);
        let phi = |p_up: f64, p_dn: f64| {
            let r = if p_up > 0.0 { p_dn / p_up } else { 1.0 };
            self.valve.flow_function(r).max(PHI_FLOOR)
        };
        let (p1, p2) = (p1.max(0.01 * self.p_atm), p2.max(0.01 * self.p_atm));
        if u_nonneg {
            (g * self.p_s * phi(self.p_s, p1), -g * p2 * phi(p2, self.p_atm))
        } else {
            (g * p1 * phi(p1, self.p_atm), -g * self.p_s * phi(self.p_s, p2))
        }
    }

    /// Velocity gain of the ideal actuator, eq. 22: ẋ_I = γ_I u with
    /// γ_I = (∂x_I/∂m)·γ_m [m/s per unit u], kept positive.
    pub fn gamma_i(&self, u_nonneg: bool, p1: f64, p2: f64, x_p: f64) -> f64 {
        let (m1, m2) = self.masses(p1, p2, x_p);
        let (d1, d2) = self.dx_i_dm(m1, m2);
        let (q1, q2) = self.gamma_m(u_nonneg, p1, p2);
        (d1 * q1 + d2 * q2).max(1e-9)
    }

    /// Valve-port gain of the spring's power balance, eq. 31:
    /// γ1 = [∂x_I/∂m + Δ/(2K) ∂K/∂m]·γ_m [m/s per unit u], so that
    /// d/dt ½K(m)Δ² = F_a(γ1 u − ẋ_p) along ṁ = γ_m u.
    pub fn gamma_1(&self, u_nonneg: bool, p1: f64, p2: f64, x_p: f64) -> f64 {
        let (m1, m2) = self.masses(p1, p2, x_p);
        let (d1, d2) = self.dx_i_dm(m1, m2);
        let (k1, k2) = self.dstiffness_dm(m1, m2);
        let c = (self.x_i(m1, m2) - x_p) / (2.0 * self.stiffness_m(m1, m2));
        let (q1, q2) = self.gamma_m(u_nonneg, p1, p2);
        (d1 + c * k1) * q1 + (d2 + c * k2) * q2
    }

    /// Air-spring storage W_pneu = ½ K(m) Δ², Δ = x_I(m) − x_p, eq. 28 [J].
    pub fn storage(&self, p1: f64, p2: f64, x_p: f64) -> f64 {
        let (m1, m2) = self.masses(p1, p2, x_p);
        let d = self.x_i(m1, m2) - x_p;
        0.5 * self.stiffness_m(m1, m2) * d * d
    }
}

impl ActuatorModel for PneumaticModel {
    fn stiffness(&self, s: &Sensed) -> f64 {
        let (m1, m2) = self.masses(s.p1, s.p2, s.x_p);
        self.stiffness_m(m1, m2)
    }
    fn gamma_q(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        self.gamma_i(u_nonneg, s.p1, s.p2, s.x_p)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        PneumaticModel::gamma_1(self, u_nonneg, s.p1, s.p2, s.x_p)
    }
    fn storage(&self, s: &Sensed) -> f64 {
        PneumaticModel::storage(self, s.p1, s.p2, s.x_p)
    }
    /// The air spring's γ1/γ_I depends on the direction of flow: u ≥ 0 and
    /// u < 0 move the two masses in different proportions (eq. 31).
    fn gamma_ratio_depends_on_sign(&self) -> bool {
        true
    }
    /// The masses come from the chamber pressures: both must be finite.
    fn measurements_usable(&self, s: &Sensed) -> bool {
        s.p1.is_finite() && s.p2.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    // 32 mm bore, 12 mm rod, 0.2 m stroke with ≈ 1.2 cm of dead length a side.
    fn rig() -> PneumaticModel {
        let a1 = core::f64::consts::PI * 0.016 * 0.016;
        let a2 = a1 - core::f64::consts::PI * 0.006 * 0.006;
        PneumaticModel::new(a1, a2, 0.112, 0.114, 293.15, 101_325.0, 6.713e5, Iso6358::new(2.7e-8, 0.3, 0.999).unwrap()).unwrap()
    }

    #[test]
    fn iso6358_choked_value_is_closed_form() {
        let v = Iso6358::new(2.7e-8, 0.3, 0.999).unwrap();
        let (p_up, t_up) = (6.713e5, 320.0);
        for &p_dn in &[0.0, 1e5, 0.3 * p_up] {
            let closed = 2.7e-8 * p_up * 1.185 * (293.15f64 / t_up).sqrt();
            assert_relative_eq!(v.mass_flow(1.0, p_up, t_up, p_dn), closed, max_relative = 1e-14);
            assert_relative_eq!(v.mass_flow(0.25, p_up, t_up, p_dn), 0.25 * closed, max_relative = 1e-14);
        }
    }

    #[test]
    fn iso6358_continuous_at_critical_ratio_and_laminar_joint() {
        let v = Iso6358::new(2.7e-8, 0.3, 0.999).unwrap();
        let p_up = 5e5;
        for &r0 in &[v.b, v.laminar_ratio] {
            let below = v.mass_flow(1.0, p_up, 293.15, p_up * (r0 - 1e-12));
            let above = v.mass_flow(1.0, p_up, 293.15, p_up * (r0 + 1e-12));
            assert!((below - above).abs() <= 1e-6 * below, "jump at r = {r0}: {below} vs {above}");
        }
        // Monotone non-increasing in the downstream pressure.
        let mut last = f64::INFINITY;
        for i in 0..=2000 {
            let q = v.mass_flow(1.0, p_up, 293.15, p_up * i as f64 / 2000.0);
            assert!(q <= last);
            last = q;
        }
    }

    #[test]
    fn iso6358_zero_at_equal_pressures_and_antisymmetric() {
        let v = Iso6358::new(2.7e-8, 0.3, 0.999).unwrap();
        assert_eq!(v.mass_flow(1.0, 4e5, 293.15, 4e5), 0.0);
        assert_eq!(v.port_flow(1.0, 4e5, 293.15, 4e5, 293.15), 0.0);
        let q = v.port_flow(0.5, 4e5, 293.15, 3e5, 293.15);
        assert!(q > 0.0);
        assert_eq!(v.port_flow(0.5, 3e5, 293.15, 4e5, 293.15), -q);
        // Vanishes continuously: flow over a 1 Pa difference is tiny.
        assert!(v.mass_flow(1.0, 4e5 + 1.0, 293.15, 4e5) < 1e-3 * v.mass_flow(1.0, 4e5, 293.15, 0.0));
    }

    #[test]
    fn eq14_to_18_reproduce_the_pressure_force() {
        // F_a = K̄(m, x_p)(x'_I − x_p) − P_atm(A1 − A2) = K̄(m, x_p)(x_I − x_p)
        // with eq. 16's x_I, to rounding, anywhere in the stroke.
        let m = rig();
        for &(p1, p2, x) in &[(4e5, 4e5, 0.0), (6.5e5, 1.2e5, 0.07), (1.1e5, 6.0e5, -0.09), (3e5, 2.2e5, 0.095), (2.5e5, 5.5e5, -0.03)] {
            let (m1, m2) = m.masses(p1, p2, x);
            let f = m.force_from_pressures(p1, p2);
            let kb = m.k_bar(m1, m2, x);
            let eq14 = kb * (m.x_i_prime(m1, m2) - x) - m.p_atm * (m.a1 - m.a2);
            let eq18 = kb * (m.x_i_bar(m1, m2, x) - x);
            let scale = p1 * m.a1 + p2 * m.a2;
            assert!((eq14 - f).abs() <= 1e-13 * scale, "eq. 14: {eq14} vs {f}");
            assert!((eq18 - f).abs() <= 1e-13 * scale, "eq. 18: {eq18} vs {f}");
        }
    }

    #[test]
    fn eq19_stiffness_is_k_bar_at_x_i_prime_and_its_error_is_exact() {
        let m = rig();
        let (m1, m2) = m.masses(4.1e5, 3.9e5, 0.02);
        let xi = m.x_i_prime(m1, m2);
        assert_relative_eq!(m.stiffness_m(m1, m2), m.k_bar(m1, m2, xi), max_relative = 1e-13);
        // Eq. 20 against eq. 14: (F + P_atm ΔA) scales by K/K̄ = (L10 + x_p)(L20 − x_p)/((L10 + x'_I)(L20 − x'_I)).
        let atm = m.p_atm * (m.a1 - m.a2);
        let f = m.force_from_pressures(4.1e5, 3.9e5);
        let ratio = (0.112 + 0.02) * (0.114 - 0.02) / ((0.112 + xi) * (0.114 - xi));
        assert_relative_eq!(m.force(m1, m2, 0.02) + atm, ratio * (f + atm), max_relative = 1e-12);
        // Centred spring (L10 + x'_I = L20 − x'_I): the error is second order,
        // K/K̄ = 1 − (Δ'/L)² for a compression Δ' = x'_I − x_p.
        let (l, d) = (0.113, 0.01);
        let c = PneumaticModel { l10: l, l20: l, ..m };
        let (m1, m2) = (2e-3, 2e-3);
        assert_relative_eq!(c.x_i_prime(m1, m2), 0.0, epsilon = 1e-15);
        assert_relative_eq!(c.stiffness_m(m1, m2) / c.k_bar(m1, m2, -d), 1.0 - (d / l) * (d / l), max_relative = 1e-12);
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let m = rig();
        let (m1, m2) = m.masses(4.4e5, 3.1e5, 0.03);
        let h = 1e-9 * (m1 + m2);
        let (d1, d2) = m.dx_i_dm(m1, m2);
        let (k1, k2) = m.dstiffness_dm(m1, m2);
        assert_relative_eq!(d1, (m.x_i(m1 + h, m2) - m.x_i(m1 - h, m2)) / (2.0 * h), max_relative = 1e-6);
        assert_relative_eq!(d2, (m.x_i(m1, m2 + h) - m.x_i(m1, m2 - h)) / (2.0 * h), max_relative = 1e-6);
        assert_relative_eq!(k1, (m.stiffness_m(m1 + h, m2) - m.stiffness_m(m1 - h, m2)) / (2.0 * h), max_relative = 1e-6);
        assert_relative_eq!(k2, (m.stiffness_m(m1, m2 + h) - m.stiffness_m(m1, m2 - h)) / (2.0 * h), max_relative = 1e-6);
    }

    #[test]
    fn storage_rate_is_eq31() {
        // Along ṁ = γ_m u, ẋ_p = v: d/dt ½KΔ² = F_a(γ1 u − v) (eq. 29-31), both signs of u.
        let m = rig();
        let (x0, v) = (0.01, 0.07);
        let (m10, m20) = m.masses(4.6e5, 3.2e5, x0);
        for &u in &[0.03, -0.05] {
            let (p1, p2) = m.pressures(m10, m20, x0);
            let (q1, q2) = m.gamma_m(u >= 0.0, p1, p2);
            let w = |t: f64| {
                let (a, b, x) = (m10 + q1 * u * t, m20 + q2 * u * t, x0 + v * t);
                let d = m.x_i(a, b) - x;
                0.5 * m.stiffness_m(a, b) * d * d
            };
            let dt = 1e-6;
            let fd = (w(dt) - w(-dt)) / (2.0 * dt);
            let eq31 = m.force(m10, m20, x0) * (m.gamma_1(u >= 0.0, p1, p2, x0) * u - v);
            assert_relative_eq!(fd, eq31, max_relative = 1e-6);
            // and ẋ_I = γ_I u (eq. 22)
            let xi = |t: f64| m.x_i(m10 + q1 * u * t, m20 + q2 * u * t);
            assert_relative_eq!((xi(dt) - xi(-dt)) / (2.0 * dt), m.gamma_i(u >= 0.0, p1, p2, x0) * u, max_relative = 1e-6);
        }
    }

    #[test]
    fn valve_gains_have_the_right_signs_and_floor() {
        let m = rig();
        let (q1, q2) = m.gamma_m(true, 4e5, 4e5);
        assert!(q1 > 0.0 && q2 < 0.0, "u > 0 fills the cap, vents the rod side");
        let (q1, q2) = m.gamma_m(false, 4e5, 4e5);
        assert!(q1 > 0.0 && q2 < 0.0, "ṁ = γ_m u with u < 0: the cap drains, the rod side fills");
        assert!(m.gamma_i(true, 4e5, 4e5, 0.0) > 0.0 && m.gamma_i(false, 4e5, 4e5, 0.0) > 0.0);
        // Stalled (cap at supply, rod at atmosphere): still a finite positive gain.
        let g = m.gamma_i(true, m.p_s, m.p_atm, 0.0);
        assert!(g > 0.0 && g.is_finite());
        // At zero compression γ1 = γ_I.
        let (m1, m2) = m.masses(4e5, 4e5, 0.0);
        let x_at_rest = m.x_i(m1, m2);
        let (p1, p2) = m.pressures(m1, m2, x_at_rest);
        assert_relative_eq!(m.gamma_1(true, p1, p2, x_at_rest), m.gamma_i(true, p1, p2, x_at_rest), max_relative = 1e-6);
    }

    #[test]
    fn stiffness_mid_stroke_matches_hand_value() {
        // Equal masses, equal lengths: K = RT·M³/(m1 m2 L_o²) = 8 RT m/L_o² = (p A1 + p A2)/L at A1 = A2.
        let a = 8e-4;
        let m = PneumaticModel::new(a, a, 0.11, 0.11, 293.15, 1e5, 6e5, Iso6358::new(2.7e-8, 0.3, 0.999).unwrap()).unwrap();
        let (m1, m2) = m.masses(4e5, 4e5, 0.0);
        assert_relative_eq!(m.stiffness_m(m1, m2), 2.0 * 4e5 * a / 0.11, max_relative = 1e-12);
    }
}

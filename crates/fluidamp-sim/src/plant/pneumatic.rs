//! Valve-controlled pneumatic cylinder: the truth model, and the
//! controller's own isothermal model as a plant.
//!
//! Truth ([`PneumaticPlant`]): two chambers with air mass m_i and
//! temperature T_i as states, ideal gas p_i = m_i R T_i/V_i,
//!   V1 = A1 (L10 + x_p),  V2 = A2 (L20 − x_p)   (dead volumes in L_i0),
//! and one of two chamber thermodynamics:
//! - polytropic: ṗ = n (R/V) Σ ṁ_k T_k − n (p/V) V̇, the chamber's air
//!   compressed as p ∝ ρⁿ and inflow carried at its source's temperature
//!   T_k, outflow at the chamber's (as the energy equation carries them);
//!   n = 1 is isothermal (the controller's assumption), n = κ the adiabatic
//!   energy equation below (docs/numerics.md);
//! - the energy equation of an open chamber with wall heat transfer,
//!   c_v m Ṫ = Σ_in ṁ_k (c_p T_k − c_v T) − Σ_out ṁ_k R T − p V̇ + h A_w (T_w − T),
//!   inflow at its source temperature, outflow at the chamber's; h = 0 is adiabatic.
//! A 5/3 proportional valve: spool s ∈ [−1, 1] with second-order dynamics,
//! four metering edges (supply→cap, cap→exhaust, supply→rod, rod→exhaust),
//! each an ISO 6358 path (fluidamp_core::pneumatic::Iso6358) of conductance
//! C·max(±s, 0) plus a centre leakage C_leak·(1 − |s|) on every edge; flow
//! runs whichever way the pressures say. The actuator force is eq. 11,
//! F_a = p1 A1 − p2 A2 − p_atm (A1 − A2): the atmosphere acts on the rod area.
//! The controller never sees these equations.
//!
//! Model-consistent ([`IdealPneumaticPlant`]): the air masses driven by the
//! controller's own valve gains, ṁ = γ_m(sgn u, p) u (eq. 23), the force its
//! linear air spring F_a = K(m)(x_I(m) − x_p) (eq. 20-21), isothermal, no
//! spool, no losses. The ledger must close on it (tests/sim/physics.rs).

use super::valve::Spool;
use super::{ActuatorPlant, ActuatorReadout};
use fluidamp_core::pneumatic::{Iso6358, PneumaticModel};

/// Chamber thermodynamics of the truth plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Thermal {
    /// The chamber's air p ∝ ρⁿ, inflow at its source's temperature,
    /// 1 ≤ n ≤ 1.4 [-] (n = κ: the adiabatic energy equation).
    Polytropic { n: f64 },
    /// Energy equation with wall heat-transfer coefficient h [W/(m²·K)]
    /// (0: adiabatic); the wall stays at the supply temperature.
    Energy { heat_transfer: f64 },
}

/// Parameters of the pneumatic truth plant (pressures absolute) [SI].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PneumaticPlant {
    /// Cap-side area A1 and rod-side annulus A2 [m²].
    pub a1: f64,
    pub a2: f64,
    /// Effective chamber lengths at x_p = 0, dead volume included [m].
    pub l10: f64,
    pub l20: f64,
    /// Gas constant R [J/(kg·K)] and heat-capacity ratio κ = c_p/c_v [-].
    pub r_gas: f64,
    pub kappa: f64,
    /// Temperature of the supply, the atmosphere and the cylinder wall [K].
    pub t_supply: f64,
    /// Atmospheric (exhaust) and supply pressure [Pa abs].
    pub p_atm: f64,
    pub p_s: f64,
    /// Each metering edge at full opening.
    pub valve: Iso6358,
    /// Sonic conductance of every edge at the spool centre [m³/(s·Pa)]
    /// (0: critically lapped, no leakage); fades linearly to 0 at |s| = 1.
    pub leakage: f64,
    /// Spool dynamics.
    pub spool: Spool,
    /// Chamber thermodynamics.
    pub thermal: Thermal,
    /// Rod-chamber pressure at rest at t = 0 [Pa abs]; p1 follows from F_a(0).
    pub p2_init: f64,
}

/// Chamber state derived from the plant state.
#[derive(Debug, Clone, Copy)]
struct Chambers {
    v1: f64,
    v2: f64,
    dv1: f64,
    dv2: f64,
    p1: f64,
    p2: f64,
}

impl PneumaticPlant {
    /// Volumes, their rates per unit piston speed, and pressures. Chamber
    /// lengths never below 1 % of their dead length (the end stops keep
    /// x_p inside long before): a clamped chamber stops changing volume.
    #[inline(always)]
    fn chambers(&self, x_p: f64, xa: &[f64]) -> Chambers {
        let (c1, dv1) = if self.l10 + x_p > 0.01 * self.l10 { (self.l10 + x_p, self.a1) } else { (0.01 * self.l10, 0.0) };
        let (c2, dv2) = if self.l20 - x_p > 0.01 * self.l20 { (self.l20 - x_p, -self.a2) } else { (0.01 * self.l20, 0.0) };
        let (v1, v2) = (self.a1 * c1, self.a2 * c2);
        Chambers { v1, v2, dv1, dv2, p1: xa[0] * self.r_gas * xa[4] / v1, p2: xa[1] * self.r_gas * xa[5] / v2 }
    }

    /// Spool position from the actuator state (ideal spool: the command).
    #[inline(always)]
    fn spool_pos(&self, xa: &[f64], u: f64) -> f64 {
        match self.spool.omega {
            Some(_) => xa[2].clamp(-1.0, 1.0),
            None => u.clamp(-1.0, 1.0),
        }
    }

    /// Signed edge flows at spool position `s` [kg/s]:
    /// (supply→cap, cap→exhaust, supply→rod, rod→exhaust).
    #[inline(always)]
    pub fn edge_flows(&self, s: f64, p1: f64, t1: f64, p2: f64, t2: f64) -> [f64; 4] {
        let leak = self.leakage / self.valve.c * (1.0 - s.abs()).max(0.0);
        let (open_pos, open_neg) = (s.max(0.0) + leak, (-s).max(0.0) + leak);
        let ts = self.t_supply;
        let v = &self.valve;
        [
            v.port_flow(open_pos, self.p_s, ts, p1, t1),
            v.port_flow(open_neg, p1, t1, self.p_atm, ts),
            v.port_flow(open_neg, self.p_s, ts, p2, t2),
            v.port_flow(open_pos, p2, t2, self.p_atm, ts),
        ]
    }

    /// Σ c T_k ṁ_k and Σ ṁ_k over the chamber's two ports: entering air
    /// at its source's temperature (supply and atmosphere are both at
    /// t_supply), leaving air at the chamber's `t`.
    #[inline(always)]
    fn carried(&self, c: f64, t: f64, m_in: f64, m_out: f64) -> (f64, f64) {
        let ts = self.t_supply;
        let (mut ct, mut q_net) = (0.0, 0.0);
        for q in [m_in, -m_out] {
            if q > 0.0 {
                ct += c * ts * q;
            } else {
                ct += c * t * q;
            }
            q_net += q;
        }
        (ct, q_net)
    }

    /// Temperature rate of one chamber [K/s]: `m_in` is the flow entering from
    /// the supply side (negative: leaving into it), `m_out` the flow leaving to
    /// the exhaust (negative: entering from it), `dv` the volume rate [m³/s].
    #[inline(always)]
    fn temperature_rate(&self, m: f64, t: f64, p: f64, v: f64, dv: f64, m_in: f64, m_out: f64, wall_area: f64) -> f64 {
        match self.thermal {
            Thermal::Polytropic { n } => {
                if n == 1.0 {
                    // T stays t_supply: inflow arrives at it and n = 1 changes nothing else.
                    0.0
                } else {
                    // ṗ V = n R Σ ṁ_k T_k − n p V̇ with p V = m R T gives
                    // m Ṫ = n Σ ṁ_k T_k − T Σ ṁ_k − (n − 1) m T V̇/V: the
                    // energy equation's carrying of inflow at its source
                    // temperature, and at n = κ the adiabatic energy equation.
                    let (nt, q) = self.carried(n, t, m_in, m_out);
                    (nt - t * q) / m - (n - 1.0) * t * dv / v
                }
            }
            Thermal::Energy { heat_transfer } => {
                let cv = self.r_gas / (self.kappa - 1.0);
                let cp = cv + self.r_gas;
                // Enthalpy flows c_p T_k ṁ_k.
                let (h_net, m_net) = self.carried(cp, t, m_in, m_out);
                let q_wall = heat_transfer * wall_area * (self.t_supply - t);
                (h_net - cv * t * m_net - p * dv + q_wall) / (cv * m)
            }
        }
    }

    /// Inner wall area of the cap and rod chambers at x_p [m²]: end faces
    /// plus barrel (and rod) surface.
    #[inline(always)]
    fn wall_areas(&self, x_p: f64) -> (f64, f64) {
        let pi = core::f64::consts::PI;
        let bore = (4.0 * self.a1 / pi).sqrt();
        let rod = (4.0 * (self.a1 - self.a2).max(0.0) / pi).sqrt();
        let c1 = (self.l10 + x_p).max(0.01 * self.l10);
        let c2 = (self.l20 - x_p).max(0.01 * self.l20);
        (2.0 * self.a1 + pi * bore * c1, 2.0 * self.a2 + pi * (bore + rod) * c2)
    }

    /// Net air mass flows into the chambers [kg/s] and the flows through the
    /// supply and exhaust ports (supply → valve, valve → exhaust) [kg/s].
    pub fn mass_flows(&self, x_p: f64, xa: &[f64], u: f64) -> ([f64; 2], f64, f64) {
        let c = self.chambers(x_p, xa);
        let e = self.edge_flows(self.spool_pos(xa, u), c.p1, xa[4], c.p2, xa[5]);
        ([e[0] - e[1], e[2] - e[3]], e[0] + e[2], e[1] + e[3])
    }
}

impl ActuatorPlant for PneumaticPlant {
    // m1, m2 [kg], spool position, spool velocity, T1, T2 [K]
    const N: usize = 6;

    fn init(&self, x_p: f64, f_a: f64, xa: &mut [f64]) {
        let ts = self.t_supply;
        let p2 = self.p2_init;
        let p1 = (f_a + self.p_atm * (self.a1 - self.a2) + p2 * self.a2) / self.a1;
        let c1 = (self.l10 + x_p).max(0.01 * self.l10);
        let c2 = (self.l20 - x_p).max(0.01 * self.l20);
        xa[0] = p1 * self.a1 * c1 / (self.r_gas * ts);
        xa[1] = p2 * self.a2 * c2 / (self.r_gas * ts);
        xa[2] = 0.0;
        xa[3] = 0.0;
        xa[4] = ts;
        xa[5] = ts;
    }

    #[inline(always)]
    fn force(&self, x_p: f64, xa: &[f64]) -> f64 {
        let c = self.chambers(x_p, xa);
        c.p1 * self.a1 - c.p2 * self.a2 - self.p_atm * (self.a1 - self.a2)
    }

    fn readout(&self, x_p: f64, xa: &[f64], u: f64) -> ActuatorReadout {
        let c = self.chambers(x_p, xa);
        let (dm, _, _) = self.mass_flows(x_p, xa, u);
        // Volume flow into the cap chamber at its own density.
        let q1 = dm[0] * self.r_gas * xa[4] / c.p1;
        ActuatorReadout { f_a: self.force(x_p, xa), p1: c.p1, p2: c.p2, q1 }
    }

    #[inline(always)]
    fn derivatives(&self, x_p: f64, v_p: f64, xa: &[f64], u: f64, d: &mut [f64]) {
        let c = self.chambers(x_p, xa);
        let (t1, t2) = (xa[4], xa[5]);
        let e = self.edge_flows(self.spool_pos(xa, u), c.p1, t1, c.p2, t2);
        d[0] = e[0] - e[1];
        d[1] = e[2] - e[3];
        let (ds, dsd) = self.spool.derivatives(xa[2], xa[3], u);
        d[2] = ds;
        d[3] = dsd;
        let (aw1, aw2) = match self.thermal {
            Thermal::Energy { heat_transfer } if heat_transfer > 0.0 => self.wall_areas(x_p),
            _ => (0.0, 0.0),
        };
        d[4] = self.temperature_rate(xa[0], t1, c.p1, c.v1, c.dv1 * v_p, e[0], e[1], aw1);
        d[5] = self.temperature_rate(xa[1], t2, c.p2, c.v2, c.dv2 * v_p, e[2], e[3], aw2);
    }

    fn project(&self, xa: &mut [f64]) {
        // A chamber never empties completely, nor cools to absolute zero.
        xa[0] = xa[0].max(1e-12);
        xa[1] = xa[1].max(1e-12);
        xa[4] = xa[4].max(1.0);
        xa[5] = xa[5].max(1.0);
    }

    #[inline(always)]
    fn pressures(&self, x_p: f64, xa: &[f64]) -> (f64, f64) {
        let c = self.chambers(x_p, xa);
        (c.p1, c.p2)
    }
}

/// The controller's isothermal air-spring model as a plant (eq. 20-23).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealPneumaticPlant {
    pub model: PneumaticModel,
    /// Rod-chamber pressure at rest at t = 0 [Pa abs]; the cap pressure
    /// is whatever makes the model force equal F_a(0).
    pub p2_init: f64,
}

impl ActuatorPlant for IdealPneumaticPlant {
    const N: usize = 2; // m1, m2 [kg]

    fn init(&self, x_p: f64, f_a: f64, xa: &mut [f64]) {
        let m = &self.model;
        let p2 = self.p2_init;
        // Start from the pressure force (eq. 11), then correct p1 until the
        // model's spring force (eq. 20) is F_a: ∂F/∂p1 ≈ A1, so a plain
        // fixed-point iteration contracts quickly.
        let mut p1 = (f_a + m.p_atm * (m.a1 - m.a2) + p2 * m.a2) / m.a1;
        for _ in 0..100 {
            let (m1, m2) = m.masses(p1, p2, x_p);
            let err = m.force(m1, m2, x_p) - f_a;
            if err.abs() < 1e-12 * (1.0 + f_a.abs()) {
                break;
            }
            p1 -= err / m.a1;
        }
        let (m1, m2) = m.masses(p1, p2, x_p);
        xa[0] = m1;
        xa[1] = m2;
    }

    #[inline]
    fn force(&self, x_p: f64, xa: &[f64]) -> f64 {
        self.model.force(xa[0], xa[1], x_p)
    }

    fn readout(&self, x_p: f64, xa: &[f64], u: f64) -> ActuatorReadout {
        let (p1, p2) = self.model.pressures(xa[0], xa[1], x_p);
        let (g1, _) = self.model.gamma_m(u >= 0.0, p1, p2);
        let q1 = g1 * u * self.model.r_gas * self.model.temperature / p1;
        ActuatorReadout { f_a: self.force(x_p, xa), p1, p2, q1 }
    }

    #[inline]
    fn derivatives(&self, x_p: f64, _v_p: f64, xa: &[f64], u: f64, d: &mut [f64]) {
        let (p1, p2) = self.model.pressures(xa[0], xa[1], x_p);
        let (g1, g2) = self.model.gamma_m(u >= 0.0, p1, p2);
        d[0] = g1 * u;
        d[1] = g2 * u;
    }

    fn project(&self, xa: &mut [f64]) {
        xa[0] = xa[0].max(1e-12);
        xa[1] = xa[1].max(1e-12);
    }

    #[inline]
    fn pressures(&self, x_p: f64, xa: &[f64]) -> (f64, f64) {
        self.model.pressures(xa[0], xa[1], x_p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::{rk4, NX};

    fn plant(thermal: Thermal, leakage: f64) -> PneumaticPlant {
        let a1 = core::f64::consts::PI * 0.016 * 0.016;
        PneumaticPlant {
            a1,
            a2: a1 - core::f64::consts::PI * 0.006 * 0.006,
            l10: 0.112,
            l20: 0.114,
            r_gas: 287.05,
            kappa: 1.4,
            t_supply: 293.15,
            p_atm: 101_325.0,
            p_s: 6.713e5,
            valve: Iso6358::new(2.7e-8, 0.3, 0.999).unwrap(),
            leakage,
            spool: Spool { omega: Some(2.0 * core::f64::consts::PI * 100.0), zeta: 0.7 },
            thermal,
            p2_init: 3.5e5,
        }
    }

    /// Open loop with a prescribed piston motion x(t) = a sin(ωt) and valve
    /// command u(t); extra state: ∫ supply flow, ∫ exhaust flow.
    fn drive(p: &PneumaticPlant, u: impl Fn(f64) -> f64, amp: f64, t_end: f64) -> ([f64; NX], f64, f64) {
        let w = 2.0 * core::f64::consts::PI * 2.0;
        let mut x = [0.0; NX];
        p.init(0.0, 20.0, &mut x[..6]);
        let h = 2e-5;
        let n = (t_end / h) as usize;
        for k in 0..n {
            rk4(
                |t, s, d| {
                    let (xp, vp) = (amp * (w * t).sin(), amp * w * (w * t).cos());
                    p.derivatives(xp, vp, &s[..6], u(t), &mut d[..6]);
                    let (_, sup, exh) = p.mass_flows(xp, &s[..6], u(t));
                    d[6] = sup;
                    d[7] = exh;
                },
                k as f64 * h,
                &mut x,
                h,
                8,
            );
        }
        (x, x[6], x[7])
    }

    #[test]
    fn air_mass_is_conserved() {
        // ∫(supply flow − exhaust flow) = Δ(m1 + m2), with the valve swept
        // both ways, leakage on, the piston moving, and hot/cold chambers.
        for thermal in [Thermal::Polytropic { n: 1.0 }, Thermal::Polytropic { n: 1.3 }, Thermal::Energy { heat_transfer: 20.0 }] {
            let p = plant(thermal, 1e-10);
            let mut x0 = [0.0; NX];
            p.init(0.0, 20.0, &mut x0[..6]);
            let (x, sup, exh) = drive(&p, |t| 0.3 * (7.0 * t).sin(), 0.03, 1.0);
            let dm = x[0] + x[1] - x0[0] - x0[1];
            assert!(sup.abs() > 1e-4 && exh.abs() > 1e-4, "flows must not be trivial: {sup} {exh}");
            assert!((dm - (sup - exh)).abs() <= 1e-9 * sup.abs().max(exh.abs()), "{thermal:?}: Δm {dm} vs ∫ṁ {}", sup - exh);
        }
    }

    #[test]
    fn polytropic_at_kappa_is_the_adiabatic_energy_equation() {
        // Valve swept both ways (air entering from the supply and from the
        // atmosphere, leaving to both), the piston moving: with n = κ the
        // polytropic law carries inflow at its source temperature as the
        // energy equation without wall heat transfer does, so the two give
        // the same run to rounding.
        let (a, _, _) = drive(&plant(Thermal::Polytropic { n: 1.4 }, 1e-10), |t| 0.6 * (7.0 * t).sin(), 0.03, 1.0);
        let (b, _, _) = drive(&plant(Thermal::Energy { heat_transfer: 0.0 }, 1e-10), |t| 0.6 * (7.0 * t).sin(), 0.03, 1.0);
        for i in [0, 1, 4, 5] {
            assert!((a[i] - b[i]).abs() <= 1e-10 * b[i].abs(), "state {i}: {} vs {}", a[i], b[i]);
        }
        let t_moved = (b[4] - 293.15).abs().max((b[5] - 293.15).abs());
        assert!(t_moved > 5.0, "temperatures moved by {t_moved} K only");
    }

    #[test]
    fn closed_chambers_compress_along_their_polytrope() {
        // Valve shut, no leakage: m constant, and p Vⁿ constant along the
        // stroke; the adiabatic energy equation gives the isentrope p V^κ.
        for (thermal, n) in [(Thermal::Polytropic { n: 1.0 }, 1.0), (Thermal::Polytropic { n: 1.4 }, 1.4), (Thermal::Energy { heat_transfer: 0.0 }, 1.4)] {
            let p = plant(thermal, 0.0);
            let mut x0 = [0.0; NX];
            p.init(0.0, 20.0, &mut x0[..6]);
            let (x, _, _) = drive(&p, |_| 0.0, 0.05, 0.1); // ends at x_p = 0.05 sin(0.4π)·…
            let xp = 0.05 * (2.0 * core::f64::consts::PI * 2.0 * 0.1f64).sin();
            assert!((x[0] - x0[0]).abs() < 1e-15 && (x[1] - x0[1]).abs() < 1e-15);
            let c0 = p.chambers(0.0, &x0[..6]);
            let c = p.chambers(xp, &x[..6]);
            let inv0 = c0.p1 * c0.v1.powf(n);
            let inv = c.p1 * c.v1.powf(n);
            assert!((inv / inv0 - 1.0).abs() < 1e-8, "{thermal:?}: p V^n drifted by {}", inv / inv0 - 1.0);
            let inv0 = c0.p2 * c0.v2.powf(n);
            let inv = c.p2 * c.v2.powf(n);
            assert!((inv / inv0 - 1.0).abs() < 1e-8, "{thermal:?}: rod side p V^n drifted by {}", inv / inv0 - 1.0);
        }
    }

    #[test]
    fn heat_transfer_pulls_temperature_back_to_the_wall() {
        // Extend by 5 cm with the valve shut: the cap side expands and cools,
        // the rod side is compressed and warms; wall heat transfer holds both
        // nearer the wall temperature than the adiabatic chamber.
        let dev = |h: f64| {
            let p = plant(Thermal::Energy { heat_transfer: h }, 0.0);
            let (x, _, _) = drive(&p, |_| 0.0, 0.05, 0.125); // quarter period: x_p = 5 cm
            (x[4] - 293.15, x[5] - 293.15)
        };
        let (c0, r0) = dev(0.0);
        let (c1, r1) = dev(50.0);
        assert!(c0 < -1.0 && r0 > 1.0, "adiabatic: cap {c0} K, rod {r0} K");
        assert!(c1 < 0.0 && c1 > c0 && r1 > 0.0 && r1 < r0, "with heat transfer: cap {c1} K, rod {r1} K");
    }

    #[test]
    fn valve_opens_cap_pressure_rises_rod_extends_and_force_is_eq11() {
        let p = plant(Thermal::Polytropic { n: 1.0 }, 0.0);
        let mut x = [0.0; 6];
        p.init(0.0, 20.0, &mut x);
        assert!((p.force(0.0, &x) - 20.0).abs() < 1e-9);
        let mut d = [0.0; 6];
        x[2] = 0.2;
        p.derivatives(0.0, 0.0, &x, 0.2, &mut d);
        assert!(d[0] > 0.0 && d[1] < 0.0, "s > 0 fills the cap and vents the rod side");
        x[2] = -0.2;
        p.derivatives(0.0, 0.0, &x, -0.2, &mut d);
        assert!(d[0] < 0.0 && d[1] > 0.0);
        x[2] = 0.0;
        p.derivatives(0.0, 0.0, &x, 0.0, &mut d);
        assert_eq!((d[0], d[1]), (0.0, 0.0), "critically lapped, no leakage: sealed at centre");
        let c = p.chambers(0.0, &x);
        assert!((p.force(0.0, &x) - (c.p1 * p.a1 - c.p2 * p.a2 - p.p_atm * (p.a1 - p.a2))).abs() < 1e-12);
    }

    #[test]
    fn centre_leakage_settles_where_inflow_equals_outflow() {
        // At the spool centre every edge leaks: a chamber settles where the
        // subsonic inflow from the supply equals the choked outflow to the
        // exhaust, p_s φ(p/p_s) = p, i.e. r² + ((r − b)/(1 − b))² = 1 for
        // r = p/p_s (when p_atm/p ≤ b). Same for both chambers.
        let p = plant(Thermal::Polytropic { n: 1.0 }, 1e-9);
        let (x, _, _) = drive(&p, |_| 0.0, 0.0, 6.0);
        let c = p.chambers(0.0, &x[..6]);
        let b = p.valve.b;
        // (1 + 1/(1−b)²) r² − 2b/(1−b)² r + b²/(1−b)² − 1 = 0
        let k = 1.0 / ((1.0 - b) * (1.0 - b));
        let (qa, qb, qc) = (1.0 + k, -2.0 * b * k, b * b * k - 1.0);
        let r = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        assert!(p.p_atm / (r * p.p_s) <= b);
        for pr in [c.p1, c.p2] {
            assert!((pr / (r * p.p_s) - 1.0).abs() < 1e-4, "{pr} vs {}", r * p.p_s);
        }
    }

    #[test]
    fn ideal_plant_is_the_model() {
        let a1 = core::f64::consts::PI * 0.016 * 0.016;
        let model = PneumaticModel::new(a1, a1 - core::f64::consts::PI * 0.006 * 0.006, 0.112, 0.114, 293.15, 101_325.0, 6.713e5, Iso6358::new(2.7e-8, 0.3, 0.999).unwrap()).unwrap();
        let ip = IdealPneumaticPlant { model, p2_init: 3.5e5 };
        let mut x = [0.0; 2];
        ip.init(0.02, 37.0, &mut x);
        assert!((ip.force(0.02, &x) - 37.0).abs() < 1e-9, "{}", ip.force(0.02, &x));
        let (p1, p2) = ip.pressures(0.02, &x);
        let (m1, m2) = model.masses(p1, p2, 0.02);
        assert!((m1 / x[0] - 1.0).abs() < 1e-14 && (m2 / x[1] - 1.0).abs() < 1e-14);
    }
}

//! Valve-controlled hydraulic cylinder, the truth model.
//!
//! Two chamber pressures with position-dependent volumes,
//!   ṗ1 = β(p1)/V1 (q1 − A1 ẋ_p),  ṗ2 = β(p2)/V2 (q2 + A2 ẋ_p),
//!   V1 = A1 (L10 + x_p),  V2 = A2 (L20 − x_p),
//! the flows of a servo valve (any [`Valve`]; the scenarios' default is the
//! critically lapped matched 4-way valve with turbulent orifices and a
//! second-order spool, valve/four_way.rs), pressures floored at cavitation,
//! and optionally entrained air that softens the oil at low pressure.
//! Actuator force F_a = p1 A1 − p2 A2. This is not the controller's model
//! (ideal actuator + linear spring, eq. 5-10): the controller never sees
//! these equations.

use super::valve::{AnyValve, Pressures, Valve};
use super::{ActuatorPlant, ActuatorReadout};

/// Parameters of the hydraulic truth plant (pressures gauge) [SI], on the
/// valve `V` (the scenarios': [`AnyValve`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HydraulicPlant<V: Valve = AnyValve> {
    /// Cap-side area A1 [m²].
    pub a1: f64,
    /// Rod-side area A2 [m²].
    pub a2: f64,
    /// Effective chamber lengths at x_p = 0, dead volume included [m].
    pub l10: f64,
    pub l20: f64,
    /// Bulk modulus of the oil [Pa].
    pub beta: f64,
    /// Entrained-air volume fraction at atmospheric pressure [-] (0: none).
    pub air_fraction: f64,
    /// Supply and tank pressure [Pa, gauge].
    pub p_s: f64,
    pub p_t: f64,
    /// Cavitation floor [Pa, gauge].
    pub p_cav: f64,
    /// The servo valve between supply, tank and the chambers.
    pub valve: V,
    /// Rod-chamber pressure at rest at t = 0 [Pa, gauge]; p1 follows from F_a(0).
    pub p2_init: f64,
}

/// Atmospheric pressure [Pa], to turn gauge into absolute for the air model.
const P_ATM: f64 = 101_325.0;

impl<V: Valve> HydraulicPlant<V> {
    /// Effective bulk modulus with entrained air (isothermal):
    /// β_e = β / (1 + ε β p_atm / p_abs²).
    #[inline(always)]
    fn beta_eff(&self, p: f64) -> f64 {
        if self.air_fraction == 0.0 {
            return self.beta;
        }
        let p_abs = (p + P_ATM).max(1e3);
        self.beta / (1.0 + self.air_fraction * self.beta * P_ATM / (p_abs * p_abs))
    }

    /// The pressures the valve connects at the actuator state.
    #[inline(always)]
    fn pressures_at(&self, xa: &[f64]) -> Pressures {
        Pressures { p1: xa[0], p2: xa[1], p_s: self.p_s, p_t: self.p_t }
    }
}

impl<V: Valve> ActuatorPlant for HydraulicPlant<V> {
    // p1, p2, then the valve's (spool position and velocity for the 4-way valve)
    const N: usize = 2 + V::N;

    fn init(&self, _x_p: f64, f_a: f64, xa: &mut [f64]) {
        xa[1] = self.p2_init;
        xa[0] = (f_a + self.p2_init * self.a2) / self.a1;
        self.valve.init(&mut xa[2..]);
    }

    #[inline(always)]
    fn force(&self, _x_p: f64, xa: &[f64]) -> f64 {
        xa[0] * self.a1 - xa[1] * self.a2
    }

    fn readout(&self, x_p: f64, xa: &[f64], u: f64) -> ActuatorReadout {
        let s = self.valve.opening(&xa[2..], u);
        let (q1, _) = self.valve.flows(s, &self.pressures_at(xa));
        ActuatorReadout { f_a: self.force(x_p, xa), p1: xa[0], p2: xa[1], q1 }
    }

    #[inline(always)]
    fn derivatives(&self, x_p: f64, v_p: f64, xa: &[f64], u: f64, d: &mut [f64]) {
        let (p1, p2) = (xa[0], xa[1]);
        let s = self.valve.opening(&xa[2..], u);
        // Volumes never below 1 % of dead volume: end stops keep x_p inside.
        let v1 = self.a1 * floor(self.l10 + x_p, 0.01 * self.l10);
        let v2 = self.a2 * floor(self.l20 - x_p, 0.01 * self.l20);
        // β_i/V_i from one division, 1/(V1 V2), instead of two: the divider
        // is the busiest unit of a closed-loop step (docs/numerics.md).
        let r = 1.0 / (v1 * v2);
        let (e1, e2) = (self.beta_eff(p1) * (v2 * r), self.beta_eff(p2) * (v1 * r));
        // ṗ_i = (β_i/V_i)(q_i ∓ A_i ẋ_p), arranged as (β_i/V_i)q_i ∓
        // (β_i/V_i)A_i ẋ_p with the valve weighting its own flows: the
        // factors depend on x_p, ẋ_p and the spool only, which an integrator
        // stage has early, so that from the pressure to its rate there is
        // only the valve's flow law and one subtraction (for the 4-way
        // valve: the port's pressure drop, its square root, one
        // multiplication; the critical path of the step, docs/numerics.md).
        let (c1, c2) = (e1 * (self.a1 * v_p), e2 * (self.a2 * v_p));
        let (q1e, q2e) = self.valve.flows_weighted(s, &self.pressures_at(xa), e1, e2);
        let mut dp1 = q1e - c1;
        let mut dp2 = q2e + c2;
        // At the cavitation floor a chamber cannot fall further: vapour
        // fills it. Branching on the pressure (known at the start of a
        // stage) keeps the check off the rate's dependency chain.
        if p1 <= self.p_cav {
            dp1 = no_fall(dp1);
        }
        if p2 <= self.p_cav {
            dp2 = no_fall(dp2);
        }
        d[0] = dp1;
        d[1] = dp2;
        self.valve.derivatives(&xa[2..], u, &mut d[2..]);
    }

    /// The stiffest actuator mode is a chamber pressure against its valve
    /// port ([`Valve::max_stable_step`], with the smaller chamber at this x_p).
    /// Near supply or tank pressure this falls to the base step; mid-stroke
    /// at working pressures it is milliseconds.
    fn max_stable_step(&self, x_p: f64, xa: &[f64], u: f64) -> f64 {
        let v1 = self.a1 * floor(self.l10 + x_p, 0.01 * self.l10);
        let v2 = self.a2 * floor(self.l20 - x_p, 0.01 * self.l20);
        self.valve.max_stable_step(self.beta / v1.min(v2), self.valve.opening(&xa[2..], u), u, &self.pressures_at(xa), 0.0)
    }

    /// The cavitation floor, as `max(p, p_cav)` (a NaN pressure becomes
    /// p_cav), taken as a branch: it is almost never active, and a `max`
    /// would add its latency to every step's dependency chain.
    #[inline(always)]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // `!(p >= p_cav)` is `max`'s NaN rule
    fn project(&self, xa: &mut [f64]) {
        if !(xa[0] >= self.p_cav) {
            xa[0] = floor_at(self.p_cav);
        }
        if !(xa[1] >= self.p_cav) {
            xa[1] = floor_at(self.p_cav);
        }
    }
}

/// max(a, lo) for the chamber lengths, as a compare and select (a NaN
/// length stays NaN, where `f64::max` would give `lo`; the runner stops on
/// a non-finite state either way).
#[inline(always)]
fn floor(a: f64, lo: f64) -> f64 {
    if a < lo { lo } else { a }
}

/// A rate that may not be negative (a chamber at the cavitation floor):
/// out of line and cold so that the check stays a predicted branch.
#[cold]
#[inline(never)]
fn no_fall(d: f64) -> f64 {
    if d < 0.0 { 0.0 } else { d }
}

/// The cavitation floor itself, out of line for the same reason.
#[cold]
#[inline(never)]
fn floor_at(p_cav: f64) -> f64 {
    p_cav
}

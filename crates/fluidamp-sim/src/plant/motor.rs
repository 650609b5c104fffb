//! Valve-controlled hydraulic motor driving a rack through a pinion, the
//! truth model, in the rack coordinate x (positive: rack extends, the arm's
//! reach r grows).
//!
//! A motor of displacement D_m [m³/rad] turns a pinion of pitch radius r_p,
//! so the shaft angle is φ = x/r_p and the rack force is the motor torque
//! over r_p:
//!   F_a = (p1 − p2) D_m/r_p,
//!   ṗ1 = β/V1 (q1 − D_m φ̇ − q_l),  ṗ2 = β/V2 (q2 + D_m φ̇ + q_l),
//!   φ̇ = ẋ/r_p,  q_l = C_l (p1 − p2)   (cross-port leakage),
//! with constant chamber volumes V1, V2 (motor, lines and manifold: they do
//! not change with the shaft angle). The valve is any [`Valve`], as on the
//! cylinder (the scenarios' default: the reference rig's critically lapped
//! matched 4-way valve with turbulent orifices and a second-order spool,
//! valve/four_way.rs), and a chamber cannot fall below the cavitation floor. Pressures are gauge.
//!
//! The controller's model of this drive (fluidamp-core motor.rs) is an ideal
//! actuator plus the linear spring K = β A² (1/V1 + 1/V2), A = D_m/r_p, and
//! no leakage: [`IdealMotorPlant`] is that model as a plant.

use super::valve::{AnyValve, Pressures, Valve};
use super::{ActuatorPlant, ActuatorReadout};
use fluidamp_core::motor::HydraulicMotorModel;

/// Parameters of the hydraulic motor truth plant [SI, pressures gauge], on
/// the valve `V` (the scenarios': [`AnyValve`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HydraulicMotorPlant<V: Valve = AnyValve> {
    /// Motor displacement D_m [m³/rad] (20 cm³/rev = 20e-6/(2π)).
    pub d_m: f64,
    /// Pinion pitch radius r_p [m].
    pub r_p: f64,
    /// Chamber volumes, lines included [m³].
    pub v1: f64,
    pub v2: f64,
    /// Bulk modulus of the oil [Pa].
    pub beta: f64,
    /// Cross-port leakage coefficient C_l [m³/(s·Pa)]: q_l = C_l (p1 − p2).
    pub leakage: f64,
    /// Supply and tank pressure [Pa, gauge].
    pub p_s: f64,
    pub p_t: f64,
    /// Cavitation floor [Pa, gauge].
    pub p_cav: f64,
    /// The servo valve between supply, tank and the ports.
    pub valve: V,
    /// Port-2 pressure at rest at t = 0 [Pa, gauge]; p1 follows from F_a(0).
    pub p2_init: f64,
}

impl<V: Valve> HydraulicMotorPlant<V> {
    /// Equivalent rack area A = D_m/r_p [m²]: F_a = A (p1 − p2).
    #[inline(always)]
    pub fn area(&self) -> f64 {
        self.d_m / self.r_p
    }

    /// The pressures the valve connects at the actuator state.
    #[inline(always)]
    fn pressures_at(&self, xa: &[f64]) -> Pressures {
        Pressures { p1: xa[0], p2: xa[1], p_s: self.p_s, p_t: self.p_t }
    }

    /// Rate at which leakage decays a trapped pressure difference with the
    /// valve shut and the rack still, d(p1 − p2)/dt = −λ (p1 − p2):
    /// λ = β C_l (1/V1 + 1/V2) [1/s].
    pub fn leakage_decay_rate(&self) -> f64 {
        self.beta * self.leakage * (1.0 / self.v1 + 1.0 / self.v2)
    }
}

impl<V: Valve> ActuatorPlant for HydraulicMotorPlant<V> {
    // p1, p2, then the valve's (same layout as HydraulicPlant)
    const N: usize = 2 + V::N;

    fn init(&self, _x: f64, f_a: f64, xa: &mut [f64]) {
        xa[1] = self.p2_init;
        xa[0] = self.p2_init + f_a / self.area();
        self.valve.init(&mut xa[2..]);
    }

    #[inline(always)]
    fn force(&self, _x: f64, xa: &[f64]) -> f64 {
        (xa[0] - xa[1]) * self.area()
    }

    fn readout(&self, x: f64, xa: &[f64], u: f64) -> ActuatorReadout {
        let s = self.valve.opening(&xa[2..], u);
        let (q1, _) = self.valve.flows(s, &self.pressures_at(xa));
        ActuatorReadout { f_a: self.force(x, xa), p1: xa[0], p2: xa[1], q1 }
    }

    #[inline(always)]
    fn derivatives(&self, _x: f64, v: f64, xa: &[f64], u: f64, d: &mut [f64]) {
        let (p1, p2) = (xa[0], xa[1]);
        let s = self.valve.opening(&xa[2..], u);
        let (q1, q2) = self.valve.flows(s, &self.pressures_at(xa));
        // Displacement flow D_m φ̇ = D_m v / r_p = A v.
        let q_m = self.area() * v;
        let q_l = self.leakage * (p1 - p2);
        let mut dp1 = self.beta / self.v1 * (q1 - q_m - q_l);
        let mut dp2 = self.beta / self.v2 * (q2 + q_m + q_l);
        // At the cavitation floor a chamber cannot fall further: vapour fills it.
        if p1 <= self.p_cav && dp1 < 0.0 {
            dp1 = 0.0;
        }
        if p2 <= self.p_cav && dp2 < 0.0 {
            dp2 = 0.0;
        }
        d[0] = dp1;
        d[1] = dp2;
        self.valve.derivatives(&xa[2..], u, &mut d[2..]);
    }

    fn project(&self, xa: &mut [f64]) {
        xa[0] = xa[0].max(self.p_cav);
        xa[1] = xa[1].max(self.p_cav);
    }

    /// The cylinder's bound ([`Valve::max_stable_step`]) with the motor's constant
    /// port volumes, plus the cross-port leakage's own rate β(1/V1 + 1/V2)·leakage.
    fn max_stable_step(&self, _x: f64, xa: &[f64], u: f64) -> f64 {
        let leak = self.beta * (1.0 / self.v1 + 1.0 / self.v2) * self.leakage;
        self.valve.max_stable_step(self.beta / self.v1.min(self.v2), self.valve.opening(&xa[2..], u), u, &self.pressures_at(xa), leak)
    }
}

/// The controller's motor model as a plant: an ideal kinematic actuator
/// x_I driven at ẋ_I = γ_q(sgn u, F_a) u (eq. 9-10 with A1 = A2 = D_m/r_p)
/// through the linear fluid spring F_a = K (x_I − x), K = β A² (1/V1 + 1/V2)
/// (eq. 7 with fixed volumes); no spool lag, no leakage, no losses. With it
/// the energy ledger closes to integration accuracy (plant/ideal.rs is the
/// same for the cylinder).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealMotorPlant {
    pub model: HydraulicMotorModel,
}

impl ActuatorPlant for IdealMotorPlant {
    const N: usize = 1; // x_I [m]

    fn init(&self, x: f64, f_a: f64, xa: &mut [f64]) {
        xa[0] = x + f_a / self.model.stiffness();
    }

    #[inline]
    fn force(&self, x: f64, xa: &[f64]) -> f64 {
        self.model.stiffness() * (xa[0] - x)
    }

    fn readout(&self, x: f64, xa: &[f64], _u: f64) -> ActuatorReadout {
        ActuatorReadout { f_a: self.force(x, xa), p1: f64::NAN, p2: f64::NAN, q1: f64::NAN }
    }

    #[inline]
    fn derivatives(&self, x: f64, _v: f64, xa: &[f64], u: f64, d: &mut [f64]) {
        let f_a = self.force(x, xa);
        d[0] = self.model.gamma_q(u >= 0.0, f_a) * u;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::rk4;
    use crate::plant::valve::{FourWay, Spool};

    /// 20 cm³/rev on a 25 mm pinion, 25 cm³ per side (the reference reach drive).
    fn plant(spool_hz: f64, leakage: f64) -> HydraulicMotorPlant<FourWay> {
        HydraulicMotorPlant {
            d_m: 20e-6 / (2.0 * core::f64::consts::PI),
            r_p: 0.025,
            v1: 25e-6,
            v2: 25e-6,
            beta: 1.0e9,
            leakage,
            p_s: 6.895e6,
            p_t: 0.0,
            p_cav: -0.95e5,
            valve: FourWay { k_v: 3.0e-8, dp_reg: 1.0e3, spool: Spool::from_hz(spool_hz, 0.7) },
            p2_init: 3.0e6,
        }
    }

    #[test]
    fn init_gives_the_force_and_force_is_dp_times_dm_over_rp() {
        let p = plant(100.0, 1e-13);
        let mut xa = [0.0; 4];
        p.init(0.0, 150.0, &mut xa);
        assert!((p.force(0.0, &xa) - 150.0).abs() < 1e-9);
        assert!(((xa[0] - xa[1]) * p.d_m / p.r_p - 150.0).abs() < 1e-9);
    }

    #[test]
    fn valve_open_positive_raises_p1_and_pushes_the_rack_positive() {
        // Rack held still: u > 0 fills port 1 and drains port 2, so the
        // force (and, on a free rack, the velocity) turns positive.
        for spool_hz in [0.0, 100.0] {
            let p = plant(spool_hz, 1e-13);
            let mut x = [0.0; 4];
            p.init(0.0, 0.0, &mut x);
            let (h, u) = (1e-5, 0.1);
            for k in 0..200 {
                rk4(|_, s: &[f64; 4], d: &mut [f64; 4]| p.derivatives(0.0, 0.0, s, u, d), k as f64 * h, &mut x, h, 4);
            }
            assert!(x[0] > p.p2_init && x[1] < p.p2_init, "{spool_hz} Hz: p1 {} p2 {}", x[0], x[1]);
            assert!(p.force(0.0, &x) > 0.0);
            // Free rack of 12 kg: the velocity follows the force.
            let (m, mut s) = (12.0, [0.0; 6]);
            p.init(0.0, 0.0, &mut s[2..]);
            for k in 0..2000 {
                rk4(
                    |_, y: &[f64; 6], d: &mut [f64; 6]| {
                        d[0] = y[1];
                        d[1] = p.force(y[0], &y[2..]) / m;
                        p.derivatives(y[0], y[1], &y[2..], u, &mut d[2..]);
                    },
                    k as f64 * h,
                    &mut s,
                    h,
                    6,
                );
            }
            assert!(s[1] > 0.0 && s[0] > 0.0, "{spool_hz} Hz: v {} x {}", s[1], s[0]);
            // And u < 0 the other way.
            let mut x = [0.0; 4];
            p.init(0.0, 0.0, &mut x);
            x[2] = -0.1;
            let mut d = [0.0; 4];
            p.derivatives(0.0, 0.0, &x, -0.1, &mut d);
            assert!(d[0] < 0.0 && d[1] > 0.0);
        }
    }

    #[test]
    fn static_pressure_balance_with_the_rack_blocked() {
        // Valve open u > 0, rack blocked, leakage C_l: in steady state the
        // flow in through the supply land equals the leakage equals the flow
        // out through the tank land, k√(p_s − p1) = C_l(p1 − p2) = k√(p2 − p_t),
        // so p1 + p2 = p_s + p_t, and the leakage flow sets the difference.
        let p = HydraulicMotorPlant { leakage: 2e-12, ..plant(0.0, 0.0) };
        let mut x = [0.0; 4];
        p.init(0.0, 0.0, &mut x);
        let (h, u) = (1e-5, 0.2);
        for k in 0..200_000 {
            rk4(|_, s: &[f64; 4], d: &mut [f64; 4]| p.derivatives(0.0, 0.0, s, u, d), k as f64 * h, &mut x, h, 4);
        }
        let (p1, p2) = (x[0], x[1]);
        assert!((p1 + p2 - (p.p_s + p.p_t)).abs() < 1e-3, "p1 + p2 = {}", p1 + p2);
        let k = p.valve.k_v * u;
        assert!((k * (p.p_s - p1).sqrt() / (p.leakage * (p1 - p2)) - 1.0).abs() < 1e-6);
        // Without leakage the blocked rack sees the full supply difference.
        let p = plant(0.0, 0.0);
        let mut x = [0.0; 4];
        p.init(0.0, 0.0, &mut x);
        for k in 0..100_000 {
            rk4(|_, s: &[f64; 4], d: &mut [f64; 4]| p.derivatives(0.0, 0.0, s, 0.5, d), k as f64 * 1e-5, &mut x, 1e-5, 4);
        }
        assert!((x[0] - p.p_s).abs() < 1e3 && (x[1] - p.p_t).abs() < 1e3, "{} {}", x[0], x[1]);
    }

    #[test]
    fn leakage_decays_a_trapped_pressure_difference_at_beta_cl_sum_inv_v() {
        // Valve shut (critically lapped: no flow at s = 0), rack still:
        // d(p1 − p2)/dt = −β C_l (1/V1 + 1/V2)(p1 − p2), unequal volumes.
        let p = HydraulicMotorPlant { v2: 40e-6, ..plant(0.0, 1e-12) };
        let lam = p.leakage_decay_rate();
        assert!((lam - 1e9 * 1e-12 * (1.0 / 25e-6 + 1.0 / 40e-6)).abs() < 1e-12);
        let mut x = [0.0; 4];
        p.init(0.0, 400.0, &mut x);
        let dp0 = x[0] - x[1];
        let (h, t_end) = (1e-4, 0.02);
        let n = (t_end / h) as usize;
        for k in 0..n {
            rk4(|_, s: &[f64; 4], d: &mut [f64; 4]| p.derivatives(0.0, 0.0, s, 0.0, d), k as f64 * h, &mut x, h, 4);
        }
        let expect = dp0 * (-lam * t_end).exp();
        assert!(((x[0] - x[1]) / expect - 1.0).abs() < 1e-9, "{} vs {expect}", x[0] - x[1]);
        // The mean pressure weighted by volume is conserved (leakage moves oil between ports).
        let m0 = p.v1 * (p.p2_init + dp0) + p.v2 * p.p2_init;
        assert!(((p.v1 * x[0] + p.v2 * x[1]) / m0 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ideal_plant_is_the_controllers_model() {
        let model = HydraulicMotorModel::new(20e-6 / (2.0 * core::f64::consts::PI), 0.025, 25e-6, 25e-6, 1.0e9, 6.895e6, 0.0, 3.0e-8).unwrap();
        let ip = IdealMotorPlant { model };
        let mut xa = [0.0];
        ip.init(0.03, 120.0, &mut xa);
        assert!((ip.force(0.03, &xa) - 120.0).abs() < 1e-9);
        let mut d = [0.0];
        ip.derivatives(0.03, 0.0, &xa, 0.4, &mut d);
        assert_eq!(d[0], model.gamma_q(true, ip.force(0.03, &xa)) * 0.4);
        // Same stiffness as the truth plant's small-signal spring β A²(1/V1 + 1/V2).
        let p = plant(0.0, 0.0);
        let a = p.area();
        assert!((model.stiffness() / (p.beta * a * a * (1.0 / p.v1 + 1.0 / p.v2)) - 1.0).abs() < 1e-12);
    }
}

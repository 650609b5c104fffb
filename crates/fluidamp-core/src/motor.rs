//! Hydraulic motor driving a rack and pinion, as an ideal kinematic
//! actuator plus a fluid spring (paper eq. 5-10 and 24-27 with fixed
//! chamber volumes), in the rack's coordinate.
//!
//! A motor of displacement D_m [m³/rad] on a pinion of radius r_p moves the
//! rack like a symmetric cylinder of area A = D_m/r_p. Its chamber volumes
//! V1, V2 (motor, lines, manifold) do not change with the shaft angle, so
//! the spring of eq. 7 is linear: K = β A² (1/V1 + 1/V2), ∂K/∂x_I = 0, and
//! eq. 27 gives γ1 = γ_q. Cross-port leakage is left to the truth plant: it
//! only removes spring energy, so it costs tracking, never passivity.

use crate::actuator::{ActuatorModel, Gains, Sensed};
use crate::error::{positive, ParamError};
use crate::hydraulic::HydraulicModel;

/// A valve-controlled hydraulic motor with rack and pinion as the
/// controller sees it [SI]. Construct with [`HydraulicMotorModel::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HydraulicMotorModel {
    /// Motor displacement D_m [m³/rad].
    pub d_m: f64,
    /// Pinion pitch radius r_p [m].
    pub r_p: f64,
    /// Chamber volumes, lines included [m³].
    pub v1: f64,
    pub v2: f64,
    /// The same valve and oil as a symmetric cylinder of area D_m/r_p
    /// (supplies γ_q, eq. 10, with A1 = A2).
    valve: HydraulicModel,
}

impl HydraulicMotorModel {
    /// Validates every field (> 0; supply above tank).
    #[allow(clippy::too_many_arguments)]
    pub fn new(d_m: f64, r_p: f64, v1: f64, v2: f64, beta: f64, p_s: f64, p_t: f64, k_v: f64) -> Result<Self, ParamError> {
        positive("d_m", d_m)?;
        positive("r_p", r_p)?;
        positive("v1", v1)?;
        positive("v2", v2)?;
        let a = d_m / r_p;
        let valve = HydraulicModel::new(a, a, v1 / a, v2 / a, beta, p_s, p_t, k_v)?;
        Ok(Self { d_m, r_p, v1, v2, valve })
    }

    /// Equivalent rack area A = D_m/r_p [m²]: F_a = A (p1 − p2).
    pub fn area(&self) -> f64 {
        self.d_m / self.r_p
    }

    /// Bulk modulus, supply, tank, valve gain (as given to `new`).
    pub fn beta(&self) -> f64 {
        self.valve.beta
    }
    pub fn p_s(&self) -> f64 {
        self.valve.p_s
    }
    pub fn p_t(&self) -> f64 {
        self.valve.p_t
    }
    pub fn k_v(&self) -> f64 {
        self.valve.k_v
    }

    /// Fluid-spring stiffness K = β A² (1/V1 + 1/V2), eq. 7 with fixed volumes [N/m].
    pub fn stiffness(&self) -> f64 {
        let a = self.area();
        self.valve.beta * a * a * (1.0 / self.v1 + 1.0 / self.v2)
    }

    /// Loaded velocity gain γ_q(sgn u, F_a) of the rack, eq. 10 with A1 = A2 [m/s].
    pub fn gamma_q(&self, u_nonneg: bool, f_a: f64) -> f64 {
        self.valve.gamma_q(u_nonneg, f_a)
    }
}

impl ActuatorModel for HydraulicMotorModel {
    fn stiffness(&self, _s: &Sensed) -> f64 {
        HydraulicMotorModel::stiffness(self)
    }
    fn gamma_q(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        HydraulicMotorModel::gamma_q(self, u_nonneg, s.f_a)
    }
    /// γ1 = γ_q: ∂K/∂x_I = 0 in eq. 27.
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        HydraulicMotorModel::gamma_q(self, u_nonneg, s.f_a)
    }
    /// W = F_a²/(2K), eq. 24 with a constant K [J].
    fn storage(&self, s: &Sensed) -> f64 {
        0.5 * s.f_a * s.f_a / HydraulicMotorModel::stiffness(self)
    }
}

/// A hydraulic drive of a multi-DOF mechanism: a cylinder (eq. 5-10) or a
/// motor through a rack and pinion (this file). One type for every axis,
/// so an n-DOF controller holds `[HydraulicDrive; N]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HydraulicDrive {
    Cylinder(HydraulicModel),
    Motor(HydraulicMotorModel),
}

impl ActuatorModel for HydraulicDrive {
    fn stiffness(&self, s: &Sensed) -> f64 {
        match self {
            Self::Cylinder(m) => ActuatorModel::stiffness(m, s),
            Self::Motor(m) => ActuatorModel::stiffness(m, s),
        }
    }
    fn gamma_q(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        match self {
            Self::Cylinder(m) => ActuatorModel::gamma_q(m, u_nonneg, s),
            Self::Motor(m) => ActuatorModel::gamma_q(m, u_nonneg, s),
        }
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        match self {
            Self::Cylinder(m) => ActuatorModel::gamma_1(m, u_nonneg, s),
            Self::Motor(m) => ActuatorModel::gamma_1(m, u_nonneg, s),
        }
    }
    fn storage(&self, s: &Sensed) -> f64 {
        match self {
            Self::Cylinder(m) => ActuatorModel::storage(m, s),
            Self::Motor(m) => ActuatorModel::storage(m, s),
        }
    }
    /// The cylinder's own one-solve `gains` (hydraulic.rs), not the default.
    fn gains(&self, s: &Sensed) -> Gains {
        match self {
            Self::Cylinder(m) => ActuatorModel::gains(m, s),
            Self::Motor(m) => ActuatorModel::gains(m, s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn motor() -> HydraulicMotorModel {
        // 20 cm³/rev on a 25 mm pinion, 25 cm³ per side (docs/scenarios.md).
        HydraulicMotorModel::new(20e-6 / (2.0 * core::f64::consts::PI), 0.025, 25e-6, 25e-6, 1.0e9, 6.895e6, 0.0, 3.0e-8).unwrap()
    }

    #[test]
    fn stiffness_is_the_hand_value_and_storage_is_f2_over_2k() {
        let m = motor();
        let a = m.area();
        assert_relative_eq!(m.stiffness(), 1.0e9 * a * a * 2.0 / 25e-6, max_relative = 1e-12);
        let s = Sensed::new(0.1, 300.0, 0.0);
        assert_relative_eq!(ActuatorModel::storage(&m, &s), 300.0 * 300.0 / (2.0 * m.stiffness()), max_relative = 1e-12);
    }

    #[test]
    fn gamma_q_is_the_symmetric_valve_law() {
        // A1 = A2 = A: v = k_v u √((A P_s − F_a)/(2A³)) for u ≥ 0, P_t = 0.
        let m = motor();
        let a = m.area();
        for f in [-400.0, 0.0, 250.0] {
            assert_relative_eq!(m.gamma_q(true, f), m.k_v() * libm::sqrt((a * m.p_s() - f) / (2.0 * a * a * a)), max_relative = 1e-12);
            assert_relative_eq!(m.gamma_q(false, f), m.k_v() * libm::sqrt((a * m.p_s() + f) / (2.0 * a * a * a)), max_relative = 1e-12);
        }
        let s = Sensed::new(0.0, 100.0, 0.0);
        assert_eq!(ActuatorModel::gamma_1(&m, true, &s), ActuatorModel::gamma_q(&m, true, &s));
    }

    #[test]
    fn drive_dispatches() {
        let m = motor();
        let d = HydraulicDrive::Motor(m);
        let s = Sensed::new(0.05, 120.0, 0.0);
        assert_eq!(d.stiffness(&s), m.stiffness());
        assert_eq!(motor().d_m, m.d_m);
        assert_eq!(HydraulicMotorModel::new(0.0, 0.025, 25e-6, 25e-6, 1.0e9, 6.895e6, 0.0, 3e-8).unwrap_err().field, "d_m");
    }
}

//! The controller's own model as a plant: an ideal kinematic actuator x_I
//! driven at ẋ_I = γ_q(sgn u, F_a) u (eq. 9-10) through a linear fluid
//! spring F_a = K(x_I)(x_I − x_p) (eq. 5-8), no spool lag, no losses. Used to
//! check that the energy ledger closes where the controller's model is
//! exact.

use super::{ActuatorPlant, ActuatorReadout};
use fluidamp_core::hydraulic::HydraulicModel;

/// Model-consistent hydraulic actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdealHydraulicPlant {
    pub model: HydraulicModel,
}

impl ActuatorPlant for IdealHydraulicPlant {
    const N: usize = 1; // x_I

    fn init(&self, x_p: f64, f_a: f64, xa: &mut [f64]) {
        xa[0] = self.model.x_i_from(f_a, x_p);
    }

    #[inline]
    fn force(&self, x_p: f64, xa: &[f64]) -> f64 {
        self.model.stiffness(xa[0]) * (xa[0] - x_p)
    }

    fn readout(&self, x_p: f64, xa: &[f64], _u: f64) -> ActuatorReadout {
        ActuatorReadout { f_a: self.force(x_p, xa), p1: f64::NAN, p2: f64::NAN, q1: f64::NAN }
    }

    #[inline]
    fn derivatives(&self, x_p: f64, _v_p: f64, xa: &[f64], u: f64, d: &mut [f64]) {
        let f_a = self.force(x_p, xa);
        d[0] = self.model.gamma_q(u >= 0.0, f_a) * u;
    }
}

//! `kind = "constant"`: a fixed valve command, whatever the measurements
//! (open loop, for trying a plant).

use super::ControllerKind;
use crate::scenario::ControllerVisitor;
use fluidamp_core::actuator::{ActuatorModel, Sensed};
use fluidamp_core::config::RigValve;
use fluidamp_core::control::{Controller, Output, Reenable};
use fluidamp_core::ParamError;
use serde::{Deserialize, Serialize};

/// The `[controller]` table of `kind = "constant"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantSpec {
    /// Controller rate [Hz].
    pub rate_hz: f64,
    /// The command u ∈ [−1, 1] [-].
    pub u: f64,
}

/// The law: u always, on the actuator model `A` for the ledger's storage.
#[derive(Debug, Clone, Copy)]
pub struct Constant<A> {
    model: A,
    u: f64,
}

impl<A: ActuatorModel> Controller for Constant<A> {
    type State = ();
    fn init(&self, _s: &Sensed) {}
    fn update(&self, _st: &mut (), _s: &Sensed, _dt: f64) -> Output {
        Output { u: self.u, ..Output::default() }
    }
    fn rho(&self) -> f64 {
        1.0
    }
    fn m_v(&self) -> f64 {
        0.0
    }
    fn fluid_storage(&self, s: &Sensed) -> f64 {
        self.model.storage(s)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        self.model.gamma_1(u_nonneg, s)
    }
}

impl<A: ActuatorModel> Reenable for Constant<A> {
    fn reset_to(&self, _st: &mut (), _s: &Sensed, _v_p: f64) {}
    fn update_scaled(&self, st: &mut (), s: &Sensed, dt: f64, _rho_scale: f64) -> Output {
        self.update(st, s, dt)
    }
}

impl ControllerKind for ConstantSpec {
    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }
    fn rho(&self) -> f64 {
        1.0
    }
    fn visit<A: ActuatorModel + Copy + 'static, V: ControllerVisitor>(&self, model: A, _m_p: f64, _rig: &RigValve, _ts: f64, v: V) -> Result<V::Out, ParamError> {
        if !(self.u.abs() <= 1.0) {
            return Err(ParamError { field: "u", value: self.u, requirement: "in [-1, 1]" });
        }
        Ok(v.visit(Constant { model, u: self.u }))
    }
}

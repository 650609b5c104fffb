//! `kind = "coordination"`: the paper's passive virtual-coordination
//! controller (fluidamp-core control/coordination.rs; its table, config.rs).

use super::ControllerKind;
use crate::scenario::ControllerVisitor;
use fluidamp_core::actuator::ActuatorModel;
use fluidamp_core::config::RigValve;
use fluidamp_core::control::Coordination;
use fluidamp_core::ParamError;

/// The coordination controller's settings (defined once, in fluidamp-core).
pub type CoordinationSpec = fluidamp_core::config::CoordinationConfig;

impl ControllerKind for CoordinationSpec {
    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }
    fn rho(&self) -> f64 {
        self.rho
    }
    fn visit<A: ActuatorModel + Copy + 'static, V: ControllerVisitor>(&self, model: A, m_p: f64, rig: &RigValve, ts: f64, v: V) -> Result<V::Out, ParamError> {
        Ok(v.visit(Coordination::new(self.build(model, m_p, rig, ts)?)))
    }
}

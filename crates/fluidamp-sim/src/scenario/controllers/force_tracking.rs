//! `kind = "force_tracking"`: the baseline, force tracking with velocity
//! positive feedback (fluidamp-core control/force_tracking.rs; its table,
//! config.rs).

use super::ControllerKind;
use crate::scenario::ControllerVisitor;
use fluidamp_core::actuator::ActuatorModel;
use fluidamp_core::config::RigValve;
use fluidamp_core::control::ForceTracking;
use fluidamp_core::ParamError;

/// The baseline's settings (defined once, in fluidamp-core).
pub type ForceTrackingSpec = fluidamp_core::config::ForceTrackingConfig;

impl ControllerKind for ForceTrackingSpec {
    fn rate_hz(&self) -> f64 {
        self.rate_hz
    }
    fn rho(&self) -> f64 {
        self.rho
    }
    /// The rig's valve does not enter this law.
    fn visit<A: ActuatorModel + Copy + 'static, V: ControllerVisitor>(&self, model: A, m_p: f64, _rig: &RigValve, ts: f64, v: V) -> Result<V::Out, ParamError> {
        Ok(v.visit(ForceTracking::new(self.build(model, m_p, ts)?)))
    }
}

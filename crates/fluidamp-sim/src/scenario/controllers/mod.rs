//! The controller kinds a one-axis scenario names in `controller.kind`:
//! each is its `[controller]` table, a [`ControllerKind`], in a file of its
//! own here, and one line in [`registry!`] below. A kind builds its law on
//! the actuator model of the scenario's plant ([`ActuatorModel`]) and hands
//! it to a [`ControllerVisitor`], which runs it (supervised or not) on the
//! rig; the law itself may live in the same file or, for the real-time
//! core, in fluidamp-core (the shipped two do). The polar arm's n-DOF
//! controller is arm/scenario.rs's.

use super::ControllerVisitor;
use fluidamp_core::actuator::ActuatorModel;
use fluidamp_core::config::RigValve;
use fluidamp_core::ParamError;
use serde::{Deserialize, Serialize};

/// A one-axis controller's `[controller]` table and how it builds its law.
pub trait ControllerKind: Clone + PartialEq + core::fmt::Debug + Serialize + serde::de::DeserializeOwned {
    /// Control rate `rate_hz` [Hz].
    fn rate_hz(&self) -> f64;
    /// Amplification `rho` [-].
    fn rho(&self) -> f64;
    /// The law on actuator model `model`, the observer's nominal moving mass
    /// `m_p` [kg], the rig's valve and loop delay `rig` (for defaults), at
    /// period `ts` [s], handed to `v`; or the first parameter out of range.
    fn visit<A: ActuatorModel + Copy + 'static, V: ControllerVisitor>(&self, model: A, m_p: f64, rig: &RigValve, ts: f64, v: V) -> Result<V::Out, ParamError>;
}

/// The controller kinds, one line each: `Variant(module::Type) = "name"`
/// declares the file scenario/controllers/module.rs and makes its
/// `Type: ControllerKind` the `[controller]` table of `kind = "name"`,
/// [`ControllerSpec::Variant`].
macro_rules! registry {
    ($($(#[$doc:meta])* $variant:ident($module:ident :: $ty:ident) = $name:literal,)+) => {
        $(mod $module;)+
        $(pub use $module::$ty;)+

        /// Controller: the `[controller]` table, its `kind` one of [`ControllerSpec::KINDS`].
        #[derive(Debug, Clone, PartialEq, Serialize)]
        #[serde(tag = "kind")]
        pub enum ControllerSpec {
            $($(#[$doc])* #[serde(rename = $name)] $variant($ty),)+
        }

        /// The kind first, then the table of that kind, so that an error
        /// names its whole key (`controller.valve_model.plan_periods`),
        /// which serde's tagged enums do not.
        impl<'de> Deserialize<'de> for ControllerSpec {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let (kind, v) = crate::scenario::tagged(d)?;
                match kind.as_deref() {
                    $(Some($name) => crate::scenario::nested(v).map(Self::$variant),)+
                    Some(k) => Err(crate::scenario::unknown_kind(k, Self::KINDS)),
                    None => Err(crate::scenario::nested_error(".", "missing field `kind`")),
                }
            }
        }

        impl ControllerSpec {
            /// Every `controller.kind` a scenario may name.
            pub const KINDS: &'static [&'static str] = &[$($name),+];

            /// Its `kind`.
            pub fn kind(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => $name,)+
                }
            }

            /// Controller rate [Hz], whatever the kind.
            pub fn rate_hz(&self) -> f64 {
                match self {
                    $(Self::$variant(c) => c.rate_hz(),)+
                }
            }

            /// Amplification ρ [-], whatever the kind.
            pub fn rho(&self) -> f64 {
                match self {
                    $(Self::$variant(c) => c.rho(),)+
                }
            }

            /// The law ([`ControllerKind::visit`]), whatever the kind.
            pub fn visit<A: ActuatorModel + Copy + 'static, V: ControllerVisitor>(&self, model: A, m_p: f64, rig: &RigValve, ts: f64, v: V) -> Result<V::Out, ParamError> {
                match self {
                    $(Self::$variant(c) => c.visit(model, m_p, rig, ts, v),)+
                }
            }
        }
    };
}

registry! {
    /// The paper's passive virtual-coordination controller.
    Coordination(coordination::CoordinationSpec) = "coordination",
    /// The baseline: force tracking with velocity positive feedback.
    ForceTracking(force_tracking::ForceTrackingSpec) = "force_tracking",
}

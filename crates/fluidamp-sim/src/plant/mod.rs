//! Truth plants: what the actuator does, independent of what the
//! controller believes. The mechanical side of an axis (mass, friction,
//! gravity, stops, walls, payloads) lives in [`crate::mechanics`]; an
//! actuator plant owns only its own states (pressures, spool, ...) and
//! returns the force it applies.
//!
//! Full state layout for one axis: `x[0] = x_p`, `x[1] = v_p`, then
//! `ActuatorPlant::N` actuator states from `x[2]`.

pub mod hydraulic;
pub mod ideal;
pub mod motor;
pub mod pneumatic;
pub mod valve;

pub use hydraulic::HydraulicPlant;
pub use ideal::IdealHydraulicPlant;
pub use motor::{HydraulicMotorPlant, IdealMotorPlant};
pub use pneumatic::{IdealPneumaticPlant, PneumaticPlant};

/// What an actuator reports to the sensors besides its force.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorReadout {
    /// Actuator force on the plant, +x_p [N].
    pub f_a: f64,
    /// Chamber pressures [Pa] (NaN where the model has none).
    pub p1: f64,
    pub p2: f64,
    /// Flow into the cap chamber [m³/s] (NaN where the model has none).
    pub q1: f64,
}

/// An actuator's own dynamics.
pub trait ActuatorPlant {
    /// Number of actuator states.
    const N: usize;
    /// Actuator states for a plant at rest at `x_p` [m] exerting `f_a` [N].
    fn init(&self, x_p: f64, f_a: f64, xa: &mut [f64]);
    /// Force and readings at the given state, with spool/command `u`.
    fn readout(&self, x_p: f64, xa: &[f64], u: f64) -> ActuatorReadout;
    /// Actuator force only (the hot path).
    fn force(&self, x_p: f64, xa: &[f64]) -> f64;
    /// Time derivatives of the actuator states.
    fn derivatives(&self, x_p: f64, v_p: f64, xa: &[f64], u: f64, d: &mut [f64]);
    /// Hard limits applied after each step (e.g. cavitation floor).
    fn project(&self, _xa: &mut [f64]) {}
    /// Chamber pressures [Pa] where the controller's actuator model needs
    /// them to evaluate its gains (the pneumatic model recovers its air
    /// masses from them); NaN for models that do not (the hydraulic one
    /// works from F_a and x_p). Used by the ledger inside every step.
    #[inline(always)]
    fn pressures(&self, _x_p: f64, _xa: &[f64]) -> (f64, f64) {
        (f64::NAN, f64::NAN)
    }
    /// The longest step [s] an explicit integrator can take from this state
    /// with command `u` without the actuator's own stiffest mode going
    /// unstable (RK4's real-axis limit with margin). 0 (the default): not
    /// analysed, so the runner never merges ticks for this plant.
    #[inline(always)]
    fn max_stable_step(&self, _x_p: f64, _xa: &[f64], _u: f64) -> f64 {
        0.0
    }
}

//! What the supervisor needs from the coordination controllers
//! (supervisor.rs): a restart from measured values and a scaled ρ.

use super::supervisor::{Reenable, ReenableN};
use super::{Controller, ControllerN, Coordination, CoordinationN, CoordinationNState, CoordinationState, Output, OutputN, SensedN};
use crate::actuator::{ActuatorModel, Sensed};
use crate::arm::Mechanism;

impl<A: ActuatorModel + Copy> Reenable for Coordination<A> {
    /// The state a fresh start gives (virtual mass on the tool, filters at
    /// the measured force), with the virtual mass and the observer moving
    /// at the measured velocity: v_E = 0, so the virtual mass brings no
    /// kinetic energy of its own relative to the tool.
    fn reset_to(&self, st: &mut CoordinationState, s: &Sensed, v_p: f64) {
        *st = self.init(s);
        st.v_v = v_p;
        st.obs.v = v_p;
        // While the fault was latched the valve held the safe command.
        st.valve = self.p.axis.valve.at_rest(self.p.axis.gains.u_safe);
    }

    /// The same law with F_d = rho_scale·ρ·F_h. The observer still sees the
    /// true F_h (scaling the measurement instead would corrupt its force
    /// model), so the scale goes into a copy of the parameters.
    fn update_scaled(&self, st: &mut CoordinationState, s: &Sensed, dt: f64, rho_scale: f64) -> Output {
        let mut c = *self;
        c.p.rho *= rho_scale;
        c.update(st, s, dt)
    }
}

impl<M: Mechanism<N> + Copy, A: ActuatorModel + Copy, const N: usize> ReenableN<N> for CoordinationN<M, A, N> {
    /// A fresh start at `s` with the virtual system and the joint observers
    /// moving at the measured joint velocities `v` (v_E = 0, as above).
    fn reset_to(&self, st: &mut CoordinationNState<N>, s: &SensedN<N>, v: &[f64; N]) {
        *st = self.init(s);
        st.v_v = *v;
        for (o, vj) in st.obs.iter_mut().zip(v) {
            o.v = *vj;
        }
        for (vs, axis) in st.valve.iter_mut().zip(&self.p.axes) {
            *vs = axis.valve.at_rest(axis.gains.u_safe);
        }
    }

    /// ρ scaled in a copy of the parameters, as for one axis.
    fn update_scaled(&self, st: &mut CoordinationNState<N>, s: &SensedN<N>, dt: f64, rho_scale: f64) -> OutputN<N> {
        let mut c = *self;
        c.p.rho *= rho_scale;
        c.update(st, s, dt)
    }
}

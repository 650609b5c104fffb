//! One prismatic axis (paper eq. 1): mechanics.rs's [`Axis`] (mass,
//! friction, gravity, stops, walls, payloads) driven by one actuator plant
//! in the axis' own coordinate (fluidamp-core's `Prismatic`: x_a = x_p,
//! J = 1), the operator on the same axis, one sensor bank.

use super::{AxisInfo, Eval, RigModel};
use crate::events::StepEvents;
use crate::human::{Drive, Human};
use crate::mechanics::{Axis, AxisStep};
use crate::plant::{ActuatorPlant, ActuatorReadout};
use crate::sensors::Sensors;
use fluidamp_core::actuator::Sensed;

/// A one-axis rig: mechanics, actuator, operator and sensors.
#[derive(Debug, Clone, Copy)]
pub struct AxisRig<P> {
    pub axis: Axis,
    pub actuator: P,
    pub human: Human,
    pub sensors: Sensors,
    /// True supply pressure, for a supply sensor [Pa] (NaN if none).
    pub p_s: f64,
}

/// The one axis: prismatic, the operator along it.
pub const AXIS: AxisInfo = AxisInfo { name: "x", rotary: false, handle: "x" };

/// The ODE state length of a one-axis rig (integrate.rs's [`crate::integrate::NX`]).
pub const AXIS_NX: usize = crate::integrate::NX;

/// The axis' own events (mechanics.rs).
impl<P> StepEvents<AXIS_NX> for AxisRig<P> {
    type Step = AxisStep;

    #[inline(always)]
    fn step(&self, t_event: f64) -> AxisStep {
        self.axis.step_at(t_event)
    }

    #[inline(always)]
    fn contacts(&self, st: &AxisStep, y: &[f64; AXIS_NX]) -> u32 {
        self.axis.contacts(st, y)
    }

    #[inline]
    fn contact_margin(&self, st: &AxisStep, contacts: u32, y: &[f64; AXIS_NX]) -> f64 {
        self.axis.contact_margin(st, contacts, y)
    }

    #[inline(always)]
    fn hold_contacts(&self, st: &mut AxisStep, contacts: u32) {
        self.axis.hold_contacts(st, contacts)
    }

    #[inline]
    fn payload_switch(&self, t0: f64, t1: f64) -> Option<f64> {
        self.axis.payload_switch(t0, t1)
    }
}

impl<P: ActuatorPlant> RigModel<1, AXIS_NX> for AxisRig<P> {
    const N_PLANT: usize = 2 + P::N;

    /// The walls stay packed; only the payload set and its mass change.
    #[inline(always)]
    fn next_step(&self, st: &mut AxisStep, t_event: f64) {
        st.sm = self.axis.step_mass(t_event);
    }

    #[inline(always)]
    fn eval(&self, st: &AxisStep, drive: &[Drive; 1], y: &[f64; AXIS_NX], u: &[f64; 1], d: Option<&mut [f64; AXIS_NX]>) -> Eval<1> {
        let (x_p, v_p) = (y[0], y[1]);
        let f_a = self.actuator.force(x_p, &y[2..]);
        let f_h = self.human.force_with(&drive[0], x_p, v_p);
        let e = self.axis.env_step(st, x_p, v_p);
        let (a, f_env) = self.axis.accel_in_step(&st.sm, &e, f_h, f_a);
        if let Some(d) = d {
            d[0] = v_p;
            d[1] = a;
            self.actuator.derivatives(x_p, v_p, &y[2..], u[0], &mut d[2..]);
        }
        Eval {
            q: [x_p],
            qd: [v_p],
            tau_h: [f_h],
            tau_a: [f_a],
            tau_env: [f_env],
            tau_friction: [e.f_friction],
            x_a: [x_p],
            v_a: [v_p],
            f_a: [f_a],
            f_h_a: [f_h],
            jac_a: [[1.0]],
            p: [x_p],
            pd: [v_p],
            f_h: [f_h],
            f_wall: [e.f_wall],
            m_payload: e.m_payload,
        }
    }

    #[inline(always)]
    fn tracking(&self, _st: &AxisStep, drive: &[Drive; 1], y: &[f64; AXIS_NX], _u: &[f64; 1]) -> ([f64; 1], [f64; 1]) {
        ([self.actuator.force(y[0], &y[2..])], [self.human.force_with(&drive[0], y[0], y[1])])
    }

    #[inline(always)]
    fn model_view(&self, _i: usize, x_a: f64, y: &[f64; AXIS_NX]) -> Sensed {
        let f_a = self.actuator.force(x_a, &y[2..]);
        // The pneumatic model's gains need the chamber pressures (NaN for hydraulic plants).
        let (p1, p2) = self.actuator.pressures(x_a, &y[2..]);
        Sensed { x_p: x_a, f_a, f_h: f64::NAN, p1, p2, p_s: f64::NAN }
    }

    #[inline(always)]
    fn actuator_position(&self, _i: usize, y: &[f64; AXIS_NX]) -> f64 {
        y[0]
    }

    fn human(&self) -> &[Human; 1] {
        core::array::from_ref(&self.human)
    }

    #[inline]
    fn readout(&self, _i: usize, e: &Eval<1>, y: &[f64; AXIS_NX], u: f64) -> ActuatorReadout {
        self.actuator.readout(e.x_a[0], &y[2..], u)
    }

    #[inline]
    fn spool(&self, _i: usize, y: &[f64; AXIS_NX], u: f64) -> f64 {
        // The spool is the third state of the valve plants (hydraulic, pneumatic).
        if P::N > 2 {
            y[4]
        } else {
            u
        }
    }

    #[inline]
    fn max_stable_step(&self, y: &[f64; AXIS_NX], u: &[f64; 1]) -> f64 {
        self.actuator.max_stable_step(y[0], &y[2..2 + P::N], u[0])
    }

    #[inline]
    fn project(&self, y: &mut [f64; AXIS_NX]) {
        self.actuator.project(&mut y[2..]);
    }

    /// The tool starts at rest at x0 with F_a = ρ F_h holding it (impedance
    /// operator), or with the actuator balancing the force profile's first value.
    fn equilibrium(&mut self, rho: f64, q0: [f64; 1]) -> [f64; AXIS_NX] {
        let x0 = q0[0];
        let e = self.axis.env(0.0, x0, 0.0);
        let f_a0 = match &mut self.human {
            Human::Impedance { stiffness, damping, preload, motion } => {
                let f_h0 = -e.f_static / (1.0 + rho);
                let (xh, vh) = motion.at(0.0);
                *preload = f_h0 - *stiffness * (xh - x0) - *damping * vh;
                rho * f_h0
            }
            Human::Force { .. } => -e.f_static - self.human.force(0.0, x0, 0.0),
        };
        let mut x = [0.0; AXIS_NX];
        x[0] = x0;
        self.actuator.init(x0, f_a0, &mut x[2..]);
        x
    }

    /// ½ M_p ẋ_p² (eq. 34; payloads are environment).
    #[inline]
    fn kinetic(&self, y: &[f64; AXIS_NX]) -> f64 {
        0.5 * self.axis.m_p * y[1] * y[1]
    }

    fn sensors(&self) -> [Sensors; 1] {
        [self.sensors]
    }

    fn p_s(&self) -> f64 {
        self.p_s
    }

    fn spans(&self) -> [f64; 1] {
        [(self.axis.x_max - self.axis.x_min).abs().max(1e-3)]
    }

    fn axes(&self) -> [AxisInfo; 1] {
        [AXIS]
    }
}

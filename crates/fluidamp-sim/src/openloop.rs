//! Open-loop drive of an actuator plant on a mass: no controller, no
//! sensors, a prescribed valve command u(t) and external force f_ext(t).
//! This is how the truth plant is validated against other simulators
//! (tests/fidelity.rs) and how its raw speed is measured (benches/).
//!
//! Mechanics: m ẍ_p = F_a + f_ext − c ẋ_p (no gravity, no Coulomb friction,
//! no end stops: the reference data never reach them). State layout as
//! everywhere: `x[0] = x_p`, `x[1] = v_p`, actuator states from `x[2]`.

use crate::integrate::{Integrator, Rhs, State, Stepper, NX};
use crate::plant::ActuatorPlant;

/// A prescribed input. `t` is the evaluation time (an integrator stage),
/// `t_event` the middle of the current step: piecewise definitions pick
/// their branch by `t_event`, so a switch that lands on a step boundary
/// takes effect for the whole step that starts there and never inside one
/// (the sample at an event time already shows the new input).
pub trait OpenLoopInput {
    /// (valve command u [-], external force on the mass f_ext [N, +x_p]).
    fn at(&self, t: f64, t_event: f64) -> (f64, f64);

    /// The input at the stage times t, t + h/2, t + h of the step from `t`
    /// (t_event = t + h/2). An input that can do this more cheaply than
    /// three calls of [`OpenLoopInput::at`] (a sine: one evaluation and two
    /// rotations) overrides it; the values must equal `at`'s to rounding.
    #[inline(always)]
    fn at_stages(&self, t: f64, h: f64) -> [(f64, f64); 3] {
        let te = t + 0.5 * h;
        [self.at(t, te), self.at(t + 0.5 * h, te), self.at(t + h, te)]
    }
}

/// The right-hand side during one step (input branch fixed by `t_event`).
struct StepRhs<'a, P, I> {
    rig: &'a OpenLoopRig<P>,
    input: &'a I,
    t: f64,
    h: f64,
    inv_m: f64,
    /// The input at the stage times t, t + h/2, t + h.
    stages: [(f64, f64); 3],
}

impl<P: ActuatorPlant, I: OpenLoopInput> Rhs for StepRhs<'_, P, I> {
    #[inline(always)]
    fn eval(&mut self, t: f64, x: &State, d: &mut State) {
        // The integrators compute their stage times as t, t + 0.5 h, t + h.
        let (u, f) = if t == self.t {
            self.stages[0]
        } else if t == self.t + 0.5 * self.h {
            self.stages[1]
        } else if t == self.t + self.h {
            self.stages[2]
        } else {
            self.input.at(t, self.t + 0.5 * self.h)
        };
        self.rig.derivatives_inv_m(x, u, f, self.inv_m, d)
    }
}

/// An actuator plant moving a mass with viscous friction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoopRig<P> {
    pub actuator: P,
    /// Moving mass [kg].
    pub m: f64,
    /// Viscous friction [N·s/m].
    pub viscous: f64,
}

impl<P: ActuatorPlant> OpenLoopRig<P> {
    /// Number of states used: x_p, v_p and the actuator's.
    pub const N: usize = 2 + P::N;

    /// State at rest at x_p = 0 with zero actuator force.
    pub fn rest(&self) -> State {
        let mut x = [0.0; NX];
        self.actuator.init(0.0, 0.0, &mut x[2..]);
        x
    }

    /// dx/dt at state `x` with command `u` and external force `f_ext`.
    #[inline(always)]
    pub fn derivatives(&self, x: &State, u: f64, f_ext: f64, d: &mut State) {
        self.derivatives_inv_m(x, u, f_ext, 1.0 / self.m, d)
    }

    /// The same with 1/m given: a multiplication instead of a division on
    /// the velocity's chain of every stage.
    #[inline(always)]
    fn derivatives_inv_m(&self, x: &State, u: f64, f_ext: f64, inv_m: f64, d: &mut State) {
        let (x_p, v_p) = (x[0], x[1]);
        let f_a = self.actuator.force(x_p, &x[2..]);
        d[0] = v_p;
        d[1] = (f_a + f_ext - self.viscous * v_p) * inv_m;
        self.actuator.derivatives(x_p, v_p, &x[2..], u, &mut d[2..]);
    }

    /// Advances `x` from `t` by one step `h` with `integrator`.
    #[inline(always)]
    pub fn step<I: OpenLoopInput>(&self, input: &I, stepper: &mut Stepper, t: f64, x: &mut State, h: f64) {
        let rhs = StepRhs { rig: self, input, t, h, inv_m: 1.0 / self.m, stages: input.at_stages(t, h) };
        stepper.step_rhs(rhs, t, x, h, Self::N);
        self.actuator.project(&mut x[2..]);
    }

    /// Simulates `n_steps` steps of `h` from `x0` at t = 0, calling
    /// `record(k, t, x, u)` at every step index k that is a multiple of
    /// `record_every` (k = 0 included, k = n_steps included when it is one).
    /// Time is counted in integer steps, t = k h, so events on the grid
    /// land exactly.
    pub fn simulate<I: OpenLoopInput, R: FnMut(usize, f64, &State, f64)>(
        &self,
        input: &I,
        integrator: Integrator,
        x0: State,
        h: f64,
        n_steps: usize,
        record_every: usize,
        mut record: R,
    ) -> State {
        let mut x = x0;
        let mut stepper = Stepper::new(integrator);
        let every = record_every.max(1);
        for k in 0..n_steps {
            let t = k as f64 * h;
            if k % every == 0 {
                record(k, t, &x, input.at(t, t + 0.5 * h).0);
            }
            self.step(input, &mut stepper, t, &mut x, h);
        }
        if n_steps % every == 0 {
            let t = n_steps as f64 * h;
            record(n_steps, t, &x, input.at(t, t + 0.5 * h).0);
        }
        x
    }
}

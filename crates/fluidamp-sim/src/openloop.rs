//! Open-loop drive of an actuator plant on its axis: no controller, a
//! prescribed valve command u(t), operator force f_h(t) and external force
//! f_ext(t). This is how the truth plant is validated against other
//! simulators (tests/sim/fidelity.rs), how its raw speed is measured
//! (benches/), how a rig is run from a recorded table (`fluidamp plant`,
//! `fluidamp.simulate_plant`, the fit) and what the plant FMU steps.
//!
//! Mechanics are the closed-loop runner's ([`Axis`]: mass, gravity,
//! viscous/Coulomb/Stribeck friction, end stops, walls, payloads), with
//! the operator's model of the scenario optionally acting at the handle
//! on top of the input's f_h. State layout as everywhere: `x[0] = x_p`,
//! `x[1] = v_p`, actuator states from `x[2]`, then the ledger integrals
//! ∫P_total, friction loss and ∫|P_total| where they are carried.

use crate::events::StepEvents;
use crate::human::{Drive, Human};
use crate::integrate::{Integrator, Rhs, State, Stepper, NX};
use crate::mechanics::{Axis, AxisStep};
use crate::plant::{ActuatorPlant, IdealHydraulicPlant};
use crate::scenario::{PlantKind, Scenario};
use crate::sensors::{SensorBank, Sensors};
use fluidamp_core::actuator::{ActuatorModel, Sensed};

/// Inputs at one instant: valve command u [-], operator force at the
/// handle f_h [N, +x_p] and an external force on the tool f_ext [N, +x_p]
/// (part of F_env, not amplified).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    pub u: f64,
    pub f_h: f64,
    pub f_ext: f64,
}

/// A prescribed input. `t` is the evaluation time (an integrator stage),
/// `t_event` the middle of the current step: piecewise definitions pick
/// their branch by `t_event`, so a switch that lands on a step boundary
/// takes effect for the whole step that starts there and never inside one
/// (the sample at an event time already shows the new input).
pub trait OpenLoopInput {
    fn at(&self, t: f64, t_event: f64) -> Inputs;

    /// The input at the stage times t, t + h/2, t + h of the step from `t`
    /// (t_event = t + h/2). An input that can do this more cheaply than
    /// three calls of [`OpenLoopInput::at`] (a sine: one evaluation and two
    /// rotations) overrides it; the values must equal `at`'s to rounding.
    #[inline(always)]
    fn at_stages(&self, t: f64, h: f64) -> [Inputs; 3] {
        let te = t + 0.5 * h;
        [self.at(t, te), self.at(t + 0.5 * h, te), self.at(t + h, te)]
    }
}

/// Inputs held constant (a co-simulation step: what the master set).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Held(pub Inputs);

impl OpenLoopInput for Held {
    #[inline(always)]
    fn at(&self, _t: f64, _t_event: f64) -> Inputs {
        self.0
    }
}

/// How a table column is read between its rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    /// Zero-order hold: the value of the last row at or before the step's
    /// middle (a command logged from a sampled controller).
    Zoh,
    /// Linear between rows; a repeated time stamp is a jump (the first row
    /// is the value before it, the second after).
    Linear,
}

/// A recorded input table: rows at increasing (non-decreasing) times,
/// held at the first/last row outside it.
#[derive(Debug, Clone, PartialEq)]
pub struct TableInput {
    pub t: Vec<f64>,
    pub u: Vec<f64>,
    pub f_h: Vec<f64>,
    pub f_ext: Vec<f64>,
    /// Rule for u; the forces are always [`Hold::Linear`].
    pub u_hold: Hold,
}

impl TableInput {
    /// Checks lengths, finiteness and order; the message names the column.
    pub fn new(t: Vec<f64>, u: Vec<f64>, f_h: Vec<f64>, f_ext: Vec<f64>, u_hold: Hold) -> Result<Self, String> {
        let n = t.len();
        if n == 0 {
            return Err("the input table has no rows".into());
        }
        for (name, c) in [("t", &t), ("u", &u), ("f_h", &f_h), ("f_ext", &f_ext)] {
            if c.len() != n {
                return Err(format!("column `{name}` has {} rows, `t` has {n}", c.len()));
            }
            if let Some(i) = c.iter().position(|v| !v.is_finite()) {
                return Err(format!("column `{name}` row {i}: not a finite number"));
            }
        }
        if let Some(i) = t.windows(2).position(|w| w[1] < w[0]) {
            return Err(format!("column `t` decreases at row {}", i + 1));
        }
        if t.windows(3).any(|w| w[0] == w[1] && w[1] == w[2]) {
            return Err("column `t`: a time repeats more than twice".into());
        }
        Ok(Self { t, u, f_h, f_ext, u_hold })
    }

    /// Index i of the segment [t_i, t_{i+1}) holding `te` (zero-length
    /// segments of a jump are skipped), or None before the first row.
    #[inline]
    fn segment(&self, te: f64) -> Option<usize> {
        let k = self.t.partition_point(|&x| x <= te);
        if k == 0 { None } else { Some(k - 1) }
    }

    #[inline]
    fn interp(&self, c: &[f64], seg: Option<usize>, t: f64) -> f64 {
        match seg {
            None => c[0],
            Some(i) if i + 1 >= c.len() => c[i],
            Some(i) => {
                let (t0, t1) = (self.t[i], self.t[i + 1]);
                c[i] + (t - t0) / (t1 - t0) * (c[i + 1] - c[i])
            }
        }
    }
}

impl OpenLoopInput for TableInput {
    fn at(&self, t: f64, t_event: f64) -> Inputs {
        let seg = self.segment(t_event);
        let u = match (self.u_hold, seg) {
            (Hold::Zoh, Some(i)) => self.u[i],
            (Hold::Zoh, None) => self.u[0],
            (Hold::Linear, _) => self.interp(&self.u, seg, t),
        };
        Inputs { u, f_h: self.interp(&self.f_h, seg, t), f_ext: self.interp(&self.f_ext, seg, t) }
    }
}

/// The tool's mechanics as the open-loop rig integrates them: fixed during
/// a step (payload set and contact set: a step ends at every switch of
/// either, events.rs) and evaluated per stage.
pub trait Mechanics: Copy + StepEvents<NX> {
    /// (ẍ_p, F_env with f_ext, friction force) at x_p, ẋ_p with the
    /// handle, actuator and external forces.
    fn accel(&self, st: &Self::Step, x: f64, v: f64, f_h: f64, f_a: f64, f_ext: f64) -> (f64, f64, f64);
}

/// A scenario's axis: gravity, friction, end stops, walls, payloads (mechanics.rs).
impl Mechanics for Axis {
    #[inline(always)]
    fn accel(&self, st: &AxisStep, x: f64, v: f64, f_h: f64, f_a: f64, f_ext: f64) -> (f64, f64, f64) {
        let mut e = self.env_step(st, x, v);
        e.f_static += f_ext;
        let (a, f_env) = self.accel_in_step(&st.sm, &e, f_h, f_a);
        (a, f_env, e.f_friction)
    }
}

/// A mass on viscous friction alone, m ẍ_p = F_a + f_h + f_ext − c ẋ_p: the
/// open-loop reference rig (no gravity, Coulomb friction or stops), whose
/// benchmark measures the actuator plant's own cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mass {
    /// [kg]
    pub m: f64,
    /// [N·s/m]
    pub viscous: f64,
}

/// No contacts, no payloads.
impl StepEvents<NX> for Mass {
    /// 1/m [1/kg]: a multiplication on the velocity's chain instead of a division.
    type Step = f64;
    #[inline(always)]
    fn step(&self, _t_event: f64) -> f64 {
        1.0 / self.m
    }
}

impl Mechanics for Mass {
    #[inline(always)]
    fn accel(&self, inv_m: &f64, _x: f64, v: f64, f_h: f64, f_a: f64, f_ext: f64) -> (f64, f64, f64) {
        let f_friction = -(self.viscous * v);
        ((f_a + (f_h + f_ext) - self.viscous * v) * inv_m, f_ext + f_friction, f_friction)
    }
}

/// Ledger integrals carried after the plant states: ∫P_total, the
/// friction loss ∫−F_friction ẋ_p and ∫|P_total|.
pub const N_LEDGER: usize = 3;

/// An actuator plant on its axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoopRig<P, M = Axis> {
    pub actuator: P,
    pub axis: M,
    /// The operator's model acting at the handle on top of the input's
    /// f_h (None: the input's f_h alone).
    pub human: Option<Human>,
    /// Amplification ρ of the supply rate ((1 + ρ) F_h + F_env) ẋ_p (eq. 3) in the ledger.
    pub rho: f64,
}

/// What one derivative evaluation gives the ledger and the trace.
#[derive(Debug, Clone, Copy, Default)]
struct Eval {
    f_h: f64,
    f_env: f64,
    f_friction: f64,
}

/// The right-hand side during one step (payloads and contacts fixed by
/// `st`, the input's branch by `t_event`).
struct StepRhs<'a, P, M: Mechanics, I: ?Sized> {
    rig: &'a OpenLoopRig<P, M>,
    input: &'a I,
    t: f64,
    h: f64,
    /// The middle of the whole plant step, which picks the input's branch
    /// for every part of it ([`OpenLoopInput::at`]).
    t_event: f64,
    st: M::Step,
    /// The input and the operator's drive at the stage times t, t + h/2, t + h.
    stages: [Inputs; 3],
    drive: [Drive; 3],
    ledger: bool,
}

impl<P: ActuatorPlant, M: Mechanics, I: OpenLoopInput + ?Sized> Rhs for StepRhs<'_, P, M, I> {
    #[inline(always)]
    fn eval(&mut self, t: f64, x: &State, d: &mut State) {
        // The integrators compute their stage times as t, t + 0.5 h, t + h.
        let k = if t == self.t {
            Some(0)
        } else if t == self.t + 0.5 * self.h {
            Some(1)
        } else if t == self.t + self.h {
            Some(2)
        } else {
            None
        };
        let (inp, hd) = match k {
            Some(k) => (self.stages[k], self.drive[k]),
            None => {
                let hd = self.rig.human.map(|h| h.drive_stages(t, 0.0)[0]).unwrap_or_default();
                (self.input.at(t, self.t_event), hd)
            }
        };
        let e = self.rig.derivatives_in_step(&self.st, x, &inp, &hd, d);
        if self.ledger {
            let n = 2 + P::N;
            let p = fluidamp_core::energy::supply_rate(self.rig.rho, e.f_h, e.f_env, x[1]);
            d[n] = p;
            d[n + 1] = -e.f_friction * x[1];
            d[n + 2] = p.abs();
        }
    }
}

impl<P: ActuatorPlant, M: Mechanics> OpenLoopRig<P, M> {
    /// Number of plant states: x_p, v_p and the actuator's.
    pub const N: usize = 2 + P::N;

    pub fn new(actuator: P, axis: M, human: Option<Human>, rho: f64) -> Self {
        Self { actuator, axis, human, rho }
    }

    /// State at rest at x_p = 0 with zero actuator force (the reference cases).
    pub fn rest(&self) -> State {
        let mut x = [0.0; NX];
        self.actuator.init(0.0, 0.0, &mut x[2..]);
        x
    }

    /// dx/dt of the plant states with the step's payload mass `sm`, the
    /// input `inp` and the operator's drive `hd`; what the ledger needs.
    #[inline(always)]
    fn derivatives_in_step(&self, st: &M::Step, x: &State, inp: &Inputs, hd: &Drive, d: &mut State) -> Eval {
        let (x_p, v_p) = (x[0], x[1]);
        let f_a = self.actuator.force(x_p, &x[2..]);
        let f_h = match &self.human {
            Some(h) => h.force_with(hd, x_p, v_p) + inp.f_h,
            None => inp.f_h,
        };
        let (a, f_env, f_friction) = self.axis.accel(st, x_p, v_p, f_h, f_a, inp.f_ext);
        d[0] = v_p;
        d[1] = a;
        self.actuator.derivatives(x_p, v_p, &x[2..], inp.u, &mut d[2..]);
        Eval { f_h, f_env, f_friction }
    }

    /// dx/dt at state `x` with inputs `inp` at time `t` (payloads by `t`).
    pub fn derivatives(&self, t: f64, x: &State, inp: &Inputs, d: &mut State) {
        let hd = self.human.map(|h| h.drive_stages(t, 0.0)[0]).unwrap_or_default();
        self.derivatives_in_step(&self.axis.step(t), x, inp, &hd, d);
    }

    /// Advances the plant states of `x` from `t` by one step `h`.
    #[inline(always)]
    pub fn step<I: OpenLoopInput + ?Sized>(&self, input: &I, stepper: &mut Stepper, t: f64, x: &mut State, h: f64) {
        self.step_impl(input, stepper, t, x, h, false)
    }

    /// The same, with the [`N_LEDGER`] ledger integrals after the plant states.
    pub fn step_ledger<I: OpenLoopInput + ?Sized>(&self, input: &I, stepper: &mut Stepper, t: f64, x: &mut State, h: f64) {
        self.step_impl(input, stepper, t, x, h, true)
    }

    #[inline(always)]
    fn step_impl<I: OpenLoopInput + ?Sized>(&self, input: &I, stepper: &mut Stepper, t: f64, x: &mut State, h: f64, ledger: bool) {
        let n = Self::N + if ledger { N_LEDGER } else { 0 };
        let mut s = PlantSteps { rig: self, input, stepper, t_event: t + 0.5 * h, st: self.axis.step(t + 0.5 * h), n, ledger };
        let contacts = crate::events::Stepping::contacts(&mut s, x);
        crate::events::advance(&mut s, t, h, x, contacts);
    }

    /// Simulates `n_steps` steps of `h` from `x0` at t = 0, calling
    /// `record(k, t, x, u)` at every step index k that is a multiple of
    /// `record_every` (k = 0 included, k = n_steps included when it is one).
    /// Time is counted in integer steps, t = k h, so events on the grid
    /// land exactly.
    #[allow(clippy::too_many_arguments)]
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
                record(k, t, &x, input.at(t, t + 0.5 * h).u);
            }
            self.step(input, &mut stepper, t, &mut x, h);
        }
        if n_steps % every == 0 {
            let t = n_steps as f64 * h;
            record(n_steps, t, &x, input.at(t, t + 0.5 * h).u);
        }
        x
    }
}

/// The parts of one open-loop plant step (events.rs): the input's branch
/// is the whole step's, payloads and contacts each part's.
struct PlantSteps<'a, P, M: Mechanics, I: ?Sized> {
    rig: &'a OpenLoopRig<P, M>,
    input: &'a I,
    stepper: &'a mut Stepper,
    t_event: f64,
    st: M::Step,
    /// States advanced (plant, and the ledger integrals where `ledger`).
    n: usize,
    ledger: bool,
}

impl<P: ActuatorPlant, M: Mechanics, I: OpenLoopInput + ?Sized> crate::events::Stepping<NX> for PlantSteps<'_, P, M, I> {
    type Events = M;

    #[inline(always)]
    fn events(&self) -> (&M, &M::Step) {
        (&self.rig.axis, &self.st)
    }

    #[inline(always)]
    fn step(&mut self, t: f64, h: f64, x: &mut State, contacts: u32, whole: bool) {
        let (rig, input, te) = (self.rig, self.input, self.t_event);
        // The whole step's payload set is the one made for its middle.
        let mut st = if whole { self.st } else { rig.axis.step(t + 0.5 * h) };
        rig.axis.hold_contacts(&mut st, contacts);
        let drive = rig.human.map(|hu| hu.drive_stages(t, h)).unwrap_or_default();
        let stages = if whole { input.at_stages(t, h) } else { [input.at(t, te), input.at(t + 0.5 * h, te), input.at(t + h, te)] };
        let rhs = StepRhs { rig, input, t, h, t_event: te, st, stages, drive, ledger: self.ledger };
        self.stepper.step_rhs(rhs, t, x, h, self.n);
        rig.actuator.project(&mut x[2..]);
    }
}

/// One recorded instant of an open-loop run, SI (the closed-loop trace's
/// columns where they apply, trace.rs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantSample {
    pub t: f64,
    pub x_p: f64,
    pub v_p: f64,
    pub f_a: f64,
    pub f_h: f64,
    pub f_ext: f64,
    pub f_env: f64,
    pub f_wall: f64,
    pub m_payload: f64,
    pub u: f64,
    pub spool: f64,
    pub p1: f64,
    pub p2: f64,
    pub q1: f64,
    /// ∫P_total [J] and its minimum over the run so far.
    pub supply_j: f64,
    pub supply_min_j: f64,
    /// ∫|P_total| [J]: the scale of the passivity tolerance.
    pub throughput_j: f64,
    /// Energy removed by friction [J].
    pub friction_j: f64,
    /// W − W(0), W = ½M_p ẋ_p² + W_fluid by the controller's actuator model [J].
    pub storage_j: f64,
    /// W_fluid alone [J].
    pub w_fluid_j: f64,
}

/// A running open-loop plant: what [`run_table`] and the plant FMU step.
pub trait PlantSession {
    /// Plant step h [s].
    fn step_size(&self) -> f64;
    /// Plant ticks taken so far (t = ticks · h).
    fn ticks(&self) -> u64;
    /// One plant step with `input` (stage times from t = ticks · h).
    fn step(&mut self, input: &dyn OpenLoopInput);
    /// The sample at the current state with the inputs `inp` (which give
    /// f_h, f_ext and the command shown as `u`).
    fn sample(&self, inp: &Inputs) -> PlantSample;
    /// What the sensors read at sample `s` (noise drawn from the scenario's seed).
    fn measure(&mut self, s: &PlantSample) -> Sensed;
    /// Whether the state became non-finite or left the plausible range.
    fn diverged(&self) -> bool;
}

struct Session<P, A> {
    rig: OpenLoopRig<P>,
    model: A,
    stepper: Stepper,
    x: State,
    n: u64,
    h: f64,
    w0: f64,
    supply_min: f64,
    sensors: SensorBank,
    p_s: f64,
    x0: f64,
    x_span: f64,
}

impl<P: ActuatorPlant, A: ActuatorModel> Session<P, A> {
    fn w_fluid(&self, x_p: f64, f_a: f64, f_h: f64, p1: f64, p2: f64) -> f64 {
        self.model.storage(&Sensed { x_p, f_a, f_h, p1, p2, p_s: self.p_s })
    }
}

impl<P: ActuatorPlant, A: ActuatorModel> PlantSession for Session<P, A> {
    fn step_size(&self) -> f64 {
        self.h
    }

    fn ticks(&self) -> u64 {
        self.n
    }

    fn step(&mut self, input: &dyn OpenLoopInput) {
        let t = self.n as f64 * self.h;
        self.rig.step_ledger(input, &mut self.stepper, t, &mut self.x, self.h);
        self.n += 1;
        self.supply_min = self.supply_min.min(self.x[OpenLoopRig::<P>::N]);
    }

    fn sample(&self, inp: &Inputs) -> PlantSample {
        let (x, rig) = (&self.x, &self.rig);
        let t = self.n as f64 * self.h;
        let (x_p, v_p) = (x[0], x[1]);
        let ro = rig.actuator.readout(x_p, &x[2..], inp.u);
        let f_h = rig.human.map(|h| h.force(t, x_p, v_p)).unwrap_or(0.0) + inp.f_h;
        // The payload set of the next step, picked by its middle (mechanics.rs).
        let mut e = rig.axis.env(t + 0.5 * self.h, x_p, v_p);
        e.f_static += inp.f_ext;
        let (_, f_env) = rig.axis.accel(&e, f_h, ro.f_a);
        let n = OpenLoopRig::<P>::N;
        let w_fluid = self.w_fluid(x_p, ro.f_a, f_h, ro.p1, ro.p2);
        PlantSample {
            t, x_p, v_p, f_a: ro.f_a, f_h, f_ext: inp.f_ext, f_env, f_wall: e.f_wall, m_payload: e.m_payload,
            u: inp.u,
            // The runner's convention (runner.rs): the spool state where the plant has one.
            spool: if n > 4 { x[4] } else { inp.u },
            p1: ro.p1, p2: ro.p2, q1: ro.q1,
            supply_j: x[n], supply_min_j: self.supply_min, throughput_j: x[n + 2], friction_j: x[n + 1],
            storage_j: 0.5 * rig.axis.m_p * v_p * v_p + w_fluid - self.w0,
            w_fluid_j: w_fluid,
        }
    }

    fn measure(&mut self, s: &PlantSample) -> Sensed {
        self.sensors.read(s.x_p, s.f_a, s.f_h, s.p1, s.p2, self.p_s)
    }

    fn diverged(&self) -> bool {
        let n = OpenLoopRig::<P>::N;
        self.x[..n].iter().any(|v| !v.is_finite()) || (self.x[0] - self.x0).abs() > 10.0 * self.x_span || self.x[1].abs() > 100.0
    }
}

impl Scenario {
    /// The scenario's rig as an open-loop plant session, at rest in
    /// equilibrium at `plant.x0` under the inputs `inp0` at t = 0 (and the
    /// operator's model where `with_operator`: its preload is set as in the
    /// closed-loop runner, F_a = ρF_h holding the tool). Supply drops apply;
    /// sensor faults and the controller do not.
    pub fn plant_session(&self, with_operator: bool, inp0: &Inputs) -> Box<dyn PlantSession> {
        let p = &self.plant;
        let model = self.hydraulic_model();
        match p.kind {
            PlantKind::Hydraulic => {
                let plant = self.hydraulic_plant();
                match p.supply_drop {
                    Some(drop) => self.session(crate::faults::SupplyDropPlant { plant, drop }, model, with_operator, inp0, None),
                    None => self.session(plant, model, with_operator, inp0, None),
                }
            }
            PlantKind::HydraulicIdeal => self.session(IdealHydraulicPlant { model }, model, with_operator, inp0, None),
            PlantKind::Pneumatic => self.session(self.pneumatic_plant(), self.pneumatic_model(), with_operator, inp0, Some(self.pressure_force())),
            PlantKind::PneumaticIdeal => self.session(self.pneumatic_ideal_plant(), self.pneumatic_model(), with_operator, inp0, None),
        }
    }

    fn session<P: ActuatorPlant + Copy + 'static, A: ActuatorModel + Copy + 'static>(
        &self,
        actuator: P,
        model: A,
        with_operator: bool,
        inp0: &Inputs,
        f_a_from_pressures: Option<crate::sensors::PressureForce>,
    ) -> Box<dyn PlantSession> {
        let (axis, human, sensors) = self.mechanics();
        let sensors = Sensors { f_a_from_pressures, ..sensors };
        let rho = self.controller.rho();
        let x0 = self.plant.x0;
        let p_s = if self.plant.kind.is_pneumatic() { self.plant.pneumatic.valve.p_s } else { self.plant.valve.p_s };
        let (x, human) = if with_operator {
            let mut r = crate::rig::AxisRig { axis, actuator, human, sensors, p_s };
            // With an input force on top of the operator's model, the actuator holds both.
            let mut x = crate::rig::RigModel::equilibrium(&mut r, rho, [x0]);
            if inp0.f_h != 0.0 || inp0.f_ext != 0.0 {
                let f_a0 = actuator.force(x0, &x[2..]) - inp0.f_h - inp0.f_ext;
                actuator.init(x0, f_a0, &mut x[2..]);
            }
            (x, Some(r.human))
        } else {
            let e = axis.env(0.0, x0, 0.0);
            let mut x = [0.0; NX];
            x[0] = x0;
            actuator.init(x0, -e.f_static - inp0.f_h - inp0.f_ext, &mut x[2..]);
            (x, None)
        };
        let rig = OpenLoopRig::new(actuator, axis, human, rho);
        let mut s = Session {
            rig, model, stepper: Stepper::new(self.sim.integrator.integrator()), x, n: 0, h: self.sim.step, w0: 0.0, supply_min: 0.0,
            sensors: SensorBank::new(sensors, self.seed), p_s, x0, x_span: (axis.x_max - axis.x_min).abs().max(1e-3),
        };
        s.w0 = s.sample(inp0).storage_j;
        Box::new(s)
    }
}

/// An open-loop run from a table: one [`PlantSample`] (and what the
/// sensors read, where `measure`) every `sim.record_rate_hz`, from t = 0 to
/// the table's last time (rounded down to the step grid). Stops early, with
/// the time, if the state diverges.
pub struct TableRun {
    pub samples: Vec<PlantSample>,
    pub measured: Vec<Sensed>,
    pub diverged_at: Option<f64>,
}

/// Runs `sc`'s rig open loop through `table` (time from 0; the operator's
/// model of the scenario acts too where `with_operator`).
pub fn run_table(sc: &Scenario, table: &TableInput, with_operator: bool, measure: bool) -> TableRun {
    let h = sc.sim.step;
    let t_end = *table.t.last().expect("validated");
    let n_steps = (t_end / h + 1e-9).floor().max(0.0) as u64;
    let every = ((1.0 / sc.sim.record_rate_hz) / h).round().max(1.0) as u64;
    let mut s = sc.plant_session(with_operator, &table.at(0.0, 0.5 * h));
    let mut out = TableRun { samples: Vec::with_capacity((n_steps / every + 2) as usize), measured: Vec::new(), diverged_at: None };
    let mut record = |s: &mut Box<dyn PlantSession>, k: u64| {
        let t = k as f64 * h;
        let row = s.sample(&table.at(t, t + 0.5 * h));
        if measure {
            out.measured.push(s.measure(&row));
        }
        out.samples.push(row);
    };
    for k in 0..n_steps {
        if k % every == 0 {
            record(&mut s, k);
        }
        s.step(table);
        if s.diverged() {
            out.diverged_at = Some((k + 1) as f64 * h);
            record(&mut s, k + 1);
            return out;
        }
    }
    if n_steps % every == 0 {
        record(&mut s, n_steps);
    }
    out
}

/// Columns of an open-loop trace: the closed-loop trace's names and units
/// (trace.rs) where they apply, then the input's external force.
const SAMPLE_COLUMNS: &[&str] = &["t", "x_p", "v_p", "f_a", "f_h", "f_env", "f_wall", "m_payload", "u", "spool", "p1", "p2", "q1", "supply_j", "storage_j", "friction_j"];

/// What the sensors read, one column each (SI), after the true signals.
const MEASURED_COLUMNS: &[(&str, &str)] = &[
    ("x_p_meas", "encoder reading [m]"),
    ("f_a_meas", "actuator load-cell reading [N]"),
    ("f_h_meas", "handle load-cell reading [N]"),
    ("p1_meas", "cap-chamber pressure reading [Pa]"),
    ("p2_meas", "rod-chamber pressure reading [Pa]"),
];

impl TableRun {
    /// (name, unit description, values) for every column, in a stable order.
    pub fn columns(&self) -> Vec<(&'static str, String, Vec<f64>)> {
        let unit = |n: &str| crate::trace::REGISTRY.iter().find(|c| c.name == n).map(|c| format!("{} [{}]", c.doc, c.unit)).expect("a trace column");
        let get = |n: &str, s: &PlantSample| match n {
            "t" => s.t, "x_p" => s.x_p, "v_p" => s.v_p, "f_a" => s.f_a, "f_h" => s.f_h, "f_env" => s.f_env, "f_wall" => s.f_wall,
            "m_payload" => s.m_payload, "u" => s.u, "spool" => s.spool, "p1" => s.p1, "p2" => s.p2, "q1" => s.q1,
            "supply_j" => s.supply_j, "storage_j" => s.storage_j, _ => s.friction_j,
        };
        let mut out: Vec<(&'static str, String, Vec<f64>)> =
            SAMPLE_COLUMNS.iter().map(|&n| (n, unit(n), self.samples.iter().map(|s| get(n, s)).collect())).collect();
        out.push(("f_ext", "external force on the tool, part of f_env [N]".into(), self.samples.iter().map(|s| s.f_ext).collect()));
        if !self.measured.is_empty() {
            let m = &self.measured;
            let cols: [Vec<f64>; 5] = [m.iter().map(|s| s.x_p).collect(), m.iter().map(|s| s.f_a).collect(), m.iter().map(|s| s.f_h).collect(), m.iter().map(|s| s.p1).collect(), m.iter().map(|s| s.p2).collect()];
            for ((n, d), c) in MEASURED_COLUMNS.iter().zip(cols) {
                out.push((n, d.to_string(), c));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(u_hold: Hold) -> TableInput {
        // u steps 0 -> 1 at t = 1 (repeated stamp), ramps to 3 at t = 2.
        TableInput::new(vec![0.0, 1.0, 1.0, 2.0], vec![0.0, 0.0, 1.0, 3.0], vec![0.0, 10.0, 10.0, 30.0], vec![0.0; 4], u_hold).unwrap()
    }

    #[test]
    fn table_linear_with_jumps_and_zoh() {
        let l = table(Hold::Linear);
        // Before and after the jump, branch by the step's middle.
        assert_eq!(l.at(1.0, 0.99995).u, 0.0);
        assert_eq!(l.at(1.0, 1.00005).u, 1.0);
        assert_eq!(l.at(1.5, 1.5).u, 2.0);
        assert_eq!(l.at(1.5, 1.5).f_h, 20.0);
        assert_eq!(l.at(0.5, 0.5).f_h, 5.0);
        // Held outside the table.
        assert_eq!(l.at(-1.0, -1.0).u, 0.0);
        assert_eq!(l.at(9.0, 9.0).u, 3.0);
        let z = table(Hold::Zoh);
        assert_eq!(z.at(1.9, 1.9).u, 1.0);
        assert_eq!(z.at(2.0, 2.00005).u, 3.0);
        assert_eq!(z.at(1.9, 1.9).f_h, 28.0);
    }

    #[test]
    fn table_rejects_bad_columns() {
        assert!(TableInput::new(vec![0.0, 1.0], vec![0.0], vec![0.0; 2], vec![0.0; 2], Hold::Zoh).unwrap_err().contains("`u`"));
        assert!(TableInput::new(vec![1.0, 0.0], vec![0.0; 2], vec![0.0; 2], vec![0.0; 2], Hold::Zoh).unwrap_err().contains("decreases"));
        assert!(TableInput::new(vec![0.0, f64::NAN], vec![0.0; 2], vec![0.0; 2], vec![0.0; 2], Hold::Zoh).unwrap_err().contains("finite"));
    }
}

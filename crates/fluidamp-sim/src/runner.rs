//! Sampled-data runner: one axis, integer ticks of the plant step h.
//!
//! Order of operations at plant tick n (docs/conventions.md):
//! 1. if n is a controller tick (n mod N = 0): sample the true state, pass
//!    it through the sensors (noise, quantisation), run the controller, and
//!    queue its command for tick n + d (d = loop delay in plant ticks);
//! 2. the newest queued command whose tick ≤ n becomes the applied one
//!    (zero-order hold until the next);
//! 3. record the row (every `record_every` ticks), then integrate the plant
//!    from n h to (n + 1) h with the applied command held, the energy
//!    ledger's integrals with it (in the ODE state, or for RK4 as RK4's own
//!    quadrature at its stages: [`rk4_step`], [`valve_port_energy`]);
//! 4. check the ledger's closure where W is evaluated, and for divergence.

use crate::integrate::{Integrator, Rhs, State, Stepper, NX};
use crate::ledger::{Ledger, LedgerSample};
use crate::mechanics::{Axis, StepMass, Wall};
use crate::human::{Drive, Human};
use crate::plant::ActuatorPlant;
use crate::sensors::{SensorBank, Sensors};
use crate::trace::Trace;
use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{status, Controller, Output};
use std::collections::VecDeque;

/// A one-axis rig: mechanics, actuator, operator and sensors.
#[derive(Debug, Clone, Copy)]
pub struct Rig<P> {
    pub axis: Axis,
    pub actuator: P,
    pub human: Human,
    pub sensors: Sensors,
    /// True supply pressure, for a supply sensor [Pa] (NaN if none).
    pub p_s: f64,
}

/// Timing and bookkeeping of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig {
    /// Simulated time [s].
    pub duration: f64,
    /// Plant integration step h [s].
    pub h: f64,
    /// Plant integrator.
    pub integrator: Integrator,
    /// Controller period in plant ticks, T_s = N h.
    pub ctrl_every: usize,
    /// Loop delay from sampling to applying the command, in plant ticks.
    pub delay_ticks: usize,
    /// Record a trace row every this many plant ticks.
    pub record_every: usize,
    /// Sensor noise seed.
    pub seed: u64,
    /// Metrics ignore t < metric_start [s] (start-up transient).
    pub metric_start: f64,
    /// Initial plant position [m]; the run starts at rest in equilibrium there.
    pub x0: f64,
    /// Longest step in plant ticks: between events (controller ticks,
    /// command due times, trace rows) up to this many ticks are taken as
    /// one step of m·h, where the plant says that is stable
    /// ([`ActuatorPlant::max_stable_step`]). 1 = every tick.
    pub max_ticks: usize,
}

/// Force-tracking and coordination metrics accumulated over t ≥ metric_start.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    pub err_sq: f64,
    pub ref_sq: f64,
    pub coord_sq: f64,
    pub time: f64,
    pub max_abs_v_e: f64,
    pub ctrl_ticks: u64,
    pub saturated_ticks: u64,
    pub fault_ticks: u64,
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub trace: Trace,
    pub ledger: Ledger,
    pub metrics: Metrics,
    /// Time at which the state became non-finite or left the plausible range [s].
    pub diverged_at: Option<f64>,
    pub wall_time_s: f64,
    pub sim_time_s: f64,
    pub ctrl_rate_hz: f64,
    /// Integrator steps taken (fewer than ticks where [`RunConfig::max_ticks`] merged them).
    pub plant_steps: usize,
}

/// Held controller outputs the plant and the ledger see during a step.
#[derive(Debug, Clone, Copy)]
struct Held {
    u: f64,
    v_v: f64,
    /// Start of the step + h/2: payload switching time (events land on ticks).
    t_event: f64,
}

/// Ledger integrals carried in the ODE state after the plant states, so
/// they are integrated to the integrator's accuracy: ∫P_total, D, the
/// continuous part of E_disc, friction loss, ∫|P_total|.
const N_INT: usize = 5;

/// What a derivative evaluation needs besides the state and the drive:
/// fixed during one plant step.
struct StepCtx<'a, P> {
    rig: &'a Rig<P>,
    /// The axis' walls, packed ([`Axis::packed_walls`]).
    walls: &'a [Wall],
    sm: StepMass,
    held: Held,
    rho: f64,
}

/// Plant derivatives at state `y` with the human drive `hd` at the
/// evaluation time; returns what the ledger needs at this state.
#[inline(always)]
fn plant_derivs<P: ActuatorPlant>(c: &StepCtx<P>, hd: &Drive, y: &State, d: &mut State) -> StageRecord {
    let rig = c.rig;
    let (x_p, v_p) = (y[0], y[1]);
    let f_a = rig.actuator.force(x_p, &y[2..]);
    let f_h = rig.human.force_with(hd, x_p, v_p);
    let e = rig.axis.env_with_walls(&c.sm, c.walls, x_p, v_p);
    let (a, f_env) = rig.axis.accel_in_step(&c.sm, &e, f_h, f_a);
    d[0] = v_p;
    d[1] = a;
    rig.actuator.derivatives(x_p, v_p, &y[2..], c.held.u, &mut d[2..]);
    StageRecord { x_p, v_p, f_a, f_h, f_env, f_friction: e.f_friction }
}

/// What the ledger integrands need from one evaluation of the plant.
#[derive(Debug, Clone, Copy)]
struct StageRecord {
    x_p: f64,
    v_p: f64,
    f_a: f64,
    f_h: f64,
    f_env: f64,
    f_friction: f64,
}

/// The measurements the controller's model would see at a plant state,
/// for its γ1 (which depends on the actuator's state only, eq. 27, 31: the
/// handle force is not needed and is left NaN).
#[inline(always)]
fn model_view<P: ActuatorPlant>(rig: &Rig<P>, x_p: f64, xa: &[f64], f_a: f64) -> Sensed {
    // The pneumatic model's gains need the chamber pressures (NaN for hydraulic plants).
    let (p1, p2) = rig.actuator.pressures(x_p, xa);
    Sensed { x_p, f_a, f_h: f64::NAN, p1, p2, p_s: f64::NAN }
}

/// The ledger integrands at one plant state (eq. 35 with the shape term
/// the applied command implies, ledger.rs): d/dt of ∫P_total, D, the
/// continuous part of E_disc, the friction loss and ∫|P_total|. The valve
/// port's part of D, γ1 F_a u, is included with `gamma_1` = γ1 and left out
/// with `gamma_1` = 0 (RK4: [`valve_port_energy`] integrates it apart).
#[inline(always)]
fn ledger_integrands(rho: f64, r: &StageRecord, held: &Held, gamma_1: f64) -> [f64; N_INT] {
    let f_d = rho * r.f_h;
    let p_total = fluidamp_core::energy::supply_rate(rho, r.f_h, r.f_env, r.v_p);
    [
        p_total,
        gamma_1 * r.f_a * held.u - r.f_a * held.v_v - f_d * (r.v_p - held.v_v),
        -(f_d - r.f_a) * held.v_v,
        -r.f_friction * r.v_p,
        p_total.abs(),
    ]
}

/// One classical RK4 step of the plant and the ledger integrals (without
/// the valve-port term) from `x`, in place; returns what
/// [`valve_port_energy`] needs of its stages. The plant states take exactly
/// the arithmetic of [`crate::integrate::rk4`], and so do the ledger
/// integrals, RK4's quadrature h/6 (g1 + 2g2 + 2g3 + g4) of their
/// integrands at the stages, on which no derivative depends (`tests`: the
/// same bits), without carrying them through the stage states. The drive is
/// `drive` at t, t + h/2 and t + h.
#[inline(always)]
fn rk4_step<P: ActuatorPlant>(c: &StepCtx<P>, drive: &[Drive; 3], x: &mut State, h: f64) -> PortStages {
    let np = 2 + P::N;
    let (mut k1, mut k2, mut k3, mut k4) = ([0.0; NX], [0.0; NX], [0.0; NX], [0.0; NX]);
    let x0 = *x;
    let mut y = *x;
    let r1 = plant_derivs(c, &drive[0], x, &mut k1);
    let g1 = ledger_integrands(c.rho, &r1, &c.held, 0.0);
    for i in 0..np {
        y[i] = x[i] + 0.5 * h * k1[i];
    }
    let mut y23 = y;
    let r2 = plant_derivs(c, &drive[1], &y, &mut k2);
    let g2 = ledger_integrands(c.rho, &r2, &c.held, 0.0);
    for i in 0..np {
        y[i] = x[i] + 0.5 * h * k2[i];
        y23[i] = 0.5 * (y23[i] + y[i]);
    }
    let r3 = plant_derivs(c, &drive[1], &y, &mut k3);
    let g3 = ledger_integrands(c.rho, &r3, &c.held, 0.0);
    for i in 0..np {
        y[i] = x[i] + h * k3[i];
    }
    let r4 = plant_derivs(c, &drive[2], &y, &mut k4);
    let g4 = ledger_integrands(c.rho, &r4, &c.held, 0.0);
    for i in 0..np {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    for j in 0..N_INT {
        x[np + j] += h / 6.0 * (g1[j] + 2.0 * g2[j] + 2.0 * g3[j] + g4[j]);
    }
    PortStages { y: [x0, y23, y], f_a: [r1.f_a, r2.f_a + r3.f_a, r4.f_a] }
}

/// What the valve-port term needs from an RK4 step: the first stage's state,
/// the mean of the second and third stages' states, the fourth's, and F_a
/// at the first, the sum at the second and third, at the fourth.
struct PortStages {
    y: [State; 3],
    f_a: [f64; 3],
}

/// ∫ γ1 F_a u dt over an RK4 step, the valve-port part of D: RK4's own
/// quadrature h/6 (G1 + 2G2 + 2G3 + G4) of G = γ1 F_a u at its stages,
/// with γ1 at the second and third stages taken once, at the mean of their
/// states: 2γ1(Y2)F2 + 2γ1(Y3)F3 = 2γ1(Ȳ)(F2 + F3) + (γ1(Y2) − γ1(Y3))(F2 − F3)
/// up to the curvature of γ1, and Y2 − Y3 = h/2 (k1 − k2) is O(h²), so the
/// last term is O(h⁴) and the integral moves by O(h⁵) per step, as RK4's
/// own error does (fourth order over a run; the ledger closes as well as
/// with γ1 at every stage, or better: docs/numerics.md). Three γ1 (for
/// the hydraulic model x_I from F_a and x_p, K, ∂K/∂x_I, γ_q: two square
/// roots and four divisions) per step instead of four; none with the valve
/// command at zero.
#[inline(always)]
fn valve_port_energy<P: ActuatorPlant, C: Controller>(rig: &Rig<P>, ctrl: &C, st: &PortStages, u: f64, h: f64) -> f64 {
    if u == 0.0 {
        return 0.0;
    }
    let g = |y: &State| {
        let f_a = rig.actuator.force(y[0], &y[2..]);
        ctrl.gamma_1(u >= 0.0, &model_view(rig, y[0], &y[2..], f_a))
    };
    let (a, b, c) = (g(&st.y[0]), g(&st.y[1]), g(&st.y[2]));
    u * (h / 6.0) * (a * st.f_a[0] + 2.0 * b * st.f_a[1] + c * st.f_a[2])
}

/// The right-hand side of a step for the integrators other than RK4
/// (Heun, the implicit trapezoid): plant and ledger derivatives, γ1
/// included, at whatever times the integrator evaluates.
struct StepRhs<'a, P, C> {
    c: StepCtx<'a, P>,
    ctrl: &'a C,
    t: f64,
    h: f64,
    drive: [Drive; 3],
}

impl<P: ActuatorPlant, C: Controller> Rhs for StepRhs<'_, P, C> {
    #[inline(always)]
    fn eval(&mut self, tt: f64, x: &State, d: &mut State) {
        // Heun evaluates at t and t + h; any other time (the trapezoid's
        // Jacobian is taken at t) is evaluated directly.
        let hd = if tt == self.t {
            self.drive[0]
        } else if tt == self.t + 0.5 * self.h {
            self.drive[1]
        } else if tt == self.t + self.h {
            self.drive[2]
        } else {
            self.c.rig.human.drive_stages(tt, 0.0)[0]
        };
        let n = 2 + P::N;
        let r = plant_derivs(&self.c, &hd, x, d);
        let gamma_1 = self.ctrl.gamma_1(self.c.held.u >= 0.0, &model_view(self.c.rig, r.x_p, &x[2..], r.f_a));
        d[n..n + N_INT].copy_from_slice(&ledger_integrands(self.c.rho, &r, &self.c.held, gamma_1));
    }
}

/// Steps between fresh evaluations of the operator's sine: in between its
/// phase is rotated from step to step ([`Human::drive_stages_carry`]),
/// which stays within an ulp or two of evaluating it.
const PHASE_REFRESH: usize = 8;

/// Cap on [`RunConfig::max_ticks`] (the stage rotations are kept in an array).
pub const MAX_TICKS: usize = 64;

/// Length in ticks of the step from tick `n` (shared with arm/runner.rs):
/// up to the next event — controller tick, command due, trace row, the end
/// — at most `max_ticks`, and no longer than `stable_step` [s] (the plants'
/// bound, [`ActuatorPlant::max_stable_step`]); at least one tick.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn merged_ticks(n: usize, ctrl_every: usize, record_every: usize, next_due: Option<usize>, n_steps: usize, max_ticks: usize, stable_step: f64, h: f64) -> usize {
    let every = record_every.max(1);
    let next = ((n / ctrl_every + 1) * ctrl_every).min((n / every + 1) * every).min(next_due.unwrap_or(usize::MAX)).min(n_steps);
    (next - n).min(max_ticks).min(((stable_step / h) as usize).max(1))
}

/// Time at the end of a step of `m` ticks ending on tick `n1`: for m = 1 the
/// arithmetic of an unmerged step (t + h), bit for bit; merged, the exact tick time.
#[inline]
pub(crate) fn step_end_time(t: f64, n1: usize, m: usize, h: f64) -> f64 {
    if m == 1 {
        t + h
    } else {
        n1 as f64 * h
    }
}

/// Sets the human preload and actuator states so that the tool starts at
/// rest at x0 with F_a = ρ F_h holding it (impedance operator), or with the
/// actuator balancing the force profile's first value.
pub fn equilibrium<P: ActuatorPlant>(rig: &mut Rig<P>, rho: f64, x0: f64) -> State {
    let e = rig.axis.env(0.0, x0, 0.0);
    let f_a0 = match &mut rig.human {
        Human::Impedance { stiffness, damping, preload, motion } => {
            let f_h0 = -e.f_static / (1.0 + rho);
            let (xh, vh) = motion.at(0.0);
            *preload = f_h0 - *stiffness * (xh - x0) - *damping * vh;
            rho * f_h0
        }
        Human::Force { .. } => -e.f_static - rig.human.force(0.0, x0, 0.0),
    };
    let mut x = [0.0; NX];
    x[0] = x0;
    rig.actuator.init(x0, f_a0, &mut x[2..]);
    x
}

/// What a trace/ledger sample can take over from an earlier evaluation at
/// the same instant and state instead of evaluating it again.
#[derive(Debug, Clone, Copy, Default)]
struct Known {
    /// F_h at this instant.
    f_h: Option<f64>,
    /// The controller model's fluid storage at this state.
    w_fluid: Option<f64>,
}

/// Valve commands between the controller and the valve: each applies from
/// its due tick (sampling tick + loop delay) on, zero-order held until the
/// next. Allocated once, before the stepping loop (shared with arm/runner.rs).
pub(crate) struct CommandQueue<U> {
    due: VecDeque<(usize, U)>,
    delay_ticks: usize,
}

impl<U: Copy> CommandQueue<U> {
    pub(crate) fn new(delay_ticks: usize, ctrl_every: usize) -> Self {
        Self { due: VecDeque::with_capacity(delay_ticks / ctrl_every.max(1) + 4), delay_ticks }
    }

    /// Queues the command computed at plant tick `n`.
    pub(crate) fn push(&mut self, n: usize, u: U) {
        self.due.push_back((n + self.delay_ticks, u));
    }

    /// The tick the next queued command is due at, if any.
    pub(crate) fn next_due(&self) -> Option<usize> {
        self.due.front().map(|&(tick, _)| tick)
    }

    /// Makes the newest command due at or before tick `n` the applied one.
    pub(crate) fn apply_due(&mut self, n: usize, applied: &mut U) {
        while let Some(&(tick, u)) = self.due.front() {
            if tick > n {
                break;
            }
            *applied = u;
            self.due.pop_front();
        }
    }
}

/// Counts one controller update in the metrics: every update, those that
/// saturated the valve, those with any other status bit (a fault).
pub(crate) fn count_status(bits: u32, ctrl_ticks: &mut u64, saturated_ticks: &mut u64, fault_ticks: &mut u64) {
    *ctrl_ticks += 1;
    if bits & status::SATURATED != 0 {
        *saturated_ticks += 1;
    }
    if bits & !status::SATURATED != 0 {
        *fault_ticks += 1;
    }
}

/// Runs one scenario. Allocates the trace and the command queue up front;
/// the stepping loop itself does not allocate.
pub fn run<P: ActuatorPlant, C: Controller>(mut rig: Rig<P>, ctrl: &C, cfg: &RunConfig) -> RunResult {
    let start = std::time::Instant::now();
    let n_state = 2 + P::N;
    let n_steps = (cfg.duration / cfg.h).round() as usize;
    let ts = cfg.h * cfg.ctrl_every as f64;
    let rho = ctrl.rho();
    let m_v = ctrl.m_v();
    let mut x = equilibrium(&mut rig, rho, cfg.x0);
    let mut sensors = SensorBank::new(rig.sensors, cfg.seed);
    let mut queue = CommandQueue::new(cfg.delay_ticks, cfg.ctrl_every);
    let mut trace = Trace::with_capacity(n_steps / cfg.record_every.max(1) + 2);
    let mut metrics = Metrics::default();
    let mut ledger = Ledger::new(m_v);
    ledger.m_p = rig.axis.m_p;

    let readout = rig.actuator.readout(x[0], &x[2..], 0.0);
    let f_h0 = rig.human.force(0.0, x[0], 0.0);
    let s0 = sensors.read(x[0], readout.f_a, f_h0, readout.p1, readout.p2, rig.p_s);
    let mut cst = ctrl.init(&s0);
    let mut out = Output { x_v: s0.x_p, ..Output::default() };
    let mut u_applied = 0.0;
    let mut diverged_at = None;
    let x_span = (rig.axis.x_max - rig.axis.x_min).abs().max(1e-3);

    let n_int0 = n_state;
    let n_all = n_state + N_INT;
    // Physical signals at (t, x) with the held outputs, for the trace and W.
    let sample = |rig: &Rig<P>, t: f64, x: &State, held: &Held, out: &Output, known: Known| -> LedgerSample {
        let (x_p, v_p) = (x[0], x[1]);
        let ro = rig.actuator.readout(x_p, &x[2..], held.u);
        let f_h = known.f_h.unwrap_or_else(|| rig.human.force(t, x_p, v_p));
        let e = rig.axis.env(held.t_event, x_p, v_p);
        let (_, f_env) = rig.axis.accel(&e, f_h, ro.f_a);
        let w_fluid = known.w_fluid.unwrap_or_else(|| ctrl.fluid_storage(&Sensed { x_p, f_a: ro.f_a, f_h, p1: ro.p1, p2: ro.p2, p_s: rig.p_s }));
        LedgerSample {
            t, x_p, v_p, f_a: ro.f_a, f_h, f_env, f_friction: e.f_friction, f_wall: e.f_wall, m_payload: e.m_payload,
            p1: ro.p1, p2: ro.p2, q1: ro.q1, spool: if n_state > 4 { x[4] } else { held.u },
            u: held.u, v_v: out.v_v, x_v: out.x_v, rho, m_v, w_fluid,
        }
    };

    let mut stepper = Stepper::new(cfg.integrator);
    let rk4 = cfg.integrator == Integrator::Rk4;
    let (walls, n_walls) = rig.axis.packed_walls();
    let max_ticks = cfg.max_ticks.clamp(1, MAX_TICKS);
    // The motion's stage rotation for each step length 1..=max_ticks ticks.
    let mut rots = [rig.human.stage_rotation(cfg.h); MAX_TICKS];
    for (m, r) in rots.iter_mut().enumerate().take(max_ticks) {
        *r = rig.human.stage_rotation((m + 1) as f64 * cfg.h);
    }
    let mut phase = None;
    let mut steps_taken = 0usize;
    let mut held = Held { u: u_applied, v_v: out.v_v, t_event: 0.5 * cfg.h };
    let mut cur = sample(&rig, 0.0, &x, &held, &out, Known::default());
    ledger.start(&cur);
    let mut n = 0usize;
    while n < n_steps {
        let t = n as f64 * cfg.h;
        // `cur` is the sample at this very state where the previous step
        // ended on a closure check (every controller tick) or at t = 0.
        let cur_is_now = cur.t == t;
        if n % cfg.ctrl_every == 0 {
            let (f_a, p1, p2, f_h) = if cur_is_now {
                (cur.f_a, cur.p1, cur.p2, cur.f_h)
            } else {
                let ro = rig.actuator.readout(x[0], &x[2..], u_applied);
                (ro.f_a, ro.p1, ro.p2, rig.human.force(t, x[0], x[1]))
            };
            let s = sensors.read(x[0], f_a, f_h, p1, p2, rig.p_s);
            let v_before = out.v_v;
            out = ctrl.update(&mut cst, &s, ts);
            ledger.virtual_jump(v_before, out.v_v);
            queue.push(n, out.u);
            if t >= cfg.metric_start {
                count_status(out.status, &mut metrics.ctrl_ticks, &mut metrics.saturated_ticks, &mut metrics.fault_ticks);
            }
        }
        queue.apply_due(n, &mut u_applied);
        held.u = u_applied;
        held.v_v = out.v_v;
        // This step's length in ticks: up to the next event, at most
        // max_ticks, and no longer than the plant can take stably.
        let m = if max_ticks > 1 {
            let stable = rig.actuator.max_stable_step(x[0], &x[2..n_state], held.u);
            merged_ticks(n, cfg.ctrl_every, cfg.record_every, queue.next_due(), n_steps, max_ticks, stable, cfg.h)
        } else {
            1
        };
        let hs = m as f64 * cfg.h;
        let rot = &rots[m - 1];
        held.t_event = t + 0.5 * hs;
        if n % cfg.record_every == 0 {
            // Same instant and state as `cur` where that is now: F_h and W_fluid carry over.
            let known = if cur_is_now { Known { f_h: Some(cur.f_h), w_fluid: Some(cur.w_fluid) } } else { Known::default() };
            cur = sample(&rig, t, &x, &held, &out, known);
            trace.push(&cur, &ledger, &out);
        }
        if steps_taken % PHASE_REFRESH == 0 {
            phase = None;
        }
        steps_taken += 1;
        let drive = rig.human.drive_stages_carry(t, rot, &mut phase);
        let c = StepCtx { rig: &rig, walls: &walls[..n_walls], sm: rig.axis.step_mass(held.t_event), held, rho };
        if rk4 {
            let st = rk4_step(&c, &drive, &mut x, hs);
            x[n_int0 + 1] += valve_port_energy(&rig, ctrl, &st, held.u, hs);
        } else {
            stepper.step_rhs(StepRhs { c, ctrl, t, h: hs, drive }, t, &mut x, hs, n_all);
        }
        rig.actuator.project(&mut x[2..]);
        let n1 = n + m;
        let t1 = step_end_time(t, n1, m, cfg.h);
        let integrals = [x[n_int0], x[n_int0 + 1], x[n_int0 + 2], x[n_int0 + 3], x[n_int0 + 4]];
        // W(t) needs the fluid storage; evaluate it only where it is used
        // (closure check every controller tick and at recorded rows).
        let need_w = n1 % cfg.ctrl_every == 0 || n1 % cfg.record_every == 0 || n1 == n_steps;
        let (x_p, v_p) = (x[0], x[1]);
        // drive[2] is the drive at t + h = t1
        let f_h1 = rig.human.force_with(&drive[2], x_p, v_p);
        if need_w {
            cur = sample(&rig, t1, &x, &held, &out, Known { f_h: Some(f_h1), w_fluid: None });
            ledger.update(&integrals, Some(&cur));
        } else {
            ledger.update(&integrals, None);
        }
        if t1 > cfg.metric_start {
            let f_a = rig.actuator.force(x_p, &x[2..]);
            let e = f_a - rho * f_h1;
            metrics.err_sq += e * e * hs;
            metrics.ref_sq += (rho * f_h1) * (rho * f_h1) * hs;
            let c = x_p - out.x_v;
            metrics.coord_sq += c * c * hs;
            metrics.time += hs;
            metrics.max_abs_v_e = metrics.max_abs_v_e.max((v_p - out.v_v).abs());
        }
        let bad = x[..n_state].iter().any(|v| !v.is_finite()) || (x[0] - cfg.x0).abs() > 10.0 * x_span || x[1].abs() > 100.0;
        if bad {
            diverged_at = Some(t1);
            break;
        }
        n = n1;
    }
    cur = sample(&rig, cur.t.max(0.0), &x, &held, &out, Known::default());
    trace.push(&cur, &ledger, &out);
    RunResult {
        trace,
        ledger,
        metrics,
        diverged_at,
        wall_time_s: start.elapsed().as_secs_f64(),
        sim_time_s: cur.t,
        ctrl_rate_hz: 1.0 / ts,
        plant_steps: steps_taken,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::human::Motion;
    use crate::integrate::rk4;
    use crate::mechanics::{Payload, MAX_PAYLOADS, MAX_WALLS};
    use crate::plant::valve::Spool;
    use crate::plant::HydraulicPlant;

    fn rig() -> Rig<HydraulicPlant> {
        let mut walls = [None; MAX_WALLS];
        walls[1] = Some(Wall { position: 0.01, side: 1.0, stiffness: 1e6, damping: 1e3 });
        let mut payloads = [None; MAX_PAYLOADS];
        payloads[0] = Some(Payload { mass: 9.7, attach: 0.0, detach: 1.0 });
        let axis = Axis {
            m_p: 20.0, gravity: 9.81, viscous: 50.0, coulomb: 20.0, coulomb_v: 1e-3, stribeck: 0.0, stribeck_v: 0.01,
            x_min: -0.1, x_max: 0.1, stop_stiffness: 1e8, stop_damping: 1e4, walls, payloads,
        };
        let actuator = HydraulicPlant {
            a1: 4.91e-4, a2: 3.78e-4, l10: 0.12, l20: 0.12, beta: 1e9, air_fraction: 0.0, p_s: 6.895e6, p_t: 0.0,
            k_v: 8.9e-8, dp_reg: 1e3, p_cav: -0.95e5, spool: Spool { omega: Some(628.3), zeta: 0.7 }, p2_init: 3.5e6,
        };
        let motion = Motion { amplitude: 0.05, frequency_hz: 0.5, ..Motion::default() };
        let human = Human::Impedance { stiffness: 2000.0, damping: 100.0, preload: 30.0, motion };
        Rig { axis, actuator, human, sensors: Sensors::default(), p_s: f64::NAN }
    }

    #[test]
    fn closed_loop_rk4_step_is_integrate_rk4() {
        // The runner's own RK4 against integrate::rk4 on the same
        // right-hand side (plant and ledger integrands without γ1), from
        // states that move fast, slowly (friction's tanh) and into the wall:
        // the same bits.
        let r = rig();
        let (walls, n_walls) = r.axis.packed_walls();
        let h = 1e-4;
        for (k, &(x_p, v_p, u)) in [(0.0, 0.3, 0.4), (0.005, 1e-3, -0.2), (0.0101, -2e-4, 0.05), (-0.03, -0.05, 0.0)].iter().enumerate() {
            let mut x0 = [0.0; NX];
            x0[0] = x_p;
            x0[1] = v_p;
            x0[2..6].copy_from_slice(&[3.1e6, 3.4e6, 0.1, -2.0]);
            let t = 0.37 + k as f64;
            let held = Held { u, v_v: 0.02, t_event: t + 0.5 * h };
            let c = StepCtx { rig: &r, walls: &walls[..n_walls], sm: r.axis.step_mass(held.t_event), held, rho: 3.0 };
            let drive = r.human.drive_stages(t, h);
            let mut a = x0;
            rk4_step(&c, &drive, &mut a, h);
            let mut b = x0;
            let np = 2 + HydraulicPlant::N;
            rk4(
                |tt, y, d| {
                    let hd = drive[if tt == t { 0 } else if tt == t + 0.5 * h { 1 } else { 2 }];
                    let g = ledger_integrands(c.rho, &plant_derivs(&c, &hd, y, d), &c.held, 0.0);
                    d[np..np + N_INT].copy_from_slice(&g);
                },
                t,
                &mut b,
                h,
                np + N_INT,
            );
            assert_eq!(a[..np + N_INT], b[..np + N_INT], "case {k}");
        }
    }

}

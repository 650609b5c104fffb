//! Sampled-data runner: one axis, integer ticks of the plant step h.
//!
//! Order of operations at plant tick n (docs/conventions.md):
//! 1. if n is a controller tick (n mod N = 0): sample the true state, pass
//!    it through the sensors (noise, quantisation), run the controller, and
//!    queue its command for tick n + d (d = loop delay in plant ticks);
//! 2. the newest queued command whose tick ≤ n becomes the applied one
//!    (zero-order hold until the next);
//! 3. record the row (every `record_every` ticks), then integrate the plant
//!    from n h to (n + 1) h with the applied command held;
//! 4. accumulate the energy ledger over the step (trapezoid) and check for
//!    divergence.

use crate::integrate::{Integrator, Rhs, State, Stepper, NX};
use crate::ledger::{Ledger, LedgerSample};
use crate::mechanics::Axis;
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
/// they are integrated to RK4 accuracy: ∫P_total, D, the continuous part of
/// E_disc, friction loss, ∫|P_total|.
const N_INT: usize = 5;

/// Plant derivatives, with the human drive `hd` at the evaluation time;
/// returns what the ledger needs at this state.
#[inline(always)]
fn plant_derivs<P: ActuatorPlant>(rig: &Rig<P>, hd: &Drive, x: &State, held: &Held, d: &mut State) -> StageRecord {
    let (x_p, v_p) = (x[0], x[1]);
    let f_a = rig.actuator.force(x_p, &x[2..]);
    let f_h = rig.human.force_with(hd, x_p, v_p);
    let e = rig.axis.env(held.t_event, x_p, v_p);
    let (a, f_env) = rig.axis.accel(&e, f_h, f_a);
    d[0] = v_p;
    d[1] = a;
    rig.actuator.derivatives(x_p, v_p, &x[2..], held.u, &mut d[2..]);
    // The pneumatic model's gains need the chamber pressures (NaN for hydraulic plants).
    let (p1, p2) = rig.actuator.pressures(x_p, &x[2..]);
    StageRecord { v_p, f_a, f_h, f_env, f_friction: e.f_friction, sensed: Sensed { x_p, f_a, f_h, p1, p2, p_s: f64::NAN } }
}

/// What the ledger integrands need from one evaluation of the plant.
#[derive(Debug, Clone, Copy)]
struct StageRecord {
    v_p: f64,
    f_a: f64,
    f_h: f64,
    f_env: f64,
    f_friction: f64,
    /// The measurements the controller's model would see at this state.
    sensed: Sensed,
}

/// The ledger integrands at one plant state (eq. 35 with the shape term
/// the applied command implies, ledger.rs): d/dt of ∫P_total, D, the
/// continuous part of E_disc, the friction loss and ∫|P_total|.
#[inline(always)]
fn ledger_integrands<C: Controller>(ctrl: &C, r: &StageRecord, held: &Held) -> [f64; N_INT] {
    let rho = ctrl.rho();
    let f_d = rho * r.f_h;
    let gamma_1 = ctrl.gamma_1(held.u >= 0.0, &r.sensed);
    let p_total = fluidamp_core::energy::supply_rate(rho, r.f_h, r.f_env, r.v_p);
    [
        p_total,
        gamma_1 * r.f_a * held.u - r.f_a * held.v_v - f_d * (r.v_p - held.v_v),
        -(f_d - r.f_a) * held.v_v,
        -r.f_friction * r.v_p,
        p_total.abs(),
    ]
}

/// Plant and ledger derivatives: the ledger integrals ride in the ODE state
/// after the plant's, so they are integrated to the plant's accuracy.
#[inline(always)]
fn derivs<P: ActuatorPlant, C: Controller>(rig: &Rig<P>, ctrl: &C, hd: &Drive, x: &State, held: &Held, d: &mut State) {
    let r = plant_derivs(rig, hd, x, held, d);
    let g = ledger_integrands(ctrl, &r, held);
    d[2 + P::N..2 + P::N + N_INT].copy_from_slice(&g);
}

/// The right-hand side during one plant step from `t`: the human drive is
/// evaluated once for the three stage times of RK4 (t, t + h/2, t + h)
/// instead of at every stage, and the body is inlined into the integrator.
struct StepRhs<'a, P, C> {
    rig: &'a Rig<P>,
    ctrl: &'a C,
    held: &'a Held,
    t: f64,
    h: f64,
    drive: [Drive; 3],
}

impl<P: ActuatorPlant, C: Controller> Rhs for StepRhs<'_, P, C> {
    #[inline(always)]
    fn eval(&mut self, tt: f64, x: &State, d: &mut State) {
        // The stage times are computed as t, t + 0.5 h, t + h by the
        // integrators; any other time is evaluated directly.
        let hd = if tt == self.t {
            self.drive[0]
        } else if tt == self.t + 0.5 * self.h {
            self.drive[1]
        } else if tt == self.t + self.h {
            self.drive[2]
        } else {
            self.rig.human.drive_stages(tt, 0.0)[0]
        };
        derivs(self.rig, self.ctrl, &hd, x, self.held, d)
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
    let mut queue: VecDeque<(usize, f64)> = VecDeque::with_capacity(cfg.delay_ticks / cfg.ctrl_every.max(1) + 4);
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
    let sample = |rig: &Rig<P>, t: f64, x: &State, held: &Held, out: &Output| -> LedgerSample {
        let (x_p, v_p) = (x[0], x[1]);
        let ro = rig.actuator.readout(x_p, &x[2..], held.u);
        let f_h = rig.human.force(t, x_p, v_p);
        let e = rig.axis.env(held.t_event, x_p, v_p);
        let (_, f_env) = rig.axis.accel(&e, f_h, ro.f_a);
        let sensed = Sensed { x_p, f_a: ro.f_a, f_h, p1: ro.p1, p2: ro.p2, p_s: rig.p_s };
        LedgerSample {
            t, x_p, v_p, f_a: ro.f_a, f_h, f_env, f_friction: e.f_friction, f_wall: e.f_wall, m_payload: e.m_payload,
            p1: ro.p1, p2: ro.p2, q1: ro.q1, spool: if n_state > 4 { x[4] } else { held.u },
            u: held.u, v_v: out.v_v, x_v: out.x_v, rho, m_v, w_fluid: ctrl.fluid_storage(&sensed),
        }
    };

    let mut stepper = Stepper::new(cfg.integrator);
    let mut held = Held { u: u_applied, v_v: out.v_v, t_event: 0.5 * cfg.h };
    let mut cur = sample(&rig, 0.0, &x, &held, &out);
    ledger.start(&cur);
    for n in 0..n_steps {
        let t = n as f64 * cfg.h;
        held.t_event = t + 0.5 * cfg.h;
        if n % cfg.ctrl_every == 0 {
            let ro = rig.actuator.readout(x[0], &x[2..], u_applied);
            let f_h = rig.human.force(t, x[0], x[1]);
            let s = sensors.read(x[0], ro.f_a, f_h, ro.p1, ro.p2, rig.p_s);
            let v_before = out.v_v;
            out = ctrl.update(&mut cst, &s, ts);
            ledger.virtual_jump(v_before, out.v_v);
            queue.push_back((n + cfg.delay_ticks, out.u));
            if t >= cfg.metric_start {
                metrics.ctrl_ticks += 1;
                if out.status & status::SATURATED != 0 {
                    metrics.saturated_ticks += 1;
                }
                if out.status & !status::SATURATED != 0 {
                    metrics.fault_ticks += 1;
                }
            }
        }
        while let Some(&(tick, u)) = queue.front() {
            if tick > n {
                break;
            }
            u_applied = u;
            queue.pop_front();
        }
        held.u = u_applied;
        held.v_v = out.v_v;
        if n % cfg.record_every == 0 {
            cur = sample(&rig, t, &x, &held, &out);
            trace.push(&cur, &ledger, out.f_d, out.v_p_hat, out.status);
        }
        let drive = rig.human.drive_stages(t, cfg.h);
        stepper.step_rhs(StepRhs { rig: &rig, ctrl, held: &held, t, h: cfg.h, drive }, t, &mut x, cfg.h, n_all);
        rig.actuator.project(&mut x[2..]);
        let t1 = t + cfg.h;
        let integrals = [x[n_int0], x[n_int0 + 1], x[n_int0 + 2], x[n_int0 + 3], x[n_int0 + 4]];
        // W(t) needs the fluid storage; evaluate it only where it is used
        // (closure check every controller tick and at recorded rows).
        let need_w = (n + 1) % cfg.ctrl_every == 0 || (n + 1) % cfg.record_every == 0 || n + 1 == n_steps;
        let (x_p, v_p) = (x[0], x[1]);
        if need_w {
            cur = sample(&rig, t1, &x, &held, &out);
            ledger.update(&integrals, Some(&cur));
        } else {
            ledger.update(&integrals, None);
        }
        if t1 > cfg.metric_start {
            let f_a = rig.actuator.force(x_p, &x[2..]);
            // drive[2] is the drive at t + h = t1
            let f_h = rig.human.force_with(&drive[2], x_p, v_p);
            let e = f_a - rho * f_h;
            metrics.err_sq += e * e * cfg.h;
            metrics.ref_sq += (rho * f_h) * (rho * f_h) * cfg.h;
            let c = x_p - out.x_v;
            metrics.coord_sq += c * c * cfg.h;
            metrics.time += cfg.h;
            metrics.max_abs_v_e = metrics.max_abs_v_e.max((v_p - out.v_v).abs());
        }
        let bad = x[..n_state].iter().any(|v| !v.is_finite()) || (x[0] - cfg.x0).abs() > 10.0 * x_span || x[1].abs() > 100.0;
        if bad {
            diverged_at = Some(t1);
            break;
        }
    }
    cur = sample(&rig, cur.t.max(0.0), &x, &held, &out);
    trace.push(&cur, &ledger, out.f_d, out.v_p_hat, out.status);
    RunResult {
        trace,
        ledger,
        metrics,
        diverged_at,
        wall_time_s: start.elapsed().as_secs_f64(),
        sim_time_s: cur.t,
        ctrl_rate_hz: 1.0 / ts,
    }
}

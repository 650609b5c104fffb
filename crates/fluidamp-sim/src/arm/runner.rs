//! Sampled-data runner of the 2-DOF rig: runner.rs's order of operations
//! (docs/conventions.md) for any `C: ControllerN<2>`.
//!
//! At plant tick n:
//! 1. if n mod N = 0: the true state is read through the sensors (both
//!    joints' banks), the controller updates, and its commands are queued
//!    for tick n + d;
//! 2. the newest queued commands due at or before n become the applied ones
//!    (ZOH);
//! 3. a trace row is recorded every `record_every` ticks, then the plant and
//!    the ledger integrals advance one step with the commands, q̇_v and the
//!    payload set held;
//! 4. W, the closure, the metrics and the divergence check follow.
//!
//! The state (4 mechanical, both actuators', 5 ledger integrals) lives in a
//! fixed [`ArmState`]; the trace and the command queue are allocated before
//! the loop, which allocates nothing.

use super::ledger::ArmLedger;
use super::rig::{ArmEval, ArmRig, X_ACT};
use super::trace::{ArmTrace, NCOL};
use crate::human::{Drive, Human};
use crate::integrate::{Integrator, Rhs, Stepper};
use crate::plant::{ActuatorPlant, ActuatorReadout};
use crate::runner::{count_status, merged_ticks, step_end_time, CommandQueue};
use crate::sensors::SensorBank;
use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{ControllerN, OutputN, SensedN};
use fluidamp_core::arm::Mechanism;
use fluidamp_core::linalg::{mat_vec, quad_form, solve};

/// Length of the arm's ODE state (room for two 6-state actuators).
pub const ARM_NX: usize = 24;
/// The arm's ODE state.
pub type ArmState = [f64; ARM_NX];

/// Ledger integrals carried after the plant states: S, D, the continuous
/// part of E_disc, friction loss, ∫|P_total|.
const N_INT: usize = 5;

/// Timing and bookkeeping of a 2-DOF run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmRunConfig {
    /// Simulated time [s].
    pub duration: f64,
    /// Plant integration step h [s].
    pub h: f64,
    pub integrator: Integrator,
    /// Controller period in plant ticks, T_s = N h.
    pub ctrl_every: usize,
    /// Loop delay from sampling to applying the command, in plant ticks.
    pub delay_ticks: usize,
    /// Record a trace row every this many plant ticks.
    pub record_every: usize,
    /// Sensor noise seed (bank 0; bank 1 derives its own from it).
    pub seed: u64,
    /// Metrics ignore t < metric_start [s].
    pub metric_start: f64,
    /// Initial joint positions (θ [rad], r [m]); the run starts at rest in equilibrium there.
    pub q0: [f64; 2],
    /// Longest step in plant ticks between events, where both actuators'
    /// stiffness bounds allow (as [`crate::runner::RunConfig::max_ticks`]). 1 = every tick.
    pub max_ticks: usize,
}

/// Per-axis (joint-space) metrics over t ≥ metric_start.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisMetrics {
    /// ∫(τ_a,i − ρτ_h,i)² dt and ∫(ρτ_h,i)² dt (true values).
    pub err_sq: f64,
    pub ref_sq: f64,
    /// ∫(q_i − q_v,i)² dt.
    pub coord_sq: f64,
    /// max |q̇_i − q̇_v,i|.
    pub max_abs_v_e: f64,
}

/// Metrics of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmMetrics {
    pub axes: [AxisMetrics; 2],
    /// Time the integrals cover [s].
    pub time: f64,
    pub ctrl_ticks: u64,
    pub saturated_ticks: u64,
    pub fault_ticks: u64,
}

impl ArmMetrics {
    fn rms(&self, sq: f64) -> f64 {
        if self.time > 0.0 {
            (sq / self.time).sqrt()
        } else {
            f64::NAN
        }
    }
    /// rms(τ_a,i − ρτ_h,i)/rms(ρτ_h,i).
    pub fn force_tracking_rms_ratio(&self, i: usize) -> f64 {
        self.rms(self.axes[i].err_sq) / self.rms(self.axes[i].ref_sq)
    }
    /// rms(τ_a,i − ρτ_h,i) [N·m or N].
    pub fn force_tracking_rms_error(&self, i: usize) -> f64 {
        self.rms(self.axes[i].err_sq)
    }
    /// rms(ρτ_h,i) [N·m or N].
    pub fn reference_rms(&self, i: usize) -> f64 {
        self.rms(self.axes[i].ref_sq)
    }
    /// rms(q_i − q_v,i) [rad or m].
    pub fn coordination_rms(&self, i: usize) -> f64 {
        self.rms(self.axes[i].coord_sq)
    }
}

/// Everything a 2-DOF run produces.
#[derive(Debug, Clone)]
pub struct ArmRunResult {
    pub trace: ArmTrace,
    pub ledger: ArmLedger,
    pub metrics: ArmMetrics,
    /// Time at which the state became non-finite or left the plausible range [s].
    pub diverged_at: Option<f64>,
    pub wall_time_s: f64,
    pub sim_time_s: f64,
    pub ctrl_rate_hz: f64,
}

/// Held controller outputs during a step.
#[derive(Debug, Clone, Copy)]
struct Held {
    u: [f64; 2],
    v_v: [f64; 2],
    /// Start of the step + h/2: payload switching time.
    t_event: f64,
}

/// The operator's drive at time t (evaluated directly, as `Human::force`).
#[inline]
fn drive_at(h: &Human, t: f64) -> Drive {
    match h {
        Human::Force { .. } => Drive { f: h.force(t, 0.0, 0.0), ..Drive::default() },
        Human::Impedance { motion, .. } => {
            let (x_h, v_h) = motion.at(t);
            Drive { x_h, v_h, f: 0.0 }
        }
    }
}

/// J⁻ᵀ b for a 2×2 J (zeros where singular: never inside the workspace).
#[inline(always)]
fn solve_transposed(j: &[[f64; 2]; 2], b: &[f64; 2]) -> [f64; 2] {
    solve(&[[j[0][0], j[1][0]], [j[0][1], j[1][1]]], b).unwrap_or([0.0; 2])
}

/// What the controller's actuator model `i` sees at a true state.
#[inline(always)]
fn sensed_of<P: ActuatorPlant>(plant: &P, x_a: f64, f_a: f64, f_h_a: f64, xa: &[f64], p_s: f64) -> Sensed {
    let (p1, p2) = plant.pressures(x_a, xa);
    Sensed { x_p: x_a, f_a, f_h: f_h_a, p1, p2, p_s }
}

/// The ledger integrands at one evaluation (module ledger.rs): d/dt of
/// S, D, the continuous part of E_disc, the friction loss and ∫|P_total|.
#[inline(always)]
fn ledger_integrands<P1: ActuatorPlant, P2: ActuatorPlant, C: ControllerN<2>>(rig: &ArmRig<P1, P2>, ctrl: &C, e: &ArmEval, x: &[f64], held: &Held) -> [f64; N_INT] {
    let rho = ctrl.rho();
    let qd = &e.qd;
    let p_total = qd[0] * ((1.0 + rho) * e.tau_h[0] + e.tau_env[0]) + qd[1] * ((1.0 + rho) * e.tau_h[1] + e.tau_env[1]);
    // Human force in actuator coordinates (J_aᵀ F_h,a = τ_h); F_d,a = ρ F_h,a.
    let f_h_a = solve_transposed(&e.jac_a, &e.tau_h);
    let v_v_a = mat_vec(&e.jac_a, &held.v_v);
    let (xa1, xa2) = (&x[X_ACT..X_ACT + P1::N], &x[X_ACT + P1::N..X_ACT + P1::N + P2::N]);
    let s0 = sensed_of(&rig.pitch, e.x_a[0], e.f_a[0], f_h_a[0], xa1, f64::NAN);
    let s1 = sensed_of(&rig.reach, e.x_a[1], e.f_a[1], f_h_a[1], xa2, f64::NAN);
    let g = [ctrl.gamma_1(0, held.u[0] >= 0.0, &s0), ctrl.gamma_1(1, held.u[1] >= 0.0, &s1)];
    let mut d = 0.0;
    let mut e_cont = 0.0;
    let mut fr = 0.0;
    for i in 0..2 {
        d += g[i] * e.f_a[i] * held.u[i] - e.f_a[i] * v_v_a[i] - rho * f_h_a[i] * (e.v_a[i] - v_v_a[i]);
        e_cont -= (rho * e.tau_h[i] - e.tau_a[i]) * held.v_v[i];
        fr -= e.tau_friction[i] * qd[i];
    }
    [p_total, d, e_cont, fr, p_total.abs()]
}

/// The right-hand side during one plant step from `t`: the operator's drive
/// at the three RK4 stage times is evaluated once per step (runner.rs).
struct StepRhs<'a, P1, P2, C> {
    rig: &'a ArmRig<P1, P2>,
    ctrl: &'a C,
    held: &'a Held,
    t: f64,
    h: f64,
    drive: [[Drive; 3]; 2],
    n_plant: usize,
}

impl<P1: ActuatorPlant, P2: ActuatorPlant, C: ControllerN<2>> Rhs<ARM_NX> for StepRhs<'_, P1, P2, C> {
    #[inline(always)]
    fn eval(&mut self, tt: f64, x: &ArmState, d: &mut ArmState) {
        let k = if tt == self.t {
            Some(0)
        } else if tt == self.t + 0.5 * self.h {
            Some(1)
        } else if tt == self.t + self.h {
            Some(2)
        } else {
            None
        };
        let dr = match k {
            Some(k) => [self.drive[0][k], self.drive[1][k]],
            None => [drive_at(&self.rig.human[0], tt), drive_at(&self.rig.human[1], tt)],
        };
        let e = self.rig.eval(&x[..], self.held.t_event, &dr, &self.held.u, Some(&mut d[..]));
        let g = ledger_integrands(self.rig, self.ctrl, &e, &x[..], self.held);
        d[self.n_plant..self.n_plant + N_INT].copy_from_slice(&g);
    }
}

/// Physical signals at one instant, for the trace and W.
#[derive(Debug, Clone, Copy)]
struct Snap {
    t: f64,
    e: ArmEval,
    ro: [ActuatorReadout; 2],
    spool: [f64; 2],
    kinetic: f64,
    virtual_kinetic: f64,
    fluid: f64,
}

impl Snap {
    fn w(&self) -> f64 {
        self.kinetic + self.virtual_kinetic + self.fluid
    }
}

fn snapshot<P1: ActuatorPlant, P2: ActuatorPlant, C: ControllerN<2>>(rig: &ArmRig<P1, P2>, ctrl: &C, ledger: &ArmLedger, t: f64, x: &ArmState, held: &Held) -> Snap {
    let drive = [drive_at(&rig.human[0], t), drive_at(&rig.human[1], t)];
    let e = rig.eval(&x[..], held.t_event, &drive, &held.u, None);
    let (xa1, xa2) = (&x[X_ACT..X_ACT + P1::N], &x[X_ACT + P1::N..X_ACT + P1::N + P2::N]);
    let ro = [rig.pitch.readout(e.x_a[0], xa1, held.u[0]), rig.reach.readout(e.x_a[1], xa2, held.u[1])];
    // Spool position: the third actuator state of the valve plants (hydraulic, motor, pneumatic), else the command.
    let spool = [if P1::N >= 4 { xa1[2] } else { held.u[0] }, if P2::N >= 4 { xa2[2] } else { held.u[1] }];
    let f_h_a = solve_transposed(&e.jac_a, &e.tau_h);
    let fluid = ctrl.fluid_storage(0, &sensed_of(&rig.pitch, e.x_a[0], e.f_a[0], f_h_a[0], xa1, rig.p_s))
        + ctrl.fluid_storage(1, &sensed_of(&rig.reach, e.x_a[1], e.f_a[1], f_h_a[1], xa2, rig.p_s));
    let kinetic = 0.5 * quad_form(&rig.arm_inertia(&e.q), &e.qd);
    Snap { t, e, ro, spool, kinetic, virtual_kinetic: ledger.virtual_kinetic(&held.v_v), fluid }
}

fn row(s: &Snap, l: &ArmLedger, out: &OutputN<2>, held: &Held, rho: f64) -> [f64; NCOL] {
    let e = &s.e;
    let li = &l.inner;
    [
        s.t,
        e.q[0],
        e.q[1],
        e.qd[0],
        e.qd[1],
        e.p[0],
        e.p[1],
        e.pd[0],
        e.pd[1],
        e.f_h[0],
        e.f_h[1],
        e.tau_h[0],
        e.tau_h[1],
        rho * e.tau_h[0],
        rho * e.tau_h[1],
        e.tau_a[0],
        e.tau_a[1],
        e.tau_env[0],
        e.tau_env[1],
        e.x_a[0],
        e.x_a[1],
        e.f_a[0],
        e.f_a[1],
        out.f_d[0],
        out.f_d[1],
        held.u[0],
        held.u[1],
        s.spool[0],
        s.spool[1],
        s.ro[0].p1,
        s.ro[0].p2,
        s.ro[1].p1,
        s.ro[1].p2,
        s.ro[0].q1,
        s.ro[1].q1,
        out.q_v[0],
        out.q_v[1],
        held.v_v[0],
        held.v_v[1],
        e.qd[0] - held.v_v[0],
        e.qd[1] - held.v_v[1],
        out.v_hat[0],
        out.v_hat[1],
        e.f_wall[0],
        e.f_wall[1],
        e.m_payload,
        li.supply.energy,
        li.w - li.w0,
        li.controller,
        li.discretisation,
        li.friction,
        li.closure,
        s.kinetic,
        s.virtual_kinetic,
        s.fluid,
        out.status as f64,
    ]
}

impl<P1, P2> ArmRig<P1, P2> {
    /// The arm's own inertia M_arm(q) (payload excluded).
    #[inline]
    pub fn arm_inertia(&self, q: &[f64; 2]) -> [[f64; 2]; 2] {
        use fluidamp_core::arm::Mechanism;
        self.arm.inertia(q)
    }
}

/// The ledger rates at state `x`, time `t`, with commands `u` and virtual
/// velocity `v_v` held: d/dt of [S, D, E_disc (continuous part), friction
/// loss, ∫|P_total|] (what the runner integrates; for derivation checks).
pub fn ledger_rates<P1: ActuatorPlant, P2: ActuatorPlant, C: ControllerN<2>>(rig: &ArmRig<P1, P2>, ctrl: &C, t: f64, x: &ArmState, u: [f64; 2], v_v: [f64; 2]) -> [f64; 5] {
    let held = Held { u, v_v, t_event: t };
    let drive = [drive_at(&rig.human[0], t), drive_at(&rig.human[1], t)];
    let e = rig.eval(&x[..], t, &drive, &u, None);
    ledger_integrands(rig, ctrl, &e, &x[..], &held)
}

/// The storage W = ½q̇ᵀM_arm q̇ + ½q̇_vᵀM_v q̇_v + Σ W_fluid,i at state `x`
/// with virtual velocity `v_v` [J].
pub fn storage<P1: ActuatorPlant, P2: ActuatorPlant, C: ControllerN<2>>(rig: &ArmRig<P1, P2>, ctrl: &C, t: f64, x: &ArmState, v_v: [f64; 2]) -> f64 {
    let held = Held { u: [0.0; 2], v_v, t_event: t };
    snapshot(rig, ctrl, &ArmLedger::new(ctrl.m_v()), t, x, &held).w()
}

/// dx/dt of the plant states at `x`, time `t`, commands `u` (entries past
/// the plant states are left 0).
pub fn plant_rates<P1: ActuatorPlant, P2: ActuatorPlant>(rig: &ArmRig<P1, P2>, t: f64, x: &ArmState, u: [f64; 2]) -> ArmState {
    let drive = [drive_at(&rig.human[0], t), drive_at(&rig.human[1], t)];
    let mut d = [0.0; ARM_NX];
    rig.eval(&x[..], t, &drive, &u, Some(&mut d[..]));
    d
}

/// Runs the rig under `ctrl`. Allocates the trace and the command queue up
/// front; the stepping loop itself does not allocate.
pub fn run_arm<P1: ActuatorPlant, P2: ActuatorPlant, C: ControllerN<2>>(mut rig: ArmRig<P1, P2>, ctrl: &C, cfg: &ArmRunConfig) -> ArmRunResult {
    let start = std::time::Instant::now();
    let n_plant = ArmRig::<P1, P2>::N_PLANT;
    assert!(n_plant + N_INT <= ARM_NX, "actuator states do not fit the arm state ({} > {ARM_NX})", n_plant + N_INT);
    let n_all = n_plant + N_INT;
    let h = cfg.h;
    let n_steps = (cfg.duration / h).round() as usize;
    let ts = h * cfg.ctrl_every as f64;
    let rho = ctrl.rho();
    let mut x: ArmState = rig.equilibrium(rho, cfg.q0);
    let mut banks = [SensorBank::new(rig.sensors.joint[0], cfg.seed), SensorBank::new(rig.sensors.joint[1], cfg.seed ^ 0x9E37_79B9_7F4A_7C15)];
    let mut queue = CommandQueue::new(cfg.delay_ticks, cfg.ctrl_every);
    let mut trace = ArmTrace::with_capacity(n_steps / cfg.record_every.max(1) + 2);
    let mut metrics = ArmMetrics::default();
    let mut ledger = ArmLedger::new(ctrl.m_v());

    // Sensor reading of the true state at time t with applied commands u.
    let read = |banks: &mut [SensorBank; 2], rig: &ArmRig<P1, P2>, t: f64, x: &ArmState, u: &[f64; 2]| -> SensedN<2> {
        let drive = [drive_at(&rig.human[0], t), drive_at(&rig.human[1], t)];
        let e = rig.eval(&x[..], t, &drive, u, None);
        let (xa1, xa2) = (&x[X_ACT..X_ACT + P1::N], &x[X_ACT + P1::N..X_ACT + P1::N + P2::N]);
        let r0 = rig.pitch.readout(e.x_a[0], xa1, u[0]);
        let r1 = rig.reach.readout(e.x_a[1], xa2, u[1]);
        let s0 = banks[0].read(x[0], r0.f_a, e.f_h[0], r0.p1, r0.p2, rig.p_s);
        let s1 = banks[1].read(x[1], r1.f_a, e.f_h[1], r1.p1, r1.p2, rig.p_s);
        SensedN { q: [s0.x_p, s1.x_p], f_a: [s0.f_a, s1.f_a], f_h: [s0.f_h, s1.f_h] }
    };

    let mut u_applied = [0.0; 2];
    let s0 = read(&mut banks, &rig, 0.0, &x, &u_applied);
    let mut cst = ctrl.init(&s0);
    let mut out = OutputN::<2> { q_v: s0.q, ..OutputN::default() };
    let mut diverged_at = None;
    let span = [
        (rig.joints[0].x_max - rig.joints[0].x_min).abs().max(1e-3),
        (rig.joints[1].x_max - rig.joints[1].x_min).abs().max(1e-3),
    ];

    let mut stepper = Stepper::new(cfg.integrator);
    let mut held = Held { u: u_applied, v_v: out.v_v, t_event: 0.5 * h };
    let cur = snapshot(&rig, ctrl, &ledger, 0.0, &x, &held);
    ledger.start(cur.w());
    let mut t_end = 0.0;
    let max_ticks = cfg.max_ticks.clamp(1, crate::runner::MAX_TICKS);
    let mut n = 0usize;
    while n < n_steps {
        let t = n as f64 * h;
        if n % cfg.ctrl_every == 0 {
            let s = read(&mut banks, &rig, t, &x, &u_applied);
            let v_before = out.v_v;
            out = ctrl.update(&mut cst, &s, ts);
            ledger.virtual_jump(&v_before, &out.v_v);
            queue.push(n, out.u);
            if t >= cfg.metric_start {
                count_status(out.status, &mut metrics.ctrl_ticks, &mut metrics.saturated_ticks, &mut metrics.fault_ticks);
            }
        }
        queue.apply_due(n, &mut u_applied);
        held.u = u_applied;
        held.v_v = out.v_v;
        // Merged step (runner.rs): up to the next event, at most max_ticks,
        // and within both actuators' stiffness bounds at their own coordinates.
        let m = if max_ticks > 1 {
            let x_a = rig.arm.actuator_positions(&[x[0], x[1]]);
            let s1 = rig.pitch.max_stable_step(x_a[0], &x[X_ACT..X_ACT + P1::N], u_applied[0]);
            let s2 = rig.reach.max_stable_step(x_a[1], &x[X_ACT + P1::N..n_plant], u_applied[1]);
            merged_ticks(n, cfg.ctrl_every, cfg.record_every, queue.next_due(), n_steps, max_ticks, s1.min(s2), h)
        } else {
            1
        };
        let hs = m as f64 * h;
        held.t_event = t + 0.5 * hs;
        if n % cfg.record_every == 0 {
            let cur = snapshot(&rig, ctrl, &ledger, t, &x, &held);
            trace.push(&row(&cur, &ledger, &out, &held, rho));
        }
        let drive = [rig.human[0].drive_stages(t, hs), rig.human[1].drive_stages(t, hs)];
        stepper.step_rhs(StepRhs { rig: &rig, ctrl, held: &held, t, h: hs, drive, n_plant }, t, &mut x, hs, n_all);
        rig.pitch.project(&mut x[X_ACT..X_ACT + P1::N]);
        rig.reach.project(&mut x[X_ACT + P1::N..n_plant]);
        let n1 = n + m;
        let t1 = step_end_time(t, n1, m, h);
        t_end = t1;
        let mut integrals = [0.0; N_INT];
        integrals.copy_from_slice(&x[n_plant..n_all]);
        // W needs the fluid storage: evaluated every controller tick and at recorded rows.
        let need_w = n1 % cfg.ctrl_every == 0 || n1 % cfg.record_every == 0 || n1 == n_steps;
        if need_w {
            let cur = snapshot(&rig, ctrl, &ledger, t1, &x, &held);
            ledger.update(&integrals, Some(cur.w()));
        } else {
            ledger.update(&integrals, None);
        }
        if t1 > cfg.metric_start {
            // drive[·][2] is the drive at t + h = t1.
            let e = rig.eval(&x[..], held.t_event, &[drive[0][2], drive[1][2]], &held.u, None);
            for i in 0..2 {
                let m = &mut metrics.axes[i];
                let err = e.tau_a[i] - rho * e.tau_h[i];
                m.err_sq += err * err * hs;
                m.ref_sq += (rho * e.tau_h[i]) * (rho * e.tau_h[i]) * hs;
                let c = x[i] - out.q_v[i];
                m.coord_sq += c * c * hs;
                m.max_abs_v_e = m.max_abs_v_e.max((x[2 + i] - out.v_v[i]).abs());
            }
            metrics.time += hs;
        }
        let bad = x[..n_plant].iter().any(|v| !v.is_finite())
            || (0..2).any(|j| (x[j] - cfg.q0[j]).abs() > 10.0 * span[j] || x[2 + j].abs() > 100.0);
        if bad {
            diverged_at = Some(t1);
            break;
        }
        n = n1;
    }
    let fin = snapshot(&rig, ctrl, &ledger, t_end, &x, &held);
    trace.push(&row(&fin, &ledger, &out, &held, rho));
    ArmRunResult {
        trace,
        ledger,
        metrics,
        diverged_at,
        wall_time_s: start.elapsed().as_secs_f64(),
        sim_time_s: t_end,
        ctrl_rate_hz: 1.0 / ts,
    }
}

//! The sampled-data runner: any rig of N axes ([`RigModel`]) under any
//! controller ([`RigController`]), integer ticks of the plant step h.
//!
//! Order of operations at plant tick n (docs/conventions.md):
//! 1. if n is a controller tick (n mod N_c = 0): sample the true state, pass
//!    it through each axis' sensors (noise, quantisation), run the
//!    controller, and queue its commands for tick n + d (d = loop delay in
//!    plant ticks);
//! 2. the newest queued commands whose tick ≤ n become the applied ones
//!    (zero-order hold until the next);
//! 3. record the row (every `record_every` ticks), then integrate the plant
//!    from n h to (n + 1) h with the applied commands held (in parts split
//!    at located contact onsets and releases and at payload switches,
//!    events.rs), the energy ledger's integrals with it (in the ODE state,
//!    or for RK4 as RK4's own quadrature at its stages: [`rk4_step`],
//!    [`valve_port_energy`]);
//! 4. check the ledger's closure where W is evaluated, and for divergence.
//!
//! Allocates the trace and the command queue before the loop; the stepping
//! loop itself does not allocate.

use crate::controller::{Command, RigController};
use crate::human::{Drive, StageRotation};
use crate::integrate::{Integrator, Rhs, Stepper};
use crate::ledger::Ledger;
use crate::rig::{Eval, RigModel};
use crate::sensors::SensorBank;
use crate::trace::{AxisRow, HandleRow, Row, Trace};
use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::status;
use fluidamp_core::linalg::mat_vec;
use std::collections::VecDeque;

/// Timing and bookkeeping of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig<const N: usize> {
    /// Simulated time [s].
    pub duration: f64,
    /// Plant integration step h [s].
    pub h: f64,
    /// Plant integrator.
    pub integrator: Integrator,
    /// Controller period in plant ticks, T_s = N_c h.
    pub ctrl_every: usize,
    /// Loop delay from sampling to applying the command, in plant ticks.
    pub delay_ticks: usize,
    /// Record a trace row every this many plant ticks.
    pub record_every: usize,
    /// Sensor noise seed (axis 0's bank; the others derive theirs from it).
    pub seed: u64,
    /// Metrics ignore t < metric_start [s] (start-up transient).
    pub metric_start: f64,
    /// Initial joint positions [m or rad]; the run starts at rest in equilibrium there.
    pub q0: [f64; N],
    /// Longest step in plant ticks: between events (controller ticks,
    /// command due times, trace rows) up to this many ticks are taken as
    /// one step of m·h, where the plants say that is stable
    /// ([`crate::plant::ActuatorPlant::max_stable_step`]). 1 = every tick.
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

/// Force-tracking and coordination metrics accumulated over t ≥ metric_start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics<const N: usize> {
    pub axes: [AxisMetrics; N],
    /// Time the integrals cover [s].
    pub time: f64,
    pub ctrl_ticks: u64,
    pub saturated_ticks: u64,
    pub fault_ticks: u64,
    /// Updates in which a virtual end stop bounded the virtual system.
    pub stop_ticks: u64,
}

impl<const N: usize> Default for Metrics<N> {
    fn default() -> Self {
        Self { axes: [AxisMetrics::default(); N], time: 0.0, ctrl_ticks: 0, saturated_ticks: 0, fault_ticks: 0, stop_ticks: 0 }
    }
}

impl<const N: usize> Metrics<N> {
    /// rms of an integral of squares over the metric time (NaN if none).
    pub fn rms(&self, sq: f64) -> f64 {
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
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct RunResult<const N: usize> {
    pub trace: Trace,
    pub ledger: Ledger<N>,
    pub metrics: Metrics<N>,
    /// Time at which the state became non-finite or left the plausible range [s].
    pub diverged_at: Option<f64>,
    pub wall_time_s: f64,
    pub sim_time_s: f64,
    pub ctrl_rate_hz: f64,
    /// The controller's ρ.
    pub rho: f64,
    /// Integrator steps taken (fewer than ticks where [`RunConfig::max_ticks`] merged them).
    pub plant_steps: usize,
    /// Each axis' stability verdict where it was taken as the rows were
    /// streamed ([`run_rows`]; `trace` then holds no rows); None: taken from
    /// `trace` (summary.rs).
    pub verdicts: Option<[crate::stability::Verdict; N]>,
}

/// Held controller outputs the plant and the ledger see during a step.
#[derive(Debug, Clone, Copy)]
struct Held<const N: usize> {
    u: [f64; N],
    v_v: [f64; N],
    /// The amplification the controller applied at its last update (the
    /// ledger's supply rate, eq. 3: a re-enable ramp or a supervisor's hold
    /// changes it).
    rho: f64,
    /// The middle of the (sub-)step being integrated: it picks the payload set
    /// (a step ends at every switch, events.rs).
    t_event: f64,
}

/// Ledger integrals carried in the ODE state after the plant states, so
/// they are integrated to the integrator's accuracy: S, D, the continuous
/// part of E_disc, friction loss, ∫|P_total|.
const N_INT: usize = 5;

/// What a derivative evaluation needs besides the state and the drive:
/// fixed during one plant step.
struct StepCtx<'a, R: RigModel<N, K>, const N: usize, const K: usize> {
    rig: &'a R,
    st: &'a R::Step,
    held: Held<N>,
}

/// The ledger integrands at one evaluation (eq. 35 with the shape term
/// the applied command implies, ledger.rs): d/dt of S, D, the continuous
/// part of E_disc, the friction loss and ∫|P_total|. The valve ports' part
/// of D, Σ γ1 F_a u, is included with `gamma_1` = γ1 and left out with
/// `gamma_1` = 0 (RK4: [`valve_port_energy`] integrates it apart).
#[inline(always)]
fn ledger_integrands<const N: usize>(e: &Eval<N>, held: &Held<N>, gamma_1: &[f64; N]) -> [f64; N_INT] {
    let rho = held.rho;
    let v_v_a = mat_vec(&e.jac_a, &held.v_v);
    let supply = |i: usize| fluidamp_core::energy::supply_rate(rho, e.tau_h[i], e.tau_env[i], e.qd[i]);
    let ctrl = |i: usize| gamma_1[i] * e.f_a[i] * held.u[i] - e.f_a[i] * v_v_a[i] - rho * e.f_h_a[i] * (e.v_a[i] - v_v_a[i]);
    let disc = |i: usize| -(rho * e.tau_h[i] - e.tau_a[i]) * held.v_v[i];
    let fric = |i: usize| -e.tau_friction[i] * e.qd[i];
    let (mut p, mut d, mut c, mut f) = (supply(0), ctrl(0), disc(0), fric(0));
    for i in 1..N {
        p += supply(i);
        d += ctrl(i);
        c += disc(i);
        f += fric(i);
    }
    [p, d, c, f, p.abs()]
}

/// What [`valve_port_energy`] needs of an RK4 step: the first stage's
/// state, the mean of the second and third stages' states, the fourth's,
/// and each F_a at the first, the sum at the second and third, at the
/// fourth; each x_a at the first and the fourth (the stages computed them).
struct PortStages<const N: usize, const K: usize> {
    y: [[f64; K]; 3],
    f_a: [[f64; 3]; N],
    x_a: [[f64; 2]; N],
}

/// One classical RK4 step of the plant and the ledger integrals (without
/// the valve-port term) from `x`, in place. The plant states take exactly
/// the arithmetic of [`crate::integrate::rk4`], and so do the ledger
/// integrals, RK4's quadrature h/6 (g1 + 2g2 + 2g3 + g4) of their
/// integrands at the stages, on which no derivative depends (`tests`: the
/// same bits), without carrying them through the stage states. The drive of
/// axis i is `drive[i]` at t, t + h/2 and t + h.
#[inline(always)]
fn rk4_step<R: RigModel<N, K>, const N: usize, const K: usize>(c: &StepCtx<R, N, K>, drive: &[[Drive; 3]; N], x: &mut [f64; K], h: f64) -> PortStages<N, K> {
    let np = R::N_PLANT;
    let z = [0.0; N];
    let dr = |k: usize| -> [Drive; N] { core::array::from_fn(|i| drive[i][k]) };
    let (mut k1, mut k2, mut k3, mut k4) = ([0.0; K], [0.0; K], [0.0; K], [0.0; K]);
    let x0 = *x;
    let mut y = *x;
    let r1 = c.rig.eval(c.st, &dr(0), x, &c.held.u, Some(&mut k1));
    let g1 = ledger_integrands(&r1, &c.held, &z);
    for i in 0..np {
        y[i] = x[i] + 0.5 * h * k1[i];
    }
    let mut y23 = y;
    let r2 = c.rig.eval(c.st, &dr(1), &y, &c.held.u, Some(&mut k2));
    let g2 = ledger_integrands(&r2, &c.held, &z);
    for i in 0..np {
        y[i] = x[i] + 0.5 * h * k2[i];
        y23[i] = 0.5 * (y23[i] + y[i]);
    }
    let r3 = c.rig.eval(c.st, &dr(1), &y, &c.held.u, Some(&mut k3));
    let g3 = ledger_integrands(&r3, &c.held, &z);
    for i in 0..np {
        y[i] = x[i] + h * k3[i];
    }
    let r4 = c.rig.eval(c.st, &dr(2), &y, &c.held.u, Some(&mut k4));
    let g4 = ledger_integrands(&r4, &c.held, &z);
    for i in 0..np {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    for j in 0..N_INT {
        x[np + j] += h / 6.0 * (g1[j] + 2.0 * g2[j] + 2.0 * g3[j] + g4[j]);
    }
    PortStages { y: [x0, y23, y], f_a: core::array::from_fn(|i| [r1.f_a[i], r2.f_a[i] + r3.f_a[i], r4.f_a[i]]), x_a: core::array::from_fn(|i| [r1.x_a[i], r4.x_a[i]]) }
}

/// ∫ γ1 F_a u dt of actuator `i` over an RK4 step, its valve-port part of
/// D: RK4's own quadrature h/6 (G1 + 2G2 + 2G3 + G4) of G = γ1 F_a u at its
/// stages, with γ1 at the second and third stages taken once, at the mean of
/// their states: 2γ1(Y2)F2 + 2γ1(Y3)F3 = 2γ1(Ȳ)(F2 + F3) + (γ1(Y2) −
/// γ1(Y3))(F2 − F3) up to the curvature of γ1, and Y2 − Y3 = h/2 (k1 − k2)
/// is O(h²), so the last term is O(h⁴) and the integral moves by O(h⁵) per
/// step, as RK4's own error does (fourth order over a run; the ledger closes
/// as well as with γ1 at every stage, or better: docs/numerics.md). Three
/// γ1 per actuator and step instead of four; none with its command at zero.
#[inline(always)]
fn valve_port_energy<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize>(rig: &R, ctrl: &C, st: &PortStages<N, K>, i: usize, u: f64, h: f64) -> f64 {
    if u == 0.0 {
        return 0.0;
    }
    let g = |x_a: f64, y: &[f64; K]| ctrl.gamma_1(i, u >= 0.0, &rig.model_view(i, x_a, y));
    let (a, b, c) = (g(st.x_a[i][0], &st.y[0]), g(rig.actuator_position(i, &st.y[1]), &st.y[1]), g(st.x_a[i][1], &st.y[2]));
    let f = &st.f_a[i];
    u * (h / 6.0) * (a * f[0] + 2.0 * b * f[1] + c * f[2])
}

/// The right-hand side of a step for the integrators other than RK4
/// (Heun, the implicit trapezoid): plant and ledger derivatives, γ1
/// included, at whatever times the integrator evaluates.
struct StepRhs<'a, R: RigModel<N, K>, C, const N: usize, const K: usize> {
    c: StepCtx<'a, R, N, K>,
    ctrl: &'a C,
    t: f64,
    h: f64,
    drive: [[Drive; 3]; N],
}

impl<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize> Rhs<K> for StepRhs<'_, R, C, N, K> {
    #[inline(always)]
    fn eval(&mut self, tt: f64, x: &[f64; K], d: &mut [f64; K]) {
        // Heun evaluates at t and t + h; any other time (the trapezoid's
        // Jacobian is taken at t) is evaluated directly.
        let k = if tt == self.t {
            Some(0)
        } else if tt == self.t + 0.5 * self.h {
            Some(1)
        } else if tt == self.t + self.h {
            Some(2)
        } else {
            None
        };
        let human = self.c.rig.human();
        let hd: [Drive; N] = core::array::from_fn(|i| match k {
            Some(k) => self.drive[i][k],
            None => human[i].drive_stages(tt, 0.0)[0],
        });
        let n = R::N_PLANT;
        let e = self.c.rig.eval(self.c.st, &hd, x, &self.c.held.u, Some(d));
        let g: [f64; N] = core::array::from_fn(|i| self.ctrl.gamma_1(i, self.c.held.u[i] >= 0.0, &self.c.rig.model_view(i, e.x_a[i], x)));
        d[n..n + N_INT].copy_from_slice(&ledger_integrands(&e, &self.c.held, &g));
    }
}

/// The plant's steps inside one runner step (events.rs): the held
/// commands and virtual velocity are the runner step's (the controller's
/// zero-order hold), the payload set and the contact set each sub-step's.
struct PlantSteps<'a, R: RigModel<N, K>, C, const N: usize, const K: usize> {
    rig: &'a R,
    ctrl: &'a C,
    st: &'a mut R::Step,
    held: &'a mut Held<N>,
    stepper: &'a mut Stepper,
    rk4: bool,
    /// The drives at the stage times of the whole runner step.
    drive: &'a [[Drive; 3]; N],
}

impl<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize> crate::events::Stepping<K> for PlantSteps<'_, R, C, N, K> {
    type Events = R;

    #[inline(always)]
    fn events(&self) -> (&R, &R::Step) {
        (self.rig, self.st)
    }

    // Natively inlined into both of events.rs's call sites (speed); in the
    // workbench's WebAssembly kept once (size: the stepping code is the
    // bundle's bulk, monomorphised per rig and controller).
    #[cfg_attr(not(target_arch = "wasm32"), inline(always))]
    #[cfg_attr(target_arch = "wasm32", inline(never))]
    fn step(&mut self, t: f64, h: f64, x: &mut [f64; K], contacts: u32, whole: bool) {
        let rig = self.rig;
        self.held.t_event = t + 0.5 * h;
        rig.next_step(self.st, self.held.t_event);
        rig.hold_contacts(self.st, contacts);
        // A part of the step: the drives at its own stage times.
        let part: [[Drive; 3]; N];
        let drive = if whole {
            self.drive
        } else {
            let human = rig.human();
            part = core::array::from_fn(|i| human[i].drive_stages(t, h));
            &part
        };
        let c = StepCtx { rig, st: self.st, held: *self.held };
        if self.rk4 {
            let ps = rk4_step(&c, drive, x, h);
            for i in 0..N {
                x[R::N_PLANT + 1] += valve_port_energy(rig, self.ctrl, &ps, i, self.held.u[i], h);
            }
        } else {
            self.stepper.step_rhs(StepRhs { c, ctrl: self.ctrl, t, h, drive: *drive }, t, x, h, R::N_PLANT + N_INT);
        }
        rig.project(x);
    }
}

/// Steps between fresh evaluations of the operator's sine: in between its
/// phase is rotated from step to step ([`crate::human::Human::drive_stages_carry`]),
/// which stays within an ulp or two of evaluating it.
const PHASE_REFRESH: usize = 8;

/// Cap on [`RunConfig::max_ticks`] (the stage rotations are kept in an array).
pub const MAX_TICKS: usize = 64;

/// Length in ticks of the step from tick `n`: up to the next event —
/// controller tick, command due, trace row, the end — at most `max_ticks`,
/// and no longer than `stable_step` [s] (the plants' bound,
/// [`crate::plant::ActuatorPlant::max_stable_step`]); at least one tick.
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

/// Valve commands between the controller and the valves: each applies from
/// its due tick (sampling tick + loop delay) on, zero-order held until the
/// next. Allocated once, before the stepping loop.
struct CommandQueue<U> {
    due: VecDeque<(usize, U)>,
    delay_ticks: usize,
}

impl<U: Copy> CommandQueue<U> {
    fn new(delay_ticks: usize, ctrl_every: usize) -> Self {
        Self { due: VecDeque::with_capacity(delay_ticks / ctrl_every.max(1) + 4), delay_ticks }
    }

    /// Queues the command computed at plant tick `n`.
    fn push(&mut self, n: usize, u: U) {
        self.due.push_back((n + self.delay_ticks, u));
    }

    /// The tick the next queued command is due at, if any.
    fn next_due(&self) -> Option<usize> {
        self.due.front().map(|&(tick, _)| tick)
    }

    /// Makes the newest command due at or before tick `n` the applied one.
    fn apply_due(&mut self, n: usize, applied: &mut U) {
        while let Some(&(tick, u)) = self.due.front() {
            if tick > n {
                break;
            }
            *applied = u;
            self.due.pop_front();
        }
    }
}

/// Physical signals at one instant with the held outputs: for the
/// sensors, the trace and W.
#[derive(Debug, Clone, Copy)]
struct Snap<const N: usize> {
    t: f64,
    /// The drives the evaluation used (a later sample at the same instant reuses them).
    drive: [Drive; N],
    e: Eval<N>,
    ro: [crate::plant::ActuatorReadout; N],
    kinetic: f64,
    fluid: f64,
}

/// The rig at (t, x) with the held commands and the drives `drive` at t;
/// `fluid`, where known, is the fluid storage at this state.
#[inline]
fn snapshot<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize>(rig: &R, ctrl: &C, t: f64, x: &[f64; K], held: &Held<N>, drive: [Drive; N], fluid: Option<f64>) -> Snap<N> {
    let e = rig.eval(&rig.step(held.t_event), &drive, x, &held.u, None);
    let ro: [_; N] = core::array::from_fn(|i| rig.readout(i, &e, x, held.u[i]));
    let p_s = rig.p_s();
    let fluid = fluid.unwrap_or_else(|| {
        let w = |i: usize| ctrl.fluid_storage(i, &Sensed { x_p: e.x_a[i], f_a: ro[i].f_a, f_h: e.f_h_a[i], p1: ro[i].p1, p2: ro[i].p2, p_s });
        let mut s = w(0);
        for i in 1..N {
            s += w(i);
        }
        s
    });
    Snap { t, drive, e, ro, kinetic: rig.kinetic(x), fluid }
}

/// W = ½q̇ᵀMq̇ + ½q̇_vᵀM_v q̇_v + Σ W_fluid (eq. 34).
#[inline]
fn storage<const N: usize>(s: &Snap<N>, ledger: &Ledger<N>, v_v: &[f64; N]) -> f64 {
    s.kinetic + ledger.virtual_kinetic(v_v) + s.fluid
}

/// The operator drives at t, evaluated directly.
#[inline]
fn drive_at<R: RigModel<N, K>, const N: usize, const K: usize>(rig: &R, t: f64) -> [Drive; N] {
    let h = rig.human();
    core::array::from_fn(|i| h[i].drive_at(t))
}

fn push_row<R: RigModel<N, K>, const N: usize, const K: usize>(trace: &mut Trace, rig: &R, s: &Snap<N>, x: &[f64; K], l: &Ledger<N>, out: &Command<N>, held: &Held<N>, rho: f64) {
    let e = &s.e;
    let axes: [AxisRow; N] = core::array::from_fn(|i| AxisRow {
        q: e.q[i],
        qd: e.qd[i],
        tau_h: e.tau_h[i],
        rho_tau_h: rho * e.tau_h[i],
        tau_a: e.tau_a[i],
        tau_env: e.tau_env[i],
        x_a: e.x_a[i],
        f_a: s.ro[i].f_a,
        f_d: out.f_d[i],
        u: held.u[i],
        spool: rig.spool(i, x, held.u[i]),
        p1: s.ro[i].p1,
        p2: s.ro[i].p2,
        q1: s.ro[i].q1,
        x_v: out.x_v[i],
        v_v: held.v_v[i],
        v_hat: out.v_hat[i],
        c_v: out.c_v[i],
        e_port: out.e_port[i],
    });
    let handle: [HandleRow; N] = core::array::from_fn(|i| HandleRow { p: e.p[i], pd: e.pd[i], f_h: e.f_h[i], f_wall: e.f_wall[i] });
    let vk = l.virtual_kinetic(&held.v_v);
    trace.push(&Row {
        t: s.t,
        m_payload: e.m_payload,
        supply: l.supply.energy,
        storage: l.w - l.w0,
        controller: l.controller,
        discretisation: l.discretisation,
        friction: l.friction,
        closure: l.closure,
        kinetic: s.kinetic,
        virtual_kinetic: vk,
        fluid: s.fluid,
        status: out.status as f64,
        axes: &axes,
        handle: &handle,
    });
}

/// Counts one controller update in the metrics: every update, those that
/// saturated a valve, those with any other status bit (a fault).
fn count_status<const N: usize>(bits: u32, m: &mut Metrics<N>) {
    m.ctrl_ticks += 1;
    if bits & status::SATURATED != 0 {
        m.saturated_ticks += 1;
    }
    if bits & status::VIRTUAL_STOP != 0 {
        m.stop_ticks += 1;
    }
    // Saturation and the virtual end stops are conditions of the law, not faults.
    if bits & !(status::SATURATED | status::VIRTUAL_STOP) != 0 {
        m.fault_ticks += 1;
    }
}

/// A run in progress: [`Stepping::advance`] steps it to a given tick,
/// [`Stepping::finish`] closes it. [`run`] is `new`, one `advance` to the
/// end and `finish`; an interactive caller (the workbench) advances in
/// pieces and may change the rig between them ([`Stepping::rig_mut`]),
/// which takes effect from the next step on. Advancing in pieces with the
/// rig unchanged gives the same bits as one `advance` where the pieces end
/// on controller ticks (a merged step ends at the piece's end).
pub struct Stepping<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize> {
    rig: R,
    ctrl: C,
    cfg: RunConfig<N>,
    start: Clock,
    /// Stop requests from outside the run (crate::interrupt).
    stop: crate::interrupt::Watch,
    n_plant: usize,
    n_all: usize,
    n_steps: usize,
    ts: f64,
    rho: f64,
    x: [f64; K],
    banks: [SensorBank; N],
    queue: CommandQueue<[f64; N]>,
    trace: Trace,
    metrics: Metrics<N>,
    ledger: Ledger<N>,
    p_s: f64,
    spans: [f64; N],
    u_applied: [f64; N],
    held: Held<N>,
    cur: Snap<N>,
    cst: C::State,
    out: Command<N>,
    diverged_at: Option<f64>,
    stepper: Stepper,
    rk4: bool,
    max_ticks: usize,
    rots: [[StageRotation; MAX_TICKS]; N],
    phase: [Option<(f64, f64)>; N],
    steps_taken: usize,
    st: R::Step,
    /// The contact set at x, carried from step to step (nothing moves the
    /// state between them); `None` after the rig was changed.
    contacts: Option<u32>,
    n: usize,
}

/// Wall-clock time of a run (none on wasm32, where `std::time` has no clock:
/// the wall time reads 0 and the page measures its own).
#[derive(Clone, Copy)]
struct Clock(#[cfg(not(target_arch = "wasm32"))] std::time::Instant);

impl Clock {
    fn now() -> Self {
        #[cfg(not(target_arch = "wasm32"))]
        return Clock(std::time::Instant::now());
        #[cfg(target_arch = "wasm32")]
        return Clock();
    }
    fn elapsed_s(&self) -> f64 {
        #[cfg(not(target_arch = "wasm32"))]
        return self.0.elapsed().as_secs_f64();
        #[cfg(target_arch = "wasm32")]
        return 0.0;
    }
}

impl<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize> Stepping<R, C, N, K> {
    /// The run at t = 0: the rig at rest in equilibrium, the first sample taken.
    pub fn new(mut rig: R, ctrl: C, cfg: &RunConfig<N>) -> Self {
        let start = Clock::now();
        let n_plant = R::N_PLANT;
        assert!(n_plant + N_INT <= K, "actuator states do not fit the state ({} > {K})", n_plant + N_INT);
        let n_all = n_plant + N_INT;
        let h = cfg.h;
        let n_steps = (cfg.duration / h).round() as usize;
        let ts = h * cfg.ctrl_every as f64;
        let rho = ctrl.rho();
        let x = rig.equilibrium(rho, cfg.q0);
        let sensors = rig.sensors();
        // Each axis' bank its own stream (axis 0 the seed itself).
        let mut banks: [SensorBank; N] = core::array::from_fn(|i| SensorBank::new(sensors[i], cfg.seed ^ 0x9E37_79B9_7F4A_7C15u64.wrapping_mul(i as u64)));
        let queue = CommandQueue::new(cfg.delay_ticks, cfg.ctrl_every);
        // Room for the rows up front (a long interactive session grows as it goes).
        let trace = Trace::new(&rig.axes(), (n_steps / cfg.record_every.max(1) + 2).min(1 << 20));
        let metrics = Metrics::<N>::default();
        let mut ledger = Ledger::new(ctrl.m_v());
        let p_s = rig.p_s();
        let spans = rig.spans();

        let u_applied = [0.0; N];
        let mut held = Held { u: u_applied, v_v: [0.0; N], rho, t_event: 0.5 * h };
        let cur = snapshot(&rig, &ctrl, 0.0, &x, &held, drive_at(&rig, 0.0), None);
        let s0 = read_sensors(&mut banks, &cur, &x, p_s);
        let cst = ctrl.init(&s0);
        let out = Command::<N> { x_v: core::array::from_fn(|i| s0[i].x_p), ..Command::default() };
        held.v_v = out.v_v;

        let stepper = Stepper::new(cfg.integrator);
        let rk4 = cfg.integrator == Integrator::Rk4;
        let max_ticks = cfg.max_ticks.clamp(1, MAX_TICKS);
        // Each operator's stage rotation for each step length 1..=max_ticks ticks.
        let rots: [[StageRotation; MAX_TICKS]; N] = core::array::from_fn(|i| {
            let hu = &rig.human()[i];
            let mut r = [hu.stage_rotation(h); MAX_TICKS];
            for (m, rm) in r.iter_mut().enumerate().take(max_ticks) {
                *rm = hu.stage_rotation((m + 1) as f64 * h);
            }
            r
        });
        let st = rig.step(held.t_event);
        ledger.start(storage(&cur, &ledger, &held.v_v));
        let stop = crate::interrupt::Watch::start();
        Self {
            stop,
            rig, ctrl, cfg: *cfg, start, n_plant, n_all, n_steps, ts, rho, x, banks, queue, trace, metrics, ledger, p_s, spans, u_applied, held, cur, cst, out,
            diverged_at: None, stepper, rk4, max_ticks, rots, phase: [None; N], steps_taken: 0, st, contacts: None, n: 0,
        }
    }

    /// The plant tick reached.
    pub fn tick(&self) -> usize {
        self.n
    }

    /// The last tick of the run (duration / h).
    pub fn end_tick(&self) -> usize {
        self.n_steps
    }

    /// Whether the run has stopped: the end reached or the state diverged.
    pub fn done(&self) -> bool {
        self.n >= self.n_steps || self.diverged_at.is_some()
    }

    /// Time the state diverged at, if it did [s].
    pub fn diverged_at(&self) -> Option<f64> {
        self.diverged_at
    }

    /// The rows recorded so far.
    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// The rows recorded so far, to drain them ([`run_rows`]).
    fn trace_mut(&mut self) -> &mut Trace {
        &mut self.trace
    }

    /// The metrics accumulated so far.
    pub fn metrics(&self) -> &Metrics<N> {
        &self.metrics
    }

    /// The energy ledger so far.
    pub fn ledger(&self) -> &Ledger<N> {
        &self.ledger
    }

    /// The controller's ρ.
    pub fn rho(&self) -> f64 {
        self.rho
    }

    /// The rig, to change its operator, payloads or walls between
    /// `advance` calls; the step's fixed part (walls, payload set) is
    /// rebuilt from it, and the operator's phase taken afresh.
    pub fn rig_mut(&mut self) -> &mut R {
        self.phase = [None; N];
        self.st = self.rig.step(self.held.t_event);
        self.contacts = None;
        &mut self.rig
    }

    /// The rig.
    pub fn rig(&self) -> &R {
        &self.rig
    }

    /// The sensors' reading of the snapshot `s`.
    fn read(&mut self, s: &Snap<N>) -> [Sensed; N] {
        read_sensors(&mut self.banks, s, &self.x, self.p_s)
    }

    /// Steps on to tick `until` (at most the end), or until the state diverges.
    pub fn advance(&mut self, until: usize) {
        let until = until.min(self.n_steps);
        let h = self.cfg.h;
        let (n_plant, n_all, rho) = (self.n_plant, self.n_all, self.rho);
        if self.diverged_at.is_some() {
            return;
        }
        while self.n < until {
            let n = self.n;
            let cfg = self.cfg;
            let t = n as f64 * h;
            // `cur` is the sample at this very state where the previous step
            // ended on a closure check (every controller tick) or at t = 0.
            let cur_is_now = self.cur.t == t;
            if n % cfg.ctrl_every == 0 {
                // A stop request (crate::interrupt): end here, as at the end of the run.
                if self.stop.stopped() {
                    self.n_steps = n;
                    break;
                }
                let s = if cur_is_now {
                    let cur = self.cur;
                    self.read(&cur)
                } else {
                    let now = Held { u: self.u_applied, ..self.held };
                    let snap = snapshot(&self.rig, &self.ctrl, t, &self.x, &now, drive_at(&self.rig, t), Some(0.0));
                    self.read(&snap)
                };
                let v_before = self.out.v_v;
                self.out = self.ctrl.update(&mut self.cst, &s, self.ts);
                self.held.rho = self.ctrl.rho_applied(&self.cst);
                self.ledger.virtual_jump(&v_before, &self.out.v_v);
                self.queue.push(n, self.out.u);
                if t >= cfg.metric_start {
                    count_status(self.out.status, &mut self.metrics);
                }
            }
            self.queue.apply_due(n, &mut self.u_applied);
            self.held.u = self.u_applied;
            self.held.v_v = self.out.v_v;
            // This step's length in ticks: up to the next event, at most
            // max_ticks, and no longer than the plants can take stably.
            let m = if self.max_ticks > 1 {
                let stable = self.rig.max_stable_step(&self.x, &self.held.u);
                merged_ticks(n, cfg.ctrl_every, cfg.record_every, self.queue.next_due(), until, self.max_ticks, stable, h)
            } else {
                1
            };
            let hs = m as f64 * h;
            self.held.t_event = t + 0.5 * hs;
            let held = self.held;
            if n % cfg.record_every == 0 {
                // Same instant and state as `cur` where that is now: the drives and W_fluid carry over.
                self.cur = if cur_is_now {
                    snapshot(&self.rig, &self.ctrl, t, &self.x, &held, self.cur.drive, Some(self.cur.fluid))
                } else {
                    snapshot(&self.rig, &self.ctrl, t, &self.x, &held, drive_at(&self.rig, t), None)
                };
                push_row(&mut self.trace, &self.rig, &self.cur, &self.x, &self.ledger, &self.out, &held, rho);
            }
            if self.steps_taken % PHASE_REFRESH == 0 {
                self.phase = [None; N];
            }
            self.steps_taken += 1;
            let human = self.rig.human();
            let drive: [[Drive; 3]; N] = core::array::from_fn(|i| human[i].drive_stages_carry(t, &self.rots[i][m - 1], &mut self.phase[i]));
            let contacts = match self.contacts {
                Some(c) => c,
                None => self.rig.contacts(&self.st, &self.x),
            };
            let contacts = {
                let mut s = PlantSteps { rig: &self.rig, ctrl: &self.ctrl, st: &mut self.st, held: &mut self.held, stepper: &mut self.stepper, rk4: self.rk4, drive: &drive };
                crate::events::advance(&mut s, t, hs, &mut self.x, contacts)
            };
            self.contacts = Some(contacts);
            // The metrics below evaluate the end state in its own contact set.
            self.rig.hold_contacts(&mut self.st, contacts);
            let held = self.held;
            let rig = &self.rig;
            let ctrl = &self.ctrl;
            let x = &mut self.x;
            let n1 = n + m;
            let t1 = step_end_time(t, n1, m, h);
            let mut integrals = [0.0; N_INT];
            integrals.copy_from_slice(&x[n_plant..n_all]);
            // drive[·][2] is the drive at t + h = t1.
            let drive1: [Drive; N] = core::array::from_fn(|i| drive[i][2]);
            // W(t) needs the fluid storage; evaluate it only where it is used
            // (closure check every controller tick and at recorded rows).
            let need_w = n1 % cfg.ctrl_every == 0 || n1 % cfg.record_every == 0 || n1 == self.n_steps;
            if need_w {
                self.cur = snapshot(rig, ctrl, t1, x, &held, drive1, None);
                self.ledger.update(&integrals, Some(storage(&self.cur, &self.ledger, &held.v_v)));
            } else {
                self.ledger.update(&integrals, None);
            }
            if t1 > cfg.metric_start {
                let (tau_a, tau_h) = rig.tracking(&self.st, &drive1, x, &held.u);
                for i in 0..N {
                    let am = &mut self.metrics.axes[i];
                    let err = tau_a[i] - rho * tau_h[i];
                    am.err_sq += err * err * hs;
                    am.ref_sq += (rho * tau_h[i]) * (rho * tau_h[i]) * hs;
                    let c = x[i] - self.out.x_v[i];
                    am.coord_sq += c * c * hs;
                    am.max_abs_v_e = am.max_abs_v_e.max((x[N + i] - self.out.v_v[i]).abs());
                }
                self.metrics.time += hs;
            }
            let bad = x[..n_plant].iter().any(|v| !v.is_finite()) || (0..N).any(|j| (x[j] - cfg.q0[j]).abs() > 10.0 * self.spans[j] || x[N + j].abs() > 100.0);
            if bad {
                self.diverged_at = Some(t1);
                break;
            }
            self.n = n1;
        }
    }

    /// Closes the run where it stands: the last row, the result.
    pub fn finish(mut self) -> RunResult<N> {
        let t_end = self.cur.t.max(0.0);
        let held = self.held;
        self.cur = snapshot(&self.rig, &self.ctrl, t_end, &self.x, &held, drive_at(&self.rig, t_end), None);
        push_row(&mut self.trace, &self.rig, &self.cur, &self.x, &self.ledger, &self.out, &held, self.rho);
        RunResult {
            trace: self.trace,
            ledger: self.ledger,
            metrics: self.metrics,
            diverged_at: self.diverged_at,
            wall_time_s: self.start.elapsed_s(),
            sim_time_s: self.cur.t,
            ctrl_rate_hz: 1.0 / self.ts,
            rho: self.rho,
            plant_steps: self.steps_taken,
            verdicts: None,
        }
    }
}

/// The sensors' reading of the snapshot `s` at state `x`.
#[inline]
fn read_sensors<const N: usize, const K: usize>(banks: &mut [SensorBank; N], s: &Snap<N>, x: &[f64; K], p_s: f64) -> [Sensed; N] {
    core::array::from_fn(|i| banks[i].read(x[i], s.ro[i].f_a, s.e.f_h[i], s.ro[i].p1, s.ro[i].p2, p_s))
}

/// Runs `rig` under `ctrl`, the trace kept whole in the result.
pub fn run<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize>(rig: R, ctrl: &C, cfg: &RunConfig<N>) -> RunResult<N> {
    let mut s = Stepping::new(rig, ctrl, cfg);
    s.advance(usize::MAX);
    s.finish()
}

/// Where a run's trace rows go.
pub enum Rows<'a> {
    /// Kept whole in [`RunResult::trace`] ([`run`]).
    Keep,
    /// Handed to `sink` in chunks of at least `chunk_rows` rows (the last
    /// one shorter) as the run records them: `sink(trace, from)` takes rows
    /// `from..` of `trace`, and returning false ends the run there. With
    /// `keep` the trace is kept whole besides (what reads it after the run,
    /// the fault reports, can); without, it is emptied after every chunk,
    /// so the run holds at most a chunk, and each axis' stability verdict is
    /// taken as the rows go by ([`crate::stability::Judge`], into
    /// [`RunResult::verdicts`]).
    Stream { chunk_rows: usize, keep: bool, sink: &'a mut dyn FnMut(&Trace, usize) -> bool },
}

impl Rows<'_> {
    /// The same, streamed rows kept whole besides as well when `needed`
    /// (a run whose fault reports read its trace).
    pub fn keeping(self, needed: bool) -> Self {
        match self {
            Rows::Stream { chunk_rows, keep, sink } => Rows::Stream { chunk_rows, keep: keep || needed, sink },
            Rows::Keep => Rows::Keep,
        }
    }
}

/// Runs `rig` under `ctrl`, the rows going where `rows` says. Streamed, the
/// run is [`Stepping::advance`]d in pieces of about `chunk_rows` rows that
/// end on controller ticks, which gives the bits of one advance
/// ([`Stepping`]): the same rows and summary as [`run`]; its wall time
/// leaves out the time spent in `sink`.
pub fn run_rows<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize>(rig: R, ctrl: &C, cfg: &RunConfig<N>, rows: Rows) -> RunResult<N> {
    let Rows::Stream { chunk_rows, keep, sink } = rows else {
        return run(rig, ctrl, cfg);
    };
    let chunk_rows = chunk_rows.max(1);
    let mut s = Stepping::new(rig, ctrl, cfg);
    if !keep {
        // A chunk and the piece that overshoots it, not the whole run.
        s.trace_mut().shrink_to(2 * chunk_rows + 2);
    }
    let mut judges = (!keep).then(|| Judges::new(s.trace(), &s.rig().axes(), cfg, s.end_tick()));
    let every = cfg.record_every.max(1);
    let piece = (chunk_rows * every).div_ceil(cfg.ctrl_every) * cfg.ctrl_every;
    // Rows of the trace already handed out (kept ones).
    let mut sent = 0;
    // Time spent in the sink (writing the file) is not the run's: left out of its wall time.
    let in_sink = core::cell::Cell::new(0.0);
    let mut hand = |tr: &mut Trace, sent: &mut usize| -> bool {
        let c = Clock::now();
        let ok = sink(tr, *sent);
        in_sink.set(in_sink.get() + c.elapsed_s());
        match judges.as_mut() {
            Some(j) => {
                j.push(tr);
                tr.clear();
            }
            None => *sent = tr.len(),
        }
        ok
    };
    let mut ok = true;
    while ok && !s.done() {
        s.advance(s.tick() + piece);
        if s.trace().len() - sent >= chunk_rows {
            ok = hand(s.trace_mut(), &mut sent);
        }
    }
    let mut r = s.finish();
    r.wall_time_s = (r.wall_time_s - in_sink.get()).max(0.0);
    if ok {
        hand(&mut r.trace, &mut sent);
    }
    let diverged = r.diverged_at.is_some();
    r.verdicts = judges.map(|j| j.finish(diverged));
    r
}

/// Each axis' [`crate::stability::Judge`] of a streamed run, on the columns
/// summary.rs judges a whole trace on, with the rows the run will record.
struct Judges<const N: usize> {
    /// Trace columns: t, status, and per axis the actuator force and ρF_h.
    cols: [usize; 2],
    axes: [(usize, usize); N],
    judges: [crate::stability::Judge; N],
}

impl<const N: usize> Judges<N> {
    fn new(tr: &Trace, axes: &[crate::rig::AxisInfo], cfg: &RunConfig<N>, n_steps: usize) -> Self {
        let names: Vec<&str> = tr.columns().map(|c| c.0).collect();
        let at = |name: &str| names.iter().position(|&c| c == name).expect("a trace column");
        let axes: [(usize, usize); N] = core::array::from_fn(|i| {
            if N == 1 { (at("f_a"), at("rho_f_h")) } else { (at(&format!("tau_a_{}", axes[i].name)), at(&format!("rho_f_h_{}", axes[i].name))) }
        });
        let every = cfg.record_every.max(1);
        let (from, h) = (cfg.metric_start, cfg.h);
        // Rows at ticks j·every < n_steps (t = tick·h, as the runner times
        // them), then the last at the end: those at t ≥ from are judged.
        let t_row = |j: usize| (j * every) as f64 * h;
        let last = n_steps.saturating_sub(1) / every + usize::from(n_steps > 0);
        let mut j0 = ((from / (every as f64 * h)).ceil().max(0.0) as usize).min(last);
        while j0 > 0 && t_row(j0 - 1) >= from {
            j0 -= 1;
        }
        while j0 < last && t_row(j0) < from {
            j0 += 1;
        }
        let tail = last - j0 + usize::from(n_steps as f64 * h >= from);
        let dt = every as f64 * h;
        let judge = || crate::stability::Judge::new(dt, from, tail, true, &crate::stability::Rules::default()).expect("dt > 0");
        Self { cols: [at("t"), at("status")], axes, judges: core::array::from_fn(|_| judge()) }
    }

    fn push(&mut self, tr: &Trace) {
        let cols: Vec<&[f64]> = tr.columns().map(|c| c.2).collect();
        let (t, bits) = (cols[self.cols[0]], cols[self.cols[1]]);
        let contact = tr.in_contact(0);
        for (j, &(a, r)) in self.judges.iter_mut().zip(&self.axes) {
            let (a, r) = (cols[a], cols[r]);
            for k in 0..t.len() {
                j.push(t[k], a[k] - r[k], r[k], bits[k] as u32, contact[k]);
            }
        }
    }

    fn finish(self, diverged: bool) -> [crate::stability::Verdict; N] {
        let mut it = self.judges.into_iter();
        core::array::from_fn(|_| it.next().expect("N judges").finish(diverged))
    }
}

/// The ledger rates at state `x`, time `t`, with commands `u` and virtual
/// velocity `v_v` held: d/dt of [S, D, E_disc (continuous part), friction
/// loss, ∫|P_total|] (what the runner integrates; for derivation checks).
pub fn ledger_rates<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize>(rig: &R, ctrl: &C, t: f64, x: &[f64; K], u: [f64; N], v_v: [f64; N]) -> [f64; 5] {
    let held = Held { u, v_v, rho: ctrl.rho(), t_event: t };
    let e = rig.eval(&rig.step(t), &drive_at(rig, t), x, &u, None);
    let g: [f64; N] = core::array::from_fn(|i| ctrl.gamma_1(i, u[i] >= 0.0, &rig.model_view(i, e.x_a[i], x)));
    ledger_integrands(&e, &held, &g)
}

/// The storage W at state `x` with virtual velocity `v_v` [J] (eq. 34).
pub fn storage_at<R: RigModel<N, K>, C: RigController<N>, const N: usize, const K: usize>(rig: &R, ctrl: &C, t: f64, x: &[f64; K], v_v: [f64; N]) -> f64 {
    let held = Held { u: [0.0; N], v_v, rho: ctrl.rho(), t_event: t };
    storage(&snapshot(rig, ctrl, t, x, &held, drive_at(rig, t), None), &Ledger::new(ctrl.m_v()), &v_v)
}

/// dx/dt of the plant states at `x`, time `t`, commands `u` (entries past
/// the plant states are left 0).
pub fn plant_rates<R: RigModel<N, K>, const N: usize, const K: usize>(rig: &R, t: f64, x: &[f64; K], u: [f64; N]) -> [f64; K] {
    let mut d = [0.0; K];
    rig.eval(&rig.step(t), &drive_at(rig, t), x, &u, Some(&mut d));
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::human::{Human, Motion};
    use crate::integrate::{rk4, NX};
    use crate::mechanics::{Axis, Payload, Wall, MAX_PAYLOADS, MAX_WALLS};
    use crate::plant::valve::{FourWay, Spool};
    use crate::plant::{ActuatorPlant, HydraulicPlant};
    use crate::events::StepEvents;
    use crate::rig::AxisRig;
    use crate::sensors::Sensors;

    fn rig() -> AxisRig<HydraulicPlant> {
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
            p_cav: -0.95e5, valve: FourWay { k_v: 8.9e-8, dp_reg: 1e3, spool: Spool { omega: Some(628.3), zeta: 0.7 } }.into(), p2_init: 3.5e6,
        };
        let motion = Motion { amplitude: 0.05, frequency_hz: 0.5, ..Motion::default() };
        let human = Human::Impedance { stiffness: 2000.0, damping: 100.0, preload: 30.0, motion };
        AxisRig { axis, actuator, human, sensors: Sensors::default(), p_s: f64::NAN }
    }

    #[test]
    fn closed_loop_rk4_step_is_integrate_rk4() {
        // The runner's own RK4 against integrate::rk4 on the same
        // right-hand side (plant and ledger integrands without γ1), from
        // states that move fast, slowly (friction's tanh) and into the wall:
        // the same bits.
        let r = rig();
        let h = 1e-4;
        for (k, &(x_p, v_p, u)) in [(0.0, 0.3, 0.4), (0.005, 1e-3, -0.2), (0.0101, -2e-4, 0.05), (-0.03, -0.05, 0.0)].iter().enumerate() {
            let mut x0 = [0.0; NX];
            x0[0] = x_p;
            x0[1] = v_p;
            x0[2..6].copy_from_slice(&[3.1e6, 3.4e6, 0.1, -2.0]);
            let t = 0.37 + k as f64;
            let held = Held { u: [u], v_v: [0.02], rho: 3.0, t_event: t + 0.5 * h };
            let st = r.step(held.t_event);
            let c = StepCtx { rig: &r, st: &st, held };
            let drive = [r.human.drive_stages(t, h)];
            let mut a = x0;
            rk4_step(&c, &drive, &mut a, h);
            let mut b = x0;
            let np = 2 + <HydraulicPlant as ActuatorPlant>::N;
            rk4(
                |tt, y, d| {
                    let hd = [drive[0][if tt == t { 0 } else if tt == t + 0.5 * h { 1 } else { 2 }]];
                    let e = r.eval(c.st, &hd, y, &c.held.u, Some(d));
                    let g = ledger_integrands(&e, &c.held, &[0.0]);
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

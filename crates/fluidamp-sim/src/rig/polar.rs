//! The 2-DOF truth rig: the paper's hydraulic amplifier as a polar arm
//! (fluidamp-core arm.rs), q = (θ pitch elevation [rad], r reach [m]).
//!
//!   M(q) q̈ + C(q, q̇) q̇ + g(q) = τ_h + τ_fr + τ_stop + J_hᵀ f_wall + J_aᵀ F_a
//!
//! with a point payload at the handle in M, C and g (`PolarArm::with_payload`:
//! a point mass at the handle adds m J_hᵀJ_h to M), per-joint viscous +
//! smooth Coulomb (+ Stribeck) friction and end stops (mechanics.rs's
//! [`Axis`] per joint, its inertia, gravity, walls and payloads unused),
//! task-space walls (half-planes at the handle, mapped by τ = J_hᵀ f), the
//! operator's task-space force f_h (τ_h = J_hᵀ f_h), and two actuators:
//! - pitch: any [`ActuatorPlant`] in the cylinder coordinate
//!   x_a1 = L(θ) − l_mid, v_a1 = L'(θ) θ̇, torque L'(θ) F_a1;
//! - reach: any [`ActuatorPlant`] in the rack coordinate x_a2 = r − r_mid.
//!
//! For the ledger, τ_env is everything but the human and the actuators, in
//! the arm's own inertia (payload excluded, it is environment as in
//! ledger.rs): τ_env := M_arm q̈ + C_arm q̇ − τ_h − τ_a, i.e. gravity of arm
//! and payload, the payload's inertial reaction, friction, stops, walls and
//! (for a locked joint) the constraint torque, which does no work.
//!
//! State layout (rig/mod.rs): x = [θ, r, θ̇, ṙ, pitch actuator states,
//! reach actuator states, ledger integrals].

use super::{AxisInfo, Eval, RigModel};
use crate::events::StepEvents;
use crate::human::{Drive, Human};
use crate::mechanics::{first_switch, Axis, AxisStep, Payload, CONTACTS_FROM_STATE, MAX_PAYLOADS, STOP_BITS};
use crate::plant::{ActuatorPlant, ActuatorReadout};
use crate::sensors::Sensors;
use fluidamp_core::actuator::Sensed;
use core::cell::Cell;
use fluidamp_core::arm::{Mechanism, PolarArm, Pose};
use fluidamp_core::linalg::{mat_t_vec, mat_vec, quad_form, solve};

/// Length of the arm's ODE state (room for two 6-state actuators and the ledger).
pub const ARM_NX: usize = 24;

/// Up to this many task-space walls (fixed, no heap in the loop).
pub const MAX_TASK_WALLS: usize = 4;

/// A half-plane obstacle in task space, acting at the handle. Its surface is
/// {p : n·p = offset}; free space is n·p ≥ offset (the unit normal n points
/// out of the obstacle). A handle at penetration δ = offset − n·p > 0 is
/// pushed along n with (k δ − c n·ṗ)⁺: a spring-damper that pushes, never pulls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskWall {
    /// Unit normal n (world frame, x forward, y up) [-].
    pub normal: [f64; 2],
    /// Surface offset n·p on the wall [m].
    pub offset: f64,
    /// Contact stiffness [N/m] and damping [N·s/m].
    pub stiffness: f64,
    pub damping: f64,
}

impl TaskWall {
    /// Contact force on the handle [N] at handle position `p` and velocity `pd`.
    #[inline]
    pub fn force(&self, p: &[f64; 2], pd: &[f64; 2]) -> [f64; 2] {
        let n = &self.normal;
        let pen = self.offset - (n[0] * p[0] + n[1] * p[1]);
        if pen <= 0.0 {
            return [0.0; 2];
        }
        let f = (self.stiffness * pen - self.damping * (n[0] * pd[0] + n[1] * pd[1])).max(0.0);
        [f * n[0], f * n[1]]
    }

    /// The switching function of the contact, as [`crate::mechanics::Wall::switching`]:
    /// min(k δ, k δ − c n·ṗ) [N], positive exactly where the wall pushes.
    #[inline]
    pub fn switching(&self, p: &[f64; 2], pd: &[f64; 2]) -> f64 {
        let n = &self.normal;
        let pen = self.offset - (n[0] * p[0] + n[1] * p[1]);
        (self.stiffness.max(1.0) * pen).min(self.stiffness * pen - self.damping * (n[0] * pd[0] + n[1] * pd[1]))
    }

    /// [`TaskWall::force`] with the contact state held (`on`: the
    /// spring-damper branch continued past its kink; otherwise none).
    #[inline]
    pub fn force_held(&self, on: bool, p: &[f64; 2], pd: &[f64; 2]) -> [f64; 2] {
        if !on {
            return [0.0; 2];
        }
        let n = &self.normal;
        let pen = self.offset - (n[0] * p[0] + n[1] * p[1]);
        let f = self.stiffness * pen - self.damping * (n[0] * pd[0] + n[1] * pd[1]);
        [f * n[0], f * n[1]]
    }
}

/// What stays fixed during one step of the arm: the payload switching time
/// and the contact set ([`CONTACTS_FROM_STATE`], or held: bit j task wall
/// j, then two bits per joint, its upper and lower stop), with what follows
/// from them once per step instead of at every evaluation: each joint's
/// [`AxisStep`] (its stop bits held with the set) and the payload mass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmStep {
    pub t_event: f64,
    pub contacts: u32,
    pub joints: [AxisStep; 2],
    pub m_payload: f64,
}

/// First contact bit of joint j's stops.
#[inline(always)]
const fn joint_bits(j: usize) -> u32 {
    (MAX_TASK_WALLS + 2 * j) as u32
}

/// The rig's sensors: one 1-DOF sensor bank per joint (sensors.rs), so each
/// channel has its noise and quantisation: bank 0 reads the θ encoder
/// (`x_p` channel) [rad], the pitch cylinder's load cell [N], the handle
/// load cell's x component [N] and the pitch chamber pressures; bank 1 the
/// r encoder [m], the rack's load cell [N], the handle's y component [N]
/// and the motor port pressures. Each bank has its own seeded stream.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmSensors {
    pub joint: [Sensors; 2],
}

/// Outputs of one evaluation of the rig's dynamics at a state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmEval {
    pub q: [f64; 2],
    pub qd: [f64; 2],
    pub qdd: [f64; 2],
    /// Handle position [m] and velocity [m/s] (world frame).
    pub p: [f64; 2],
    pub pd: [f64; 2],
    /// Operator force on the handle [N] and its joint-space image τ_h = J_hᵀ f_h.
    pub f_h: [f64; 2],
    pub tau_h: [f64; 2],
    /// Sum of wall contact forces on the handle [N].
    pub f_wall: [f64; 2],
    /// Actuator coordinates [m], velocities [m/s], Jacobian J_a and forces [N].
    pub x_a: [f64; 2],
    pub v_a: [f64; 2],
    pub jac_a: [[f64; 2]; 2],
    pub f_a: [f64; 2],
    /// τ_a = J_aᵀ F_a [N·m, N].
    pub tau_a: [f64; 2],
    /// Everything but human and actuators, in the arm's own inertia (module doc).
    pub tau_env: [f64; 2],
    /// Friction part of τ_env (opposes q̇).
    pub tau_friction: [f64; 2],
    /// Attached payload mass [kg].
    pub m_payload: f64,
}

/// The last pose the rig computed, by the bits of θ. A step asks for the
/// pose at its end state up to five times (the contact set, the closure
/// sample, the tracking metrics, the next step's bound and its first
/// stage): with this it is computed once, to the same bits. The geometry
/// of [`ArmRig::arm`] must not change once the rig has evaluated
/// (`equilibrium` clears it).
#[derive(Debug, Clone, Default)]
pub struct PoseMemo(Cell<Option<(u64, Pose)>>);

/// The 2-DOF rig: arm, joints, payloads, walls, actuators, operator, sensors.
#[derive(Debug, Clone)]
pub struct ArmRig<P1, P2> {
    /// Truth geometry and inertias (the controller holds its own nominal copy).
    pub arm: PolarArm,
    /// Gravity [m/s²] (9.81 or 0), acting along −y.
    pub gravity: f64,
    /// Per-joint friction and end stops: θ [rad, N·m], r [m, N]. Only the
    /// friction, Stribeck and stop fields of [`Axis`] are used.
    pub joints: [Axis; 2],
    /// Payload point masses at the handle over [attach, detach) [kg, s].
    pub payloads: [Option<Payload>; MAX_PAYLOADS],
    pub walls: [Option<TaskWall>; MAX_TASK_WALLS],
    /// Pitch actuator (cylinder coordinate) and reach actuator (rack coordinate).
    pub pitch: P1,
    pub reach: P2,
    /// The operator along world x and world y of the handle: each an arm
    /// impedance tracking a [`crate::human::Motion`] of that coordinate
    /// (2-D diagonal stiffness and damping), or an open-loop force profile.
    pub human: [Human; 2],
    pub sensors: ArmSensors,
    /// True supply pressure, for a supply sensor [Pa] (NaN if none).
    pub p_s: f64,
    /// Joints held fixed (q̇_j = q̈_j = 0; the constraint torque is part of τ_env).
    pub locked: [bool; 2],
    pub pose_memo: PoseMemo,
}

/// The arm's axes: the pitch joint θ (revolute; its operator and load-cell
/// channel along world x) and the reach r (prismatic; world y).
pub const ARM_AXES: [AxisInfo; 2] = [AxisInfo { name: "pitch", rotary: true, handle: "x" }, AxisInfo { name: "reach", rotary: false, handle: "y" }];

/// Index of the first pitch-actuator state.
pub const X_ACT: usize = 4;

/// J⁻ᵀ b for a 2×2 J (zeros where singular: never inside the workspace).
#[inline(always)]
fn solve_transposed(j: &[[f64; 2]; 2], b: &[f64; 2]) -> [f64; 2] {
    solve(&[[j[0][0], j[1][0]], [j[0][1], j[1][1]]], b).unwrap_or([0.0; 2])
}

/// The arm's events: its stops and task-space walls, its payloads.
impl<P1: ActuatorPlant, P2: ActuatorPlant> StepEvents<ARM_NX> for ArmRig<P1, P2> {
    type Step = ArmStep;

    #[inline(always)]
    fn step(&self, t_event: f64) -> ArmStep {
        ArmStep { t_event, contacts: CONTACTS_FROM_STATE, joints: [self.joints[0].step_at(t_event), self.joints[1].step_at(t_event)], m_payload: self.payload_mass(t_event) }
    }

    fn contacts(&self, _st: &ArmStep, x: &[f64; ARM_NX]) -> u32 {
        let mut m = 0;
        self.switching(x, |j, g| m |= ((g > 0.0) as u32) << j);
        m
    }

    fn contact_margin(&self, _st: &ArmStep, contacts: u32, x: &[f64; ARM_NX]) -> f64 {
        let mut m = f64::INFINITY;
        self.switching(x, |j, g| m = m.min(if contacts >> j & 1 == 1 { g } else { -g }));
        m
    }

    #[inline(always)]
    fn hold_contacts(&self, st: &mut ArmStep, contacts: u32) {
        st.contacts = contacts;
        for (j, js) in st.joints.iter_mut().enumerate() {
            js.contacts = if contacts == CONTACTS_FROM_STATE { CONTACTS_FROM_STATE } else { (contacts >> joint_bits(j) & 3) << STOP_BITS };
        }
    }

    #[inline]
    fn payload_switch(&self, t0: f64, t1: f64) -> Option<f64> {
        first_switch(&self.payloads, t0, t1)
    }
}

impl<P1: ActuatorPlant, P2: ActuatorPlant> RigModel<2, ARM_NX> for ArmRig<P1, P2> {
    const N_PLANT: usize = X_ACT + P1::N + P2::N;

    /// The joints' walls and stops stay packed; only the payload set, its
    /// mass and the time change (the contact set follows in `hold_contacts`).
    #[inline(always)]
    fn next_step(&self, st: &mut ArmStep, t_event: f64) {
        st.t_event = t_event;
        for (js, joint) in st.joints.iter_mut().zip(&self.joints) {
            js.sm = joint.step_mass(t_event);
        }
        st.m_payload = self.payload_mass(t_event);
    }

    #[inline(always)]
    fn eval(&self, st: &ArmStep, drive: &[Drive; 2], x: &[f64; ARM_NX], u: &[f64; 2], d: Option<&mut [f64; ARM_NX]>) -> Eval<2> {
        let e = self.eval_arm_in(&x[..], st, drive, u, d.map(|d| &mut d[..]));
        Eval {
            q: e.q,
            qd: e.qd,
            tau_h: e.tau_h,
            tau_a: e.tau_a,
            tau_env: e.tau_env,
            tau_friction: e.tau_friction,
            x_a: e.x_a,
            v_a: e.v_a,
            f_a: e.f_a,
            // Human force in actuator coordinates (J_aᵀ F_h,a = τ_h).
            f_h_a: solve_transposed(&e.jac_a, &e.tau_h),
            jac_a: e.jac_a,
            p: e.p,
            pd: e.pd,
            f_h: e.f_h,
            f_wall: e.f_wall,
            m_payload: e.m_payload,
        }
    }

    #[inline(always)]
    fn model_view(&self, i: usize, x_a: f64, x: &[f64; ARM_NX]) -> Sensed {
        let (xa, f_a, (p1, p2)) = if i == 0 {
            let xa = &x[X_ACT..X_ACT + P1::N];
            (x_a, self.pitch.force(x_a, xa), self.pitch.pressures(x_a, xa))
        } else {
            let xa = &x[X_ACT + P1::N..X_ACT + P1::N + P2::N];
            (x_a, self.reach.force(x_a, xa), self.reach.pressures(x_a, xa))
        };
        Sensed { x_p: xa, f_a, f_h: f64::NAN, p1, p2, p_s: f64::NAN }
    }

    #[inline(always)]
    fn actuator_position(&self, i: usize, x: &[f64; ARM_NX]) -> f64 {
        if i == 0 {
            self.arm.actuator_positions_at(&self.pose(&[x[0], x[1]]))[0]
        } else {
            self.arm.actuator_position(1, &[x[0], x[1]])
        }
    }

    fn human(&self) -> &[Human; 2] {
        &self.human
    }

    #[inline]
    fn readout(&self, i: usize, e: &Eval<2>, x: &[f64; ARM_NX], u: f64) -> ActuatorReadout {
        if i == 0 {
            self.pitch.readout(e.x_a[0], &x[X_ACT..X_ACT + P1::N], u)
        } else {
            self.reach.readout(e.x_a[1], &x[X_ACT + P1::N..X_ACT + P1::N + P2::N], u)
        }
    }

    /// The third actuator state of the valve plants (hydraulic, motor, pneumatic), else the command.
    #[inline]
    fn spool(&self, i: usize, x: &[f64; ARM_NX], u: f64) -> f64 {
        match i {
            0 if P1::N >= 4 => x[X_ACT + 2],
            1 if P2::N >= 4 => x[X_ACT + P1::N + 2],
            _ => u,
        }
    }

    /// Both actuators' bounds at their own coordinates.
    #[inline]
    fn max_stable_step(&self, x: &[f64; ARM_NX], u: &[f64; 2]) -> f64 {
        let x_a = self.arm.actuator_positions_at(&self.pose(&[x[0], x[1]]));
        let s1 = self.pitch.max_stable_step(x_a[0], &x[X_ACT..X_ACT + P1::N], u[0]);
        let s2 = self.reach.max_stable_step(x_a[1], &x[X_ACT + P1::N..X_ACT + P1::N + P2::N], u[1]);
        s1.min(s2)
    }

    #[inline]
    fn project(&self, x: &mut [f64; ARM_NX]) {
        self.pitch.project(&mut x[X_ACT..X_ACT + P1::N]);
        self.reach.project(&mut x[X_ACT + P1::N..X_ACT + P1::N + P2::N]);
    }

    fn equilibrium(&mut self, rho: f64, q0: [f64; 2]) -> [f64; ARM_NX] {
        self.equilibrium_state(rho, q0)
    }

    /// ½ q̇ᵀ M_arm(q) q̇ (payload excluded: it is environment).
    #[inline]
    fn kinetic(&self, x: &[f64; ARM_NX]) -> f64 {
        0.5 * quad_form(&self.arm.inertia(&[x[0], x[1]]), &[x[2], x[3]])
    }

    fn sensors(&self) -> [Sensors; 2] {
        self.sensors.joint
    }

    fn p_s(&self) -> f64 {
        self.p_s
    }

    fn spans(&self) -> [f64; 2] {
        [(self.joints[0].x_max - self.joints[0].x_min).abs().max(1e-3), (self.joints[1].x_max - self.joints[1].x_min).abs().max(1e-3)]
    }

    fn axes(&self) -> [AxisInfo; 2] {
        ARM_AXES
    }
}

impl<P1: ActuatorPlant, P2: ActuatorPlant> ArmRig<P1, P2> {
    /// Number of plant states: 4 mechanical + both actuators'.
    pub const N_PLANT: usize = X_ACT + P1::N + P2::N;

    /// Payload mass attached at `t_event` (the middle of the step: a step
    /// ends at every switch, events.rs).
    #[inline]
    pub fn payload_mass(&self, t_event: f64) -> f64 {
        let mut m = 0.0;
        for p in self.payloads.iter().flatten() {
            if t_event >= p.attach && t_event < p.detach {
                m += p.mass;
            }
        }
        m
    }

    /// [`PolarArm::pose`] at `q`, through [`PoseMemo`].
    #[inline(always)]
    fn pose(&self, q: &[f64; 2]) -> Pose {
        let key = q[0].to_bits();
        if let Some((k, p)) = self.pose_memo.0.get() {
            if k == key {
                return Pose { r: q[1], ..p };
            }
        }
        let p = self.arm.pose(q);
        self.pose_memo.0.set(Some((key, p)));
        p
    }

    /// Each contact's switching function at `x` with its bit ([`ArmStep`]):
    /// the task walls at the handle, then each joint's stops.
    fn switching(&self, x: &[f64], mut visit: impl FnMut(u32, f64)) {
        let pose = self.pose(&[x[0], x[1]]);
        let p = self.arm.handle_position_at(&pose);
        let pd = mat_vec(&self.arm.handle_jacobian_at(&pose), &[x[2], x[3]]);
        for (j, w) in self.walls.iter().enumerate() {
            if let Some(w) = w {
                visit(j as u32, w.switching(&p, &pd));
            }
        }
        for (j, joint) in self.joints.iter().enumerate() {
            for (k, s) in joint.stops().iter().enumerate() {
                visit(joint_bits(j) + k as u32, s.switching(x[j], x[2 + j]));
            }
        }
    }

    /// Dynamics at state `x`; writes dx/dt of the plant states into `d`
    /// where given. `drive` is the operator's drive (x and y) at this time,
    /// `u` the applied valve commands; contacts judged at `x`.
    #[inline(always)]
    pub fn eval_arm(&self, x: &[f64], t_event: f64, drive: &[Drive; 2], u: &[f64; 2], d: Option<&mut [f64]>) -> ArmEval {
        self.eval_arm_in(x, &self.step(t_event), drive, u, d)
    }

    /// [`ArmRig::eval_arm`] in step `st` (its payload time and contact set).
    #[inline(always)]
    fn eval_arm_in(&self, x: &[f64], st: &ArmStep, drive: &[Drive; 2], u: &[f64; 2], d: Option<&mut [f64]>) -> ArmEval {
        let held = st.contacts != CONTACTS_FROM_STATE;
        let arm = &self.arm;
        let q = [x[0], x[1]];
        let qd = [x[2], x[3]];
        let (xa1, xa2) = (&x[X_ACT..X_ACT + P1::N], &x[X_ACT + P1::N..X_ACT + P1::N + P2::N]);

        // Actuators in their own coordinates (one sine and cosine per evaluation).
        let pose = self.pose(&q);
        let x_a = arm.actuator_positions_at(&pose);
        let jac_a = arm.actuator_jacobian_at(&pose);
        let v_a = mat_vec(&jac_a, &qd);
        let f_a = [self.pitch.force(x_a[0], xa1), self.reach.force(x_a[1], xa2)];
        let tau_a = mat_t_vec(&jac_a, &f_a);

        // Handle, operator, walls.
        let p = arm.handle_position_at(&pose);
        let jh = arm.handle_jacobian_at(&pose);
        let pd = mat_vec(&jh, &qd);
        let f_h = [self.human[0].force_with(&drive[0], p[0], pd[0]), self.human[1].force_with(&drive[1], p[1], pd[1])];
        let tau_h = mat_t_vec(&jh, &f_h);
        let mut f_wall = [0.0; 2];
        for (j, w) in self.walls.iter().enumerate() {
            if let Some(w) = w {
                let f = if held { w.force_held(st.contacts >> j & 1 == 1, &p, &pd) } else { w.force(&p, &pd) };
                f_wall[0] += f[0];
                f_wall[1] += f[1];
            }
        }
        let tau_wall = mat_t_vec(&jh, &f_wall);

        // Joint friction and stops (f_static of a massless, gravity-free axis).
        let (e0, e1) = (self.joints[0].env_step(&st.joints[0], q[0], qd[0]), self.joints[1].env_step(&st.joints[1], q[1], qd[1]));
        let tau_friction = [e0.f_friction, e1.f_friction];
        let tau_fs = [e0.f_static, e1.f_static];

        // Rigid body with the payload: M_tot q̈ = b.
        let m_payload = st.m_payload;
        let tot = arm.with_payload(m_payload);
        let mt = tot.inertia(&q);
        let ct = mat_vec(&tot.coriolis(&q, &qd), &qd);
        let gt = tot.gravity_at(&pose, self.gravity);
        let mut b = [0.0; 2];
        for j in 0..2 {
            b[j] = tau_h[j] + tau_a[j] + tau_fs[j] + tau_wall[j] - ct[j] - gt[j];
        }
        let qdd = match self.locked {
            [false, false] => {
                let det = mt[0][0] * mt[1][1] - mt[0][1] * mt[1][0];
                [(mt[1][1] * b[0] - mt[0][1] * b[1]) / det, (mt[0][0] * b[1] - mt[1][0] * b[0]) / det]
            }
            [true, false] => [0.0, b[1] / mt[1][1]],
            [false, true] => [b[0] / mt[0][0], 0.0],
            [true, true] => [0.0, 0.0],
        };

        // τ_env in the arm's own inertia (payload inertia and weight are environment).
        let ma = arm.inertia(&q);
        let ca = mat_vec(&arm.coriolis(&q, &qd), &qd);
        let maq = mat_vec(&ma, &qdd);
        let tau_env = [maq[0] + ca[0] - tau_h[0] - tau_a[0], maq[1] + ca[1] - tau_h[1] - tau_a[1]];

        if let Some(d) = d {
            d[0] = qd[0];
            d[1] = qd[1];
            d[2] = qdd[0];
            d[3] = qdd[1];
            self.pitch.derivatives(x_a[0], v_a[0], xa1, u[0], &mut d[X_ACT..X_ACT + P1::N]);
            self.reach.derivatives(x_a[1], v_a[1], xa2, u[1], &mut d[X_ACT + P1::N..X_ACT + P1::N + P2::N]);
        }
        ArmEval { q, qd, qdd, p, pd, f_h, tau_h, f_wall, x_a, v_a, jac_a, f_a, tau_a, tau_env, tau_friction, m_payload }
    }

    /// Kinetic energy of the arm and payload ½q̇ᵀM_tot q̇ and potential energy
    /// of arm and payload in gravity [J] (energy-balance tests).
    pub fn mechanical_energy(&self, x: &[f64], t_event: f64) -> (f64, f64) {
        let q = [x[0], x[1]];
        let qd = [x[2], x[3]];
        let tot = self.arm.with_payload(self.payload_mass(t_event));
        (0.5 * fluidamp_core::linalg::quad_form(&tot.inertia(&q), &qd), tot.potential(&q, self.gravity))
    }

    /// Static load the operator and the actuators hold at rest at `q0`:
    /// τ_s = g_tot(q0) − τ_stops − τ_walls (friction is zero at rest).
    fn static_load(&self, q0: &[f64; 2]) -> [f64; 2] {
        let tot = self.arm.with_payload(self.payload_mass(0.0));
        let gt = tot.gravity(q0, self.gravity);
        let e0 = self.joints[0].env(0.0, q0[0], 0.0);
        let e1 = self.joints[1].env(0.0, q0[1], 0.0);
        let p = self.arm.handle_position(q0);
        let mut f_wall = [0.0; 2];
        for w in self.walls.iter().flatten() {
            let f = w.force(&p, &[0.0; 2]);
            f_wall[0] += f[0];
            f_wall[1] += f[1];
        }
        let tw = mat_t_vec(&self.arm.handle_jacobian(q0), &f_wall);
        [gt[0] - e0.f_static - tw[0], gt[1] - e1.f_static - tw[1]]
    }

    /// Sets the operator's preloads and the actuator states so the arm starts
    /// at rest at `q0` in equilibrium, as the one-axis rig does (rig/axis.rs): with
    /// an impedance operator on both handle axes, the static load is shared
    /// (1 : ρ) between operator and actuators, τ_h = τ_s/(1 + ρ), τ_a = ρ τ_h
    /// (f_h = J_h⁻ᵀ τ_h sets the two preloads); otherwise (any open-loop
    /// force profile) the actuators hold τ_s − J_hᵀ f_h(0) and impedance
    /// axes start without preload. Returns the state (ledger integrals 0).
    pub fn equilibrium_state<const K: usize>(&mut self, rho: f64, q0: [f64; 2]) -> [f64; K] {
        self.pose_memo = PoseMemo::default();
        let tau_s = self.static_load(&q0);
        let p = self.arm.handle_position(&q0);
        let jh = self.arm.handle_jacobian(&q0);
        let both_impedance = self.human.iter().all(|h| matches!(h, Human::Impedance { .. }));
        let tau_a0 = if both_impedance {
            let tau_h0 = [tau_s[0] / (1.0 + rho), tau_s[1] / (1.0 + rho)];
            // J_hᵀ f_h0 = τ_h0 (det J_h = −r: invertible for r > 0).
            let jt = [[jh[0][0], jh[1][0]], [jh[0][1], jh[1][1]]];
            let f_h0 = solve(&jt, &tau_h0).unwrap_or([0.0; 2]);
            for (i, h) in self.human.iter_mut().enumerate() {
                if let Human::Impedance { stiffness, damping, preload, motion } = h {
                    let (xh, vh) = motion.at(0.0);
                    *preload = f_h0[i] - *stiffness * (xh - p[i]) - *damping * vh;
                }
            }
            [rho * tau_h0[0], rho * tau_h0[1]]
        } else {
            for h in self.human.iter_mut() {
                if let Human::Impedance { preload, .. } = h {
                    *preload = 0.0;
                }
            }
            let f_h0 = [self.human[0].force(0.0, p[0], 0.0), self.human[1].force(0.0, p[1], 0.0)];
            let th = mat_t_vec(&jh, &f_h0);
            [tau_s[0] - th[0], tau_s[1] - th[1]]
        };
        // J_aᵀ F_a0 = τ_a0.
        let ja = self.arm.actuator_jacobian(&q0);
        let jat = [[ja[0][0], ja[1][0]], [ja[0][1], ja[1][1]]];
        let f_a0 = solve(&jat, &tau_a0).unwrap_or([0.0; 2]);
        let x_a = self.arm.actuator_positions(&q0);
        let mut x = [0.0; K];
        x[0] = q0[0];
        x[1] = q0[1];
        self.pitch.init(x_a[0], f_a0[0], &mut x[X_ACT..X_ACT + P1::N]);
        self.reach.init(x_a[1], f_a0[1], &mut x[X_ACT + P1::N..X_ACT + P1::N + P2::N]);
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_pushes_along_its_normal_and_never_pulls() {
        // A ceiling at y = 0.8: n = (0, −1), offset = −0.8.
        let w = TaskWall { normal: [0.0, -1.0], offset: -0.8, stiffness: 1e6, damping: 1e3 };
        assert_eq!(w.force(&[0.3, 0.79], &[0.0, 1.0]), [0.0, 0.0]);
        let f = w.force(&[0.3, 0.801], &[0.0, 0.0]);
        assert!((f[1] + 1000.0).abs() < 1e-6 && f[0] == 0.0);
        // Leaving fast: the damper would pull, the contact releases instead.
        assert_eq!(w.force(&[0.3, 0.8001], &[0.0, -1.0]), [0.0, 0.0]);
    }
}

//! The 2-DOF rig: physics of the truth arm, the n-DOF ledger, the
//! signs of both drives, the reduction to the 1-DOF runner with the pitch
//! joint held, the shipped scenarios, scenario errors, determinism and the
//! allocation-free stepping loop. (M(q) SPD and Ṁ − 2C skew are tested in
//! fluidamp-core arm.rs.)

use fluidamp_core::actuator::Sensed;
use fluidamp_core::arm::{Mechanism, PolarArm};
use fluidamp_core::control::{AxisGains, Coordination, CoordinationN, CoordinationNParams, CoordinationParams, ControllerN, Discretisation, OutputN, SensedN};
use fluidamp_core::estimator::ObserverParams;
use fluidamp_core::hydraulic::HydraulicModel;
use fluidamp_core::motor::{HydraulicDrive, HydraulicMotorModel};
use fluidamp_sim::ScenarioText;
use fluidamp_sim::arm::{ArmRig, ArmScenario, ArmSensors, TaskWall, ARM_NX};
use fluidamp_sim::controller::{Coupled, Single};
use fluidamp_sim::rig::{AxisRig, RigModel};
use fluidamp_sim::runner::{ledger_rates, plant_rates, run, storage_at as storage, RunConfig};
use fluidamp_sim::human::{Human, Motion, MAX_PROFILE};
use fluidamp_sim::integrate::{rk4, Integrator};
use fluidamp_sim::mechanics::{Axis, Payload, Wall, MAX_PAYLOADS, MAX_WALLS};
use fluidamp_sim::plant::{ActuatorPlant, HydraulicMotorPlant, HydraulicPlant, IdealHydraulicPlant, IdealMotorPlant};
use fluidamp_sim::sensors::Sensors;

const FREE_LOAD: &str = include_str!("../../../../scenarios/hydraulic_2dof_free_load.toml");
const WALL: &str = include_str!("../../../../scenarios/hydraulic_2dof_wall.toml");

fn arm(d: f64) -> PolarArm {
    PolarArm::new(1.2, 10.0, 0.35, 12.0, 0.05, d, 0.3, 0.25, -0.2, 0.476, 0.6).unwrap()
}

fn cylinder_model() -> HydraulicModel {
    HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1.0e9, 6.895e6, 0.0, 8.9e-8).unwrap()
}

fn motor_model() -> HydraulicMotorModel {
    HydraulicMotorModel::new(20e-6 / (2.0 * core::f64::consts::PI), 0.025, 25e-6, 25e-6, 1.0e9, 6.895e6, 0.0, 3.0e-8).unwrap()
}

/// The reference pitch cylinder and reach motor of the shipped 2-DOF
/// scenario, with the spool (and leakage) a test asks for.
fn cylinder_plant(spool_hz: f64) -> HydraulicPlant {
    let mut sc = ArmScenario::from_toml(FREE_LOAD, "free load").unwrap();
    (sc.pitch.valve.spool_bandwidth_hz, sc.pitch.valve.spool_damping) = (spool_hz, 0.7);
    sc.pitch_plant()
}

fn motor_plant(spool_hz: f64, leakage: f64) -> HydraulicMotorPlant {
    let mut sc = ArmScenario::from_toml(FREE_LOAD, "free load").unwrap();
    (sc.reach.valve.spool_bandwidth_hz, sc.reach.valve.spool_damping) = (spool_hz, 0.7);
    HydraulicMotorPlant { leakage, ..sc.reach_plant() }
}

/// A joint with friction and stops (only those fields of `Axis` are used).
fn joint(min: f64, max: f64, viscous: f64, coulomb: f64) -> Axis {
    Axis {
        m_p: 0.0,
        gravity: 0.0,
        viscous,
        coulomb,
        coulomb_v: 1e-3,
        stribeck: 0.0,
        stribeck_v: 0.01,
        x_min: min,
        x_max: max,
        stop_stiffness: 1e8,
        stop_damping: 1e4,
        walls: [None; MAX_WALLS],
        payloads: [None; MAX_PAYLOADS],
    }
}

fn no_force() -> Human {
    Human::Force { times: [0.0; MAX_PROFILE], forces: [0.0; MAX_PROFILE], n: 1 }
}

fn rig<P1, P2>(pitch: P1, reach: P2, d: f64, gravity: f64) -> ArmRig<P1, P2> {
    ArmRig {
        arm: arm(d),
        gravity,
        joints: [joint(-10.0, 10.0, 0.0, 0.0), joint(-10.0, 10.0, 0.0, 0.0)],
        payloads: [None; MAX_PAYLOADS],
        walls: [None; 4],
        pitch,
        reach,
        human: [no_force(), no_force()],
        sensors: ArmSensors::default(),
        p_s: 6.895e6,
        locked: [false, false],
        pose_memo: Default::default(),
    }
}

/// A controller that holds fixed valve commands (open-loop sign tests).
struct Fixed {
    u: [f64; 2],
}

impl ControllerN<2> for Fixed {
    type State = ();
    fn init(&self, _s: &SensedN<2>) {}
    fn update(&self, _st: &mut (), _s: &SensedN<2>, _dt: f64) -> OutputN<2> {
        OutputN { u: self.u, ..OutputN::default() }
    }
    fn rho(&self) -> f64 {
        0.0
    }
    fn m_v(&self) -> [[f64; 2]; 2] {
        [[1.0, 0.0], [0.0, 1.0]]
    }
    fn fluid_storage(&self, _i: usize, _s: &Sensed) -> f64 {
        0.0
    }
    fn gamma_1(&self, _i: usize, _u_nonneg: bool, _s: &Sensed) -> f64 {
        0.0
    }
}

fn cfg(duration: f64, q0: [f64; 2]) -> RunConfig<2> {
    RunConfig { duration, h: 1e-4, integrator: Integrator::Rk4, ctrl_every: 10, delay_ticks: 1, record_every: 10, seed: 1, metric_start: 0.5, q0, max_ticks: 1 }
}

/// The arm's ODE state.
type ArmState = [f64; ARM_NX];

/// Integrates the plant with fixed commands from `x`, returning the state after `n` steps of `h`.
fn integrate<P1: ActuatorPlant, P2: ActuatorPlant>(r: &ArmRig<P1, P2>, x: &mut ArmState, h: f64, n: usize, mut each: impl FnMut(&ArmState)) {
    let np = <ArmRig<P1, P2> as RigModel<2, ARM_NX>>::N_PLANT;
    for k in 0..n {
        rk4(|t, s: &ArmState, d: &mut ArmState| *d = plant_rates(r, t, s, [0.0; 2]), k as f64 * h, x, h, np);
        each(x);
    }
}

#[test]
fn energy_is_conserved_with_valves_shut_on_the_ideal_actuators() {
    // Gravity on, no friction, no operator, valves shut: the fluid springs
    // are then fixed-x_I springs, and KE + PE + ½KΔ² (both) is constant.
    let model = cylinder_model();
    let mut r = rig(IdealHydraulicPlant { model }, IdealMotorPlant { model: motor_model() }, 0.05, 9.81);
    let mut x: ArmState = r.equilibrium_state(0.0, [65f64.to_radians(), 0.6]);
    x[2] = 0.8; // θ̇ [rad/s]
    x[3] = -0.4; // ṙ [m/s]
    let energy = |r: &ArmRig<IdealHydraulicPlant, IdealMotorPlant>, x: &ArmState| {
        let (ke, pe) = r.mechanical_energy(&x[..], 0.0);
        let x_a = r.arm.actuator_positions(&[x[0], x[1]]);
        let f1 = r.pitch.force(x_a[0], &x[4..5]);
        let f2 = r.reach.force(x_a[1], &x[5..6]);
        ke + pe + model.storage(f1, x_a[0]) + 0.5 * f2 * f2 / motor_model().stiffness()
    };
    let e0 = energy(&r, &x);
    let mut worst = 0.0f64;
    let (mut th_min, mut th_max) = (f64::MAX, f64::MIN);
    integrate(&r, &mut x, 2e-5, 25_000, |s| {
        worst = worst.max((energy(&r, s) - e0).abs());
        th_min = th_min.min(s[0]);
        th_max = th_max.max(s[0]);
    });
    let ke0 = 0.5 * fluidamp_core::linalg::quad_form(&r.arm.inertia(&[65f64.to_radians(), 0.6]), &[0.8, -0.4]);
    assert!(th_max - th_min > 0.004, "the arm must actually swing on its fluid springs: {th_min}..{th_max}");
    assert!(worst < 1e-9 * ke0.max(1.0), "energy drift {worst} J (kinetic energy {ke0} J)");
    // Payload mass part of M: same check with 9.7 kg attached.
    r.payloads[0] = Some(Payload { mass: 9.7, attach: 0.0, detach: 1e9 });
    let mut x: ArmState = r.equilibrium_state(0.0, [65f64.to_radians(), 0.6]);
    x[2] = -0.5;
    x[3] = 0.3;
    let e0 = energy(&r, &x);
    let mut worst = 0.0f64;
    integrate(&r, &mut x, 2e-5, 25_000, |s| worst = worst.max((energy(&r, s) - e0).abs()));
    assert!(worst < 1e-9 * e0.abs().max(1.0), "with payload: drift {worst} J");
}

#[test]
fn energy_is_conserved_with_valves_shut_on_the_truth_plants() {
    // The truth cylinder and motor with the valves shut (critically lapped)
    // and no leakage are closed chambers: the cylinder's oil follows
    // p = p0 − β ln(V/V0) and stores U = −∫p dV; the motor's fixed volumes
    // store V p²/(2β). KE + PE + U is constant.
    let mut r = rig(cylinder_plant(100.0), motor_plant(100.0, 0.0), 0.05, 9.81);
    let mut x: ArmState = r.equilibrium_state(0.0, [60f64.to_radians(), 0.55]);
    // Small enough that no chamber reaches the cavitation floor (which is not conservative).
    x[2] = 0.15;
    x[3] = 0.1;
    let (c, m) = (cylinder_plant(100.0), motor_plant(100.0, 0.0));
    let (p10, p20) = (x[4], x[5]);
    let x_a0 = r.arm.actuator_positions(&[x[0], x[1]])[0];
    let fluid = |s: &ArmState| {
        let xa = r.arm.actuator_positions(&[s[0], s[1]])[0];
        let (c1, c10) = (c.l10 + xa, c.l10 + x_a0);
        let (c2, c20) = (c.l20 - xa, c.l20 - x_a0);
        let u1 = -c.a1 * (p10 * (xa - x_a0) - c.beta * (c1 * (c1 / c10).ln() - (c1 - c10)));
        let u2 = c.a2 * (p20 * (xa - x_a0) + c.beta * (c2 * (c2 / c20).ln() - (c2 - c20)));
        let um = (m.v1 * s[8] * s[8] + m.v2 * s[9] * s[9]) / (2.0 * m.beta);
        u1 + u2 + um
    };
    let energy = |s: &ArmState| {
        let (ke, pe) = r.mechanical_energy(&s[..], 0.0);
        ke + pe + fluid(s)
    };
    let e0 = energy(&x);
    let mut worst = 0.0f64;
    let mut swing = 0.0f64;
    let th0 = x[0];
    let (mut p_lo, mut p_hi) = (f64::MAX, f64::MIN);
    integrate(&r, &mut x, 2e-5, 25_000, |s| {
        worst = worst.max((energy(s) - e0).abs());
        swing = swing.max((s[0] - th0).abs());
        for p in [s[4], s[5], s[8], s[9]] {
            p_lo = p_lo.min(p);
            p_hi = p_hi.max(p);
        }
    });
    assert!(p_lo > 0.0 && p_hi - p_lo > 1e6, "pressures {p_lo}..{p_hi} Pa: must swing, and stay off the floor");
    assert!(swing > 3e-4, "swing {swing}");
    // Relative to the moving energy (kinetic at the start), not to the fluid's large offsets.
    let ke0 = 0.5 * fluidamp_core::linalg::quad_form(&r.arm.inertia(&[60f64.to_radians(), 0.55]), &[0.15, 0.1]);
    assert!(worst < 1e-9 * ke0, "energy drift {worst} J of {ke0} J");
}

/// The reference controller on the model-consistent or truth plants.
fn ctrl_for(arm: PolarArm, m_v: [[f64; 2]; 2], c_v: [f64; 2], lambda: f64) -> CoordinationN<PolarArm, HydraulicDrive, 2> {
    let g = AxisGains { b: 400.0, k_e: 0.0, k_f: 200.0, lambda, observer_bandwidth: 2000.0, force_weight: 0.0, accel_weight: 0.0, u_safe: 0.0, force_rate_hz: 0.0 };
    CoordinationN::new(
        CoordinationNParams::new(arm, [HydraulicDrive::Cylinder(cylinder_model()), HydraulicDrive::Motor(motor_model())], 3.0, m_v, c_v, [g, g], 1e-3, true).unwrap(),
    )
}

#[test]
fn ledger_rates_reproduce_the_storage_derivative() {
    // Derivation check at a few states of the model-consistent plant:
    // dW/dt (central difference along the dynamics, q̇_v held) equals
    // dS/dt + dD/dt + dE_disc/dt (the continuous part; jumps are at samples).
    let mut r = rig(IdealHydraulicPlant { model: cylinder_model() }, IdealMotorPlant { model: motor_model() }, 0.05, 9.81);
    r.joints = [joint(0.5, 1.6, 2.0, 0.0), joint(0.4, 0.8, 50.0, 0.0)];
    let m = Motion { amplitude: 0.05, frequency_hz: 0.5, ..Motion::default() };
    r.human = [Human::Impedance { stiffness: 2000.0, damping: 100.0, preload: 0.0, motion: m }, Human::Impedance { stiffness: 1500.0, damping: 80.0, preload: 0.0, motion: m }];
    r.payloads[0] = Some(Payload { mass: 9.7, attach: 0.0, detach: 1e9 });
    let ctrl = Coupled(ctrl_for(r.arm, [[0.3, 0.05], [0.05, 1.5]], [0.2, 5.0], 0.0));
    let mut x: ArmState = r.equilibrium_state(3.0, [65f64.to_radians(), 0.6]);
    for (qd, u, v_v, t) in [([0.3, -0.2], [0.2, -0.1], [0.25, -0.15], 0.7), ([-0.5, 0.1], [-0.3, 0.4], [-0.45, 0.2], 1.3), ([0.0, 0.0], [0.05, 0.0], [0.1, 0.1], 2.1)] {
        x[2] = qd[0];
        x[3] = qd[1];
        let d = plant_rates(&r, t, &x, u);
        let eps = 1e-7;
        let (mut xp, mut xm) = (x, x);
        for i in 0..<ArmRig<IdealHydraulicPlant, IdealMotorPlant> as RigModel<2, ARM_NX>>::N_PLANT {
            xp[i] += eps * d[i];
            xm[i] -= eps * d[i];
        }
        let dw = (storage(&r, &ctrl, t + eps, &xp, v_v) - storage(&r, &ctrl, t - eps, &xm, v_v)) / (2.0 * eps);
        let g = ledger_rates(&r, &ctrl, t, &x, u, v_v);
        let rhs = g[0] + g[1] + g[2];
        assert!((dw - rhs).abs() < 1e-5 * (dw.abs() + g[0].abs() + g[1].abs()).max(1.0), "t = {t}: dW/dt = {dw} vs dS + dD + dE = {rhs} ({g:?})");
    }
}

#[test]
fn ledger_closes_on_the_model_consistent_plant() {
    // Both scenarios on the controller's own actuator models (sensor noise,
    // payload switching, friction, the wall all on): S = W − W0 − D − E_disc
    // to integration accuracy.
    let ideal = |text: &str, name: &str| {
        let mut sc = ArmScenario::from_toml(text, name).unwrap();
        sc.pitch.kind = fluidamp_sim::arm::scenario::PitchKind::HydraulicIdeal;
        sc.reach.kind = fluidamp_sim::arm::scenario::ReachKind::MotorIdeal;
        sc.duration = 5.0;
        sc
    };
    let closure = |sc: &ArmScenario| {
        let r = sc.run();
        assert!(r.diverged_at.is_none());
        assert!(r.ledger.scale > 0.02, "{}: the ledger must see real energy flows ({} J)", sc.name, r.ledger.scale);
        r.ledger.closure_rel_error()
    };
    let rel = closure(&ideal(FREE_LOAD, "free"));
    assert!(rel < 1e-9, "free load: closure {rel:e}");
    // A damped wall's force jumps by c·|v| when contact is made (it pushes
    // as soon as the handle arrives moving inwards): no fixed-step
    // integrator resolves that jump, and the closure converges as O(h²)
    // (4.9e-7 at 1e-4 s, 1.2e-7 at 5e-5 s, 2.9e-8 at 2.5e-5 s). Without the
    // jump (undamped contact) the wall run closes to a few 1e-9.
    let rel = closure(&ideal(WALL, "wall"));
    assert!(rel < 1e-6, "wall: closure {rel:e}");
    let mut sc = ideal(WALL, "wall, h = 2.5e-5 s");
    sc.sim.step = 2.5e-5;
    let rel_fine = closure(&sc);
    assert!(rel_fine < rel / 8.0, "wall: closure {rel_fine:e} at h/4 vs {rel:e}");
    let mut sc = ideal(WALL, "wall, undamped contact");
    sc.wall[0].damping = 0.0;
    sc.sim.step = 5e-5;
    let rel = closure(&sc);
    assert!(rel < 5e-9, "wall, undamped contact: closure {rel:e}");
}

#[test]
fn opening_the_pitch_valve_lifts_the_boom_and_the_reach_valve_extends_the_rack() {
    for spool in [0.0, 100.0] {
        let r = rig(cylinder_plant(spool), motor_plant(spool, 1e-13), 0.05, 0.0);
        let q0 = [60f64.to_radians(), 0.6];
        // Pitch valve open positively: cap pressure rises, θ increases, r stays.
        let res = run(r.clone(), &Coupled(Fixed { u: [0.1, 0.0] }), &cfg(0.2, q0));
        let tr = &res.trace;
        let (p1, th, rr) = (tr.column("p1_pitch").unwrap(), tr.column("x_p_pitch").unwrap(), tr.column("x_p_reach").unwrap());
        assert!(p1[5] > p1[0], "spool {spool}: p1 {} -> {}", p1[0], p1[5]);
        assert!(th[th.len() - 1] > q0[0] + 0.01, "spool {spool}: θ {} -> {}", q0[0], th[th.len() - 1]);
        assert!((rr[rr.len() - 1] - q0[1]).abs() < 1e-4, "reach moved {}", rr[rr.len() - 1] - q0[1]);
        assert!(tr.column("tau_a_pitch").unwrap()[5] > 0.0);
        // Reach valve open positively: port-1 pressure rises, r increases.
        let res = run(r.clone(), &Coupled(Fixed { u: [0.0, 0.1] }), &cfg(0.2, q0));
        let tr = &res.trace;
        let (p1, rr) = (tr.column("p1_reach").unwrap(), tr.column("x_p_reach").unwrap());
        assert!(p1[5] > p1[0], "spool {spool}: motor p1 {} -> {}", p1[0], p1[5]);
        assert!(rr[rr.len() - 1] > q0[1] + 0.005, "spool {spool}: r {} -> {}", q0[1], rr[rr.len() - 1]);
        assert!(tr.column("f_a_reach").unwrap()[5] > 0.0);
        // And negative commands the other way.
        let res = run(r, &Coupled(Fixed { u: [-0.1, -0.1] }), &cfg(0.2, q0));
        let tr = &res.trace;
        assert!(*tr.column("x_p_pitch").unwrap().last().unwrap() < q0[0] - 0.01);
        assert!(*tr.column("x_p_reach").unwrap().last().unwrap() < q0[1] - 0.005);
    }
}

#[test]
fn with_the_pitch_joint_held_and_no_offset_the_reach_axis_is_the_1dof_runner() {
    // θ held at 90° and d = 0: the reach is a vertical prismatic axis of
    // mass m_r, gravity 9.81·sin 90° = 9.81, the operator's y impedance acts
    // along it, a ceiling is a 1-DOF wall, the payload adds to m_r. The
    // n-DOF controller with diagonal M_v and J_a decouples, so its reach
    // channel is the 1-DOF law. Same plant, operator, sensors (noise and
    // quantisation off: the two runners draw their noise in different
    // orders and quantise r vs r − r_mid), gains and timing. They agree to
    // rounding (measured: 5e-15 m, 2e-12 relative in F_a, u and v_v), not
    // bit for bit: the arm solves M(q) q̈ = τ and maps forces through J_h,
    // J_a and M̂⁻¹, which reorders the same sums.
    let theta = core::f64::consts::FRAC_PI_2;
    let (r_mid, r0) = (0.6, 0.6);
    let reach = motor_plant(0.0, 1e-13);
    let payload = Payload { mass: 9.7, attach: 1.0, detach: 2.0 };
    let ceiling = 0.64;
    let (k_h, b_h) = (2000.0, 100.0);
    let motion = Motion { amplitude: 0.05, frequency_hz: 0.5, ..Motion::default() };
    let (m_v, c_v, b, k_f, lambda, obs_bw, fw) = (1.5, 5.0, 400.0, 200.0, 0.0, 2000.0, 0.0);
    let quiet = Sensors::default();

    // 2-DOF.
    let mut r2 = rig(cylinder_plant(0.0), reach, 0.0, 9.81);
    r2.locked = [true, false];
    r2.joints = [joint(40f64.to_radians(), 90f64.to_radians(), 2.0, 4.0), joint(r_mid - 0.2, r_mid + 0.2, 50.0, 20.0)];
    r2.payloads[0] = Some(payload);
    r2.walls[0] = Some(TaskWall { normal: [0.0, -1.0], offset: -ceiling, stiffness: 1e6, damping: 1e3 });
    let p0 = r2.arm.handle_position(&[theta, r0]);
    r2.human = [
        Human::Impedance { stiffness: k_h, damping: b_h, preload: 0.0, motion: Motion { offset: p0[0], ..Motion::default() } },
        Human::Impedance { stiffness: k_h, damping: b_h, preload: 0.0, motion: Motion { offset: p0[1], ..motion } },
    ];
    r2.sensors = ArmSensors { joint: [quiet, quiet] };
    let g = |lam: f64| AxisGains { b, k_e: 0.0, k_f, lambda: lam, observer_bandwidth: obs_bw, force_weight: fw, accel_weight: 0.0, u_safe: 0.0, force_rate_hz: 0.0 };
    let c2 = CoordinationN::new(
        CoordinationNParams::new(r2.arm, [HydraulicDrive::Cylinder(cylinder_model()), HydraulicDrive::Motor(motor_model())], 3.0, [[0.3, 0.0], [0.0, m_v]], [0.2, c_v], [g(0.0), g(lambda)], 1e-3, true).unwrap(),
    );
    let duration = 3.0;
    let res2 = run(r2, &Coupled(c2), &cfg(duration, [theta, r0]));

    // 1-DOF, x_p = r − r_mid.
    let mut walls = [None; MAX_WALLS];
    walls[0] = Some(Wall { position: ceiling - r_mid, side: 1.0, stiffness: 1e6, damping: 1e3 });
    let mut payloads = [None; MAX_PAYLOADS];
    payloads[0] = Some(payload);
    let axis = Axis { m_p: 12.0, gravity: 9.81 * theta.sin(), walls, payloads, ..joint(-0.2, 0.2, 50.0, 20.0) };
    let r1 = AxisRig { axis, actuator: reach, human: Human::Impedance { stiffness: k_h, damping: b_h, preload: 0.0, motion }, sensors: quiet, p_s: 6.895e6 };
    let obs = ObserverParams::new(12.0, obs_bw).unwrap().with_force_weight(fw).unwrap();
    let c1 = Coordination::new(
        CoordinationParams::new(motor_model(), 3.0, m_v, b, k_f, lambda, obs, 1e-3, Discretisation::Implicit)
            .and_then(|p| p.with_virtual_damping(c_v))
            .unwrap(),
    );
    let cfg1 = RunConfig { duration, h: 1e-4, integrator: Integrator::Rk4, ctrl_every: 10, delay_ticks: 1, record_every: 10, seed: 1, metric_start: 0.5, q0: [r0 - r_mid], max_ticks: 1 };
    let res1 = run(r1, &Single(c1), &cfg1);

    assert!(res1.diverged_at.is_none() && res2.diverged_at.is_none());
    let (t1, t2) = (&res1.trace, &res2.trace);
    assert_eq!(t1.len(), t2.len());
    let th = t2.column("x_p_pitch").unwrap();
    assert!(th.iter().all(|v| *v == theta), "pitch must stay held");
    let max_abs = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mut worst = [0.0f64; 4];
    let rr = t2.column("x_p_reach").unwrap();
    let (fa, u, vv) = (t2.column("f_a_reach").unwrap(), t2.column("u_reach").unwrap(), t2.column("v_v_reach").unwrap());
    for i in 0..t1.len() {
        worst[0] = worst[0].max((rr[i] - r_mid - t1.column("x_p").unwrap()[i]).abs());
        worst[1] = worst[1].max((fa[i] - t1.column("f_a").unwrap()[i]).abs());
        worst[2] = worst[2].max((u[i] - t1.column("u").unwrap()[i]).abs());
        worst[3] = worst[3].max((vv[i] - t1.column("v_v").unwrap()[i]).abs());
    }
    // The run must exercise contact and the payload.
    assert!(max_abs(t2.column("f_wall_y").unwrap()) > 10.0);
    assert!(max_abs(t1.column("f_wall").unwrap()) > 10.0);
    let scale = [max_abs(t1.column("x_p").unwrap()).max(1e-3), max_abs(t1.column("f_a").unwrap()), 1.0, max_abs(t1.column("v_v").unwrap())];
    for (k, name) in ["x_p", "f_a", "u", "v_v"].iter().enumerate() {
        assert!(worst[k] <= 1e-10 * scale[k], "{name}: 2-DOF vs 1-DOF differ by {:e} (scale {:e})", worst[k], scale[k]);
    }
}

#[test]
fn runs_start_at_rest_in_equilibrium_with_the_load_shared_one_to_rho() {
    // Impedance operator holding still: the static load (arm, carriage and
    // the payload attached from t = 0) is shared 1 : ρ, τ_a = ρ τ_h, and
    // nothing moves.
    let mut sc = ArmScenario::from_toml(FREE_LOAD, "still").unwrap();
    if let fluidamp_sim::arm::scenario::ArmHumanSpec::Impedance(fluidamp_sim::arm::scenario::ArmImpedanceSpec { motion_x, motion_y, .. }) = &mut sc.human {
        *motion_x = Motion::default();
        *motion_y = Motion::default();
    }
    sc.payload[0].attach = 0.0;
    sc.duration = 0.5;
    // Without it the motor's leakage (no integral action in the shape law)
    // lets the rack force droop by ≈ 1 % of the load in 0.5 s.
    sc.reach.leakage = 0.0;
    for v in [&mut sc.sensors.f_a_pitch, &mut sc.sensors.f_a_reach, &mut sc.sensors.f_h] {
        v.noise_std = 0.0;
    }
    let r = sc.run();
    let tr = &r.trace;
    for c in ["v_p_pitch", "v_p_reach"] {
        let m = tr.column(c).unwrap().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // (encoder quantisation alone stirs ≈ 1e-4 rad/s; the Fig. 5 motion is ≈ 0.3)
        assert!(m < 1e-3, "{c}: {m}");
    }
    for ax in ["pitch", "reach"] {
        let (ta, rt) = (tr.column(&format!("tau_a_{ax}")).unwrap(), tr.column(&format!("rho_f_h_{ax}")).unwrap());
        assert!(rt[0].abs() > 10.0, "{ax}: the operator holds a real load ({})", rt[0]);
        assert!((ta[0] - rt[0]).abs() < 1e-9 * rt[0].abs(), "{ax}: τ_a {} vs ρτ_h {}", ta[0], rt[0]);
        assert!((ta[ta.len() - 1] - rt[rt.len() - 1]).abs() < 0.01 * rt[0].abs(), "{ax}: still shared at the end: {} vs {} (start {})", ta[ta.len() - 1], rt[rt.len() - 1], rt[0]);
    }
    // Open-loop force profile: the actuators hold whatever static load the
    // profile's first value leaves (none here: gravity off, so a zero
    // force is an equilibrium; with gravity the amplifier would let the
    // unheld weight fall, as it should), then the operator's upward push
    // is amplified and moves the handle up.
    let mut sc = ArmScenario::from_toml(FREE_LOAD, "push").unwrap();
    sc.arm.gravity = 0.0;
    sc.human = fluidamp_sim::arm::scenario::ArmHumanSpec::Force(fluidamp_sim::arm::scenario::ArmForceProfileSpec { times: vec![0.0, 0.2, 1.0], f_x: vec![0.0, 0.0, 0.0], f_y: vec![0.0, 0.0, 15.0] });
    sc.payload.clear();
    sc.duration = 1.0;
    let r = sc.run();
    assert!(r.diverged_at.is_none());
    let y = r.trace.column("handle_y").unwrap();
    let th = r.trace.column("v_p_pitch").unwrap();
    assert!(th[..150].iter().all(|v| v.abs() < 1e-3), "at rest while the profile is 0");
    assert!(y[y.len() - 1] > y[0] + 0.01, "lifted: {} -> {}", y[0], y[y.len() - 1]);
}

#[test]
fn shipped_scenarios_run_and_meet_the_targets() {
    for (name, text) in [("hydraulic_2dof_free_load", FREE_LOAD), ("hydraulic_2dof_wall", WALL)] {
        let sc = ArmScenario::from_toml(text, name).unwrap();
        assert_eq!(sc.name, name);
        let r = sc.run();
        let s = sc.summary(&r);
        assert!(r.diverged_at.is_none(), "{name} diverged at {:?}", r.diverged_at);
        assert!(s.passive, "{name}: min S {} J, W0 {} J", s.supply_energy_min_j, s.initial_storage_j);
        for a in &s.axes {
            assert!(a.force_tracking_rms_ratio <= 0.05, "{name} {}: ratio {}", a.name, a.force_tracking_rms_ratio);
        }
        assert_eq!(s.saturated_ticks, 0, "{name}");
        assert_eq!(s.fault_ticks, 0, "{name}");
        assert!(s.control_rate_hz == 1000.0);
        if name.ends_with("free_load") {
            let m = r.trace.column("m_payload").unwrap();
            assert!(m.contains(&9.7) && *m.last().unwrap() == 0.0);
        } else {
            let f = r.trace.column("f_wall_x").unwrap();
            let touching = f.iter().filter(|v| **v < -1.0).count();
            assert!(touching > f.len() / 4 && touching < f.len(), "{name}: contact made and broken ({touching} of {} rows)", f.len());
        }
    }
}

#[test]
fn run_arm_scenario_returns_named_columns_and_the_summary() {
    let (cols, s) = fluidamp_sim::arm::run_arm_scenario(&FREE_LOAD.replace("duration = 10.0", "duration = 1.0"), "free.toml").unwrap();
    assert_eq!(cols.len(), fluidamp_sim::trace::layout(&fluidamp_sim::rig::polar::ARM_AXES).len());
    assert_eq!(cols[0].0, "t");
    assert_eq!(cols[0].1, "s");
    assert!(cols.iter().all(|c| c.2.len() == cols[0].2.len()));
    for k in ["passive", "supply_energy_min_j", "initial_storage_j", "ledger_closure_rel_error", "diverged_at_s", "realtime_factor", "control_rate_hz", "plant_steps"] {
        assert!(s.get(k).is_some(), "summary lacks {k}");
    }
    let axes = s["axes"].as_array().unwrap();
    assert_eq!(axes[0]["name"], "pitch");
    assert_eq!(axes[1]["name"], "reach");
    assert!(axes[1]["force_tracking_rms_ratio"].as_f64().unwrap() > 0.0);
    assert!(fluidamp_sim::arm::is_arm_scenario(FREE_LOAD));
    assert!(!fluidamp_sim::arm::is_arm_scenario(include_str!("../../../../scenarios/hydraulic_free_load.toml")));
    // The 1-DOF loader refuses a 2-DOF file by its marker.
    let e = fluidamp_sim::Scenario::from_toml(FREE_LOAD, "free.toml").unwrap_err();
    assert!(e.to_string().contains("arm") || e.key.contains("arm"), "{e}");
}

#[test]
fn a_diverging_run_stops_and_says_when() {
    // An end stop far too stiff for a 1 ms step (|λh| beyond RK4's
    // stability), hit hard: the run stops at the divergence and says when
    // (within steps of the first impact, located at its onset: 0.465 s).
    let mut sc = ArmScenario::from_toml(FREE_LOAD, "diverge").unwrap();
    sc.arm.reach_joint.stop_stiffness = 1e10;
    sc.sim.step = 1e-3;
    sc.sensors.loop_delay = 0.0;
    // The operator swings the handle 0.4 m both ways: the rack strikes both stops.
    if let fluidamp_sim::arm::scenario::ArmHumanSpec::Impedance(fluidamp_sim::arm::scenario::ArmImpedanceSpec { motion_x, motion_y, .. }) = &mut sc.human {
        motion_x.amplitude = 0.4;
        motion_y.amplitude = 0.4;
    }
    let r = sc.run();
    let t = r.diverged_at.expect("must diverge");
    assert!(t > 0.1 && t < 5.0, "{t}");
    assert!((r.sim_time_s - t).abs() < 1e-9);
    assert!(*r.trace.column("t").unwrap().last().unwrap() <= t + 1e-9);
    let s = sc.summary(&r);
    assert!(!s.passive && s.diverged_at_s == Some(t));
}

#[test]
fn misspelled_key_is_named_with_its_path() {
    let bad = FREE_LOAD.replace("k_v = 3.0e-8", "k_vv = 3.0e-8");
    let e = ArmScenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "reach.valve.k_vv", "{e}");
    assert!(e.message.contains("unknown field `k_vv`"), "{e}");
    assert!(e.to_string().starts_with("rig.toml"), "{e}");
    let bad = FREE_LOAD.replacen("observer_bandwidth = 4000.0 # rad/s", "observer_bandwith = 4000.0 # rad/s", 1);
    let e = ArmScenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "controller.pitch.observer_bandwith", "{e}");
    // The controller table is read kind first: its errors keep their path too.
    let bad = FREE_LOAD.replacen("kind = \"coordination\"", "kind = \"force_trackin\"", 1);
    let e = ArmScenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "controller.kind", "{e}");
    assert!(e.message.contains("`coordination` or `force_tracking`"), "{e}");
    let bad = FREE_LOAD.replacen("kind = \"coordination\"", "kind = \"force_tracking\"", 1);
    let e = ArmScenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert!(e.key.starts_with("controller.") && e.message.contains("unknown field"), "{e}");
    // Non-finite numbers reach the validation, which names them.
    let bad = FREE_LOAD.replacen("k_f = 50.0 # 1/s", "k_f = nan # 1/s", 1);
    let e = ArmScenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "controller.pitch.k_f", "{e}");
    assert!(e.message.contains("got NaN"), "{e}");
    let bad = FREE_LOAD.replace("viscous = 50.0 ", "viscus = 50.0 ");
    let e = ArmScenario::from_toml(&bad, "rig.toml").unwrap_err();
    assert_eq!(e.key, "arm.reach_joint.viscus", "{e}");
    // Bad values are named too.
    let bad = FREE_LOAD.replace("m_r = 12.0", "m_r = -12.0");
    assert_eq!(ArmScenario::from_toml(&bad, "rig.toml").unwrap_err().key, "arm.m_r");
    let bad = FREE_LOAD.replace("m_v = [[0.3, 0.0], [0.0, 1.5]]", "m_v = [[0.3, 1.0], [1.0, 1.5]]");
    assert_eq!(ArmScenario::from_toml(&bad, "rig.toml").unwrap_err().key, "controller.m_v");
    let bad = FREE_LOAD.replace("rate_hz = 1000.0", "rate_hz = 3000.0");
    assert_eq!(ArmScenario::from_toml(&bad, "rig.toml").unwrap_err().key, "controller.rate_hz");
    let bad = WALL.replace("stiffness = 1.0e6          # N/m", "stiffness = 1.0e9          # N/m");
    assert_eq!(ArmScenario::from_toml(&bad, "rig.toml").unwrap_err().key, "wall[0].stiffness");
}

#[test]
fn same_seed_same_trace() {
    let short = |seed: u64| {
        let mut sc = ArmScenario::from_toml(WALL, "wall").unwrap();
        sc.duration = 1.0;
        sc.seed = seed;
        sc.run().trace
    };
    let (a, b, c) = (short(5), short(5), short(6));
    assert_eq!(a, b);
    assert_ne!(a.column("f_a_pitch"), c.column("f_a_pitch"));
}

// The reference plants' states and the 5 ledger integrals fit the arm state.
const _: () = assert!(<ArmRig<HydraulicPlant, HydraulicMotorPlant> as RigModel<2, ARM_NX>>::N_PLANT + 5 <= ARM_NX);


/// Merged steps on the 2-DOF runner (as tests/sim/physics.rs for the 1-DOF
/// one): the shipped 0.5 ms on Fig. 5 with quiet sensors against a 1e-5 s
/// solution, within a quarter of the two reference tools' agreement
/// (0.5 µm at the handle, 0.0125 bar). Measured: the handle within
/// 0.01 µm, the four chamber pressures within 0.6 Pa.
#[test]
fn merged_steps_stay_within_a_quarter_of_the_tools_agreement() {
    let quiet = |max_step: f64, step: f64| {
        let mut sc = ArmScenario::from_toml(FREE_LOAD, "free load").unwrap();
        assert_eq!(sc.sim.max_step, 5e-4, "the test measures the shipped setting");
        sc.sim.max_step = max_step;
        sc.sim.step = step;
        sc.duration = 4.0;
        sc.sensors.theta.quantum = 0.0;
        sc.sensors.r.quantum = 0.0;
        for v in [&mut sc.sensors.f_a_pitch, &mut sc.sensors.f_a_reach, &mut sc.sensors.f_h, &mut sc.sensors.pressure] {
            v.noise_std = 0.0;
        }
        sc.run()
    };
    let (merged, fine) = (quiet(5e-4, 1e-4), quiet(0.0, 1e-5));
    let worst = |c: &str| {
        let (a, b) = (merged.trace.column(c).unwrap(), fine.trace.column(c).unwrap());
        assert_eq!(a.len(), b.len());
        a.iter().zip(b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max)
    };
    let (dx, dy) = (worst("handle_x"), worst("handle_y"));
    assert!(dx < 0.5e-6 && dy < 0.5e-6, "handle {dx} m, {dy} m");
    for c in ["p1_pitch", "p2_pitch", "p1_reach", "p2_reach"] {
        assert!(worst(c) < 1250.0, "{c}: {} Pa", worst(c));
    }
}

/// The free-load arm run for 2 s with the `[[sensors.fault]]` tables `faults` (TOML).
fn faulted(faults: &str) -> ArmScenario {
    let text = FREE_LOAD.replace("duration = 10.0", "duration = 2.0").replace("\n[sim]", &format!("\n{faults}\n[sim]"));
    ArmScenario::from_toml(&text, "faulted.toml").unwrap()
}

#[test]
fn each_arm_sensor_fault_reaches_the_law_on_its_own_channel_and_nothing_before_its_onset() {
    let clean = ArmScenario::from_toml(&FREE_LOAD.replace("duration = 10.0", "duration = 2.0"), "clean.toml").unwrap().run();
    let t = clean.trace.column("t").unwrap().to_vec();
    let onset = t.iter().position(|&x| x >= 1.0).unwrap();
    for (channel, value) in [("theta", 0.01), ("r", 0.01), ("f_a_pitch", 200.0), ("f_a_reach", 50.0), ("f_h_x", 20.0), ("f_h_y", 20.0)] {
        let r = faulted(&format!("[[sensors.fault]]\nkind = \"offset\"\nchannel = \"{channel}\"\nstart = 1.0\nvalue = {value}\n")).run();
        for u in ["u_pitch", "u_reach"] {
            let (a, b) = (clean.trace.column(u).unwrap(), r.trace.column(u).unwrap());
            assert_eq!(&a[..onset], &b[..onset], "{channel}: {u} before the onset");
        }
        let moved = ["u_pitch", "u_reach"].iter().any(|u| clean.trace.column(u).unwrap()[onset..] != r.trace.column(u).unwrap()[onset..]);
        assert!(moved, "{channel}: the offset changed no command");
    }
    // A stuck encoder: the controller's velocity estimate of that joint
    // falls to zero while the joint moves; the other joint's is unaffected.
    let v_p = |r: &fluidamp_sim::runner::RunResult<2>, j: &str| -> (f64, f64) {
        let (v, hat) = (r.trace.column(&format!("v_p_{j}")).unwrap(), r.trace.column(&format!("v_p_hat_{j}")).unwrap());
        // rms of the true speed and of the estimate's error over [1.2, 2] s
        let rows = onset + 200..v.len();
        let n = rows.len() as f64;
        let rms = |f: &dyn Fn(usize) -> f64| (rows.clone().map(|i| f(i) * f(i)).sum::<f64>() / n).sqrt();
        (rms(&|i| v[i]), rms(&|i| hat[i] - v[i]))
    };
    for (channel, stuck, free) in [("theta", "pitch", "reach"), ("r", "reach", "pitch")] {
        let r = faulted(&format!("[[sensors.fault]]\nkind = \"stuck\"\nchannel = \"{channel}\"\nstart = 1.0\n")).run();
        let (speed, err) = v_p(&r, stuck);
        assert!(speed > 0.01 && err > 0.9 * speed, "{channel}: |v| {speed}, estimate error {err}");
        let (speed, err) = v_p(&r, free);
        assert!(err < 0.1 * speed, "{channel}: the {free} joint's estimate error {err} against |v| {speed}");
    }
}

#[test]
fn a_nan_sample_on_the_arm_sends_the_safe_commands_and_is_reported() {
    let sc = faulted("[[sensors.fault]]\nkind = \"nan\"\nchannel = \"f_h_y\"\nstart = 1.0\nduration = 0.05\n");
    let r = sc.run();
    let s = sc.summary(&r);
    let (t, bits) = (r.trace.column("t").unwrap(), r.trace.column("status").unwrap());
    let flagged: Vec<f64> = t.iter().zip(bits).filter(|(_, b)| (**b as u32) & fluidamp_core::control::status::NONFINITE_INPUT != 0).map(|(t, _)| *t).collect();
    // Every sample in [1.0, 1.05) s, and nothing else (status is held between samples).
    assert!(flagged.first().is_some_and(|&x| (1.0..1.001).contains(&x)) && flagged.last().is_some_and(|&x| (1.049..1.051).contains(&x)), "{:?}", (flagged.first(), flagged.last()));
    // 50 samples of 1 ms, give or take one at each end (the sample clock is a running sum).
    assert!((49..=52).contains(&s.fault_ticks), "{}", s.fault_ticks);
    // The applied commands are the safe ones (u_safe = 0) once the loop delay has passed.
    for u in ["u_pitch", "u_reach"] {
        let col = r.trace.column(u).unwrap();
        let rows: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= 1.002 && t[i] < 1.049).collect();
        assert!(!rows.is_empty() && rows.iter().all(|&i| col[i] == 0.0), "{u}");
    }
    // Reported, not detected: this run has no supervisor to latch it.
    assert_eq!(s.faults.len(), 1);
    let f = &s.faults[0];
    assert_eq!((f.injected.clone(), f.injected_at_s, f.detected_at_s), (vec!["sensors.fault[0]".to_string()], Some(1.0), None));
    assert!(f.kinetic_energy_at_onset_j > 0.0 && f.kinetic_energy_at_onset_j.is_finite());
    assert!(r.diverged_at.is_none() && s.passive);
}

#[test]
fn arm_fault_tables_are_validated_with_their_channels() {
    let e = ArmScenario::from_toml(&FREE_LOAD.replace("\n[sim]", "\n[[sensors.fault]]\nkind = \"nan\"\nchannel = \"x_p\"\nstart = 1.0\n[sim]"), "f.toml").unwrap_err();
    assert_eq!(e.key, "sensors.fault[0].channel", "{e}");
    assert!(e.message.contains("theta"), "{e}");
    let e = ArmScenario::from_toml(&FREE_LOAD.replace("\n[sim]", "\n[[sensors.fault]]\nkind = \"nan\"\nstart = 1.0\n[sim]"), "f.toml").unwrap_err();
    assert_eq!(e.key, "sensors.fault[0].channel", "{e}");
    assert!(e.message.contains("f_h_y"), "{e}");
    let e = ArmScenario::from_toml(&FREE_LOAD.replace("\n[sim]", "\n[[sensors.fault]]\nkind = \"late\"\nchannel = \"r\"\nstart = 1.0\nvalue = 1e-4\n[sim]"), "f.toml").unwrap_err();
    assert_eq!(e.key, "sensors.fault[0].channel", "{e}");
}

const STUCK_REACH: &str = include_str!("../../../../scenarios/faults/hydraulic_2dof_stuck_reach_encoder.toml");

/// The shipped supervised arm scenario with `from` replaced by `to`.
fn supervised(from: &str, to: &str) -> ArmScenario {
    assert!(STUCK_REACH.contains(from), "{from}");
    ArmScenario::from_toml(&STUCK_REACH.replacen(from, to, 1), "supervised.toml").unwrap()
}

/// The `[supervisor.*]` tables of the shipped scenario (from its comment on).
fn supervisor_tables() -> &'static str {
    &STUCK_REACH[STUCK_REACH.find("# Each axis' checks").unwrap()..]
}

#[test]
fn the_arm_supervisor_closes_both_valves_when_an_encoder_sticks() {
    use fluidamp_core::control::status;
    for (channel, cause) in [("r", "stuck"), ("theta", "stuck")] {
        let sc = supervised("channel = \"r\"", &format!("channel = \"{channel}\""));
        let r = sc.run();
        let s = sc.summary(&r);
        assert_eq!(s.faults.len(), 1, "{channel}: {:?}", s.faults);
        let f = &s.faults[0];
        assert_eq!((f.injected.clone(), f.cause.as_str()), (vec!["sensors.fault[0]".to_string()], cause), "{channel}");
        // Found once the actuator has moved by the 0.5 mm residual limit
        // (the rack at ~0.1 m/s within a few ms, the cylinder, slower, within
        // tens), the valves closed a sample later, the handle held within
        // 5 mm of where it was.
        let latency = f.detection_latency_s.unwrap();
        eprintln!("{channel}: latency {latency} s, travel {} m", f.travel_after_m);
        assert!((0.0..0.1).contains(&latency), "{channel}: latency {latency} s");
        let safe = f.safe_state_at_s.unwrap();
        assert!(safe - f.detected_at_s.unwrap() <= 2e-3, "{channel}: safe at {safe}");
        assert!(f.travel_after_m < 5e-3, "{channel}: travel {} m", f.travel_after_m);
        let (t, bits) = (r.trace.column("t").unwrap(), r.trace.column("status").unwrap());
        for u in ["u_pitch", "u_reach"] {
            let col = r.trace.column(u).unwrap();
            assert!((0..t.len()).filter(|&i| t[i] >= safe).all(|i| col[i] == 0.0 && (bits[i] as u32) & status::FAULT != 0), "{channel}: {u} not held at u_safe");
        }
        // Without the supervisor the same freeze goes unseen and the tool runs on.
        let bare = ArmScenario::from_toml(&STUCK_REACH.replacen("channel = \"r\"", &format!("channel = \"{channel}\""), 1).replace(supervisor_tables(), ""), "bare.toml").unwrap();
        let rb = bare.run();
        let fb = &bare.summary(&rb).faults[0];
        assert!(fb.detected_at_s.is_none() && fb.travel_after_m > 10.0 * f.travel_after_m.max(1e-3), "{channel}: unsupervised travel {} m", fb.travel_after_m);
    }
}

#[test]
fn the_arm_supervisor_changes_no_command_of_a_healthy_run() {
    // The shipped free-load arm (payload attached and removed) and its
    // 100 Hz-spool wall twin, with and without the supervisor tables.
    for (name, text) in [("free load", FREE_LOAD.to_string()), ("wall 100 Hz", include_str!("../../../../scenarios/valves/hydraulic_2dof_wall_100hz_spool.toml").to_string())] {
        let clean = ArmScenario::from_toml(&text, "clean.toml").unwrap();
        let sup = ArmScenario::from_toml(&format!("{text}\n{}", supervisor_tables()), "sup.toml").unwrap();
        let (a, b) = (clean.run(), sup.run());
        assert_eq!(sup.summary(&b).fault_ticks, 0, "{name}");
        for u in ["u_pitch", "u_reach"] {
            assert_eq!(a.trace.column(u).unwrap(), b.trace.column(u).unwrap(), "{name}: {u}");
        }
    }
}

#[test]
fn an_arm_fault_is_left_only_by_a_reenable_that_its_checks_allow() {
    use fluidamp_core::control::status;
    // A 50 ms NaN on the pitch load cell; the operator presses re-enable
    // during it (refused) and after it (accepted).
    let sc = supervised(
        "kind = \"stuck\"\nchannel = \"r\"\nstart = 1.0                # s\nduration = 0.0",
        "kind = \"nan\"\nchannel = \"f_a_pitch\"\nstart = 1.0\nduration = 0.05",
    );
    let mut sc = sc;
    let sup = sc.supervisor.as_mut().unwrap();
    for axis in [&mut sup.pitch, &mut sup.reach] {
        axis.reenable_at = vec![1.02, 1.2];
    }
    sc.validate("reenable.toml").unwrap();
    let r = sc.run();
    let s = sc.summary(&r);
    assert_eq!(s.faults.len(), 1, "{:?}", s.faults);
    let f = &s.faults[0];
    assert_eq!(f.cause, "nonfinite_input");
    assert!((f.detected_at_s.unwrap() - 1.0).abs() < 2e-3, "{:?}", f.detected_at_s);
    // Held through the refused press at 1.02 s, released by the one at 1.2 s.
    assert!((f.episode_end_s - 1.2).abs() < 3e-3, "episode ended at {}", f.episode_end_s);
    let (t, bits) = (r.trace.column("t").unwrap(), r.trace.column("status").unwrap());
    let at = |x: f64| bits[t.iter().position(|&y| y >= x).unwrap()] as u32;
    assert!(at(1.1) & status::FAULT != 0 && at(1.3) & status::FAULT == 0 && at(1.3) & status::RAMPING != 0, "{:#x} {:#x}", at(1.1), at(1.3));
    // ρ back to its full value after the 0.5 s ramp, and the loop amplifying again.
    assert_eq!(at(1.8) & (status::RAMPING | status::FAULTS), 0, "{:#x}", at(1.8));
    assert!(r.diverged_at.is_none() && s.passive);
}

#[test]
fn arm_supervisor_tables_are_validated_with_their_keys() {
    let e = ArmScenario::from_toml(&STUCK_REACH.replacen("ramp_time = 0.5                 # s\nrho_start = 0.0                 # -\n", "ramp_time = 0.2\nrho_start = 0.0\n", 2).replacen("ramp_time = 0.2", "ramp_time = 0.5", 1), "s.toml").unwrap_err();
    assert_eq!(e.key, "supervisor.reach.ramp_time", "{e}");
    let e = ArmScenario::from_toml(&STUCK_REACH.replacen("x_p_range = [0.4, 0.8]", "x_p_range = [0.8, 0.4]", 1), "s.toml").unwrap_err();
    assert_eq!(e.key, "supervisor.reach.x_p_range", "{e}");
    let e = ArmScenario::from_toml(&STUCK_REACH.replacen("force_samples = 3", "force_samples = 0", 1), "s.toml").unwrap_err();
    assert_eq!(e.key, "supervisor.pitch.force_samples", "{e}");
    let e = ArmScenario::from_toml(&STUCK_REACH.replacen("[supervisor.reach]", "[supervisor.reach]\nstuck_displacment = 1e-3", 1), "s.toml").unwrap_err();
    assert!(e.key.starts_with("supervisor.reach"), "{e}");
    let ft = STUCK_REACH.replacen("kind = \"coordination\"", "kind = \"force_tracking\"", 1);
    let ft = ft[..ft.find("m_v = [[").unwrap()].to_string() + &ft[ft.find("[sensors]").unwrap()..];
    let e = ArmScenario::from_toml(&ft, "s.toml").unwrap_err();
    assert_eq!(e.key, "supervisor", "{e}");
}

/// The supervised arm with its encoder fault replaced by a supply that
/// falls from 6.9 MPa towards 1 MPa (20 ms) at t = 1 s.
fn supply_dropping(supervised: bool) -> ArmScenario {
    let fault = "[[sensors.fault]]\nkind = \"stuck\"\nchannel = \"r\"\nstart = 1.0                # s\nduration = 0.0             # s, 0 = to the end\n";
    assert!(STUCK_REACH.contains(fault));
    let mut text = STUCK_REACH.replacen(fault, "", 1);
    if !supervised {
        text = text.replace(supervisor_tables(), "");
    }
    text.push_str("\n[supply_drop]\nstart = 1.0\npressure = 1.0e6\ntime_constant = 0.02\n");
    ArmScenario::from_toml(&text, "supply.toml").unwrap()
}

#[test]
fn a_supply_drop_on_the_arm_is_caught_by_the_supply_check_and_closes_both_valves() {
    let sc = supply_dropping(true);
    let r = sc.run();
    let s = sc.summary(&r);
    assert_eq!(s.faults.len(), 1, "{:?}", s.faults);
    let f = &s.faults[0];
    assert_eq!((f.injected.clone(), f.cause.as_str()), (vec!["supply_drop".to_string()], "supply_lost"));
    // The sensor reads 5 MPa (p_s_min) τ ln(5.9/4) = 7.8 ms after the onset.
    let latency = f.detection_latency_s.unwrap();
    assert!((0.0068..0.0092).contains(&latency), "latency {latency} s");
    let safe = f.safe_state_at_s.unwrap();
    let t = r.trace.column("t").unwrap();
    for u in ["u_pitch", "u_reach"] {
        let col = r.trace.column(u).unwrap();
        assert!((0..t.len()).filter(|&i| t[i] >= safe).all(|i| col[i] == 0.0), "{u}");
    }
    assert!(f.travel_after_m < 5e-3 && s.passive, "{f:?}");
    // Unsupervised, the truth plants feel it: with the valves open the
    // chambers follow the supply down to about 1 MPa.
    let bare = supply_dropping(false);
    let rb = bare.run();
    let fb = &bare.summary(&rb).faults[0];
    assert!(fb.detected_at_s.is_none() && fb.injected == vec!["supply_drop".to_string()], "{fb:?}");
    let tb = rb.trace.column("t").unwrap();
    let late: Vec<usize> = (0..tb.len()).filter(|&i| tb[i] >= 1.5).collect();
    let top = ["p1_pitch", "p2_pitch", "p1_reach", "p2_reach"].iter().flat_map(|c| late.iter().map(move |&i| (c, i))).map(|(c, i)| rb.trace.column(c).unwrap()[i]).fold(f64::MIN, f64::max);
    assert!(top < 1.3e6, "chamber pressure {top} Pa with a 1 MPa supply");
    let top_before = ["p1_pitch", "p2_pitch"].iter().flat_map(|c| (0..tb.len()).filter(|&i| tb[i] < 1.0).map(move |i| (c, i))).map(|(c, i)| rb.trace.column(c).unwrap()[i]).fold(f64::MIN, f64::max);
    assert!(top_before > 2.0e6, "{top_before}");
}

#[test]
fn an_arm_supply_drop_is_validated() {
    let text = |extra: &str, from: &str, to: &str| STUCK_REACH.replacen(from, to, 1) + extra;
    let table = "\n[supply_drop]\nstart = 1.0\npressure = 1.0e6\n";
    let e = ArmScenario::from_toml(&text(table, "kind = \"motor\"", "kind = \"motor_ideal\""), "s.toml").unwrap_err();
    assert_eq!(e.key, "supply_drop", "{e}");
    let e = ArmScenario::from_toml(&text("\n[supply_drop]\nstart = 1.0\npressure = 8.0e6\n", "", ""), "s.toml").unwrap_err();
    assert_eq!(e.key, "supply_drop.pressure", "{e}");
    let e = ArmScenario::from_toml(&text("\n[supply_drop]\nstart = -1.0\npressure = 1.0e6\n", "", ""), "s.toml").unwrap_err();
    assert_eq!(e.key, "supply_drop.start", "{e}");
}

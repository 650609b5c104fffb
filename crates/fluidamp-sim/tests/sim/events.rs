//! Order of the integration through events (events.rs): contact onsets and
//! releases located inside a step, payload switches split at their times.
//! A step that integrated over the kink of a contact force (or the jump of
//! a payload's mass) would make the error of the whole run first order in
//! h; located, each piece is smooth and RK4 keeps its fourth order. Each
//! test halves the step twice through the events and asserts the observed
//! order log2(e(h)/e(h/2)) ≥ 3 on both halvings (4 expected, 1 without
//! the events located), against the closed form where there is one and a
//! far finer step elsewhere.

use fluidamp_sim::ScenarioText;
use fluidamp_sim::integrate::{Integrator, State, NX};
use fluidamp_sim::mechanics::{Axis, Payload, Wall, MAX_PAYLOADS, MAX_WALLS};
use fluidamp_sim::openloop::{Held, Hold, Inputs, OpenLoopRig, PlantSession, TableInput};
use fluidamp_sim::plant::{ActuatorPlant, ActuatorReadout};
use fluidamp_sim::Scenario;

/// No actuator: the mechanics alone.
#[derive(Debug, Clone, Copy)]
struct NoActuator;

impl ActuatorPlant for NoActuator {
    const N: usize = 0;
    fn init(&self, _x_p: f64, _f_a: f64, _xa: &mut [f64]) {}
    fn readout(&self, _x_p: f64, _xa: &[f64], _u: f64) -> ActuatorReadout {
        ActuatorReadout::default()
    }
    fn force(&self, _x_p: f64, _xa: &[f64]) -> f64 {
        0.0
    }
    fn derivatives(&self, _x_p: f64, _v_p: f64, _xa: &[f64], _u: f64, _d: &mut [f64]) {}
}

const G: f64 = 9.81;
/// Tool mass [kg], wall stiffness [N/m] and damping [N·s/m]: a 36 Hz,
/// 2 %-damped contact, resolved by every step below (ω h ≤ 0.22).
const M: f64 = 2.0;
const K: f64 = 1e5;
const C: f64 = 20.0;

/// A vertical axis (gravity along −x) with a floor at x = 0 and the
/// end stops far away; no friction.
fn axis(payloads: [Option<Payload>; MAX_PAYLOADS]) -> Axis {
    let mut walls = [None; MAX_WALLS];
    walls[0] = Some(Wall { position: 0.0, side: -1.0, stiffness: K, damping: C });
    Axis {
        m_p: M, gravity: G, viscous: 0.0, coulomb: 0.0, coulomb_v: 1e-3, stribeck: 0.0, stribeck_v: 0.01,
        x_min: -1.0, x_max: 1.0, stop_stiffness: 1e7, stop_damping: 1e3, walls, payloads,
    }
}

/// m ẍ + C ẋ + K x = −m g from (x0, v0), after τ: (x, v) (underdamped).
fn contact(m: f64, x0: f64, v0: f64, tau: f64) -> (f64, f64) {
    let w = (K / m).sqrt();
    let z = C / (2.0 * (K * m).sqrt());
    let wd = w * (1.0 - z * z).sqrt();
    let x_eq = -m * G / K;
    let (y0, s) = (x0 - x_eq, z * w);
    let (a, b) = (y0, (v0 + s * y0) / wd);
    let (e, c, sn) = ((-s * tau).exp(), (wd * tau).cos(), (wd * tau).sin());
    (x_eq + e * (a * c + b * sn), e * ((b * wd - s * a) * c - (a * wd + s * b) * sn))
}

/// Runs the open-loop rig `axis` from (x0, v0) at t = 0 to `t_end` with step h.
fn run(axis: Axis, x0: f64, v0: f64, h: f64, t_end: f64) -> (f64, f64) {
    let rig = OpenLoopRig::new(NoActuator, axis, None, 0.0);
    let mut x: State = [0.0; NX];
    x[0] = x0;
    x[1] = v0;
    let n = (t_end / h).round() as usize;
    assert!((n as f64 * h - t_end).abs() < 1e-12, "t_end on the grid of h = {h}");
    let x = rig.simulate(&Held(Inputs::default()), Integrator::Rk4, x, h, n, usize::MAX, |_, _, _, _| {});
    (x[0], x[1])
}

/// The observed orders of errors at h, h/2, h/4; asserts both ≥ 3.
fn assert_fourth_order(what: &str, e: [f64; 3]) {
    let p = [(e[0] / e[1]).log2(), (e[1] / e[2]).log2()];
    println!("{what}: errors {:.3e} {:.3e} {:.3e}, observed orders {:.2} {:.2}", e[0], e[1], e[2], p[0], p[1]);
    assert!(p[0] >= 3.0 && p[1] >= 3.0, "{what}: errors {e:?}, observed orders {p:?} (4 expected)");
}

#[test]
fn mass_dropped_on_a_wall_is_fourth_order_through_impact_and_release() {
    // Dropped from 1 cm: free fall (exact for RK4: constant acceleration),
    // impact at t_i off every grid, the underdamped contact from the impact
    // velocity, release where the spring-damper force returns to zero
    // (k x + c ẋ = 0, found on the closed form), free flight again.
    let h0 = 0.01;
    let t_i = (2.0 * h0 / G).sqrt();
    let v_i = -G * t_i;
    let force = |tau: f64| {
        let (x, v) = contact(M, 0.0, v_i, tau);
        -K * x - C * v
    };
    // The force is positive from the impact until the release, about half
    // a period later: bisect its sign change to rounding.
    let (mut a, mut b) = (1e-4, 1.2 * std::f64::consts::PI / (K / M).sqrt());
    assert!(force(a) > 0.0 && force(b) < 0.0);
    for _ in 0..200 {
        let c = 0.5 * (a + b);
        if force(c) > 0.0 { a = c } else { b = c }
    }
    let (x_r, v_r) = contact(M, 0.0, v_i, a);
    let t_r = t_i + a;
    // In flight 20 ms after the release (it lands again 2 v_r/g ≈ 80 ms later).
    let t_end = 0.08;
    assert!(t_end > t_r + 0.01 && t_end < t_r + 2.0 * v_r / G);
    let dt = t_end - t_r;
    let exact = (x_r + v_r * dt - 0.5 * G * dt * dt, v_r - G * dt);
    let err = |h: f64| {
        let (x, v) = run(axis([None; MAX_PAYLOADS]), h0, 0.0, h, t_end);
        (x - exact.0).abs().max((v - exact.1).abs() / (K / M).sqrt())
    };
    assert_fourth_order("drop on a wall", [err(1e-3), err(5e-4), err(2.5e-4)]);
}

#[test]
fn payload_switches_are_fourth_order() {
    // At rest on the floor's spring (compressed by m g/k), a 0.5 kg payload
    // attaches at t_a and detaches at t_d, neither on any grid: the closed
    // form is the underdamped contact of each mass in turn, the contact
    // staying closed throughout (compression ≥ 1e-4 m, force > 0).
    let m_pl = 0.5;
    let (t_a, t_d, t_end) = (0.012345, 0.034567, 0.06);
    let mut payloads = [None; MAX_PAYLOADS];
    payloads[0] = Some(Payload { mass: m_pl, attach: t_a, detach: t_d });
    let x0 = -M * G / K;
    let (x1, v1) = contact(M + m_pl, x0, 0.0, t_d - t_a);
    let exact = contact(M, x1, v1, t_end - t_d);
    let err = |h: f64| {
        let (x, v) = run(axis(payloads), x0, 0.0, h, t_end);
        (x - exact.0).abs().max((v - exact.1).abs() / (K / M).sqrt())
    };
    assert_fourth_order("payload switch", [err(1e-3), err(5e-4), err(2.5e-4)]);
}

const HYDRAULIC: &str = include_str!("../../../../scenarios/hydraulic_free_load.toml");
const PNEUMATIC: &str = include_str!("../../../../scenarios/pneumatic_free_load.toml");

/// (x_p [m], p1 [Pa], p2 [Pa]) every `every` s of an open-loop run of the
/// scenario's plant at step h: the valve command `u` until `t_rev`, −u
/// after (a zero-order held table, its switch on every grid), from rest.
fn stop_run(text: &str, tweak: fn(&mut Scenario), h: f64, u: f64, t_rev: f64, t_end: f64, every: f64) -> Vec<[f64; 3]> {
    let mut sc = Scenario::from_toml(text, "stops.toml").unwrap();
    tweak(&mut sc);
    sc.sim.step = h;
    let table = TableInput::new(vec![0.0, t_rev, t_rev, t_end], vec![u, u, -u, -u], vec![0.0; 4], vec![0.0; 4], Hold::Zoh).unwrap();
    let mut s: Box<dyn PlantSession> = sc.plant_session(false, &Inputs { u, ..Inputs::default() });
    let (n, m) = ((t_end / h).round() as u64, (every / h).round() as u64);
    let mut out = Vec::new();
    for k in 0..=n {
        if k % m == 0 {
            let r = s.sample(&Inputs::default());
            out.push([r.x_p, r.p1, r.p2]);
        }
        if k < n {
            s.step(&table);
        }
    }
    assert!(!s.diverged());
    out
}

/// Largest |Δx_p| [m] and |Δp| [Pa] between two runs sampled alike.
fn max_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold((0.0, 0.0), |(dx, dp), (a, b)| (dx.max((a[0] - b[0]).abs()), dp.max((a[1] - b[1]).abs()).max((a[2] - b[2]).abs())))
}

/// A closed air chamber behind the piston (one state, its pressure p):
/// p Vⁿ constant, F_a = (p − p_atm) A. Smooth, so that the end stop is the
/// run's only kink.
#[derive(Debug, Clone, Copy)]
struct AirSpring;

const A: f64 = 8e-4; // m², a 32 mm bore
const L0: f64 = 0.1; // m, chamber length at x_p = 0
const P_ATM: f64 = 1e5;

impl ActuatorPlant for AirSpring {
    const N: usize = 1;
    fn init(&self, _x_p: f64, _f_a: f64, xa: &mut [f64]) {
        xa[0] = 5e5;
    }
    fn readout(&self, x_p: f64, xa: &[f64], _u: f64) -> ActuatorReadout {
        ActuatorReadout { f_a: self.force(x_p, xa), p1: xa[0], p2: f64::NAN, q1: f64::NAN }
    }
    fn force(&self, _x_p: f64, xa: &[f64]) -> f64 {
        (xa[0] - P_ATM) * A
    }
    fn derivatives(&self, x_p: f64, v_p: f64, xa: &[f64], _u: f64, d: &mut [f64]) {
        // ṗ = −n p V̇/V, n = 1.4, V = A (L0 + x_p).
        d[0] = -1.4 * xa[0] * v_p / (L0 + x_p);
    }
}

#[test]
fn piston_driven_into_an_end_stop_is_fourth_order() {
    // The air spring (5 bar, 2 kg) drives the piston from rest into the
    // upper end stop 5 cm away at ≈ 3 m/s; it bounces off the stop
    // (1e7 N/m, 1e3 N·s/m, the shipped pneumatic stops: ζ = 0.11, ω h ≤
    // 0.22 at every step below) and is driven back into it, each onset and
    // release an event. Reference: h/256.
    let mut ax = axis([None; MAX_PAYLOADS]);
    ax.walls = [None; MAX_WALLS];
    ax.gravity = 0.0;
    ax.x_max = 0.05;
    let rig = OpenLoopRig::new(AirSpring, ax, None, 0.0);
    let t_end = 0.1;
    let run = |h: f64, impacts: &mut usize| {
        let n = (t_end / h).round() as usize;
        let mut inside = false;
        let x = rig.simulate(&Held(Inputs::default()), Integrator::Rk4, rig.rest(), h, n, 1, |_, _, x, _| {
            *impacts += (x[0] > 0.05 && !inside) as usize;
            inside = x[0] > 0.05;
        });
        (x[0], x[2])
    };
    let h = 1e-4;
    let mut impacts = 0;
    let reference = run(h / 256.0, &mut impacts);
    println!("{impacts} impacts");
    assert!(impacts >= 2, "{impacts} impacts");
    // Errors in position and in the pressure's equivalent stop penetration (ΔF/k).
    let err = |h: f64| {
        let (x, p) = run(h, &mut 0);
        (x - reference.0).abs().max((p - reference.1).abs() * A / 1e7)
    };
    assert_fourth_order("piston into an end stop", [err(h), err(h / 2.0), err(h / 4.0)]);
}

#[test]
fn shipped_plants_through_end_stop_impacts_at_the_shipped_step() {
    // Open loop, valve command held into the upper stop, reversed into the
    // lower one (pneumatic: 1e7 N/m, 1e3 N·s/m; hydraulic 1e8 N/m, 1e4
    // N·s/m), at the shipped 1e-4 s against 1e-6 s, sampled every 0.2 ms.
    // Measured: pneumatic 1.5 µm / 21 Pa, and 0.27 µm / 14 Pa with the seal
    // friction off; hydraulic 0.06 µm / 12 kPa. What remains is not the
    // contacts: the pneumatic position error is the Coulomb term's tanh
    // (1 mm/s wide) swept through in microseconds as the piston bounces,
    // the hydraulic pressure error the stalled valve's ports at zero
    // pressure drop and the cavitation floor (docs/numerics.md, "Events").
    let shipped: fn(&mut Scenario) = |sc| sc.plant.x0 = 0.06;
    let no_seal_friction: fn(&mut Scenario) = |sc| {
        sc.plant.friction.coulomb = 0.0;
        sc.plant.friction.stribeck = 0.0;
    };
    let diff = |text, tweak, u, t_rev| max_diff(&stop_run(text, tweak, 1e-4, u, t_rev, 1.0, 2e-4), &stop_run(text, tweak, 1e-6, u, t_rev, 1.0, 2e-4));
    let (dx, _) = diff(HYDRAULIC, shipped, 0.3, 0.5);
    println!("hydraulic: {dx:.3e} m");
    assert!(dx < 1e-6, "hydraulic: x_p {dx} m from the 1e-6 s run");
    let (_, dp) = diff(PNEUMATIC, |_| {}, 0.5, 0.4);
    println!("pneumatic: {dp:.1} Pa");
    assert!(dp < 100.0, "pneumatic: p {dp} Pa from the 1e-6 s run");
    let (dx, dp) = diff(PNEUMATIC, no_seal_friction, 0.5, 0.4);
    println!("pneumatic without seal friction: {dx:.3e} m, {dp:.1} Pa");
    assert!(dx < 1e-6 && dp < 100.0, "pneumatic without seal friction: x_p {dx} m, p {dp} Pa from the 1e-6 s run");
}

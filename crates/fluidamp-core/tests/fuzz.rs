//! Fuzzing the real-time update: whatever the sensors, the clock and the
//! (valid) parameters, an update never panics, always returns a finite
//! command in [−1, 1], and flags bad inputs in its status.
//!
//! Two engines over the same property ([`check`]):
//! - proptest (arbitrary f64 including NaN, ±∞, huge, subnormal; arbitrary
//!   sequences; shrinking to a minimal failing sequence);
//! - a hand-written random driver ([`drive`]) that is fast enough for
//!   10⁷–10⁸ updates: `make fuzz` runs it long (FLUIDAMP_FUZZ_UPDATES), and
//!   `cargo test` runs a bounded version.

use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{
    CoordinationState,
    status, Controller, Coordination, CoordinationParams, Discretisation, ForceCheck, Range, Supervised, SupervisorParams,
};
use fluidamp_core::estimator::ObserverParams;
use fluidamp_core::hydraulic::HydraulicModel;
use fluidamp_core::valve::{SpoolModel, ValveModel, MAX_PLAN};
use proptest::prelude::*;

/// Controller gains (any valid set) drawn by either engine.
#[derive(Debug, Clone, Copy)]
struct Gains {
    rho: f64,
    m_v: f64,
    b: f64,
    k_f: f64,
    lambda: f64,
    ts: f64,
    /// The valve model: spool bandwidth [Hz] (0 = ideal), loop delay [s],
    /// plan periods; the horizon's acceleration share; passivity-controller
    /// damping [N s/m].
    spool_hz: f64,
    implicit: bool,
    delay: f64,
    plan: usize,
    accel: f64,
    po: f64,
}

fn law(g: &Gains) -> Coordination<HydraulicModel> {
    let m = HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap();
    let obs = ObserverParams::new(20.0, 300.0).unwrap();
    let disc = if g.implicit { Discretisation::Implicit } else { Discretisation::Explicit };
    let spool = SpoolModel::from_hz(g.spool_hz, 0.7).unwrap();
    // A plan too short for a second-order spool is refused at construction; take the shortest that is not.
    let valve = (g.plan..=MAX_PLAN).find_map(|n| ValveModel::new(spool, g.delay, g.ts, n, 0.0).ok()).unwrap();
    let p = CoordinationParams::new(m, g.rho, g.m_v, g.b, g.k_f, g.lambda, obs, g.ts, disc)
        .and_then(|p| p.with_valve(valve))
        .and_then(|p| p.with_accel_weight(g.accel))
        .and_then(|p| p.with_passivity_controller(g.po, 0.5))
        .unwrap();
    Coordination::new(p)
}

fn supervised(g: &Gains) -> Supervised<Coordination<HydraulicModel>> {
    let mut p = SupervisorParams::new(g.ts);
    p.x_p = Range::new(-0.11, 0.11);
    p.f_a = Range::new(-4000.0, 4000.0);
    p.f_h = Range::new(-500.0, 500.0);
    p.max_rate_x_p = 2.0;
    p.max_rate_f_a = 5e6;
    p.stale_samples = 20;
    p.stuck_displacement = 2e-3;
    p.pressures = true;
    p.p_s_min = Some(5e6);
    p.force_check = Some(ForceCheck { a1: 4.91e-4, a2: 3.78e-4, p_ref: 0.0, tolerance: 200.0, samples: 3 });
    Supervised::new(law(g), p).unwrap()
}

/// What carries over between updates must stay finite whatever came in
/// (a NaN here would be hidden by the anti-windup's max/min).
fn state_finite(kind: &str, st: &CoordinationState, s: &Sensed) -> Result<(), String> {
    let v = [st.x_v, st.v_v, st.e_port, st.po_x, st.po_f, st.obs.v, st.valve.x[0], st.valve.x[1], st.valve.x[2]];
    if v.iter().all(|x| x.is_finite()) && st.valve.sent.iter().all(|x| x.is_finite()) { Ok(()) } else { Err(format!("{kind}: state went non-finite {st:?} after {s:?}")) }
}

fn finite3(s: &Sensed) -> bool {
    s.x_p.is_finite() && s.f_a.is_finite() && s.f_h.is_finite()
}

/// The property, for one update of each controller.
fn check(kind: &str, u: f64, st: u32, s: &Sensed, dt: f64, supervised: bool) -> Result<(), String> {
    if !(u.is_finite() && (-1.0..=1.0).contains(&u)) {
        return Err(format!("{kind}: command {u} for {s:?}, dt {dt}"));
    }
    let bad_dt = !(dt.is_finite() && dt > 0.0);
    if supervised {
        if (!finite3(s) || bad_dt) && st & status::FAULT == 0 {
            return Err(format!("{kind}: bad input not latched: status {st:#x} for {s:?}, dt {dt}"));
        }
        if st & status::FAULT != 0 && u != 0.0 {
            return Err(format!("{kind}: fault latched but command {u} is not the safe one"));
        }
    } else {
        if !finite3(s) && st & status::NONFINITE_INPUT == 0 {
            return Err(format!("{kind}: non-finite input not flagged: {st:#x} for {s:?}"));
        }
        if finite3(s) && bad_dt && st & status::BAD_PERIOD == 0 {
            return Err(format!("{kind}: bad period {dt} not flagged: {st:#x}"));
        }
    }
    Ok(())
}

/// Inputs a real rig can deliver to the bare law (what the supervisor lets
/// through, plus NaN and bad periods, which the law flags itself): readings
/// within 1 km, 10⁸ N, 10¹⁰ Pa, and a period within a factor 2 of T_s.
fn physical(s: &Sensed, dt: f64, ts: f64) -> bool {
    let ok = |y: f64, lim: f64| !y.is_finite() || y.abs() <= lim;
    ok(s.x_p, 1e3) && ok(s.f_a, 1e8) && ok(s.f_h, 1e8) && (!(dt.is_finite() && dt > 0.0) || (dt >= 0.5 * ts && dt <= 2.0 * ts))
}

/// Updates checked, and how many of the supervised ones reached the law
/// (the rest were answered by a latched fault).
#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    updates: u64,
    law_ran: u64,
}

/// Runs two supervised controllers (rig limits, and defaults with no
/// ranges) and, if `with_bare`, the bare law while the inputs stay
/// physical, along one sequence, with a re-enable request wherever the
/// step says so (and whenever a fault is latched, if the step asks).
fn run_sequence(g: &Gains, first: &Sensed, steps: &[(Sensed, f64, bool)], with_bare: bool, tally: &mut Tally) -> Result<(), String> {
    let plain = law(g);
    let sup = supervised(g);
    let bare = Supervised::new(law(g), SupervisorParams::new(g.ts)).unwrap();
    let mut a = plain.init(first);
    let mut b = sup.init(first);
    let mut c = bare.init(first);
    let mut plain_on = with_bare && physical(first, g.ts, g.ts);
    for (s, dt, reenable) in steps {
        plain_on &= physical(s, *dt, g.ts);
        if plain_on {
            let o = plain.update(&mut a, s, *dt);
            check("coordination", o.u, o.status, s, *dt, false)?;
            state_finite("coordination", &a, s)?;
            tally.updates += 1;
        }
        for (name, k, st) in [("supervised", &sup, &mut b), ("supervised (default limits)", &bare, &mut c)] {
            let o = k.update(st, s, *dt);
            check(name, o.u, o.status, s, *dt, true)?;
            state_finite(name, &st.inner, s)?;
            tally.updates += 1;
            tally.law_ran += (o.status & status::FAULT == 0) as u64;
            if *reenable {
                let _ = k.reenable(st, s);
            }
        }
    }
    Ok(())
}

// ---- proptest ---------------------------------------------------------------

/// Values a sensor can deliver: plausible ones, and every kind of garbage.
fn value(typical: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -typical..typical,
        1 => any::<f64>(), // all classes: NaN, ±∞, subnormal, zero, huge
        1 => prop_oneof![
            Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), Just(f64::MAX), Just(-f64::MAX),
            Just(f64::MIN_POSITIVE), Just(5e-324), Just(-5e-324), Just(0.0), Just(-0.0), Just(1e300), Just(-1e300),
        ],
    ]
}

fn sensed() -> impl Strategy<Value = Sensed> {
    (value(0.12), value(5000.0), value(600.0), value(8e6), value(8e6), value(8e6))
        .prop_map(|(x_p, f_a, f_h, p1, p2, p_s)| Sensed { x_p, f_a, f_h, p1, p2, p_s })
}

fn period() -> impl Strategy<Value = f64> {
    prop_oneof![8 => Just(1e-3), 2 => 1e-5..2e-2, 1 => any::<f64>(), 1 => Just(0.0), 1 => Just(-1e-3), 1 => Just(f64::NAN)]
}

fn gains() -> impl Strategy<Value = Gains> {
    (
        (0.0..20.0, 0.05..50.0, 0.0..5e3, 0.0..1e3, 0.0..0.999, prop_oneof![Just(1e-3), 1e-4..5e-3], prop_oneof![Just(0.0), 30.0..2000.0], any::<bool>()),
        (prop_oneof![Just(0.0), 0.0..3e-3], 1usize..4, 0.0..1.0, prop_oneof![Just(0.0), 0.0..1e3]),
    )
        .prop_map(|((rho, m_v, b, k_f, lambda, ts, spool_hz, implicit), (delay, plan, accel, po))| Gains {
            rho, m_v, b, k_f, lambda, ts, spool_hz, implicit, delay, plan, accel, po,
        })
}

/// A step: a fresh sample, or a sign flip / repeat / small perturbation of
/// the previous one (what stuck, glitching and noisy sensors do).
#[derive(Debug, Clone)]
enum Step {
    Fresh(Sensed),
    FlipSigns,
    Repeat,
    Nudge(f64),
}

fn steps() -> impl Strategy<Value = Vec<(Step, f64, bool)>> {
    let step = prop_oneof![
        4 => sensed().prop_map(Step::Fresh),
        1 => Just(Step::FlipSigns),
        2 => Just(Step::Repeat),
        2 => (-1e-3..1e-3).prop_map(Step::Nudge),
    ];
    prop::collection::vec((step, period(), prop::bool::weighted(0.05)), 1..120)
}

fn realise(first: &Sensed, steps: &[(Step, f64, bool)]) -> Vec<(Sensed, f64, bool)> {
    let mut prev = *first;
    steps
        .iter()
        .map(|(st, dt, re)| {
            let s = match st {
                Step::Fresh(s) => *s,
                Step::FlipSigns => Sensed { x_p: -prev.x_p, f_a: -prev.f_a, f_h: -prev.f_h, ..prev },
                Step::Repeat => prev,
                Step::Nudge(e) => Sensed { x_p: prev.x_p + e, f_a: prev.f_a * (1.0 + e), f_h: prev.f_h + 1e3 * e, ..prev },
            };
            prev = s;
            (s, *dt, *re)
        })
        .collect()
}

proptest! {
    // 256 cases in `cargo test`; `make fuzz` raises it through PROPTEST_CASES.
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(256),
        ..ProptestConfig::default()
    })]

    #[test]
    fn update_is_total_on_arbitrary_sequences(g in gains(), first in sensed(), seq in steps()) {
        let steps = realise(&first, &seq);
        run_sequence(&g, &first, &steps, false, &mut Tally::default()).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn update_is_total_from_a_plausible_start(g in gains(), x in -0.1..0.1f64, f in -3000.0..3000.0f64, seq in steps()) {
        let first = Sensed { x_p: x, f_a: f, f_h: f / 3.0, p1: 4e6, p2: 3.5e6, p_s: 6.9e6 };
        let steps = realise(&first, &seq);
        run_sequence(&g, &first, &steps, false, &mut Tally::default()).map_err(TestCaseError::fail)?;
    }
}

// ---- hand-written random driver --------------------------------------------

/// xorshift64*: fast, deterministic, no dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Mostly plausible around `typical`, sometimes any bit pattern or a special value.
    fn value(&mut self, typical: f64) -> f64 {
        match self.next() % 16 {
            0 => f64::from_bits(self.next()), // every class, NaN payloads included
            1 => [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -f64::MAX, 5e-324, -0.0, 1e300][(self.next() % 8) as usize],
            2 => self.range(-1e-300, 1e-300) * 1e-10, // subnormals
            _ => self.range(-typical, typical),
        }
    }
    fn sensed(&mut self) -> Sensed {
        Sensed { x_p: self.value(0.12), f_a: self.value(5000.0), f_h: self.value(600.0), p1: self.value(8e6), p2: self.value(8e6), p_s: self.value(8e6) }
    }
}

/// Runs random sequences until `updates` controller updates are checked.
/// Each sequence picks its own character: how often a reading is garbage
/// (never, rarely, often), whether the plausible readings drift like a
/// real rig (random walk) or jump, how often the clock misbehaves, and how
/// eagerly the operator re-enables, so that the law behind the supervisor
/// runs on a large share of the updates instead of a latched fault
/// answering them all.
fn drive(seed: u64, updates: u64, with_bare: bool) -> Result<Tally, String> {
    let mut r = Rng(seed | 1);
    let mut tally = Tally::default();
    let mut steps = Vec::with_capacity(4000);
    while tally.updates < updates {
        let g = Gains {
            rho: r.range(0.0, 20.0),
            m_v: r.range(0.05, 50.0),
            b: r.range(0.0, 5e3),
            k_f: r.range(0.0, 1e3),
            lambda: r.range(0.0, 0.999),
            ts: if r.next() % 2 == 0 { 1e-3 } else { r.range(1e-4, 5e-3) },
            spool_hz: if r.next() % 3 == 0 { 0.0 } else { r.range(30.0, 2000.0) },
            implicit: r.next() % 4 != 0,
            delay: if r.next() % 2 == 0 { 0.0 } else { r.range(0.0, 3e-3) },
            plan: 1 + (r.next() % 3) as usize,
            accel: r.range(0.0, 1.0),
            po: if r.next() % 2 == 0 { 0.0 } else { r.range(0.0, 1e3) },
        };
        let p_garbage = [0.0, 1e-4, 1e-3, 1e-2, 0.1, 0.5][(r.next() % 6) as usize];
        let p_bad_clock = [0.0, 1e-3, 0.05][(r.next() % 3) as usize];
        let p_reenable = [0.0, 0.01, 0.2][(r.next() % 3) as usize];
        let walk = r.next() % 3 != 0;
        let plausible = |r: &mut Rng| Sensed {
            x_p: r.range(-0.1, 0.1),
            f_a: r.range(-3e3, 3e3),
            f_h: r.range(-300.0, 300.0),
            p1: r.range(0.0, 6.9e6),
            p2: r.range(0.0, 6.9e6),
            p_s: r.range(6.0e6, 7.0e6),
        };
        let first = if r.unit() < p_garbage { r.sensed() } else { plausible(&mut r) };
        let n = 1 + (r.next() % 4000) as usize;
        let mut prev = first;
        steps.clear();
        for _ in 0..n {
            let s = if r.unit() < p_garbage {
                match r.next() % 4 {
                    0 => r.sensed(),
                    1 => Sensed { x_p: -prev.x_p, f_a: -prev.f_a, f_h: -prev.f_h, ..prev },
                    2 => Sensed { f_a: r.value(5000.0), ..prev },
                    _ => Sensed { x_p: r.value(0.12), ..prev },
                }
            } else if walk {
                // Drift within the stroke and the force range, with noise.
                let mut q = prev;
                q.x_p = (if q.x_p.is_finite() { q.x_p } else { 0.0 } + r.range(-1e-3, 1e-3)).clamp(-0.1, 0.1);
                q.f_a = (if q.f_a.is_finite() { q.f_a } else { 0.0 } + r.range(-50.0, 50.0)).clamp(-3e3, 3e3);
                q.f_h = (if q.f_h.is_finite() { q.f_h } else { 0.0 } + r.range(-10.0, 10.0)).clamp(-300.0, 300.0);
                q.p2 = 3.5e6 + r.range(-1e3, 1e3);
                q.p1 = (q.f_a + q.p2 * 3.78e-4) / 4.91e-4;
                q.p_s = 6.895e6 + r.range(-1e3, 1e3);
                if r.next() % 8 == 0 {
                    q.x_p = prev.x_p; // an encoder at rest repeats itself
                }
                q
            } else {
                plausible(&mut r)
            };
            let dt = if r.unit() < p_bad_clock {
                match r.next() % 3 {
                    0 => f64::from_bits(r.next()),
                    1 => r.range(1e-5, 2e-2),
                    _ => [0.0, -1e-3, f64::NAN, f64::INFINITY][(r.next() % 4) as usize],
                }
            } else {
                g.ts
            };
            steps.push((s, dt, r.unit() < p_reenable));
            prev = s;
        }
        run_sequence(&g, &first, &steps, with_bare, &mut tally)?;
    }
    Ok(tally)
}

#[test]
fn random_driver_bounded() {
    // The bounded version CI runs; `make fuzz` runs the ignored one below.
    let t = drive(0x5eed, 400_000, false).unwrap();
    assert!(t.updates >= 400_000);
    assert!(t.law_ran * 4 > t.updates, "the law ran on too few updates: {t:?}");
}

#[test]
#[ignore = "long: make fuzz"]
fn random_driver_long() {
    let updates: u64 = std::env::var("FLUIDAMP_FUZZ_UPDATES").ok().and_then(|v| v.parse().ok()).unwrap_or(10_000_000);
    let seed: u64 = std::env::var("FLUIDAMP_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(0x00f1_ada3);
    let t0 = std::time::Instant::now();
    let t = drive(seed, updates, false).unwrap();
    let secs = t0.elapsed().as_secs_f64();
    println!(
        "fuzz: {} supervised-controller updates checked ({} reached the control law, the rest answered by a latched fault), seed {seed:#x}, {secs:.1} s, no failure",
        t.updates, t.law_ran
    );
}

/// The bare law, without a supervisor, on inputs a rig can deliver.
#[test]
fn bare_law_is_total() {
    drive(0xba4e, 2_000_000, true).unwrap();
}

/// Two inputs the bare law fails on, found by the fuzzer.
#[test]
fn bare_law_known_failures() {
    let g = Gains { rho: 3.0, m_v: 2.0, b: 400.0, k_f: 100.0, lambda: 0.9, ts: 1e-3, spool_hz: 100.0, implicit: true, delay: 1e-4, plan: 2, accel: 0.67, po: 400.0 };
    let c = law(&g);
    // 1. Initialised from a sample with a NaN load cell: every later command is NaN.
    let mut st = c.init(&Sensed::new(0.0, f64::NAN, 0.0));
    let o = c.update(&mut st, &Sensed::new(0.0, 0.0, 0.0), 1e-3);
    assert!(o.u.is_finite(), "NaN first sample poisons the state: u = {}", o.u);
    // 2. Piston beyond the chamber length with a large force: γ1/γ_q < 0,
    //    so the anti-windup clamp gets min > max and panics.
    let mut st = c.init(&Sensed::new(0.0, 0.0, 0.0));
    let o = c.update(&mut st, &Sensed::new(-0.13, 4.9e5, 0.0), 1e-3);
    assert!(o.u.is_finite());
}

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

mod corpus;

use corpus::{gains, law, random_sequence, realise, sensed, steps, supervised, supervised_default, Gains, Rng};
use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{status, Controller, CoordinationState};
use proptest::prelude::*;

/// What carries over between updates must stay finite whatever came in
/// (a NaN here would be hidden by the anti-windup's max/min).
fn state_finite(kind: &str, st: &CoordinationState, s: &Sensed) -> Result<(), String> {
    let v = [st.x_v, st.v_v, st.e_port, st.po_x, st.po_f, st.obs.v, st.valve.x[0], st.valve.x[1], st.valve.x[2], st.valve.moved, st.x_f, st.f_a_prev, st.f_d_rate.rate];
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
    let bare = supervised_default(g);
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

/// Runs random sequences ([`corpus::random_sequence`]) until `updates`
/// controller updates are checked.
fn drive(seed: u64, updates: u64, with_bare: bool) -> Result<Tally, String> {
    let mut r = Rng(seed | 1);
    let mut tally = Tally::default();
    let mut steps = Vec::with_capacity(4000);
    while tally.updates < updates {
        let (g, first) = random_sequence(&mut r, &mut steps);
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
    let g = Gains { rho: 3.0, m_v: 2.0, b: 400.0, k_f: 100.0, lambda: 0.9, ts: 1e-3, spool_hz: 100.0, implicit: true, delay: 1e-4, plan: 2, accel: 0.67, fusion: 5.0, po: 400.0 };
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

//! The inputs the fuzzer feeds the real-time update (tests/fuzz.rs), as a
//! module of their own: the controllers under test, the proptest
//! strategies and the hand-written random driver's sequences. The
//! instruction-count benchmark (examples/update_instructions.rs, `make
//! bench`) replays the same corpus.
#![allow(dead_code)]

use fluidamp_core::actuator::Sensed;
use fluidamp_core::control::{Coordination, CoordinationParams, Discretisation, ForceCheck, Range, Supervised, SupervisorParams};
use fluidamp_core::estimator::ObserverParams;
use fluidamp_core::hydraulic::HydraulicModel;
use fluidamp_core::valve::{SpoolModel, ValveModel, MAX_PLAN};
use proptest::prelude::*;

/// Controller gains (any valid set) drawn by either engine.
#[derive(Debug, Clone, Copy)]
pub struct Gains {
    pub rho: f64,
    pub m_v: f64,
    pub b: f64,
    pub k_f: f64,
    pub lambda: f64,
    pub ts: f64,
    /// The valve model: spool bandwidth [Hz] (0 = ideal), loop delay [s],
    /// plan periods; the horizon's acceleration share; the fluid-spring
    /// fusion's crossover [Hz]; passivity-controller damping [N s/m].
    pub spool_hz: f64,
    pub implicit: bool,
    pub delay: f64,
    pub plan: usize,
    pub accel: f64,
    pub fusion: f64,
    pub po: f64,
}

pub fn law(g: &Gains) -> Coordination<HydraulicModel> {
    let m = HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap();
    let obs = ObserverParams::new(20.0, 300.0).unwrap();
    let disc = if g.implicit { Discretisation::Implicit } else { Discretisation::Explicit };
    let spool = SpoolModel::from_hz(g.spool_hz, 0.7).unwrap();
    // A plan too short for a second-order spool is refused at construction; take the shortest that is not.
    let valve = (g.plan..=MAX_PLAN).find_map(|n| ValveModel::new(spool, g.delay, g.ts, n, 0.0).ok()).unwrap();
    let p = CoordinationParams::new(m, g.rho, g.m_v, g.b, g.k_f, g.lambda, obs, g.ts, disc)
        .and_then(|p| p.with_valve(valve))
        .and_then(|p| p.with_accel_weight(g.accel))
        .and_then(|p| p.with_spring_fusion(g.fusion))
        .and_then(|p| p.with_passivity_controller(g.po, 0.5))
        .unwrap();
    Coordination::new(p)
}

pub fn supervised(g: &Gains) -> Supervised<Coordination<HydraulicModel>> {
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

/// The supervised controller with the default supervisor (no ranges).
pub fn supervised_default(g: &Gains) -> Supervised<Coordination<HydraulicModel>> {
    Supervised::new(law(g), SupervisorParams::new(g.ts)).unwrap()
}

// ---- proptest ---------------------------------------------------------------

/// Values a sensor can deliver: plausible ones, and every kind of garbage.
pub fn value(typical: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -typical..typical,
        1 => any::<f64>(), // all classes: NaN, ±∞, subnormal, zero, huge
        1 => prop_oneof![
            Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY), Just(f64::MAX), Just(-f64::MAX),
            Just(f64::MIN_POSITIVE), Just(5e-324), Just(-5e-324), Just(0.0), Just(-0.0), Just(1e300), Just(-1e300),
        ],
    ]
}

pub fn sensed() -> impl Strategy<Value = Sensed> {
    (value(0.12), value(5000.0), value(600.0), value(8e6), value(8e6), value(8e6))
        .prop_map(|(x_p, f_a, f_h, p1, p2, p_s)| Sensed { x_p, f_a, f_h, p1, p2, p_s })
}

pub fn period() -> impl Strategy<Value = f64> {
    prop_oneof![8 => Just(1e-3), 2 => 1e-5..2e-2, 1 => any::<f64>(), 1 => Just(0.0), 1 => Just(-1e-3), 1 => Just(f64::NAN)]
}

pub fn gains() -> impl Strategy<Value = Gains> {
    (
        (0.0..20.0, 0.05..50.0, 0.0..5e3, 0.0..1e3, 0.0..0.999, prop_oneof![Just(1e-3), 1e-4..5e-3], prop_oneof![Just(0.0), 30.0..2000.0], any::<bool>()),
        (prop_oneof![Just(0.0), 0.0..3e-3], 1usize..4, 0.0..1.0, prop_oneof![Just(0.0), 0.0..1e3]),
    )
        .prop_map(|((rho, m_v, b, k_f, lambda, ts, spool_hz, implicit), (delay, plan, accel, po))| Gains {
            rho, m_v, b, k_f, lambda, ts, spool_hz, implicit, delay, plan, accel, fusion: if plan == 2 { 5.0 } else { 0.0 }, po,
        })
}

/// A step: a fresh sample, or a sign flip / repeat / small perturbation of
/// the previous one (what stuck, glitching and noisy sensors do).
#[derive(Debug, Clone)]
pub enum Step {
    Fresh(Sensed),
    FlipSigns,
    Repeat,
    Nudge(f64),
}

pub fn steps() -> impl Strategy<Value = Vec<(Step, f64, bool)>> {
    let step = prop_oneof![
        4 => sensed().prop_map(Step::Fresh),
        1 => Just(Step::FlipSigns),
        2 => Just(Step::Repeat),
        2 => (-1e-3..1e-3).prop_map(Step::Nudge),
    ];
    prop::collection::vec((step, period(), prop::bool::weighted(0.05)), 1..120)
}

pub fn realise(first: &Sensed, steps: &[(Step, f64, bool)]) -> Vec<(Sensed, f64, bool)> {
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

// ---- hand-written random driver --------------------------------------------

/// xorshift64*: fast, deterministic, no dependency.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Mostly plausible around `typical`, sometimes any bit pattern or a special value.
    pub fn value(&mut self, typical: f64) -> f64 {
        match self.next() % 16 {
            0 => f64::from_bits(self.next()), // every class, NaN payloads included
            1 => [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -f64::MAX, 5e-324, -0.0, 1e300][(self.next() % 8) as usize],
            2 => self.range(-1e-300, 1e-300) * 1e-10, // subnormals
            _ => self.range(-typical, typical),
        }
    }
    pub fn sensed(&mut self) -> Sensed {
        Sensed { x_p: self.value(0.12), f_a: self.value(5000.0), f_h: self.value(600.0), p1: self.value(8e6), p2: self.value(8e6), p_s: self.value(8e6) }
    }
}

/// One sequence of the random driver into `steps` (cleared first), and
/// its gains and first sample. Each sequence picks its own character: how
/// often a reading is garbage (never, rarely, often), whether the plausible
/// readings drift like a real rig (random walk) or jump, how often the
/// clock misbehaves, and how eagerly the operator re-enables, so that the
/// law behind the supervisor runs on a large share of the updates instead
/// of a latched fault answering them all.
pub fn random_sequence(r: &mut Rng, steps: &mut Vec<(Sensed, f64, bool)>) -> (Gains, Sensed) {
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
        fusion: if r.next() % 2 == 0 { 0.0 } else { r.range(0.5, 50.0) },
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
    let first = if r.unit() < p_garbage { r.sensed() } else { plausible(r) };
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
            plausible(r)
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
    (g, first)
}

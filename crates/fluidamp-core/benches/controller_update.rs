//! Controller update latency: every one of 10⁶ updates timed on its own,
//! on a recorded-looking trajectory of the reference rig (motion, noisy
//! forces, consistent pressures), after a warm-up. Reports median, tail
//! percentiles and maximum, for the supervised controller (what the C ABI
//! ships) and for the bare coordination law, and merges them into
//! results/bench.json (read-modify-write: other benchmarks' keys stay).
//!
//! Each figure includes one `Instant::now()` pair (its own median is
//! reported as `controller_update_timer_overhead_ns`): the numbers are an
//! upper bound on the update itself. The maximum is wall clock on a shared,
//! non-real-time OS: an interrupt or a preemption inside one update shows
//! up in it, which is why the percentiles are reported too.
//!
//! `cargo bench -p fluidamp-core --bench controller_update` (`make bench`).

use fluidamp_core::actuator::Sensed;
use fluidamp_core::valve::{SpoolModel, ValveModel};
use fluidamp_core::control::{Controller, Coordination, CoordinationParams, Discretisation, ForceCheck, Range, Supervised, SupervisorParams};
use fluidamp_core::estimator::ObserverParams;
use fluidamp_core::hydraulic::HydraulicModel;
use serde_json::{Map, Value};
use std::hint::black_box;
use std::time::Instant;

const N: usize = 1_000_000;
const TS: f64 = 1e-3;
const A1: f64 = 4.91e-4;
const A2: f64 = 3.78e-4;

/// A reference-rig law with everything on the update's path: the 100 Hz
/// spool's model behind the 0.1 ms loop delay, acceleration in the
/// prediction, and the passivity controller.
fn law() -> Coordination<HydraulicModel> {
    let m = HydraulicModel::new(A1, A2, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap();
    let obs = ObserverParams::new(20.0, 2000.0).and_then(|o| o.with_force_weight(0.0)).unwrap();
    let p = CoordinationParams::new(m, 3.0, 0.2, 6000.0, 50.0, 0.0, obs, TS, Discretisation::Implicit)
        .and_then(|p| p.with_valve(ValveModel::new(SpoolModel::from_hz(100.0, 0.7)?, 1e-4, TS, 2, 0.0)?))
        .and_then(|p| p.with_accel_weight(2.0 / 3.0))
        .and_then(|p| p.with_passivity_controller(400.0, 0.5))
        .unwrap();
    Coordination::new(p)
}

/// The reference rig's supervisor with every check on.
fn supervised() -> Supervised<Coordination<HydraulicModel>> {
    let mut p = SupervisorParams::new(TS);
    p.deadline_tolerance = 0.25;
    p.x_p = Range::new(-0.1, 0.1);
    p.f_a = Range::new(-4000.0, 4000.0);
    p.f_h = Range::new(-500.0, 500.0);
    p.pressure = Range::new(-1e5, 8e6);
    p.max_rate_x_p = 2.0;
    p.max_rate_f_a = 5e6;
    p.max_rate_f_h = 2e5;
    p.max_rate_pressure = 1e10;
    p.stale_samples = 50;
    p.stuck_displacement = 2e-3;
    p.pressures = true;
    p.p_s_min = Some(5e6);
    p.force_check = Some(ForceCheck { a1: A1, a2: A2, p_ref: 0.0, tolerance: 200.0, samples: 3 });
    Supervised::new(law(), p).unwrap()
}

/// A 0.5 Hz, 5 cm stroke of the 20 kg tool with ρ = 3 on a vertical axis,
/// quantised encoder, noisy load cells and pressure transducers.
fn trajectory(n: usize) -> Vec<Sensed> {
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut noise = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (0..n)
        .map(|k| {
            let t = k as f64 * TS;
            let w = 2.0 * std::f64::consts::PI * 0.5;
            let x_p = ((0.05 * (w * t).sin()) * 1e6).round() / 1e6;
            let acc = -0.05 * w * w * (w * t).sin();
            let f_total = 20.0 * (acc + 9.81) + 50.0 * 0.05 * w * (w * t).cos();
            let f_h = f_total / 4.0 + 0.2 * noise();
            let f_a = 3.0 * f_total / 4.0 + 0.5 * noise();
            let p2 = 3.5e6 + 1e3 * noise();
            let p1 = (f_a + p2 * A2) / A1 + 1e3 * noise();
            Sensed { x_p, f_a, f_h, p1, p2, p_s: 6.895e6 + 1e3 * noise() }
        })
        .collect()
}

struct Stats {
    median: f64,
    p99: f64,
    p999: f64,
    p9999: f64,
    max: f64,
    mean: f64,
}

fn stats(mut ns: Vec<f64>) -> Stats {
    let mean = ns.iter().sum::<f64>() / ns.len() as f64;
    ns.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize];
    Stats { median: q(0.5), p99: q(0.99), p999: q(0.999), p9999: q(0.9999), max: ns[ns.len() - 1], mean }
}

/// Times each update of `c` along `traj` individually; returns ns per update.
fn time_each<C: Controller>(c: &C, traj: &[Sensed]) -> Vec<f64> {
    let mut st = c.init(&traj[0]);
    // Warm-up: caches, branch predictors, CPU clock.
    for s in traj.iter().take(100_000) {
        black_box(c.update(&mut st, black_box(s), TS));
    }
    let mut st = c.init(&traj[0]);
    let mut out = Vec::with_capacity(traj.len());
    let mut faults = 0u32;
    for s in traj {
        let t0 = Instant::now();
        let o = c.update(&mut st, black_box(s), black_box(TS));
        let dt = t0.elapsed();
        black_box(o);
        faults += (o.status & fluidamp_core::control::status::FAULTS != 0) as u32;
        out.push(dt.as_nanos() as f64);
    }
    assert_eq!(faults, 0, "the benchmark trajectory must not trip the supervisor");
    out
}

fn timer_overhead() -> f64 {
    let mut v = Vec::with_capacity(100_000);
    for _ in 0..100_000 {
        let t0 = Instant::now();
        v.push(black_box(t0.elapsed()).as_nanos() as f64);
    }
    stats(v).median
}

fn main() {
    let traj = trajectory(N);
    let overhead = timer_overhead();
    let sup = stats(time_each(&supervised(), &traj));
    let bare = stats(time_each(&law(), &traj));
    let report = |name: &str, s: &Stats| {
        println!(
            "{name:<24} median {:6.1} ns  p99 {:6.1}  p99.9 {:7.1}  p99.99 {:8.1}  max {:9.1} ns  (mean {:.1})",
            s.median, s.p99, s.p999, s.p9999, s.max, s.mean
        );
    };
    println!("{N} updates each, timed one by one (timer overhead {overhead:.1} ns included):");
    report("supervised controller", &sup);
    report("bare coordination law", &bare);

    let path = std::env::var("FLUIDAMP_BENCH_JSON").unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../results/bench.json").into());
    let mut doc: Map<String, Value> = std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or_default();
    let r1 = |x: f64| Value::from((x * 10.0).round() / 10.0);
    for (k, v) in [
        ("controller_update_median_ns", sup.median),
        ("controller_update_max_ns", sup.max),
        ("controller_update_p99_ns", sup.p99),
        ("controller_update_p999_ns", sup.p999),
        ("controller_update_p9999_ns", sup.p9999),
        ("controller_update_mean_ns", sup.mean),
        ("controller_update_timer_overhead_ns", overhead),
        ("coordination_update_median_ns", bare.median),
        ("coordination_update_max_ns", bare.max),
    ] {
        doc.insert(k.into(), r1(v));
    }
    doc.insert("controller_update_count".into(), Value::from(N as u64));
    doc.insert(
        "controller_update_note".into(),
        Value::from("supervised hydraulic coordination controller (all checks on), 1e6 updates timed one by one incl. one Instant::now() pair; max is wall clock on a non-real-time OS"),
    );
    if let Some(dir) = std::path::Path::new(&path).parent() {
        std::fs::create_dir_all(dir).unwrap();
    }
    std::fs::write(&path, serde_json::to_string_pretty(&Value::Object(doc)).unwrap() + "\n").unwrap();
    println!("merged into {path}");
}

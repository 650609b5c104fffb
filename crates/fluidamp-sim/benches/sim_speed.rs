//! Simulator speed and accuracy-per-cost on the open-loop reference rig,
//! and real-time factors of the shipped scenarios. Prints one JSON object
//! on stdout; `bench/sim_bench.py` (run by `make bench`) merges it into
//! results/bench.json next to the numpy comparison.
//!
//! `cargo bench -p fluidamp-sim --bench sim_speed [-- --study]`:
//! `--study` adds the error-versus-cost table of docs/numerics.md.
//! Timings are medians over repeats, wall clock, one thread.

#[path = "../tests/sim/common/refdata.rs"]
#[allow(dead_code)]
mod refdata;

use fluidamp_sim::integrate::{Integrator, Stepper, NX};
use fluidamp_sim::openloop::{Mass, OpenLoopRig};
use fluidamp_sim::plant::valve::FourWay;
use fluidamp_sim::plant::HydraulicPlant;
use fluidamp_sim::reference::{Case, ReferenceInput, DURATION, SAMPLE};
use refdata::{MaxErr, RefData};
use serde_json::{json, Map, Value};
use std::hint::black_box;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// Median wall time [s] of `f` over `repeats` runs after one warm-up.
fn time<F: FnMut()>(repeats: usize, f: F) -> f64 {
    time_both(repeats, f).0
}

/// This process's CPU time [s] (user + system, /proc/self/stat, clock
/// ticks of 10 ms); NaN where unavailable. On a shared machine the wall
/// time includes waiting for the core; CPU time does not.
fn cpu_time() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    // fields after the parenthesised command name; utime and stime are 14 and 15
    let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else { return f64::NAN };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i - 3).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    (ticks(14) + ticks(15)) / 100.0
}

/// (median wall time, mean CPU time) [s] of `f` over `repeats` runs after one warm-up.
fn time_both<F: FnMut()>(repeats: usize, mut f: F) -> (f64, f64) {
    f();
    let c0 = cpu_time();
    let wall = median((0..repeats).map(|_| {
        let t0 = Instant::now();
        f();
        t0.elapsed().as_secs_f64()
    }).collect());
    (wall, (cpu_time() - c0) / repeats as f64)
}

/// Plain stepping loop of case A: no recording, the state is the result.
fn run_plain(rig: &OpenLoopRig<HydraulicPlant<FourWay>, Mass>, integrator: Integrator, h: f64, n_steps: usize) -> [f64; NX] {
    let mut x = rig.rest();
    let mut st = Stepper::new(integrator);
    for k in 0..n_steps {
        rig.step(&ReferenceInput, &mut st, k as f64 * h, &mut x, h);
    }
    x
}

/// Simulates case A over 2 s at step h and keeps every state on the data
/// grid (what a user comparing against the file needs); returns the
/// largest differences to `data`.
fn run_and_compare(rig: &OpenLoopRig<HydraulicPlant<FourWay>, Mass>, integrator: Integrator, h: f64, data: &RefData, buf: &mut Vec<[f64; 4]>) -> MaxErr {
    let n_steps = (DURATION / h).round() as usize;
    let every = if h <= SAMPLE { (SAMPLE / h).round() as usize } else { 1 };
    buf.clear();
    rig.simulate(&ReferenceInput, integrator, rig.rest(), h, n_steps, every, |_, _, x, _| buf.push([x[0], x[1], x[2], x[3]]));
    let stride = if h <= SAMPLE { 1 } else { (h / SAMPLE).round() as usize };
    let mut e = MaxErr::default();
    for (j, s) in buf.iter().enumerate() {
        let i = j * stride;
        e.add(data, i, s[0], s[1], s[2], s[3], s[2] * rig.actuator.a1 - s[3] * rig.actuator.a2);
    }
    e
}

/// Steps h that are multiples of the 1e-4 s data interval and put the
/// input events (0.1, 0.6, 1.0 s) and the end (2 s) on the grid.
fn grid_steps() -> Vec<f64> {
    (1..=20).map(|m| m as f64 * SAMPLE).filter(|h| [0.1, 0.6, 1.0, 2.0].iter().all(|t| ((t / h) - (t / h).round()).abs() < 1e-9)).collect()
}

fn main() {
    let study = std::env::args().any(|a| a == "--study");
    let mut out = Map::new();
    let rig = Case::A.rig();

    // 1. ns per step at 1e-5 s, RK4, case A input, 2 s (200 000 steps, Hopsan's run).
    let h = 1e-5;
    let n = (DURATION / h).round() as usize;
    let (t, t_cpu) = time_both(25, || {
        black_box(run_plain(black_box(&rig), Integrator::Rk4, h, n));
    });
    out.insert("sim_ns_per_step".into(), json!(t / n as f64 * 1e9));
    out.insert("sim_ns_per_step_cpu".into(), json!(t_cpu / n as f64 * 1e9));
    // The same with Heun's method (two evaluations per step), and how close
    // each is to the converged file at this step.
    let t2 = time(25, || {
        black_box(run_plain(black_box(&rig), Integrator::Rk2, h, n));
    });
    out.insert("sim_ns_per_step_rk2".into(), json!(t2 / n as f64 * 1e9));
    {
        let rumoca = RefData::load("rumoca", "A");
        let mut buf = Vec::with_capacity(20001);
        let e4 = run_and_compare(&rig, Integrator::Rk4, h, &rumoca, &mut buf);
        let e2 = run_and_compare(&rig, Integrator::Rk2, h, &rumoca, &mut buf);
        out.insert("sim_ns_per_step_error_vs_rumoca".into(), json!({ "rk4": e4.to_string(), "rk2": e2.to_string() }));
    }
    out.insert("sim_ns_per_step_note".into(), json!("open-loop hydraulic plant (case A), RK4 at 1e-5 s, 200000 steps, median of 25; Hopsan: 25.5 ms / 200000 = 127.5 ns"));

    // 2. Wall time to Hopsan's accuracy: the largest grid step at which RK4
    // is at least as close to the converged file as Hopsan at 1e-5 s.
    let rumoca = RefData::load("rumoca", "A");
    let hopsan = RefData::load("hopsan", "A");
    let target = MaxErr::between(&hopsan, &rumoca);
    let mut buf = Vec::with_capacity(20001);
    let mut best = None;
    for &h in &grid_steps() {
        let e = run_and_compare(&rig, Integrator::Rk4, h, &rumoca, &mut buf);
        if e.worst_ratio(&target) <= 1.0 {
            best = Some((h, e));
        }
    }
    let (h_acc, e_acc) = best.expect("some step reaches Hopsan's accuracy");
    let n_acc = (DURATION / h_acc).round() as usize;
    let every = if h_acc <= SAMPLE { (SAMPLE / h_acc).round() as usize } else { 1 };
    let t_acc = time(51, || {
        buf.clear();
        rig.simulate(&ReferenceInput, Integrator::Rk4, rig.rest(), h_acc, n_acc, every, |_, _, x, _| buf.push([x[0], x[1], x[2], x[3]]));
        black_box(&buf);
    });
    out.insert("sim_s_to_hopsan_accuracy".into(), json!(t_acc));
    out.insert("sim_s_to_hopsan_accuracy_step_s".into(), json!(h_acc));
    out.insert("sim_s_to_hopsan_accuracy_integrator".into(), json!("rk4"));
    out.insert("sim_s_to_hopsan_accuracy_note".into(), json!(format!(
        "case A, 2 s, RK4 at h = {h_acc:e} s ({n_acc} steps, states kept on the data grid); error vs rumoca {e_acc}; Hopsan at 1e-5 s: {target} in 25.5 ms"
    )));

    // 3. Real-time factor of each shipped scenario through the Rust runner.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
    let mut files: Vec<_> = std::fs::read_dir(dir).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
    files.sort();
    let mut rtf = Map::new();
    for p in files {
        let text = std::fs::read_to_string(&p).unwrap();
        let src = p.display().to_string();
        let mut sim_time = 0.0;
        // Every rig on the one runner.
        let sc = fluidamp_sim::scenario::RigScenario::from_toml(&text, &src).unwrap_or_else(|e| panic!("{e}"));
        let mut merged = (sc.sim().max_step, 0usize); // (sim.max_step, integrator steps)
        let t = time_both(15, || {
            let r = sc.run();
            sim_time = r.1.sim_time_s;
            merged.1 = r.1.plant_steps;
            black_box(&r);
        });
        let (name, step, integrator, (wall, cpu)) = (sc.name().to_string(), sc.sim().step, sc.sim().integrator, t);
        rtf.insert(name, json!({
            "realtime_factor": sim_time / wall,
            "realtime_factor_cpu": sim_time / cpu,
            "wall_s": wall,
            "cpu_s": cpu,
            "sim_s": sim_time,
            "step_s": step,
            "max_step_s": merged.0,
            "plant_steps": merged.1,
            "integrator": format!("{integrator:?}").to_lowercase(),
        }));
    }
    out.insert("realtime_factor".into(), Value::Object(rtf));

    // 4. The Rust side of the numpy comparison: the same 0.2 s of case A at
    // 1e-5 s (20 000 steps, across the valve step at 0.1 s), and its end state.
    let n_np = 20_000;
    let x_np = run_plain(&rig, Integrator::Rk4, 1e-5, n_np);
    let t_np = time(31, || {
        black_box(run_plain(black_box(&rig), Integrator::Rk4, 1e-5, n_np));
    });
    out.insert("numpy_reference".into(), json!({ "steps": n_np, "h": 1e-5, "rust_ns_per_step": t_np / n_np as f64 * 1e9, "x_end": &x_np[..4] }));

    if study {
        out.insert("study".into(), study_table());
    }
    println!("{}", Value::Object(out));
}

/// Error against the converged files versus cost, cases A and B.
fn study_table() -> Value {
    let mut rows = Vec::new();
    for case in [Case::A, Case::B] {
        let rig = case.rig();
        let rumoca = RefData::load("rumoca", case.name());
        for (integ, steps) in [
            (Integrator::Rk4, &[1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 2.5e-5, 5e-5, 1e-4, 2e-4, 2.5e-4, 5e-4, 1e-3][..]),
            (Integrator::Rk2, &[1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4][..]),
            (Integrator::Trapezoid, &[1e-6, 2e-6, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3][..]),
        ] {
            for &h in steps {
                // compare on the grid both share
                let n = (DURATION / h).round() as usize;
                let mut e = MaxErr::default();
                let every = if h <= SAMPLE { (SAMPLE / h).round() as usize } else { 1 };
                rig.simulate(&ReferenceInput, integ, rig.rest(), h, n, every, |k, _, x, _| {
                    let s = k as f64 * h / SAMPLE;
                    let i = s.round() as usize;
                    if (s - i as f64).abs() < 1e-6 {
                        e.add(&rumoca, i, x[0], x[1], x[2], x[3], x[2] * rig.actuator.a1 - x[3] * rig.actuator.a2);
                    }
                });
                let reps = if n > 100_000 { 3 } else { 9 };
                let t = time(reps, || {
                    black_box(run_plain(&rig, integ, h, n));
                });
                rows.push(json!({
                    "case": case.name(), "integrator": format!("{integ:?}").to_lowercase(), "h": h, "steps": n,
                    "wall_s": t, "ns_per_step": t / n as f64 * 1e9,
                    "err_x_p": e.x_p, "err_v_p": e.v_p, "err_p1": e.p1, "err_p2": e.p2, "err_f_a": e.f_a,
                }));
            }
        }
    }
    Value::Array(rows)
}

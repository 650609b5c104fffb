//! The corpus whose worst-case instruction count `make bench` measures
//! (bench/controller_bound.py runs this under valgrind's callgrind, which
//! counts the instructions of each call of [`measured_update`] separately).
//!
//! The corpus, in this order, every update of two supervised controllers
//! (the rig's limits, and the default supervisor without ranges) along each
//! sequence, as the fuzzer runs them (tests/fuzz.rs, tests/corpus/):
//! 1. proptest, both properties: the persisted regression seeds, then 256
//!    cases each from a fixed seed;
//! 2. the random driver at `cargo test`'s seed, for `DRIVER_STEPS` steps;
//! 3. the shipped scenarios' samples, from a file the bench writes (one
//!    line `scenario NAME` and `config KEY=VALUE ...`, then one line per
//!    controller sample `x_p f_a f_h p1 p2 p_s dt`).
//!
//! `update_instructions list [SCENARIOS]` prints `SOURCE COUNT` per source;
//! `update_instructions run START END [SCENARIOS]` replays the corpus and
//! sends the updates with index in [START, END) through `measured_update`,
//! the others through `replay_update` (the same code under another
//! name), so that every update starts from the state the corpus gives it.

#[path = "../tests/corpus/mod.rs"]
mod corpus;

use corpus::{gains, random_sequence, realise, sensed, steps, supervised, supervised_default, Rng};
use fluidamp_core::actuator::Sensed;
use fluidamp_core::config::{CoordinationConfig, DiscretisationKind, RigValve, ValveModelConfig};
use fluidamp_core::control::{Controller, Coordination, Output, Range, Supervised, SupervisedState, SupervisorParams};
use fluidamp_core::hydraulic::HydraulicModel;
use proptest::strategy::Strategy;
use proptest::test_runner::{Config, FileFailurePersistence, RngAlgorithm, TestRng, TestRunner};
use std::cell::RefCell;
use std::hint::black_box;

type Ctrl = Supervised<Coordination<HydraulicModel>>;
type State = SupervisedState<<Coordination<HydraulicModel> as Controller>::State>;

const DRIVER_SEED: u64 = 0x5eed;
const DRIVER_STEPS: usize = 25_000;
const PROPTEST_CASES: u32 = 256;

#[inline(never)]
pub fn measured_update(k: &Ctrl, st: &mut State, s: &Sensed, dt: f64) -> Output {
    k.update(black_box(st), black_box(s), black_box(dt))
}

#[inline(never)]
pub fn replay_update(k: &Ctrl, st: &mut State, s: &Sensed, dt: f64) -> Output {
    // not the same machine code as `measured_update`, so that the linker
    // cannot fold the two into one symbol
    black_box(0u8);
    k.update(black_box(st), black_box(s), black_box(dt))
}

/// Counts updates and routes each to the measured or the unmeasured copy.
struct Replay {
    index: usize,
    range: (usize, usize),
    sources: Vec<(String, usize)>,
}

impl Replay {
    fn update(&mut self, k: &Ctrl, st: &mut State, s: &Sensed, dt: f64) {
        let i = self.index;
        self.index += 1;
        let o = if i >= self.range.0 && i < self.range.1 { measured_update(k, st, s, dt) } else { replay_update(k, st, s, dt) };
        black_box(o);
        if let Some(last) = self.sources.last_mut() {
            last.1 += 1;
        }
    }

    fn source(&mut self, name: &str) {
        self.sources.push((name.to_string(), 0));
    }

    /// One sequence through both supervised controllers, re-enabling where the step says so.
    fn sequence(&mut self, ctrls: &[Ctrl], first: &Sensed, seq: &[(Sensed, f64, bool)]) {
        let mut states: Vec<State> = ctrls.iter().map(|k| k.init(first)).collect();
        for (s, dt, reenable) in seq {
            for (k, st) in ctrls.iter().zip(states.iter_mut()) {
                self.update(k, st, s, *dt);
                if *reenable {
                    let _ = k.reenable(st, s);
                }
            }
        }
    }
}

fn proptest_part(replay: &RefCell<Replay>, name: &str, plausible_start: bool) {
    replay.borrow_mut().source(name);
    let config = Config {
        cases: PROPTEST_CASES,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fuzz.proptest-regressions")))),
        ..Config::default()
    };
    let mut runner = TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let run = |(g, first, seq): (corpus::Gains, Sensed, Vec<(corpus::Step, f64, bool)>)| {
        let steps = realise(&first, &seq);
        replay.borrow_mut().sequence(&[supervised(&g), supervised_default(&g)], &first, &steps);
        Ok(())
    };
    if plausible_start {
        let start = (-0.1..0.1f64, -3000.0..3000.0f64).prop_map(|(x, f)| Sensed { x_p: x, f_a: f, f_h: f / 3.0, p1: 4e6, p2: 3.5e6, p_s: 6.9e6 });
        runner.run(&(gains(), start, steps()), run).expect("the corpus runs");
    } else {
        runner.run(&(gains(), sensed(), steps()), run).expect("the corpus runs");
    }
}

fn driver_part(replay: &mut Replay) {
    replay.source("fuzz_random_driver");
    let mut r = Rng(DRIVER_SEED | 1);
    let mut seq = Vec::with_capacity(4000);
    let mut done = 0;
    while done < DRIVER_STEPS {
        let (g, first) = random_sequence(&mut r, &mut seq);
        seq.truncate(DRIVER_STEPS - done);
        done += seq.len();
        replay.sequence(&[supervised(&g), supervised_default(&g)], &first, &seq);
    }
}

/// A scenario's controller from its `config` line: the hydraulic
/// coordination law with the scenario's gains, and the supervisor of the C
/// ABI's default configuration (non-finite inputs, the stroke, the deadline).
fn scenario_controller(kv: &[(String, f64)], name: &str) -> Ctrl {
    let get = |k: &str| kv.iter().find(|(n, _)| n == k).map(|(_, v)| *v).unwrap_or_else(|| panic!("{name}: no `{k}` in its config line"));
    let optional = |k: &str| kv.iter().find(|(n, _)| n == k).map(|(_, v)| *v);
    let model = HydraulicModel::new(get("a1"), get("a2"), get("l10"), get("l20"), get("beta"), get("p_s"), get("p_t"), get("k_v")).expect(name);
    let ts = 1.0 / get("rate_hz");
    let count = |k: &str| (get(k) != 0.0).then_some(get(k) as usize);
    // The scenario's [controller] table as the simulator builds it (fluidamp-core's config).
    let cfg = CoordinationConfig {
        rate_hz: get("rate_hz"),
        rho: get("rho"),
        m_v: get("m_v"),
        c_v: get("c_v"),
        discretisation: if get("implicit") != 0.0 { DiscretisationKind::Implicit } else { DiscretisationKind::Explicit },
        po_damping: get("po_damping"),
        po_energy: get("po_energy"),
        b: get("b"),
        // (config lines written before the coordination stiffness have none)
        k_e: optional("k_e").unwrap_or(0.0),
        k_f: get("k_f"),
        lambda: get("lambda"),
        accel_weight: get("accel_weight"),
        observer_bandwidth: get("observer_bandwidth"),
        observer_force_weight: get("observer_force_weight"),
        u_safe: get("u_safe"),
        force_rate_hz: get("force_rate_hz"),
        observer_spring_fusion_hz: get("observer_spring_fusion_hz"),
        // (absent where the table has no virtual end stops)
        x_v_min: optional("x_v_min"),
        x_v_max: optional("x_v_max"),
        x_v_stop_tau: optional("x_v_stop_tau").unwrap_or(0.0),
        valve_model: ValveModelConfig { plan_periods: count("plan_periods"), horizon_periods: count("horizon_periods"), ..ValveModelConfig::default() },
    };
    let rig = RigValve { spool_bandwidth_hz: get("spool_bandwidth_hz"), spool_damping: get("spool_damping"), loop_delay: get("loop_delay") };
    let p = cfg.build(model, get("m_p"), &rig, ts).expect(name);
    let mut sp = SupervisorParams::new(ts);
    let half = 0.5 * get("stroke");
    sp.x_p = Range::new(-half, half);
    Supervised::new(Coordination::new(p), sp).expect(name)
}

fn scenarios_part(replay: &mut Replay, path: &str) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        let name = line.strip_prefix("scenario ").unwrap_or_else(|| panic!("{path}: expected `scenario NAME`, got {line:?}"));
        let cfg = lines.next().and_then(|l| l.strip_prefix("config ")).unwrap_or_else(|| panic!("{path}: {name}: no config line"));
        let kv: Vec<(String, f64)> = cfg
            .split_whitespace()
            .map(|t| {
                let (k, v) = t.split_once('=').expect("KEY=VALUE");
                (k.to_string(), v.parse().expect("a number"))
            })
            .collect();
        let k = scenario_controller(&kv, name);
        replay.source(&format!("scenario:{name}"));
        let mut samples = Vec::new();
        while let Some(l) = lines.next_if(|l| !l.starts_with("scenario ")) {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().expect("a number")).collect();
            samples.push((Sensed { x_p: v[0], f_a: v[1], f_h: v[2], p1: v[3], p2: v[4], p_s: v[5] }, v[6]));
        }
        let mut st = k.init(&samples[0].0);
        for (s, dt) in &samples[1..] {
            replay.update(&k, &mut st, s, *dt);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (range, scenarios) = match args.get(1).map(String::as_str) {
        Some("list") => ((0, 0), args.get(2)),
        Some("run") => ((args[2].parse().expect("START"), args[3].parse().expect("END")), args.get(4)),
        _ => {
            eprintln!("usage: update_instructions list [SCENARIOS] | run START END [SCENARIOS]");
            std::process::exit(2);
        }
    };
    let replay = RefCell::new(Replay { index: 0, range, sources: Vec::new() });
    proptest_part(&replay, "fuzz_proptest_arbitrary", false);
    proptest_part(&replay, "fuzz_proptest_plausible_start", true);
    let mut replay = replay.into_inner();
    driver_part(&mut replay);
    if let Some(path) = scenarios {
        scenarios_part(&mut replay, path);
    }
    if args[1] == "list" {
        for (name, n) in &replay.sources {
            println!("{name} {n}");
        }
    }
}

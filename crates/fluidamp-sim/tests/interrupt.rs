//! A stop request (fluidamp_sim::interrupt, what Ctrl-C sends) ends a
//! run in progress at its next controller tick, with no summary; a run
//! started after the request is not affected. Its own test binary: the
//! request is process-wide.

use fluidamp_sim::interrupt;
use fluidamp_sim::scenario::RigScenario;
use std::time::{Duration, Instant};

#[test]
fn a_stop_request_ends_a_long_run_at_once() {
    let text = include_str!("../../../scenarios/hydraulic_free_load.toml").replacen("duration = ", "duration = 1000.0 #", 1);
    let sc = RigScenario::from_toml(&text, "long.toml").unwrap();
    let count = interrupt::requests();
    let run = std::thread::spawn(move || {
        let out = sc.run_unless_stopped(count);
        (out.is_none(), Instant::now())
    });
    std::thread::sleep(Duration::from_millis(300));
    let asked = Instant::now();
    interrupt::request_stop();
    let (stopped, ended) = run.join().unwrap();
    let latency = ended.duration_since(asked).as_secs_f64();
    println!("stopped {latency:.4} s after the request");
    assert!(stopped, "the run finished 1000 s of simulated time in 0.3 s?");
    // One controller period of simulation and dropping the trace: far below 0.1 s.
    assert!(latency < 0.1, "stopped {latency} s after the request");
    // A run started after the request runs to its end.
    let short = RigScenario::from_toml(&include_str!("../../../scenarios/hydraulic_free_load.toml").replacen("duration = ", "duration = 0.05 #", 1), "short.toml").unwrap();
    let (trace, summary) = short.run_unless_stopped(interrupt::requests()).expect("not stopped");
    assert!((summary.sim_time_s - 0.05).abs() < 1e-9 && trace.len() > 40);
}

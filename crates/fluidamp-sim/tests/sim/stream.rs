//! A streamed run (runner.rs `run_rows`, what `fluidamp run` does) hands
//! out the rows of the run held in memory, bit for bit, in chunks, and its
//! summary, the stability verdict taken as the rows went by, is the same.

use fluidamp_sim::runner::Rows;
use fluidamp_sim::scenario::RigScenario;
use fluidamp_sim::trace::Trace;

/// Every shipped scenario, (file, text).
fn shipped() -> Vec<(String, String)> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
    let mut out = Vec::new();
    for dir in [root.to_string(), format!("{root}/faults")] {
        let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
        files.sort();
        for f in files {
            out.push((f.display().to_string(), std::fs::read_to_string(&f).unwrap()));
        }
    }
    assert!(out.len() >= 12, "{} scenarios", out.len());
    out
}

/// The summary as JSON without the wall-clock figures.
fn figures(s: &fluidamp_sim::summary::Summary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap();
    let m = v.as_object_mut().unwrap();
    m.remove("wall_time_s");
    m.remove("realtime_factor");
    v
}

/// Column values as bits (NaN-safe equality).
fn bits(cols: impl Iterator<Item = (String, Vec<f64>)>) -> Vec<(String, Vec<u64>)> {
    cols.map(|(n, v)| (n, v.iter().map(|x| x.to_bits()).collect())).collect()
}

#[test]
fn streamed_rows_and_summary_are_the_in_memory_ones() {
    for (file, text) in shipped() {
        let faults = file.contains("/faults/");
        check_streamed(&file, &text, faults);
    }
    // The arm with an injected fault keeps its rows too: its summary's fault report reads them.
    let arm = include_str!("../../../../scenarios/hydraulic_2dof_free_load.toml")
        .replace("duration = 10.0", "duration = 2.0")
        .replace("\n[sim]", "\n[[sensors.fault]]\nkind = \"nan\"\nchannel = \"f_h_y\"\nstart = 1.0\nduration = 0.05\n[sim]");
    let s = check_streamed("arm with a fault", &arm, true);
    assert_eq!(s.faults.len(), 1, "{:?}", s.faults);
}

/// Streams `text` in small chunks and compares rows and summary with the
/// run held in memory; `faults`: it has fault reports, so keeps its rows.
fn check_streamed(file: &str, text: &str, faults: bool) -> fluidamp_sim::summary::Summary {
    let sc = RigScenario::from_toml(text, file).unwrap();
    let (whole, summary) = sc.run();
    // Small chunks: many of them, ends inside controller periods and rows.
    let chunk_rows = 777;
    let mut got: Vec<(String, Vec<f64>)> = whole.columns().map(|(n, _, _)| (n.to_string(), Vec::new())).collect();
    let mut chunks = Vec::new();
    let mut sink = |tr: &Trace, from: usize| {
        chunks.push(tr.len() - from);
        for ((_, g), (_, _, v)) in got.iter_mut().zip(tr.columns()) {
            g.extend_from_slice(&v[from..]);
        }
        true
    };
    let (rest, streamed) = sc.run_rows_unless_stopped(fluidamp_sim::interrupt::requests(), Rows::Stream { chunk_rows, keep: false, sink: &mut sink }).expect("not stopped");
    assert_eq!(bits(got.into_iter()), bits(whole.clone().into_columns().into_iter().map(|(n, _, v)| (n, v))), "{file}: rows");
    assert_eq!(figures(&streamed), figures(&summary), "{file}: summary");
    assert!(chunks[..chunks.len() - 1].iter().all(|&n| n >= chunk_rows) && chunks.len() >= whole.len() / (3 * chunk_rows), "{file}: chunks {chunks:?}");
    // Only a scenario with fault reports keeps its rows besides.
    assert_eq!(rest.len(), if faults { whole.len() } else { 0 }, "{file}");
    if !faults {
        assert!(chunks.iter().all(|&n| n < 3 * chunk_rows), "{file}: chunks {chunks:?}");
    }
    streamed
}

#[test]
fn a_sink_that_fails_ends_the_run() {
    let text = include_str!("../../../../scenarios/hydraulic_free_load.toml").replacen("duration = ", "duration = 100.0 #", 1);
    let sc = RigScenario::from_toml(&text, "long.toml").unwrap();
    let mut calls = 0;
    let mut sink = |_: &Trace, _: usize| {
        calls += 1;
        false
    };
    let t0 = std::time::Instant::now();
    let (_, s) = sc.run_rows_unless_stopped(fluidamp_sim::interrupt::requests(), Rows::Stream { chunk_rows: 1000, keep: false, sink: &mut sink }).unwrap();
    assert_eq!(calls, 1);
    // Ended after the first chunk: ~1 s of the 100 s simulated.
    assert!(s.sim_time_s < 5.0, "{}", s.sim_time_s);
    assert!(t0.elapsed().as_secs_f64() < 5.0);
}

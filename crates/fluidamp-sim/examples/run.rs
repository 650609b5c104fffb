//! `cargo run --release --example run -- SCENARIO.toml [key=value ...]`:
//! runs a scenario of any rig and prints its summary; overrides by dotted
//! JSON path (`plant.valve.spool_bandwidth_hz=100`, array entries by index:
//! `controller.c_v.1=5`). `TRACE=out.csv` also writes the trace (header:
//! name [unit]). `--batch` instead reads one set of overrides per line from
//! stdin and prints one summary line each.
use fluidamp_sim::scenario::RigScenario;
use serde_json::Value;

fn with_overrides(base: &Value, kvs: &[&str]) -> Value {
    let mut v = base.clone();
    for kv in kvs {
        let (k, val) = kv.split_once('=').unwrap_or_else(|| panic!("not key=value: {kv}"));
        let mut node = &mut v;
        for part in k.split('.') {
            node = match part.parse::<usize>() {
                Ok(i) if node.is_array() => node.get_mut(i),
                _ => node.get_mut(part),
            }
            .unwrap_or_else(|| panic!("no key {k}"));
        }
        *node = serde_json::from_str(val).unwrap_or(Value::String(val.into()));
    }
    v
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = &args[1];
    let text = std::fs::read_to_string(path).expect("readable scenario");
    let sc = RigScenario::from_toml(&text, path).unwrap_or_else(|e| panic!("{e}"));
    let base: Value = serde_json::from_str(&sc.to_json()).unwrap();
    let run = |v: &Value| RigScenario::from_json(&v.to_string(), path).map(|sc| sc.run());
    if args.iter().any(|a| a == "--batch") {
        for line in std::io::stdin().lines() {
            let line = line.unwrap();
            let kvs: Vec<&str> = line.split_whitespace().collect();
            match run(&with_overrides(&base, &kvs)) {
                Ok((_, s)) => println!("{}", serde_json::json!({ "overrides": line, "summary": s })),
                Err(e) => println!("{}", serde_json::json!({ "overrides": line, "error": e.to_string() })),
            }
        }
        return;
    }
    let kvs: Vec<&str> = args[2..].iter().filter(|a| !a.starts_with("--")).map(String::as_str).collect();
    let (trace, summary) = run(&with_overrides(&base, &kvs)).unwrap_or_else(|e| panic!("{e}"));
    if let Ok(out) = std::env::var("TRACE") {
        let cols: Vec<_> = trace.columns().collect();
        let mut s = cols.iter().map(|c| format!("{} [{}]", c.0, c.1)).collect::<Vec<_>>().join(",") + "\n";
        for i in 0..trace.len() {
            s += &cols.iter().map(|c| c.2[i].to_string()).collect::<Vec<_>>().join(",");
            s.push('\n');
        }
        std::fs::write(out, s).unwrap();
    }
    println!("{}", serde_json::to_string_pretty(&summary).unwrap());
}

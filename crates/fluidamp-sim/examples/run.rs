//! `cargo run --release --example run -- SCENARIO.toml [key=value ...]`:
//! prints the summary of one run (overrides by dotted JSON path).
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = &args[1];
    let text = std::fs::read_to_string(path).expect("readable scenario");
    let sc = fluidamp_sim::Scenario::from_toml(&text, path).unwrap_or_else(|e| panic!("{e}"));
    let mut v: serde_json::Value = serde_json::from_str(&sc.to_json()).unwrap();
    for kv in &args[2..] {
        let (k, val) = kv.split_once('=').unwrap();
        let mut node = &mut v;
        for part in k.split('.') {
            node = node.get_mut(part).unwrap_or_else(|| panic!("no key {k}"));
        }
        *node = serde_json::from_str(val).unwrap_or(serde_json::Value::String(val.into()));
    }
    let sc = fluidamp_sim::Scenario::from_json(&v.to_string(), path).unwrap_or_else(|e| panic!("{e}"));
    let r = sc.run();
    let s = fluidamp_sim::summary::Summary::new(&sc, &r);
    if let Ok(path) = std::env::var("TRACE") {
        let cols = r.trace.columns();
        let mut out = cols.iter().map(|c| c.0).collect::<Vec<_>>().join(",") + "\n";
        for i in 0..r.trace.len() {
            out += &cols.iter().map(|c| c.1[i].to_string()).collect::<Vec<_>>().join(",");
            out.push('\n');
        }
        std::fs::write(path, out).unwrap();
    }
    println!("{}", serde_json::to_string_pretty(&s).unwrap());
}

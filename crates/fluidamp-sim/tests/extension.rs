//! A new valve and a new controller are each one file plus one registration
//! line. The test copies fluidamp-core and fluidamp-sim as they are to a
//! folder of the target directory, adds the laminar valve
//! (tests/extension/laminar.rs) and the constant-command controller
//! (tests/extension/constant.rs) as one file and one registry line each,
//! checks that nothing else in the copy differs, builds the example runner
//! there (a debug build, about a minute) and runs a scenario file that names
//! both.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const VALVE: &str = include_str!("extension/laminar.rs");
const CONTROLLER: &str = include_str!("extension/constant.rs");
const VALVE_FILE: &str = "crates/fluidamp-sim/src/plant/valve/laminar.rs";
const VALVE_REGISTRY: &str = "crates/fluidamp-sim/src/plant/valve/mod.rs";
const CONTROLLER_FILE: &str = "crates/fluidamp-sim/src/scenario/controllers/constant.rs";
const CONTROLLER_REGISTRY: &str = "crates/fluidamp-sim/src/scenario/controllers/mod.rs";

/// An open-loop push on the reference cylinder, nothing else said.
const SCENARIO: &str = r#"
name = "extension"
duration = 0.3
[plant.valve]
kind = "laminar"
[human]
kind = "force"
times = [0.0]
forces = [0.0]
[controller]
kind = "constant"
rate_hz = 1000.0
u = 0.1
"#;

/// Every file under `dir`, by path relative to `root`, with its bytes.
fn files(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(root, &p, out);
        } else {
            out.insert(p.strip_prefix(root).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
        }
    }
}

fn copy(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let dst = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy(&p, &dst);
        } else {
            std::fs::copy(&p, &dst).unwrap();
        }
    }
}

/// `line` inserted after the one line of `path` that is `after`.
fn insert_line(path: &Path, after: &str, line: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert_eq!(text.lines().filter(|l| *l == after).count(), 1, "{}: one line `{after}`", path.display());
    let new: Vec<&str> = text.lines().flat_map(|l| if l == after { vec![l, line] } else { vec![l] }).collect();
    std::fs::write(path, new.join("\n") + "\n").unwrap();
}

/// The lines of `new` that are not in `old`, `old` being `new` without them
/// (insertions only).
fn inserted(old: &[u8], new: &[u8]) -> Vec<String> {
    let (old, new) = (String::from_utf8_lossy(old), String::from_utf8_lossy(new));
    let (old, new): (Vec<&str>, Vec<&str>) = (old.lines().collect(), new.lines().collect());
    let (mut i, mut added) = (0, Vec::new());
    for l in &new {
        if i < old.len() && old[i] == *l {
            i += 1;
        } else {
            added.push(l.to_string());
        }
    }
    assert_eq!(i, old.len(), "lines were changed or removed, not only inserted");
    added
}

fn summary(runner: &Path, scenario: &Path, overrides: &[&str]) -> serde_json::Value {
    let out = Command::new(runner).arg(scenario).args(overrides).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_new_valve_and_a_new_controller_are_one_file_and_one_line_each() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let work = Path::new(env!("CARGO_TARGET_TMPDIR")).join("extension");
    let tree = work.join("tree");
    // The two crates as they are, in a workspace of their own.
    let _ = std::fs::remove_dir_all(&tree);
    for c in ["fluidamp-core", "fluidamp-sim"] {
        copy(&root.join("crates").join(c), &tree.join("crates").join(c));
    }
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let manifest: Vec<&str> = manifest.lines().filter(|l| !l.starts_with("default-members")).collect();
    let manifest = manifest.join("\n").replacen(
        manifest.iter().find(|l| l.starts_with("members")).unwrap(),
        r#"members = ["crates/fluidamp-core", "crates/fluidamp-sim"]"#,
        1,
    );
    std::fs::write(tree.join("Cargo.toml"), manifest).unwrap();
    std::fs::copy(root.join("Cargo.lock"), tree.join("Cargo.lock")).unwrap();
    let mut before = BTreeMap::new();
    files(&tree, &tree.join("crates"), &mut before);

    // The extension.
    std::fs::write(tree.join(VALVE_FILE), VALVE).unwrap();
    insert_line(&tree.join(VALVE_REGISTRY), r#"    four_way::FourWay = "four_way","#, r#"    laminar::Laminar = "laminar","#);
    std::fs::write(tree.join(CONTROLLER_FILE), CONTROLLER).unwrap();
    insert_line(&tree.join(CONTROLLER_REGISTRY), r#"    ForceTracking(force_tracking::ForceTrackingSpec) = "force_tracking","#, r#"    Constant(constant::ConstantSpec) = "constant","#);

    // What it touched: two new files, one line in each of two registries.
    let mut after = BTreeMap::new();
    files(&tree, &tree.join("crates"), &mut after);
    let new: Vec<_> = after.keys().filter(|k| !before.contains_key(*k)).cloned().collect();
    assert_eq!(new, [PathBuf::from(VALVE_FILE), PathBuf::from(CONTROLLER_FILE)]);
    let changed: Vec<_> = before.keys().filter(|k| after[*k] != before[*k]).cloned().collect();
    assert_eq!(changed, [PathBuf::from(VALVE_REGISTRY), PathBuf::from(CONTROLLER_REGISTRY)]);
    for k in &changed {
        assert_eq!(inserted(&before[k], &after[k]).len(), 1, "{}", k.display());
    }

    // It builds, and a scenario file names both.
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let target = work.join("target");
    let build = Command::new(cargo)
        .args(["build", "--offline", "-q", "-p", "fluidamp-sim", "--example", "run"])
        .current_dir(&tree)
        .env("CARGO_TARGET_DIR", &target)
        .output()
        .unwrap();
    assert!(build.status.success(), "{}", String::from_utf8_lossy(&build.stderr));
    let runner = target.join("debug/examples/run");
    let scenario = work.join("extension.toml");
    std::fs::write(&scenario, SCENARIO).unwrap();
    let s = summary(&runner, &scenario, &[]);
    assert_eq!(s["controller"], "constant", "{s}");
    assert!(s["diverged_at_s"].is_null(), "{s}");
    // u > 0 opens supply to the cap: the tool extends, by an amount that
    // depends on the valve (laminar lands pass less than turbulent ones
    // above half the supply drop, more below).
    let trace = work.join("trace.csv");
    let end = |kind: &str| {
        let out = Command::new(&runner).arg(&scenario).arg(format!("plant.valve.kind={kind}")).env("TRACE", &trace).output().unwrap();
        assert!(out.status.success(), "{kind}: {}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(&trace).unwrap();
        let mut rows = text.lines();
        let col = rows.next().unwrap().split(',').position(|c| c.starts_with("x_p ")).expect("an x_p column");
        rows.last().unwrap().split(',').nth(col).unwrap().parse::<f64>().unwrap()
    };
    let (laminar, four_way) = (end("laminar"), end("four_way"));
    assert!(laminar > 1e-3 && four_way > 1e-3, "laminar {laminar} m, four_way {four_way} m");
    assert!((laminar / four_way - 1.0).abs() > 1e-3, "the kinds give the same motion: {laminar} m");
    // An unknown kind is named with the ones there are.
    let out = Command::new(&runner).arg(&scenario).arg("plant.valve.kind=spool").output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("`plant.valve.kind`: must be one of four_way, laminar, got \"spool\""), "{err}");
}

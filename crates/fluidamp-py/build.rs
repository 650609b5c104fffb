//! Builds the FMU binary (crates/fluidamp-fmu as a cdylib), unless
//! FLUIDAMP_FMU_LIB names one already built, so that the
//! Python extension can carry it: `fluidamp export-fmu` writes it into
//! every FMU. A separate cargo run with its own target folder (under
//! OUT_DIR), so it never waits on the outer build's lock; release profile
//! whatever the outer one, since the FMU runs simulations.

use std::env;
use std::path::PathBuf;
use std::process::Command;

fn main() {
    // A binary built beforehand (the Makefile's `fmu-lib`) saves the
    // nested build below.
    println!("cargo:rerun-if-env-changed=FLUIDAMP_FMU_LIB");
    if let Ok(lib) = env::var("FLUIDAMP_FMU_LIB") {
        assert!(PathBuf::from(&lib).is_file(), "FLUIDAMP_FMU_LIB={lib}: no such file");
        println!("cargo:rerun-if-changed={lib}");
        println!("cargo:rustc-env=FLUIDAMP_FMU_BINARY={lib}");
        return;
    }
    let manifest_dir = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let fmu_manifest = manifest_dir.join("../fluidamp-fmu/Cargo.toml");
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    let target_dir = out.join("fmu-target");
    for dir in ["../fluidamp-fmu/src", "../fluidamp-sim/src", "../fluidamp-core/src"] {
        println!("cargo:rerun-if-changed={}", manifest_dir.join(dir).display());
    }
    println!("cargo:rerun-if-changed={}", fmu_manifest.display());
    let cargo = env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(["build", "--release", "--quiet", "--lib", "--manifest-path"]).arg(&fmu_manifest).arg("--target-dir").arg(&target_dir);
    // The outer build's settings are for the extension module (and its
    // target folder); the FMU binary is a plain cdylib.
    for var in ["CARGO_TARGET_DIR", "CARGO_BUILD_TARGET", "RUSTFLAGS", "CARGO_ENCODED_RUSTFLAGS", "CARGO_MAKEFLAGS", "CARGO_PRIMARY_PACKAGE", "PYO3_CONFIG_FILE"] {
        cmd.env_remove(var);
    }
    let status = cmd.status().expect("running cargo for the FMU binary");
    assert!(status.success(), "building crates/fluidamp-fmu failed");
    let name = if cfg!(target_os = "windows") {
        "fluidamp_fmu.dll"
    } else if cfg!(target_os = "macos") {
        "libfluidamp_fmu.dylib"
    } else {
        "libfluidamp_fmu.so"
    };
    let lib = target_dir.join("release").join(name);
    assert!(lib.exists(), "{} was not built", lib.display());
    println!("cargo:rustc-env=FLUIDAMP_FMU_BINARY={}", lib.display());
}

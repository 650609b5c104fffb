//! Generates the C header from the crate's `extern "C"` items with cbindgen.
//! The header is written to OUT_DIR; a test compares it with the committed
//! include/fluidamp.h (drift check). `FLUIDAMP_WRITE_HEADER=1` rewrites the
//! committed one instead (`make header`).
use std::path::PathBuf;

fn main() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=cbindgen.toml");
    println!("cargo:rerun-if-env-changed=FLUIDAMP_WRITE_HEADER");
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new().with_crate(&dir).with_config(config).generate().expect("cbindgen could not generate the header");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("fluidamp.h");
    bindings.write_to_file(&out);
    if std::env::var("FLUIDAMP_WRITE_HEADER").as_deref() == Ok("1") {
        bindings.write_to_file(dir.join("include/fluidamp.h"));
    }
}

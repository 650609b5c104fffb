"""Builds the workbench's WebAssembly (crates/fluidamp-wasm: fluidamp-core
and the truth plants of fluidamp-sim) into python/fluidamp/workbench/pkg/:
the .wasm, its JS glue from wasm-bindgen, and SOURCE_SHA256, the hash of
the Rust sources it was built from (tests/test_workbench.py checks that the
committed build is the sources', so CI need not build it).

    python3 scripts/build_wasm.py          # build (make wasm)
    python3 scripts/build_wasm.py --check  # exit 1 if pkg/ is older than the sources

Needs the wasm32-unknown-unknown target (rustup target add
wasm32-unknown-unknown) and the wasm-bindgen CLI of the version the crate
pins (cargo install wasm-bindgen-cli --version <that version>).
"""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "python" / "fluidamp" / "workbench" / "pkg"
HASH_FILE = PKG / "SOURCE_SHA256"
# What the .wasm is built from: the three crates' manifests and sources, the
# workspace manifest (profile, shared dependencies) and the default scenario.
SOURCES = ["Cargo.toml", "scenarios/hydraulic_free_load.toml"] + [f"crates/{c}/{p}" for c in ("fluidamp-core", "fluidamp-sim", "fluidamp-wasm") for p in ("Cargo.toml", "src")]


def source_hash(root: Path = ROOT) -> str:
    """sha256 over the sources' relative paths and contents, in path order."""
    files = []
    for s in SOURCES:
        p = root / s
        files += sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
    h = hashlib.sha256()
    for f in sorted(files, key=lambda f: f.relative_to(root).as_posix()):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def pinned_bindgen() -> str:
    text = (ROOT / "crates" / "fluidamp-wasm" / "Cargo.toml").read_text()
    return re.search(r'^wasm-bindgen = "=([0-9.]+)"', text, re.M).group(1)


def build() -> None:
    want = pinned_bindgen()
    exe = shutil.which("wasm-bindgen")
    if exe is None:
        sys.exit(f"error: wasm-bindgen not found; install it with `cargo install wasm-bindgen-cli --version {want}`")
    have = subprocess.run([exe, "--version"], capture_output=True, text=True).stdout.split()[-1]
    if have != want:
        sys.exit(f"error: wasm-bindgen {have} found, the crate pins {want}; `cargo install wasm-bindgen-cli --version {want}`")
    subprocess.run(["cargo", "build", "--profile", "wasm", "-q", "-p", "fluidamp-wasm", "--target", "wasm32-unknown-unknown"], cwd=ROOT, check=True)
    target = ROOT / "target"
    wasm = target / "wasm32-unknown-unknown" / "wasm" / "fluidamp_wasm.wasm"
    if PKG.exists():
        shutil.rmtree(PKG)
    subprocess.run([exe, "--target", "web", "--no-typescript", "--remove-name-section", "--remove-producers-section", "--out-dir", str(PKG), str(wasm)], check=True)
    HASH_FILE.write_text(source_hash() + "\n")
    size = (PKG / "fluidamp_wasm_bg.wasm").stat().st_size
    print(f"{PKG.relative_to(ROOT)}: fluidamp_wasm_bg.wasm {size / 1e6:.2f} MB, sources {HASH_FILE.read_text().strip()[:12]}")


def main(argv: list[str]) -> int:
    if "--check" in argv:
        have = HASH_FILE.read_text().strip() if HASH_FILE.is_file() else "(none)"
        if have != source_hash():
            print(f"{PKG.relative_to(ROOT)} was built from other sources than these: run `make wasm`", file=sys.stderr)
            return 1
        return 0
    build()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

//! fluidamp-sim's integration tests, one file per subject, built as one
//! test binary (one link of the simulator instead of one per file). The
//! tests that need a process of their own stay apart: `no_alloc.rs` (its
//! counting global allocator), `interrupt.rs` (the process-wide Ctrl-C
//! flag) and `extension.rs` (builds a copy of the crates).
//! `cargo test -p fluidamp-sim --test sim events::` runs one subject.

mod common;

mod arm;
mod events;
mod faults;
mod fidelity;
mod physics;
mod pneumatic;
mod stream;

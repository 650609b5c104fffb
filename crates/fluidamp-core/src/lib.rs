//! fluidamp-core: models and controllers for fluid-powered human power
//! amplifiers that a hard real-time target can run.
//!
//! `#![no_std]`, no `alloc`: every function here is plain arithmetic on
//! small `Copy` structs, so a controller update never allocates, never
//! panics on bad numbers and always returns a command.
//!
//! Names follow the paper (Li & Durbha, "Passive control of fluid powered
//! human power amplifiers"): `x_p`, `v_p` plant, `x_v`, `v_v` virtual mass,
//! `x_i` ideal kinematic actuator, `delta` fluid-spring compression, `f_h`,
//! `f_env`, `f_a`, `f_d`, `rho`, `m_p`, `m_v`, `m_l`, `m_e`, `v_l`, `v_e`.
//! All quantities are SI (m, s, N, Pa, kg).
#![no_std]
#![forbid(unsafe_code)]

pub mod actuator;
pub mod arm;
pub mod config;
pub mod control;
pub mod decomposition;
pub mod energy;
pub mod error;
pub mod estimator;
pub mod hydraulic;
pub mod linalg;
pub mod motor;
pub mod pneumatic;
pub mod valve;

pub use error::ParamError;

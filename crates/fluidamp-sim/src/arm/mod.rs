//! The paper's 2-DOF hydraulic rig: a polar arm with a pitch
//! cylinder acting through its linkage and a reach motor driving a rack,
//! simulated under any n-DOF controller with the sampled-data discipline
//! and the energy ledger of the 1-DOF runner.
//!
//! - [`rig`]: truth mechanics (M(q), C, g from fluidamp-core's `PolarArm`,
//!   payload, joint friction and stops, task-space walls), operator,
//!   sensors;
//! - [`runner`]: integer ticks, ZOH, loop delay, ledger in the ODE state;
//! - [`ledger`]: the n-DOF supply rate and storage;
//! - [`trace`]: named columns with units;
//! - [`scenario`]: the TOML schema (`[arm]` table) and [`run_arm_scenario`].

pub mod ledger;
pub mod rig;
pub mod runner;
pub mod scenario;
pub mod trace;

pub use ledger::ArmLedger;
pub use rig::{ArmEval, ArmRig, ArmSensors, TaskWall, MAX_TASK_WALLS};
pub use runner::{ledger_rates, plant_rates, run_arm, storage, ArmMetrics, ArmRunConfig, ArmRunResult, ArmState, AxisMetrics, ARM_NX};
pub use scenario::{is_arm_scenario, run_arm_scenario, run_arm_scenario_json, ArmScenario, ArmSummary, Columns};
pub use trace::ArmTrace;

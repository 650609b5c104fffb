//! The paper's 2-DOF hydraulic rig: a polar arm with a pitch cylinder
//! acting through its linkage and a reach motor driving a rack. Its truth
//! mechanics are rig/polar.rs; it runs on the one runner (runner.rs) under
//! any n-DOF controller. This module holds its scenario schema
//! ([`scenario`]: the `[arm]` table) and [`run_arm_scenario`].

pub mod scenario;

pub use crate::rig::polar::{ArmEval, ARM_NX};
pub use crate::rig::{ArmRig, ArmSensors, TaskWall, MAX_TASK_WALLS};
pub use scenario::{is_arm_scenario, run_arm_scenario, run_arm_scenario_json, ArmScenario, Columns};

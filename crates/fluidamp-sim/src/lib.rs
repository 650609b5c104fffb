//! fluidamp-sim: truth plants, operators, sensors, the sampled-data runner,
//! the energy ledger and scenario files.

pub mod arm;
pub mod controller;
pub mod events;
pub mod faults;
pub mod human;
pub mod integrate;
pub mod interrupt;
pub mod ledger;
pub mod mechanics;
pub mod openloop;
pub mod plant;
pub mod reference;
pub mod rig;
pub mod runner;
pub mod scenario;
pub mod sensors;
pub mod stability;
pub mod summary;
pub mod trace;
pub mod workbench;

pub use scenario::{Scenario, ScenarioError, ScenarioText};

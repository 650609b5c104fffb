//! The pneumatic plant's scenario tables, `[plant.pneumatic]` and
//! `[plant.pneumatic.valve]`, their validation, and the plant and model
//! they build. Pressures here are absolute (the paper's "5.7 bar gauge"
//! supply is 6.713e5 Pa abs). Defaults: the paper's 1-DOF rig as
//! docs/reference_rig.md describes it, a 32/12 mm cylinder of 0.2 m stroke and a Festo MPYE-5-1/8
//! class 5/3 proportional valve.

use super::{PlantKind, PlantSpec, Scenario, ScenarioError, Validator};
use crate::plant::pneumatic::Thermal;
use crate::plant::valve::Spool;
use crate::plant::{IdealPneumaticPlant, PneumaticPlant};
use crate::sensors::PressureForce;
use fluidamp_core::pneumatic::{Iso6358, PneumaticModel, R_AIR};
use serde::{Deserialize, Serialize};

/// Cylinder and air of a pneumatic plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PneumaticSpec {
    /// Cap-side area A1 [m²] (32 mm bore).
    pub a1: f64,
    /// Rod-side annulus A2 [m²] (12 mm rod).
    pub a2: f64,
    /// Effective chamber lengths at x = 0 [m]: half the stroke plus the
    /// dead volume (end cap, ports, tubing to the valve) over the area.
    pub l10: f64,
    pub l20: f64,
    /// Usable stroke, centred on x = 0 [m].
    pub stroke: f64,
    /// Supply, atmosphere and wall temperature [K]; the controller's isothermal T.
    pub temperature: f64,
    /// Atmospheric pressure [Pa abs].
    pub p_atm: f64,
    /// Chamber thermodynamics: "polytropic" (exponent `n`) or "energy"
    /// (energy equation with wall heat transfer `heat_transfer`).
    pub thermal: ThermalSpec,
    /// Polytropic exponent n [-], 1 (isothermal) to 1.4 (isentropic).
    pub n: f64,
    /// Wall heat-transfer coefficient h [W/(m²·K)] of the energy equation (0: adiabatic).
    pub heat_transfer: f64,
    /// Rod-chamber pressure at rest at t = 0 [Pa abs]; the cap pressure follows from F_a(0).
    pub p2_init: f64,
    pub valve: PneumaticValveSpec,
}

/// Chamber thermodynamics of the truth plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThermalSpec {
    Polytropic,
    Energy,
}

impl Default for PneumaticSpec {
    fn default() -> Self {
        let a1 = core::f64::consts::PI * 0.016 * 0.016;
        Self {
            a1,
            a2: a1 - core::f64::consts::PI * 0.006 * 0.006,
            // ≈ 9 cm³ of dead volume a side (end cap, port, 0.3 m of 4 mm tube).
            l10: 0.111,
            l20: 0.113,
            stroke: 0.2,
            temperature: 293.15,
            p_atm: 101_325.0,
            thermal: ThermalSpec::Energy,
            n: 1.0,
            heat_transfer: 30.0,
            p2_init: 4.0e5,
            valve: PneumaticValveSpec::default(),
        }
    }
}

/// 5/3 proportional valve and supply.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PneumaticValveSpec {
    /// ISO 6358 sonic conductance of one metering edge at full opening [m³/(s·Pa)].
    pub c: f64,
    /// ISO 6358 critical pressure ratio [-].
    pub b: f64,
    /// Pressure ratio above which the edge flow is taken laminar [-].
    pub laminar_ratio: f64,
    /// Supply pressure [Pa abs].
    pub p_s: f64,
    /// Sonic conductance of every edge at the spool centre [m³/(s·Pa)] (0: none).
    pub leakage: f64,
    /// Spool natural frequency [Hz]; 0 for an ideal spool.
    pub spool_bandwidth_hz: f64,
    /// Spool damping ratio [-].
    pub spool_damping: f64,
}

impl Default for PneumaticValveSpec {
    fn default() -> Self {
        Self { c: 2.7e-8, b: 0.3, laminar_ratio: 0.999, p_s: 5.7e5 + 101_325.0, leakage: 0.0, spool_bandwidth_hz: 100.0, spool_damping: 0.7 }
    }
}

impl PlantKind {
    /// A pneumatic plant (truth or model-consistent).
    pub fn is_pneumatic(self) -> bool {
        matches!(self, PlantKind::Pneumatic | PlantKind::PneumaticIdeal)
    }
}

impl PlantSpec {
    /// Usable stroke of the plant's cylinder [m].
    pub fn stroke(&self) -> f64 {
        if self.kind.is_pneumatic() {
            self.pneumatic.stroke
        } else {
            self.cylinder.stroke
        }
    }
}

/// Checks `[plant.pneumatic]`, and that a plant uses only its own tables.
pub(super) fn validate(p: &PlantSpec, v: &mut Validator<'_>) -> Result<(), ScenarioError> {
    let d = PlantSpec::default();
    if p.kind.is_pneumatic() {
        for (key, unused) in [("plant.cylinder", p.cylinder != d.cylinder), ("plant.fluid", p.fluid != d.fluid), ("plant.valve", p.valve != d.valve)] {
            if unused {
                return v.err(key, "is a hydraulic table; a pneumatic plant takes its cylinder, air and valve from plant.pneumatic");
            }
        }
    } else if p.pneumatic != d.pneumatic {
        return v.err("plant.pneumatic", "is used only with plant.kind = \"pneumatic\" or \"pneumatic_ideal\"");
    }
    let n = &p.pneumatic;
    v.pos("plant.pneumatic.a1", n.a1)?;
    v.pos("plant.pneumatic.a2", n.a2)?;
    v.pos("plant.pneumatic.l10", n.l10)?;
    v.pos("plant.pneumatic.l20", n.l20)?;
    v.pos("plant.pneumatic.stroke", n.stroke)?;
    if n.stroke / 2.0 >= n.l10.min(n.l20) {
        return v.err("plant.pneumatic.stroke", "half the stroke must be shorter than l10 and l20 (the chambers would vanish)");
    }
    v.pos("plant.pneumatic.temperature", n.temperature)?;
    v.pos("plant.pneumatic.p_atm", n.p_atm)?;
    v.range("plant.pneumatic.n", n.n, 1.0, 1.4)?;
    v.nonneg("plant.pneumatic.heat_transfer", n.heat_transfer)?;
    let c = &n.valve;
    v.pos("plant.pneumatic.valve.c", c.c)?;
    v.range("plant.pneumatic.valve.b", c.b, 0.0, 0.99)?;
    if !(c.laminar_ratio > c.b && c.laminar_ratio < 1.0) {
        return v.err("plant.pneumatic.valve.laminar_ratio", "must lie between plant.pneumatic.valve.b and 1");
    }
    v.pos("plant.pneumatic.valve.p_s", c.p_s)?;
    if c.p_s <= n.p_atm {
        return v.err("plant.pneumatic.valve.p_s", "must be above plant.pneumatic.p_atm (pressures are absolute)");
    }
    v.nonneg("plant.pneumatic.valve.leakage", c.leakage)?;
    v.nonneg("plant.pneumatic.valve.spool_bandwidth_hz", c.spool_bandwidth_hz)?;
    v.pos("plant.pneumatic.valve.spool_damping", c.spool_damping)?;
    v.range("plant.pneumatic.p2_init", n.p2_init, n.p_atm, c.p_s)?;
    Ok(())
}

impl Scenario {
    /// The controller's isothermal model of the pneumatic actuator.
    pub(crate) fn pneumatic_model(&self) -> PneumaticModel {
        let n = &self.plant.pneumatic;
        let valve = Iso6358::new(n.valve.c, n.valve.b, n.valve.laminar_ratio).expect("validated");
        PneumaticModel::new(n.a1, n.a2, n.l10, n.l20, n.temperature, n.p_atm, n.valve.p_s, valve).expect("validated")
    }

    /// Chamber pressures at rest with no actuator force (p2 = `p2_init`) [Pa, absolute].
    pub(super) fn pneumatic_initial_pressures(&self) -> (f64, f64) {
        let n = &self.plant.pneumatic;
        let p2 = n.p2_init;
        ((n.p_atm * (n.a1 - n.a2) + p2 * n.a2) / n.a1, p2)
    }

    /// The pneumatic truth plant.
    pub(crate) fn pneumatic_plant(&self) -> PneumaticPlant {
        let n = &self.plant.pneumatic;
        PneumaticPlant {
            a1: n.a1,
            a2: n.a2,
            l10: n.l10,
            l20: n.l20,
            r_gas: R_AIR,
            kappa: 1.4,
            t_supply: n.temperature,
            p_atm: n.p_atm,
            p_s: n.valve.p_s,
            valve: Iso6358::new(n.valve.c, n.valve.b, n.valve.laminar_ratio).expect("validated"),
            leakage: n.valve.leakage,
            spool: Spool::from_hz(n.valve.spool_bandwidth_hz, n.valve.spool_damping),
            thermal: match n.thermal {
                ThermalSpec::Polytropic => Thermal::Polytropic { n: n.n },
                ThermalSpec::Energy => Thermal::Energy { heat_transfer: n.heat_transfer },
            },
            p2_init: n.p2_init,
        }
    }

    /// The model-consistent pneumatic plant.
    pub(crate) fn pneumatic_ideal_plant(&self) -> IdealPneumaticPlant {
        IdealPneumaticPlant { model: self.pneumatic_model(), p2_init: self.plant.pneumatic.p2_init }
    }

    /// F_a from the chamber pressure transducers (eq. 11), as on the paper's rig.
    pub(crate) fn pressure_force(&self) -> PressureForce {
        let n = &self.plant.pneumatic;
        PressureForce { a1: n.a1, a2: n.a2, p_atm: n.p_atm }
    }
}

//! Controller settings as a user writes them: the `[controller]` table of a
//! scenario, the C ABI's configuration and the Python API all deserialise
//! into these types (serde behind the `serde` feature) and build the
//! runtime parameters through them, so each setting is defined and
//! validated once, here. SI units; a rejected value names its key as the
//! scenario spells it, relative to `[controller]` (e.g. `m_v`,
//! `valve_model.plan_periods`).

use crate::actuator::ActuatorModel;
use crate::control::coordination::{CoordinationParams, Discretisation};
use crate::arm::Mechanism;
use crate::control::coordination_nd::{AxisGains, CoordinationNParams};
use crate::control::force_tracking::ForceTrackingParams;
use crate::error::{in_range, positive, ParamError};
use crate::estimator::ObserverParams;
use crate::valve::{SpoolModel, ValveModel, MAX_DELAY_PERIODS, MAX_PLAN};

#[cfg(feature = "serde")]
use serde::{Deserialize, Serialize};

/// Virtual-mass discretisation, as written in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize), serde(rename_all = "snake_case"))]
pub enum DiscretisationKind {
    #[default]
    Implicit,
    Explicit,
}

impl From<DiscretisationKind> for Discretisation {
    fn from(k: DiscretisationKind) -> Self {
        match k {
            DiscretisationKind::Implicit => Discretisation::Implicit,
            DiscretisationKind::Explicit => Discretisation::Explicit,
        }
    }
}

/// What the rig itself says about its valve and loop: the defaults of a
/// [`ValveModelConfig`] that leaves a value out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigValve {
    /// Spool bandwidth [Hz] (0 = ideal) and damping [-] of the rig's valve.
    pub spool_bandwidth_hz: f64,
    pub spool_damping: f64,
    /// The rig's sampling-to-valve delay [s].
    pub loop_delay: f64,
}

/// The controller's model of its valve (docs/theory.md §4): a datasheet
/// spool and the known loop delay. Left out, each value is the rig's own.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize), serde(deny_unknown_fields, default))]
pub struct ValveModelConfig {
    /// Spool bandwidth [Hz]; 0 = an ideal spool.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub spool_bandwidth_hz: Option<f64>,
    /// Spool damping ratio [-].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub spool_damping: Option<f64>,
    /// Sampling-to-valve delay [s].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub loop_delay: Option<f64>,
    /// Periods after the delay in which the plan puts the spool at rest at
    /// its target [-]; left out: the fewest that settle the spool.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub plan_periods: Option<usize>,
    /// Periods after the delay over which the delivered force is predicted
    /// [-]; left out: the plan's length.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub horizon_periods: Option<usize>,
}

impl ValveModelConfig {
    /// The valve model at period `ts` [s], values left out taken from `rig`.
    pub fn build(&self, rig: &RigValve, ts: f64) -> Result<ValveModel, ParamError> {
        let hz = self.spool_bandwidth_hz.unwrap_or(rig.spool_bandwidth_hz);
        let zeta = self.spool_damping.unwrap_or(rig.spool_damping);
        let delay = self.loop_delay.unwrap_or(rig.loop_delay);
        in_range("valve_model.spool_bandwidth_hz", hz, 0.0, 1e5, "0 (ideal) or a bandwidth up to 1e5 Hz")?;
        if hz > 0.0 {
            in_range("valve_model.spool_damping", zeta, 0.05, 5.0, "in [0.05, 5]")?;
        }
        in_range("valve_model.loop_delay", delay, 0.0, (MAX_DELAY_PERIODS - 2) as f64 * ts, "in [0, 30 controller periods]")?;
        let spool = if hz == 0.0 { SpoolModel::Ideal } else { SpoolModel::SecondOrder { omega: 2.0 * core::f64::consts::PI * hz, zeta } };
        let horizon = |n: usize| match self.horizon_periods {
            Some(h) => delay + h as f64 * ts,
            None => delay + n as f64 * ts,
        };
        if let Some(h) = self.horizon_periods {
            if h == 0 || h > 4 * MAX_DELAY_PERIODS {
                return Err(ParamError { field: "valve_model.horizon_periods", requirement: "in 1 ..= 128", value: h as f64 });
            }
        }
        match self.plan_periods {
            Some(n) => {
                if n == 0 || n > MAX_PLAN {
                    return Err(ParamError { field: "valve_model.plan_periods", requirement: "in 1 ..= 32", value: n as f64 });
                }
                ValveModel::new(spool, delay, ts, n, horizon(n)).map_err(|e| ParamError { field: "valve_model.plan_periods", ..e })
            }
            None => {
                let n0 = default_plan_periods(&spool, ts);
                (n0..=MAX_PLAN).find_map(|n| ValveModel::new(spool, delay, ts, n, horizon(n)).ok().filter(|v| v.overdrive() <= MAX_OVERDRIVE)).ok_or(ParamError {
                    field: "valve_model.spool_bandwidth_hz",
                    requirement: "a spool the plan can settle within 32 controller periods",
                    value: hz,
                })
            }
        }
    }
}

/// Largest first command per unit of target opening a default plan may
/// ask of the valve [-]: the plan is lengthened until it asks less.
pub const MAX_OVERDRIVE: f64 = 30.0;

/// The default plan length: one period for an ideal spool, a lag, or a
/// spool that settles well within a period (ω T ≥ 10); otherwise two, the fewest
/// that put a second-order spool at rest at its target (one period can set
/// its opening but not its rate: the replanned loop rings at the Nyquist
/// frequency).
pub fn default_plan_periods(spool: &SpoolModel, ts: f64) -> usize {
    match *spool {
        SpoolModel::SecondOrder { omega, .. } if omega * ts < 10.0 => 2,
        _ => 1,
    }
}

/// Per-actuator settings of a coordination controller (one axis of an arm,
/// or the only one).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize), serde(deny_unknown_fields, default))]
pub struct AxisConfig {
    /// Coordination damper b of F_a* = F_d − b v_E − k_E E [N·s/m].
    pub b: f64,
    /// Coordination stiffness k_E of F_a* [N/m] (E = x_p − x_v).
    pub k_e: f64,
    /// Force-loop rate k_f of the backstepping step [1/s].
    pub k_f: f64,
    /// Share λ of the measured velocity in the feed-forward [-].
    pub lambda: f64,
    /// Share w of the estimated acceleration in the horizon's prediction [-].
    pub accel_weight: f64,
    /// Velocity-observer bandwidth [rad/s].
    pub observer_bandwidth: f64,
    /// Share of the measured forces the observer takes as known acceleration [-].
    pub observer_force_weight: f64,
    /// Command sent on a bad sample [-].
    pub u_safe: f64,
    /// Bandwidth of the desired force's rate in the horizon's prediction [Hz] (0 = held).
    pub force_rate_hz: f64,
    /// The controller's model of this actuator's valve.
    pub valve_model: ValveModelConfig,
}

impl Default for AxisConfig {
    fn default() -> Self {
        Self { b: 0.0, k_e: 0.0, k_f: 50.0, lambda: 0.0, accel_weight: 0.0, observer_bandwidth: 2000.0, observer_force_weight: 0.0, u_safe: 0.0, force_rate_hz: 0.0, valve_model: ValveModelConfig::default() }
    }
}

impl AxisConfig {
    /// The shape-law and observer gains, validated.
    pub fn gains(&self) -> Result<AxisGains, ParamError> {
        AxisGains {
            b: self.b,
            k_e: self.k_e,
            k_f: self.k_f,
            lambda: self.lambda,
            observer_bandwidth: self.observer_bandwidth,
            force_weight: self.observer_force_weight,
            accel_weight: self.accel_weight,
            u_safe: self.u_safe,
            force_rate_hz: self.force_rate_hz,
        }
        .validated()
    }
}

/// The 1-DOF coordination controller (`kind = "coordination"`): the shared
/// settings and the one axis' gains in one flat table.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize), serde(deny_unknown_fields, default))]
pub struct CoordinationConfig {
    /// Controller rate [Hz].
    pub rate_hz: f64,
    /// Amplification ρ [-].
    pub rho: f64,
    /// Virtual inertia M_v [kg].
    pub m_v: f64,
    /// Virtual damper to ground [N·s/m].
    pub c_v: f64,
    /// Virtual-mass discretisation.
    pub discretisation: DiscretisationKind,
    /// Passivity controller: damping [N·s/m] (0 = off) and credit [J].
    pub po_damping: f64,
    pub po_energy: f64,
    pub b: f64,
    pub k_e: f64,
    pub k_f: f64,
    pub lambda: f64,
    pub accel_weight: f64,
    pub observer_bandwidth: f64,
    pub observer_force_weight: f64,
    pub u_safe: f64,
    pub force_rate_hz: f64,
    /// Crossover of the encoder / fluid-spring position fusion [Hz] (0 = encoder only).
    pub observer_spring_fusion_hz: f64,
    /// Virtual end stops on x_v [m] (absent: none on that side).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub x_v_min: Option<f64>,
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub x_v_max: Option<f64>,
    /// Time constant of the approach to a virtual end stop [s] (0 = one period).
    pub x_v_stop_tau: f64,
    pub valve_model: ValveModelConfig,
}

impl Default for CoordinationConfig {
    fn default() -> Self {
        let a = AxisConfig::default();
        Self {
            rate_hz: 1000.0,
            rho: 3.0,
            m_v: 0.2,
            c_v: 0.0,
            discretisation: DiscretisationKind::Implicit,
            po_damping: 0.0,
            po_energy: 1.0,
            b: a.b,
            k_e: a.k_e,
            k_f: a.k_f,
            lambda: a.lambda,
            accel_weight: a.accel_weight,
            observer_bandwidth: a.observer_bandwidth,
            observer_force_weight: a.observer_force_weight,
            u_safe: a.u_safe,
            force_rate_hz: a.force_rate_hz,
            observer_spring_fusion_hz: 0.0,
            x_v_min: None,
            x_v_max: None,
            x_v_stop_tau: 0.0,
            valve_model: a.valve_model,
        }
    }
}

/// Checks of a controller rate (a period of at most 1 s, at least 1 µs).
pub fn check_rate(rate_hz: f64) -> Result<f64, ParamError> {
    in_range("rate_hz", rate_hz, 1.0, 1e6, "in [1, 1e6] Hz")?;
    Ok(1.0 / rate_hz)
}

impl CoordinationConfig {
    /// The axis part of the table.
    pub fn axis(&self) -> AxisConfig {
        AxisConfig {
            b: self.b,
            k_e: self.k_e,
            k_f: self.k_f,
            lambda: self.lambda,
            accel_weight: self.accel_weight,
            observer_bandwidth: self.observer_bandwidth,
            observer_force_weight: self.observer_force_weight,
            u_safe: self.u_safe,
            force_rate_hz: self.force_rate_hz,
            valve_model: self.valve_model,
        }
    }

    /// The runtime parameters for `actuator` at period `ts` [s] (the rig's
    /// whole number of plant steps nearest 1/`rate_hz`), with the observer's
    /// nominal inertia `m_p` [kg] and the rig's valve for the defaults.
    pub fn build<A: ActuatorModel>(&self, actuator: A, m_p: f64, rig: &RigValve, ts: f64) -> Result<CoordinationParams<A>, ParamError> {
        check_rate(self.rate_hz)?;
        in_range("m_v", self.m_v, 1e-6, 1e6, "in [1e-6, 1e6] kg")?;
        let g = self.axis().gains()?;
        let obs = ObserverParams::new(positive("m_p", m_p)?, g.observer_bandwidth)?.with_force_weight(g.force_weight)?;
        CoordinationParams::new(actuator, self.rho, self.m_v, g.b, g.k_f, g.lambda, obs, ts, self.discretisation.into())?
            .with_virtual_damping(self.c_v)?
            .with_passivity_controller(self.po_damping, self.po_energy)?
            .with_accel_weight(g.accel_weight)?
            .with_coordination_stiffness(g.k_e)?
            .with_u_safe(g.u_safe)?
            .with_force_rate(g.force_rate_hz)?
            .with_spring_fusion(self.observer_spring_fusion_hz)?
            .with_virtual_stops(self.x_v_min.unwrap_or(f64::NEG_INFINITY), self.x_v_max.unwrap_or(f64::INFINITY), self.x_v_stop_tau)?
            .with_valve(self.valve_model.build(rig, ts)?)
    }
}

/// The force-tracking baseline (`kind = "force_tracking"`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize), serde(deny_unknown_fields, default))]
pub struct ForceTrackingConfig {
    /// Controller rate [Hz].
    pub rate_hz: f64,
    /// Amplification ρ [-].
    pub rho: f64,
    /// Proportional force-loop rate k_p [1/s].
    pub k_p: f64,
    /// Integral gain k_i [1/s²].
    pub k_i: f64,
    /// Gain of the velocity positive feedback g_v [-].
    pub velocity_gain: f64,
    /// Velocity-observer bandwidth [rad/s].
    pub observer_bandwidth: f64,
    /// Share of measured forces the observer uses as known acceleration [-].
    pub observer_force_weight: f64,
    /// Lead on the velocity feed-forward [s].
    pub lead: f64,
    /// Low-pass on the lead's acceleration [rad/s] (0 = none).
    pub lead_bandwidth: f64,
    /// Command sent on a bad sample [-].
    pub u_safe: f64,
}

impl Default for ForceTrackingConfig {
    /// The tuning of docs/theory.md §6 for the reference rig at 1 kHz.
    fn default() -> Self {
        Self { rate_hz: 1000.0, rho: 3.0, k_p: 300.0, k_i: 1.0e5, velocity_gain: 1.0, observer_bandwidth: 2000.0, observer_force_weight: 1.0, lead: 1.0e-3, lead_bandwidth: 0.0, u_safe: 0.0 }
    }
}

impl ForceTrackingConfig {
    /// The runtime parameters for `actuator` at period `ts` [s], observer inertia `m_p` [kg].
    pub fn build<A: ActuatorModel>(&self, actuator: A, m_p: f64, ts: f64) -> Result<ForceTrackingParams<A>, ParamError> {
        check_rate(self.rate_hz)?;
        in_range("lead", self.lead, 0.0, 0.1, "in [0, 0.1] s")?;
        let obs = ObserverParams::new(positive("m_p", m_p)?, self.observer_bandwidth)?.with_force_weight(self.observer_force_weight)?;
        ForceTrackingParams::new(actuator, self.rho, self.k_p, self.k_i, self.velocity_gain, obs, ts)?.with_lead(self.lead, self.lead_bandwidth)?.with_safe_command(self.u_safe)
    }
}

/// The n-DOF coordination controller's parameters from its shared settings
/// and one [`AxisConfig`] per actuator (each with its rig's valve for the
/// defaults), at period `ts` [s].
#[allow(clippy::too_many_arguments)]
pub fn coordination_n<M: Mechanism<N>, A: ActuatorModel + Copy, const N: usize>(
    mechanism: M,
    actuators: [A; N],
    rho: f64,
    m_v: [[f64; N]; N],
    c_v: [f64; N],
    axes: [&AxisConfig; N],
    rigs: [RigValve; N],
    ts: f64,
    implicit: bool,
    po_damping: f64,
    po_energy: f64,
    spring_fusion_hz: f64,
    stops: &JointStops<N>,
) -> Result<CoordinationNParams<M, A, N>, ParamError> {
    let mut gains = [AxisGains { b: 0.0, k_e: 0.0, k_f: 0.0, lambda: 0.0, observer_bandwidth: 1.0, force_weight: 0.0, accel_weight: 0.0, u_safe: 0.0, force_rate_hz: 0.0 }; N];
    let mut valves = [ValveModel::new(SpoolModel::Ideal, 0.0, ts, 1, 0.0)?; N];
    for i in 0..N {
        gains[i] = axes[i].gains()?;
        valves[i] = axes[i].valve_model.build(&rigs[i], ts)?;
    }
    CoordinationNParams::new(mechanism, actuators, rho, m_v, c_v, gains, ts, implicit)?
        .with_valves(valves)?
        .with_passivity_controller(po_damping, po_energy)?
        .with_spring_fusion(spring_fusion_hz)?
        .with_virtual_stops(stops.q_v_min.unwrap_or([f64::NEG_INFINITY; N]), stops.q_v_max.unwrap_or([f64::INFINITY; N]), stops.q_v_stop_tau)
}

/// The virtual end stops of an n-DOF controller, joint space (docs/theory.md §8).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointStops<const N: usize> {
    /// Lower and upper stop of each joint's virtual position [rad or m] (none: no stops).
    pub q_v_min: Option<[f64; N]>,
    pub q_v_max: Option<[f64; N]>,
    /// Time constant of the approach to a stop [s].
    pub q_v_stop_tau: f64,
}

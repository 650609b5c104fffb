//! summary.json: the figures of one run, each with a fixed meaning.

use crate::runner::RunResult;
use crate::stability::{classify, Rules, Stability, Verdict};
use crate::scenario::{ControllerSpec, Scenario};
use serde::Serialize;

/// One run's headline numbers. Every field is SI; see docs/scenarios.md.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub controller: String,
    pub plant: String,
    pub control_rate_hz: f64,
    pub rho: f64,
    pub m_v: f64,
    /// rms(F_a − ρF_h)/rms(ρF_h) over t ≥ metric_start (true forces).
    pub force_tracking_rms_ratio: f64,
    /// rms(F_a − ρF_h) [N].
    pub force_tracking_rms_error_n: f64,
    /// rms(x_p − x_v) with x_v(0) = x_p(0) [m].
    pub coordination_rms_m: f64,
    /// min_t ∫P_total [J].
    pub supply_energy_min_j: f64,
    /// W(0) [J].
    pub initial_storage_j: f64,
    /// Allowance of the verdict [J].
    pub passivity_tolerance_j: f64,
    /// min_t ∫P_total ≥ −W(0) − tol.
    pub passive: bool,
    /// No sustained oscillation or growth of the force error after
    /// metric_start (stability.rs: the sweeps' rule), and not diverged.
    pub stable: bool,
    /// stable / oscillating / unstable, and the figures of that verdict:
    /// the largest 0.1 s window's rms of the detrended force error [N], the
    /// amplitude that counts [N], the envelope's growth rate [1/s].
    pub stability: String,
    pub max_oscillation_n: f64,
    pub oscillation_threshold_n: f64,
    pub envelope_growth_per_s: f64,
    /// max|S − (W − W0 − D − E_disc)| / max(|S|, |W − W0|, |D|, |E_disc|).
    pub ledger_closure_rel_error: f64,
    /// Final D, E_disc, friction loss, ∫P_total [J].
    pub controller_energy_j: f64,
    pub discretisation_energy_j: f64,
    pub friction_energy_j: f64,
    pub supply_energy_final_j: f64,
    /// max|v_p − v_v| over t ≥ metric_start [m/s].
    pub max_abs_v_e_m_s: f64,
    /// Share of controller updates whose command was clipped.
    pub valve_saturation_fraction: f64,
    /// Share of controller updates that reported a fault.
    pub fault_fraction: f64,
    /// Time the state diverged [s], or null.
    pub diverged_at_s: Option<f64>,
    pub sim_time_s: f64,
    /// Integrator steps the run took (docs/numerics.md, merged steps).
    pub plant_steps: usize,
    pub wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub realtime_factor: f64,
}

impl Summary {
    pub fn new(sc: &Scenario, r: &RunResult) -> Self {
        let m = &r.metrics;
        let l = &r.ledger;
        let (controller, rho, m_v) = match &sc.controller {
            ControllerSpec::Coordination(c) => ("coordination", c.rho, c.m_v),
            ControllerSpec::ForceTracking(c) => ("force_tracking", c.rho, 0.0),
        };
        let rms = |sq: f64| if m.time > 0.0 { (sq / m.time).sqrt() } else { f64::NAN };
        let err = rms(m.err_sq);
        let reference = rms(m.ref_sq);
        let ticks = m.ctrl_ticks.max(1) as f64;
        let v = r.stability(sc.metric_start);
        Summary {
            scenario: sc.name.clone(),
            controller: controller.into(),
            plant: serde_json::to_value(sc.plant.kind).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default(),
            control_rate_hz: r.ctrl_rate_hz,
            rho,
            m_v,
            force_tracking_rms_ratio: err / reference,
            force_tracking_rms_error_n: err,
            coordination_rms_m: rms(m.coord_sq),
            supply_energy_min_j: l.supply.min_energy,
            initial_storage_j: l.w0,
            passivity_tolerance_j: l.tolerance(),
            passive: l.passive() && r.diverged_at.is_none(),
            stable: v.stability == Stability::Stable,
            stability: v.stability.as_str().into(),
            max_oscillation_n: v.osc_amplitude_n,
            oscillation_threshold_n: v.osc_threshold_n,
            envelope_growth_per_s: v.envelope_growth_per_s,
            ledger_closure_rel_error: l.closure_rel_error(),
            controller_energy_j: l.controller,
            discretisation_energy_j: l.discretisation,
            friction_energy_j: l.friction,
            supply_energy_final_j: l.supply.energy,
            max_abs_v_e_m_s: m.max_abs_v_e,
            valve_saturation_fraction: m.saturated_ticks as f64 / ticks,
            fault_fraction: m.fault_ticks as f64 / ticks,
            diverged_at_s: r.diverged_at,
            sim_time_s: r.sim_time_s,
            plant_steps: r.plant_steps,
            wall_time_s: r.wall_time_s,
            realtime_factor: r.sim_time_s / r.wall_time_s.max(1e-12),
        }
    }
}

impl RunResult {
    /// The run's stability verdict (stability.rs) from its trace, judged
    /// from `t_start` on.
    pub fn stability(&self, t_start: f64) -> Verdict {
        let tr = &self.trace;
        let err: Vec<f64> = tr.f_a.iter().zip(&tr.rho_f_h).map(|(a, b)| a - b).collect();
        let bits: Vec<u32> = tr.status.iter().map(|&x| x as u32).collect();
        classify(&tr.t, &err, &tr.rho_f_h, Some(&bits), self.diverged_at.is_some(), t_start, &Rules::default())
    }
}

//! summary.json: the figures of one run, each with a fixed meaning, the
//! same keys for every rig (docs/scenarios.md). Per-axis figures are under
//! `axes`; on a one-axis rig they are also the top-level headline ones.

use crate::rig::AxisInfo;
use crate::runner::RunResult;
use crate::stability::{classify, Rules, Stability, Verdict};
use serde::Serialize;

/// What a summary says about the rig besides the run: from the scenario.
#[derive(Debug, Clone)]
pub struct RigInfo<const N: usize> {
    pub scenario: String,
    pub controller: String,
    /// Plant kind of each axis (scenario spelling).
    pub plants: [String; N],
    /// Spool bandwidth of each axis' valve [Hz] (0: ideal spool).
    pub spool_bandwidth_hz: [f64; N],
    pub axes: [AxisInfo; N],
    /// Start of the judged span [s] (the scenario's metric_start).
    pub metric_start: f64,
}

/// Per-axis figures of a run (joint space).
#[derive(Debug, Clone, Serialize)]
pub struct AxisSummary {
    /// Axis name ("x" on a one-axis rig; "pitch", "reach").
    pub name: String,
    pub plant: String,
    /// Units of the axis' force (torque) and position.
    pub force_unit: String,
    pub position_unit: String,
    /// rms(τ_a,i − ρτ_h,i)/rms(ρτ_h,i) over t ≥ metric_start (true values).
    pub force_tracking_rms_ratio: f64,
    /// rms(τ_a,i − ρτ_h,i) and rms(ρτ_h,i) [N·m or N].
    pub force_tracking_rms_error: f64,
    pub reference_rms: f64,
    /// rms(q_i − q_v,i) [rad or m].
    pub coordination_rms: f64,
    /// max |q̇_i − q̇_v,i| [rad/s or m/s].
    pub max_abs_v_e: f64,
    pub spool_bandwidth_hz: f64,
    /// The axis' stability verdict (stability.rs) and its largest windowed
    /// oscillation of the force error [N or N·m].
    pub stability: String,
    pub max_oscillation: f64,
}

/// M_v: a number on one axis [kg], the joint-space matrix on several.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum VirtualInertia {
    Scalar(f64),
    Matrix(Vec<Vec<f64>>),
}

/// One run's headline numbers. Every field is SI; see docs/scenarios.md.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub controller: String,
    /// Plant kind (several axes: the axes' kinds joined by "+").
    pub plant: String,
    pub control_rate_hz: f64,
    pub rho: f64,
    pub m_v: VirtualInertia,
    /// rms(F_a − ρF_h)/rms(ρF_h) over t ≥ metric_start (true forces); on
    /// several axes the largest of the axes'.
    pub force_tracking_rms_ratio: f64,
    /// rms(F_a − ρF_h) [N] (one axis; NaN, null in JSON, on several: see `axes`).
    pub force_tracking_rms_error_n: f64,
    /// rms(x_p − x_v) with x_v(0) = x_p(0) [m] (one axis; NaN/null on several).
    pub coordination_rms_m: f64,
    /// min_t ∫P_total [J].
    pub supply_energy_min_j: f64,
    /// W(0) [J].
    pub initial_storage_j: f64,
    /// Allowance of the verdict [J].
    pub passivity_tolerance_j: f64,
    /// min_t ∫P_total ≥ −W(0) − tol, and no divergence.
    pub passive: bool,
    /// No sustained oscillation or growth of the force error after
    /// metric_start (stability.rs: the sweeps' rule), and not diverged.
    pub stable: bool,
    /// stable / oscillating / unstable (`not judged` when the tail after
    /// metric_start holds no window: `stable` is then false), and the
    /// figures of that verdict:
    /// the largest 0.1 s window's rms of the detrended force error [N], the
    /// amplitude that counts [N], the envelope's growth rate [1/s].
    pub stability: String,
    pub max_oscillation_n: f64,
    pub oscillation_threshold_n: f64,
    pub envelope_growth_per_s: f64,
    /// Wall impacts whose ring-down (the first `impact_s` = 0.1 s after
    /// the onset) the verdict left out, and the largest |F_a − ρF_h| in
    /// those rows [N] (0 without impacts).
    pub impacts: usize,
    pub impact_peak_error_n: f64,
    /// Time of the judged tail the verdict left out for faults (rows with a
    /// fault status bit) and the 0.1 s of recovery after each [s].
    pub fault_excused_s: f64,
    /// max|S − (W − W0 − D − E_disc)| / max(|S|, |W − W0|, |D|, |E_disc|).
    pub ledger_closure_rel_error: f64,
    /// Final D, E_disc, friction loss, ∫P_total [J].
    pub controller_energy_j: f64,
    pub discretisation_energy_j: f64,
    pub friction_energy_j: f64,
    pub supply_energy_final_j: f64,
    /// max|v_p − v_v| over t ≥ metric_start [m/s] (one axis; NaN/null on several).
    pub max_abs_v_e_m_s: f64,
    /// Share of controller updates whose command was clipped.
    pub valve_saturation_fraction: f64,
    /// Share of controller updates that reported a fault.
    pub fault_fraction: f64,
    /// Share of controller updates in which a virtual end stop held the
    /// virtual system (the tool is then held, not amplified: F_a ≠ ρF_h).
    pub virtual_stop_fraction: f64,
    /// Controller updates counted (t ≥ metric_start), of which clipped / faulted.
    pub ctrl_ticks: u64,
    pub saturated_ticks: u64,
    pub fault_ticks: u64,
    /// Time the state diverged [s], or null.
    pub diverged_at_s: Option<f64>,
    pub sim_time_s: f64,
    /// Integrator steps the run took (docs/numerics.md, merged steps).
    pub plant_steps: usize,
    pub wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub realtime_factor: f64,
    pub axes: Vec<AxisSummary>,
    /// Each fault and what followed it (faults.rs [`crate::faults::FaultReport`]);
    /// empty without faults.
    pub faults: Vec<crate::faults::FaultReport>,
}

/// The stability label of a run whose tail after metric_start holds no
/// window to judge ([`Verdict::no_window`]).
pub const NOT_JUDGED: &str = "not judged";

impl Summary {
    /// The summary of run `r` on the rig `info` describes.
    pub fn of<const N: usize>(info: &RigInfo<N>, r: &RunResult<N>) -> Self {
        let m = &r.metrics;
        let l = &r.ledger;
        let ticks = m.ctrl_ticks.max(1) as f64;
        let verdicts = r.stability(info);
        // No window after metric_start (and no divergence or fault): there
        // is nothing to judge, and `unstable` would be a verdict on nothing.
        let label = |v: &Verdict| if v.no_window { NOT_JUDGED } else { v.stability.as_str() };
        let axes: Vec<AxisSummary> = (0..N)
            .map(|i| {
                let ax = &info.axes[i];
                let am = &m.axes[i];
                AxisSummary {
                    name: ax.name.into(),
                    plant: info.plants[i].clone(),
                    force_unit: if ax.rotary { "N*m" } else { "N" }.into(),
                    position_unit: if ax.rotary { "rad" } else { "m" }.into(),
                    force_tracking_rms_ratio: m.force_tracking_rms_ratio(i),
                    force_tracking_rms_error: m.rms(am.err_sq),
                    reference_rms: m.rms(am.ref_sq),
                    coordination_rms: m.rms(am.coord_sq),
                    max_abs_v_e: am.max_abs_v_e,
                    spool_bandwidth_hz: info.spool_bandwidth_hz[i],
                    stability: label(&verdicts[i]).into(),
                    max_oscillation: verdicts[i].osc_amplitude_n,
                }
            })
            .collect();
        let one = |f: fn(&AxisSummary) -> f64| if N == 1 { f(&axes[0]) } else { f64::NAN };
        let v = worst(&verdicts);
        Summary {
            scenario: info.scenario.clone(),
            controller: info.controller.clone(),
            plant: info.plants.join("+"),
            control_rate_hz: r.ctrl_rate_hz,
            rho: r.rho,
            m_v: if N == 1 { VirtualInertia::Scalar(l.m_v[0][0]) } else { VirtualInertia::Matrix(l.m_v.iter().map(|row| row.to_vec()).collect()) },
            force_tracking_rms_ratio: axes.iter().map(|a| a.force_tracking_rms_ratio).fold(f64::NAN, f64::max),
            force_tracking_rms_error_n: one(|a| a.force_tracking_rms_error),
            coordination_rms_m: one(|a| a.coordination_rms),
            supply_energy_min_j: l.supply.min_energy,
            initial_storage_j: l.w0,
            passivity_tolerance_j: l.tolerance(),
            passive: l.passive() && r.diverged_at.is_none(),
            stable: v.stability == Stability::Stable,
            stability: label(&v).into(),
            max_oscillation_n: v.osc_amplitude_n,
            oscillation_threshold_n: v.osc_threshold_n,
            envelope_growth_per_s: v.envelope_growth_per_s,
            impacts: v.impacts,
            impact_peak_error_n: v.impact_peak_error_n,
            fault_excused_s: v.fault_excused_s,
            ledger_closure_rel_error: l.closure_rel_error(),
            controller_energy_j: l.controller,
            discretisation_energy_j: l.discretisation,
            friction_energy_j: l.friction,
            supply_energy_final_j: l.supply.energy,
            max_abs_v_e_m_s: one(|a| a.max_abs_v_e),
            valve_saturation_fraction: m.saturated_ticks as f64 / ticks,
            fault_fraction: m.fault_ticks as f64 / ticks,
            virtual_stop_fraction: m.stop_ticks as f64 / ticks,
            ctrl_ticks: m.ctrl_ticks,
            saturated_ticks: m.saturated_ticks,
            fault_ticks: m.fault_ticks,
            diverged_at_s: r.diverged_at,
            sim_time_s: r.sim_time_s,
            plant_steps: r.plant_steps,
            wall_time_s: r.wall_time_s,
            realtime_factor: r.sim_time_s / r.wall_time_s.max(1e-12),
            axes,
            faults: Vec::new(),
        }
    }
}

impl<const N: usize> RunResult<N> {
    /// Each axis' stability verdict (stability.rs) from the trace: the
    /// joint-space force error τ_a − ρτ_h, judged from the metrics' start
    /// (that of a streamed run was taken as its rows went by, on the same
    /// columns: runner.rs [`crate::runner::run_rows`]).
    pub fn stability(&self, info: &RigInfo<N>) -> [Verdict; N] {
        if let Some(v) = self.verdicts {
            return v;
        }
        let tr = &self.trace;
        let names: [&str; N] = core::array::from_fn(|i| info.axes[i].name);
        let v = column_verdicts(|name| tr.column(name), &names, &tr.in_contact(0), self.diverged_at.is_some(), info.metric_start, &Rules::default());
        core::array::from_fn(|i| v[i])
    }
}

/// Each axis' stability verdict (stability.rs) from a run's trace columns
/// (`col` by name): the force error τ_a − ρτ_h of the axis, in `f_a` and
/// `rho_f_h` on one axis and `tau_a_NAME`, `rho_f_h_NAME` on several
/// (`axes`: their names), with the `status` bits and the wall `contact`
/// per row, judged from `t_start` [s] under `rules`. The one rule of a
/// run's summary and of a sweep's re-classification with its own rules.
pub fn column_verdicts<'a>(col: impl Fn(&str) -> Option<&'a [f64]>, axes: &[&str], contact: &[bool], diverged: bool, t_start: f64, rules: &Rules) -> Vec<Verdict> {
    let get = |name: &str| col(name).unwrap_or(&[]);
    let t = get("t");
    let bits: Vec<u32> = get("status").iter().map(|&x| x as u32).collect();
    (0..axes.len())
        .map(|i| {
            let (fa, rf) = if axes.len() == 1 { ("f_a".to_string(), "rho_f_h".to_string()) } else { (format!("tau_a_{}", axes[i]), format!("rho_f_h_{}", axes[i])) };
            let (a, r) = (get(&fa), get(&rf));
            let err: Vec<f64> = a.iter().zip(r).map(|(x, y)| x - y).collect();
            classify(t, &err, r, Some(&bits), Some(contact), diverged, t_start, rules)
        })
        .collect()
}

/// A run's verdict from its axes': the worst (unstable over oscillating over
/// stable, then the larger oscillation).
pub fn worst(verdicts: &[Verdict]) -> Verdict {
    let rank = |v: &Verdict| (v.stability as u8, v.osc_amplitude_n.max(0.0));
    verdicts.iter().copied().fold(verdicts[0], |a, b| if rank(&b) > rank(&a) { b } else { a })
}

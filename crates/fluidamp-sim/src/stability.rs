//! Stability verdict of one run from its force-error trace: stable,
//! oscillating (a sustained oscillation or limit cycle) or unstable.
//!
//! The signal is the force-tracking error e = F_a − ρF_h. A centred moving
//! average over `detrend_s` removes the operator's motion and payload
//! steps; what remains, o(t), is how an instability shows itself (the
//! hydraulic mode, the shape mode, contact bouncing). Over the tail, in
//! windows of `window_s` counted back from its end, A_k = rms(o) per window,
//! A = max_k A_k (a burst counts), g = least-squares slope of ln A_k in
//! time. With the scale S = rms(ρF_h) over the tail and the threshold
//! A* = max(`amplitude_floor_n`, `amplitude_rel` · S):
//!
//! 1. the runner flagged divergence → unstable;
//! 2. max |e| over the tail > `runaway_rel` · max(S, `amplitude_floor_n`) → unstable;
//! 3. A ≤ A* → stable;
//! 4. g > `growth_per_s` → unstable (growing envelope);
//! 5. valve saturated in more than `saturation_fraction` of the tail → unstable;
//! 6. g < −`growth_per_s` → stable (decaying);
//! 7. otherwise → oscillating.
//!
//! The sweeps classify with this function too (through the Python
//! extension), so a run's `stable` and a sweep row's label are one rule.

use fluidamp_core::control::status;
use serde::{Deserialize, Serialize};

/// The thresholds of the verdict (docs/sweeps.md, "Classification").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rules {
    /// Centred moving-average length removed from e [s].
    pub detrend_s: f64,
    /// Length of the judged tail [s]; 0 = everything from the metrics' start.
    pub tail_s: f64,
    /// Window of the rms amplitudes [s].
    pub window_s: f64,
    /// Least amplitude that counts as an oscillation [N].
    pub amplitude_floor_n: f64,
    /// Amplitude that counts, relative to rms(ρF_h) [-].
    pub amplitude_rel: f64,
    /// Envelope growth or decay rate that counts [1/s].
    pub growth_per_s: f64,
    /// Share of saturated samples that makes an oscillation unstable [-].
    pub saturation_fraction: f64,
    /// Peak |e| relative to max(S, floor) that is a runaway [-].
    pub runaway_rel: f64,
}

impl Default for Rules {
    fn default() -> Self {
        Self { detrend_s: 0.05, tail_s: 0.0, window_s: 0.1, amplitude_floor_n: 50.0, amplitude_rel: 0.1, growth_per_s: 1.0, saturation_fraction: 0.2, runaway_rel: 3.0 }
    }
}

impl Rules {
    /// Checks every threshold is finite and in its range; names the field.
    pub fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        for (name, ok, what) in [
            ("detrend_s", pos(self.detrend_s), "finite and > 0"),
            ("tail_s", nonneg(self.tail_s), "finite and >= 0"),
            ("window_s", pos(self.window_s), "finite and > 0"),
            ("amplitude_floor_n", nonneg(self.amplitude_floor_n), "finite and >= 0"),
            ("amplitude_rel", nonneg(self.amplitude_rel), "finite and >= 0"),
            ("growth_per_s", nonneg(self.growth_per_s), "finite and >= 0"),
            ("saturation_fraction", self.saturation_fraction.is_finite() && (0.0..=1.0).contains(&self.saturation_fraction), "in [0, 1]"),
            ("runaway_rel", pos(self.runaway_rel), "finite and > 0"),
        ] {
            if !ok {
                return Err((name, what));
            }
        }
        Ok(())
    }
}

/// Stability labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stability {
    Stable,
    Oscillating,
    Unstable,
}

impl Stability {
    pub fn as_str(self) -> &'static str {
        match self {
            Stability::Stable => "stable",
            Stability::Oscillating => "oscillating",
            Stability::Unstable => "unstable",
        }
    }
}

/// The verdict and the figures it was taken on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Verdict {
    pub stability: Stability,
    /// A: the largest window's rms of the detrended error [N].
    pub osc_amplitude_n: f64,
    /// A*: the amplitude that counts [N].
    pub osc_threshold_n: f64,
    /// g: slope of ln A_k [1/s].
    pub envelope_growth_per_s: f64,
    /// Share of the tail's samples with the valve saturated.
    pub tail_saturation_fraction: f64,
    /// max |e| over the tail [N].
    pub peak_error_n: f64,
}

impl Verdict {
    fn unjudged() -> Self {
        Verdict {
            stability: Stability::Unstable,
            osc_amplitude_n: f64::NAN,
            osc_threshold_n: f64::NAN,
            envelope_growth_per_s: f64::NAN,
            tail_saturation_fraction: f64::NAN,
            peak_error_n: f64::NAN,
        }
    }
}

/// Centred moving average of `n` samples, the edges by the shorter window.
fn moving_average(x: &[f64], n: usize) -> Vec<f64> {
    if n <= 1 {
        return x.to_vec();
    }
    let mut c = Vec::with_capacity(x.len() + 1);
    c.push(0.0);
    let mut s = 0.0;
    for &v in x {
        s += v;
        c.push(s);
    }
    let half = n / 2;
    (0..x.len())
        .map(|i| {
            let lo = i.saturating_sub(half).min(x.len());
            let hi = (i + n).saturating_sub(half).min(x.len());
            (c[hi] - c[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// Classifies a run from its trace: uniformly spaced times `t` [s], the
/// force error `f_err` = F_a − ρF_h [N], the desired force `rho_f_h` [N],
/// the status bits per row (None: no saturation information) and whether
/// the runner flagged divergence. The tail is the last `rules.tail_s`
/// seconds, or everything from `t_start` when `tail_s` is 0.
pub fn classify(t: &[f64], f_err: &[f64], rho_f_h: &[f64], status_bits: Option<&[u32]>, diverged: bool, t_start: f64, rules: &Rules) -> Verdict {
    let mut out = Verdict::unjudged();
    let n = t.len().min(f_err.len()).min(rho_f_h.len());
    if n < 4 || f_err[..n].iter().any(|v| !v.is_finite()) {
        return out;
    }
    let (t, e, r) = (&t[..n], &f_err[..n], &rho_f_h[..n]);
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    d.sort_by(f64::total_cmp);
    let dt = if d.len() % 2 == 1 { d[d.len() / 2] } else { 0.5 * (d[d.len() / 2 - 1] + d[d.len() / 2]) };
    if !(dt > 0.0) {
        return out;
    }
    let trend = moving_average(e, ((rules.detrend_s / dt).round() as usize).max(1));
    let t_end = t[n - 1];
    let from = if rules.tail_s > 0.0 { t_end - rules.tail_s } else { t_start };
    let idx: Vec<usize> = (0..n).filter(|&i| t[i] >= from).collect();
    let nw = ((rules.window_s / dt).round() as usize).max(1);
    let k = idx.len() / nw;
    if k == 0 {
        return out;
    }
    // Windows counted back from the end, so the last one is always full.
    let first = idx.len() - k * nw;
    let mut amps = Vec::with_capacity(k);
    let mut centres = Vec::with_capacity(k);
    for w in 0..k {
        let span = &idx[first + w * nw..first + (w + 1) * nw];
        let ms = span.iter().map(|&i| (e[i] - trend[i]).powi(2)).sum::<f64>() / nw as f64;
        amps.push(ms.sqrt());
        centres.push(span.iter().map(|&i| t[i]).sum::<f64>() / nw as f64);
    }
    let a = amps.iter().cloned().fold(0.0, f64::max);
    let scale = (idx.iter().map(|&i| r[i] * r[i]).sum::<f64>() / idx.len() as f64).sqrt();
    let thr = rules.amplitude_floor_n.max(rules.amplitude_rel * scale);
    let g = if k >= 3 { slope(&centres, &amps.iter().map(|&v| v.max(1e-12).ln()).collect::<Vec<_>>()) } else { 0.0 };
    let sat = match status_bits {
        Some(s) if s.len() >= n => idx.iter().filter(|&&i| s[i] & status::SATURATED != 0).count() as f64 / idx.len() as f64,
        _ => 0.0,
    };
    let peak = idx.iter().map(|&i| e[i].abs()).fold(0.0, f64::max);
    out = Verdict { osc_amplitude_n: a, osc_threshold_n: thr, envelope_growth_per_s: g, tail_saturation_fraction: sat, peak_error_n: peak, ..out };
    out.stability = if diverged || peak > rules.runaway_rel * scale.max(rules.amplitude_floor_n) {
        Stability::Unstable
    } else if a <= thr {
        Stability::Stable
    } else if g > rules.growth_per_s || sat > rules.saturation_fraction {
        Stability::Unstable
    } else if g < -rules.growth_per_s {
        Stability::Stable
    } else {
        Stability::Oscillating
    };
    out
}

/// Least-squares slope of y against x.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
    }
    if sxx > 0.0 { sxy / sxx } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(dur: f64, dt: f64) -> Vec<f64> {
        (0..(dur / dt).round() as usize).map(|i| i as f64 * dt).collect()
    }

    /// Constructed traces with known labels: a growing 96 Hz oscillation,
    /// a sustained one, a decaying one, quiet tracking, a runaway, and
    /// saturation turning a sustained oscillation into unstable.
    #[test]
    fn labels_of_constructed_traces() {
        let dt = 1e-3;
        let t = grid(2.0, dt);
        let w = 2.0 * std::f64::consts::PI * 96.0;
        let r = vec![100.0; t.len()];
        let rules = Rules { tail_s: 1.5, ..Rules::default() };
        let lab = |e: Vec<f64>, s: Option<&[u32]>| classify(&t, &e, &r, s, false, 0.0, &rules).stability;
        assert_eq!(lab(t.iter().map(|&x| 300.0 * (2.0 * x).exp() * (w * x).sin()).collect(), None), Stability::Unstable);
        assert_eq!(lab(t.iter().map(|&x| 200.0 * (w * x).sin()).collect(), None), Stability::Oscillating);
        assert_eq!(lab(t.iter().map(|&x| 200.0 * (-3.0 * x).exp() * (w * x).sin()).collect(), None), Stability::Stable);
        assert_eq!(lab(t.iter().map(|&x| 5.0 * (w * x).sin() + 20.0 * (3.0 * x).sin()).collect(), None), Stability::Stable);
        assert_eq!(lab(t.iter().map(|&x| 400.0 * x * x).collect(), None), Stability::Unstable);
        let sat = vec![status::SATURATED; t.len()];
        assert_eq!(lab(t.iter().map(|&x| 200.0 * (w * x).sin()).collect(), Some(&sat)), Stability::Unstable);
        let v = classify(&t, &t.iter().map(|&x| 200.0 * (w * x).sin()).collect::<Vec<_>>(), &r, None, false, 0.0, &rules);
        // rms of a 200 N sine, 141 N, less what the 50 ms moving average of
        // its 4.8 periods leaves in the trend (≈ 4 %); threshold max(50, 0.1 · 100) = 50 N.
        assert!((v.osc_amplitude_n - 200.0 / 2f64.sqrt()).abs() < 0.05 * 141.0, "{}", v.osc_amplitude_n);
        assert_eq!(v.osc_threshold_n, 50.0);
        assert!(classify(&t, &vec![0.0; t.len()], &r, None, true, 0.0, &rules).stability == Stability::Unstable);
    }

    /// `tail_s` = 0 judges everything from `t_start`: a burst before it does
    /// not count, one after it does.
    #[test]
    fn tail_from_the_metrics_start() {
        let dt = 1e-3;
        let t = grid(3.0, dt);
        let w = 2.0 * std::f64::consts::PI * 96.0;
        let r = vec![100.0; t.len()];
        let burst = |at: f64| t.iter().map(|&x| if (x - at).abs() < 0.1 { 300.0 * (w * x).sin() } else { 0.0 }).collect::<Vec<_>>();
        let rules = Rules::default();
        assert_eq!(classify(&t, &burst(0.2), &r, None, false, 0.5, &rules).stability, Stability::Stable);
        assert_ne!(classify(&t, &burst(2.85), &r, None, false, 0.5, &rules).stability, Stability::Stable);
        assert!(Rules { window_s: 0.0, ..rules }.validate().is_err());
    }
}

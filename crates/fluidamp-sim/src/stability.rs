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
//! 2. max |e| over the tail > `runaway_rel` · max(S, `amplitude_floor_n`) → unstable,
//!    the peak taken over the samples in which no virtual end stop held the
//!    virtual system (status `VIRTUAL_STOP`: there the law holds the tool
//!    instead of amplifying, F_a ≠ ρF_h by design, docs/theory.md §4.1);
//! 3. A ≤ A* → stable;
//! 4. g > `growth_per_s` → unstable (growing envelope);
//! 5. valve saturated in more than `saturation_fraction` of the tail → unstable;
//! 6. g < −`growth_per_s` → stable (decaying);
//! 7. otherwise → oscillating.
//!
//! *Impacts.* A wall contact that begins after at least `impact_quiet_s`
//! without one is an impulse from the environment: the loop's answer to it
//! is a ring-down whose size is set by the impact, not by the loop's
//! stability. The rows within `impact_s` of such an onset are left out of
//! the windows (a window keeps its amplitude if at least half its rows are
//! not excused) and of the peak of rule 2. What rings on past `impact_s`,
//! chatter in sustained contact, and bouncing that re-strikes within
//! `impact_quiet_s` are judged as before; `impacts` and
//! `impact_peak_error_n` report what was excused. Without contact
//! information (`contact` None) no row is excused.
//!
//! *Faults.* A row whose status carries a fault bit (`status::FAULTS`: a
//! supervisor holding the safe command, a non-finite sample the law met
//! with `u_safe`) is not the loop amplifying: F_a ≠ ρF_h by design, as at
//! a virtual stop. Those rows, and the `impact_s` after the last of them
//! (the loop's recovery, a ring-down like an impact's), are left out of the
//! windows and of the peak in the same way, with the half moving-average
//! span before a fault's onset (their trend reaches into it);
//! `fault_excused_s` reports how long. A tail with no window left (a fault held through it) is not
//! judged: unstable, its figures NaN. The summary's `faults` say what the
//! fault was and what followed it.
//!
//! The sweeps classify with this function too (through the Python
//! extension), so a run's `stable` and a sweep row's label are one rule.
//! [`classify`] feeds the rows to a [`Judge`], which holds only the moving
//! average's span and the windows' figures: a streamed run is judged by the
//! same [`Judge`] as its rows go by (runner.rs `run_rows`), with the same bits.

use fluidamp_core::control::status;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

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
    /// Rows excused after the onset of an impact [s] (0: none).
    pub impact_s: f64,
    /// Time without contact before an onset that makes it an impact [s].
    pub impact_quiet_s: f64,
}

impl Default for Rules {
    fn default() -> Self {
        Self { detrend_s: 0.05, tail_s: 0.0, window_s: 0.1, amplitude_floor_n: 50.0, amplitude_rel: 0.1, growth_per_s: 1.0, saturation_fraction: 0.2, runaway_rel: 3.0, impact_s: 0.1, impact_quiet_s: 0.2 }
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
            ("impact_s", nonneg(self.impact_s), "finite and >= 0"),
            ("impact_quiet_s", nonneg(self.impact_quiet_s), "finite and >= 0"),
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
    /// max |e| over the tail's rows not excused [N].
    pub peak_error_n: f64,
    /// Impacts whose ring-down was excused (onsets in the tail), and the
    /// largest |e| over the excused rows [N] (0 without).
    pub impacts: usize,
    pub impact_peak_error_n: f64,
    /// Time of the tail left out for faults and the recovery after them [s].
    pub fault_excused_s: f64,
    /// The tail held no window to judge and nothing was excused from it
    /// (fewer rows than a window, e.g. none after `metric_start`): the
    /// label is `unstable` for the sweeps, a run's summary says `not judged`.
    pub no_window: bool,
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
            impacts: 0,
            impact_peak_error_n: f64::NAN,
            fault_excused_s: f64::NAN,
            no_window: false,
        }
    }
}

/// The verdict taken row by row in bounded memory: what [`classify`]
/// computes on a whole trace, fed one row at a time, so a run whose trace
/// streams to disk is judged without holding it (runner.rs
/// [`crate::runner::run_rows`]). [`classify`] is this fed from arrays: one rule.
///
/// State: the centred moving average's span of rows and prefix sums
/// (`detrend_s` of rows), the window being filled, and the windows'
/// amplitudes and centres up to [`Judge::KEPT_WINDOWS`] (the envelope slope
/// is then exactly the two-pass least-squares one; past that, blocks of
/// them are folded into running moments, equal to rounding).
#[derive(Debug, Clone)]
pub struct Judge {
    rules: Rules,
    /// Moving-average length and window in rows.
    nd: usize,
    nw: usize,
    /// Rows with t ≥ `from` are judged; `tail_rows` of them are expected
    /// (the windows are counted back from the last).
    from: f64,
    skip: usize,
    sat_known: bool,
    /// Rows pushed; c[k] = Σ e over rows < k for k in `c_base..=seen`.
    seen: usize,
    c: VecDeque<f64>,
    c_base: usize,
    run_sum: f64,
    /// Rows pushed whose trend is not known yet: (t, e, r, saturated, held
    /// at a virtual stop, excused: 0 no, 1 an impact's ring-down, 2 a fault).
    pending: VecDeque<(f64, f64, f64, bool, bool, u8)>,
    /// Row spacing [s], the end of the current fault excuse and the rows
    /// of the judged span excused for faults.
    dt: f64,
    fault_until: f64,
    fault_rows: usize,
    /// Impact tracking: the last row in contact, the previous row's
    /// contact, the end of the current excuse, the impacts begun in the
    /// judged span and the largest |e| excused.
    last_contact_t: f64,
    was_contact: bool,
    excuse_until: f64,
    impacts: usize,
    impact_peak: f64,
    /// Rows of the window being filled that count (not excused).
    win_k: usize,
    next: usize,
    finite: bool,
    tail: usize,
    win_ms: f64,
    win_t: f64,
    win_n: usize,
    a: f64,
    scale_sq: f64,
    sat: usize,
    peak: f64,
    amps: Vec<f64>,
    centres: Vec<f64>,
    folded: Option<Moments>,
}

/// Count, means and co-moments of (centre, ln A) pairs.
#[derive(Debug, Clone, Copy)]
struct Moments {
    n: f64,
    mx: f64,
    my: f64,
    sxy: f64,
    sxx: f64,
}

impl Moments {
    /// Two-pass moments of `x`, `y`: the least-squares slope of y against x.
    fn of(x: &[f64], y: &[f64]) -> Self {
        let n = x.len() as f64;
        let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (a, b) in x.iter().zip(y) {
            sxy += (a - mx) * (b - my);
            sxx += (a - mx) * (a - mx);
        }
        Moments { n, mx, my, sxy, sxx }
    }

    /// The moments of both sets together (Chan et al.'s pairwise update).
    fn merge(self, o: Self) -> Self {
        let n = self.n + o.n;
        let (dx, dy) = (o.mx - self.mx, o.my - self.my);
        let f = self.n * o.n / n;
        Moments { n, mx: self.mx + dx * o.n / n, my: self.my + dy * o.n / n, sxy: self.sxy + o.sxy + dx * dy * f, sxx: self.sxx + o.sxx + dx * dx * f }
    }

    fn slope(&self) -> f64 {
        if self.sxx > 0.0 { self.sxy / self.sxx } else { 0.0 }
    }
}

impl Judge {
    /// Windows whose amplitude and centre are kept for the exact slope
    /// (1 MB; 6554 s of the default 0.1 s windows).
    pub const KEPT_WINDOWS: usize = 1 << 16;

    /// A judge of rows spaced `dt` [s] of which those at t ≥ `from` [s] are
    /// judged, `tail_rows` of them expected; `status`: whether saturation
    /// bits come with the rows. None where `dt` is not > 0.
    pub fn new(dt: f64, from: f64, tail_rows: usize, status: bool, rules: &Rules) -> Option<Self> {
        if !(dt > 0.0) {
            return None;
        }
        let nd = ((rules.detrend_s / dt).round() as usize).max(1);
        let nw = ((rules.window_s / dt).round() as usize).max(1);
        let k = tail_rows / nw;
        Some(Judge {
            rules: *rules,
            nd,
            nw,
            from,
            skip: tail_rows - k * nw,
            sat_known: status,
            seen: 0,
            c: VecDeque::from([0.0]),
            c_base: 0,
            run_sum: 0.0,
            pending: VecDeque::with_capacity(nd + 1),
            dt,
            fault_until: f64::NEG_INFINITY,
            fault_rows: 0,
            last_contact_t: f64::NEG_INFINITY,
            was_contact: false,
            excuse_until: f64::NEG_INFINITY,
            impacts: 0,
            impact_peak: 0.0,
            win_k: 0,
            next: 0,
            finite: true,
            tail: 0,
            win_ms: 0.0,
            win_t: 0.0,
            win_n: 0,
            a: 0.0,
            scale_sq: 0.0,
            sat: 0,
            peak: 0.0,
            amps: Vec::new(),
            centres: Vec::new(),
            folded: None,
        })
    }

    /// The next row: time `t` [s], force error `e` and desired force `r` [N],
    /// its status bits (ignored without `status`), and whether a wall
    /// touches the tool in it (`contact`).
    pub fn push(&mut self, t: f64, e: f64, r: f64, bits: u32, contact: bool) {
        self.finite &= e.is_finite();
        self.run_sum += e;
        self.seen += 1;
        self.c.push_back(self.run_sum);
        if contact {
            if !self.was_contact && self.rules.impact_s > 0.0 && t - self.last_contact_t >= self.rules.impact_quiet_s {
                self.excuse_until = t + self.rules.impact_s;
                self.impacts += usize::from(t >= self.from);
            }
            self.last_contact_t = t;
        }
        self.was_contact = contact;
        if self.sat_known && bits & status::FAULTS != 0 {
            // At an onset, the rows whose trend is still open reach into this
            // one: a fault's step in e would show in their detrended error.
            // (Later faulted rows find them marked already.)
            if t >= self.fault_until {
                for row in self.pending.iter_mut() {
                    row.5 = 2;
                }
            }
            self.fault_until = t + self.rules.impact_s;
        }
        let excused = if self.sat_known && (bits & status::FAULTS != 0 || t < self.fault_until) {
            2
        } else {
            u8::from(t < self.excuse_until)
        };
        self.pending.push_back((t, e, r, bits & status::SATURATED != 0, bits & status::VIRTUAL_STOP != 0, excused));
        // Row i's trend needs c up to i + nd − nd/2.
        while self.next + self.nd - self.nd / 2 <= self.seen {
            self.settle(self.seen);
        }
    }

    /// Judges the oldest pending row; `len` bounds its moving average.
    fn settle(&mut self, len: usize) {
        let i = self.next;
        let (t, e, r, saturated, held, excused) = self.pending.pop_front().expect("a pending row");
        let trend = if self.nd <= 1 {
            e
        } else {
            let half = self.nd / 2;
            let lo = i.saturating_sub(half);
            let hi = (i + self.nd).saturating_sub(half).min(len);
            (self.c[hi - self.c_base] - self.c[lo - self.c_base]) / (hi - lo) as f64
        };
        self.next += 1;
        // Prefix sums before the next row's lower edge are not needed again.
        while self.c_base + self.nd / 2 < self.next && self.c.len() > 1 {
            self.c.pop_front();
            self.c_base += 1;
        }
        if !(t >= self.from) {
            return;
        }
        self.tail += 1;
        self.scale_sq += r * r;
        self.sat += saturated as usize;
        match excused {
            0 if !held => self.peak = self.peak.max(e.abs()),
            1 => self.impact_peak = self.impact_peak.max(e.abs()),
            2 => self.fault_rows += 1,
            _ => {}
        }
        if self.tail <= self.skip {
            return;
        }
        if excused == 0 {
            self.win_ms += (e - trend).powi(2);
            self.win_k += 1;
        }
        self.win_t += t;
        self.win_n += 1;
        if self.win_n == self.nw {
            // A window mostly excused says nothing about the loop: dropped.
            if 2 * self.win_k >= self.nw {
                let amp = (self.win_ms / self.win_k as f64).sqrt();
                self.a = self.a.max(amp);
                self.amps.push(amp);
                self.centres.push(self.win_t / self.nw as f64);
            }
            (self.win_ms, self.win_t, self.win_n, self.win_k) = (0.0, 0.0, 0, 0);
            if self.amps.len() == Self::KEPT_WINDOWS {
                let m = self.block();
                self.folded = Some(self.folded.map_or(m, |f| f.merge(m)));
                self.amps.clear();
                self.centres.clear();
            }
        }
    }

    /// Moments of the kept windows.
    fn block(&self) -> Moments {
        let y: Vec<f64> = self.amps.iter().map(|&v| v.max(1e-12).ln()).collect();
        Moments::of(&self.centres, &y)
    }

    /// The verdict on the rows pushed (`diverged`: the runner flagged
    /// divergence). Windows are counted back from the expected last row; a
    /// window left unfilled (fewer rows came) is not counted.
    pub fn finish(mut self, diverged: bool) -> Verdict {
        let len = self.seen;
        while !self.pending.is_empty() {
            self.settle(len);
        }
        let mut out = Verdict::unjudged();
        let k = self.folded.map_or(0.0, |m| m.n) as usize + self.amps.len();
        if len < 4 || !self.finite || k == 0 {
            out.no_window = self.finite && self.fault_rows == 0 && !diverged;
            return out;
        }
        let rules = &self.rules;
        let scale = (self.scale_sq / self.tail as f64).sqrt();
        let thr = rules.amplitude_floor_n.max(rules.amplitude_rel * scale);
        let g = if k < 3 {
            0.0
        } else {
            match (self.folded, self.amps.is_empty()) {
                (None, _) => self.block().slope(),
                (Some(f), true) => f.slope(),
                (Some(f), false) => f.merge(self.block()).slope(),
            }
        };
        let sat = if self.sat_known { self.sat as f64 / self.tail as f64 } else { 0.0 };
        let (a, peak) = (self.a, self.peak);
        out = Verdict { osc_amplitude_n: a, osc_threshold_n: thr, envelope_growth_per_s: g, tail_saturation_fraction: sat, peak_error_n: peak, impacts: self.impacts, impact_peak_error_n: self.impact_peak, fault_excused_s: self.fault_rows as f64 * self.dt, ..out };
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
}

/// Classifies a run from its trace: uniformly spaced times `t` [s], the
/// force error `f_err` = F_a − ρF_h [N], the desired force `rho_f_h` [N],
/// the status bits per row (None: no saturation information) and whether
/// the runner flagged divergence; `contact`, per row, whether a wall
/// touches the tool (None: unknown, no impact is excused). The tail is the
/// last `rules.tail_s` seconds, or everything from `t_start` when `tail_s`
/// is 0. The row spacing is the median step of `t`.
#[allow(clippy::too_many_arguments)]
pub fn classify(t: &[f64], f_err: &[f64], rho_f_h: &[f64], status_bits: Option<&[u32]>, contact: Option<&[bool]>, diverged: bool, t_start: f64, rules: &Rules) -> Verdict {
    let n = t.len().min(f_err.len()).min(rho_f_h.len());
    if n < 4 {
        return Verdict::unjudged();
    }
    let (t, e, r) = (&t[..n], &f_err[..n], &rho_f_h[..n]);
    let mut d: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    d.sort_by(f64::total_cmp);
    let dt = if d.len() % 2 == 1 { d[d.len() / 2] } else { 0.5 * (d[d.len() / 2 - 1] + d[d.len() / 2]) };
    let from = if rules.tail_s > 0.0 { t[n - 1] - rules.tail_s } else { t_start };
    let bits = status_bits.filter(|s| s.len() >= n);
    let contact = contact.filter(|c| c.len() >= n);
    let Some(mut j) = Judge::new(dt, from, t.iter().filter(|&&x| x >= from).count(), bits.is_some(), rules) else {
        return Verdict::unjudged();
    };
    for i in 0..n {
        j.push(t[i], e[i], r[i], bits.map_or(0, |b| b[i]), contact.is_some_and(|c| c[i]));
    }
    j.finish(diverged)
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
        let lab = |e: Vec<f64>, s: Option<&[u32]>| classify(&t, &e, &r, s, None, false, 0.0, &rules).stability;
        assert_eq!(lab(t.iter().map(|&x| 300.0 * (2.0 * x).exp() * (w * x).sin()).collect(), None), Stability::Unstable);
        assert_eq!(lab(t.iter().map(|&x| 200.0 * (w * x).sin()).collect(), None), Stability::Oscillating);
        assert_eq!(lab(t.iter().map(|&x| 200.0 * (-3.0 * x).exp() * (w * x).sin()).collect(), None), Stability::Stable);
        assert_eq!(lab(t.iter().map(|&x| 5.0 * (w * x).sin() + 20.0 * (3.0 * x).sin()).collect(), None), Stability::Stable);
        assert_eq!(lab(t.iter().map(|&x| 400.0 * x * x).collect(), None), Stability::Unstable);
        let sat = vec![status::SATURATED; t.len()];
        assert_eq!(lab(t.iter().map(|&x| 200.0 * (w * x).sin()).collect(), Some(&sat)), Stability::Unstable);
        let v = classify(&t, &t.iter().map(|&x| 200.0 * (w * x).sin()).collect::<Vec<_>>(), &r, None, None, false, 0.0, &rules);
        // rms of a 200 N sine, 141 N, less what the 50 ms moving average of
        // its 4.8 periods leaves in the trend (≈ 4 %); threshold max(50, 0.1 · 100) = 50 N.
        assert!((v.osc_amplitude_n - 200.0 / 2f64.sqrt()).abs() < 0.05 * 141.0, "{}", v.osc_amplitude_n);
        assert_eq!(v.osc_threshold_n, 50.0);
        assert!(classify(&t, &vec![0.0; t.len()], &r, None, None, true, 0.0, &rules).stability == Stability::Unstable);
    }

    /// A tool held at a virtual end stop: the error ramps slowly to −ρF_h
    /// and stays there (the law holds instead of amplifying). Without the
    /// status bits rule 2 calls that a runaway; with VIRTUAL_STOP on the
    /// held rows it is stable, and the same ramp with a 96 Hz, 200 N ring on
    /// the held rows is still caught (the oscillation rules see every row).
    #[test]
    fn a_tool_held_at_a_virtual_stop_is_not_a_runaway() {
        let dt = 1e-3;
        let t = grid(3.0, dt);
        let w = 2.0 * std::f64::consts::PI * 96.0;
        let r = vec![100.0; t.len()];
        let rules = Rules::default();
        let held: Vec<u32> = t.iter().map(|&x| if x >= 1.0 { status::VIRTUAL_STOP } else { status::OK }).collect();
        let ramp: Vec<f64> = t.iter().map(|&x| -1000.0 * ((x - 1.0) / 0.5).clamp(0.0, 1.0)).collect();
        assert_eq!(classify(&t, &ramp, &r, None, None, false, 0.5, &rules).stability, Stability::Unstable);
        let v = classify(&t, &ramp, &r, Some(&held), None, false, 0.5, &rules);
        assert_eq!(v.stability, Stability::Stable, "{v:?}");
        let ringing: Vec<f64> = ramp.iter().zip(&t).map(|(e, &x)| e + if x >= 1.0 { 200.0 * (w * x).sin() } else { 0.0 }).collect();
        assert_ne!(classify(&t, &ringing, &r, Some(&held), None, false, 0.5, &rules).stability, Stability::Stable);
    }

    /// Past [`Judge::KEPT_WINDOWS`] windows the envelope slope comes from
    /// merged moments: equal to the two-pass slope to rounding, on a trace
    /// of 3.2 times that many windows (one row each) with a growing envelope.
    #[test]
    fn folded_windows_give_the_two_pass_slope() {
        let (x, y): (Vec<f64>, Vec<f64>) = (0..200_003).map(|i| (i as f64 * 0.1 + 0.05, (1e-5 * i as f64).sin() + 2e-3 * i as f64)).unzip();
        let whole = Moments::of(&x, &y);
        let mut m: Option<Moments> = None;
        for (cx, cy) in x.chunks(Judge::KEPT_WINDOWS).zip(y.chunks(Judge::KEPT_WINDOWS)) {
            let b = Moments::of(cx, cy);
            m = Some(m.map_or(b, |a| a.merge(b)));
        }
        let m = m.unwrap();
        assert!((m.slope() - whole.slope()).abs() < 1e-12 * whole.slope().abs(), "{} vs {}", m.slope(), whole.slope());
        assert_eq!(m.n, whole.n);
        // Through classify: rows at the window length with a growing
        // oscillation (growth 2e-4 /s over 21 000 s): the slope it reports.
        let dt = 0.1;
        let t: Vec<f64> = (0..210_000).map(|i| i as f64 * dt).collect();
        let rules = Rules { window_s: dt, detrend_s: 3.0 * dt, ..Rules::default() };
        let e: Vec<f64> = t.iter().enumerate().map(|(i, &x)| (2e-4 * x).exp() * if i % 2 == 0 { 100.0 } else { -100.0 }).collect();
        let r = vec![100.0; t.len()];
        let v = classify(&t, &e, &r, None, None, false, 0.0, &rules);
        assert!((v.envelope_growth_per_s - 2e-4).abs() < 1e-6, "{}", v.envelope_growth_per_s);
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
        assert_eq!(classify(&t, &burst(0.2), &r, None, None, false, 0.5, &rules).stability, Stability::Stable);
        assert_ne!(classify(&t, &burst(2.85), &r, None, None, false, 0.5, &rules).stability, Stability::Stable);
        assert!(Rules { window_s: 0.0, ..rules }.validate().is_err());
    }

    /// Impacts: a 40 Hz ring-down of 400 N (first peak 275 N) decaying at 60/s after each of
    /// three wall contacts a second apart, the tool then resting on the wall
    /// for 0.6 s. Without contact information the periodic bursts are an
    /// oscillation (g ≈ 0, A ≫ A*); with it they are excused ring-downs and
    /// the run is stable, with the impacts counted and their peak reported.
    /// What the excuse must not hide: the same ring sustained through each
    /// contact (chatter in contact), a ring-down that lasts past `impact_s`
    /// (decaying at 8/s, still > A* after 0.2 s), and bouncing that
    /// re-strikes every 50 ms (only the first strike is an impact).
    #[test]
    fn impact_ring_downs_are_excused_and_nothing_else() {
        let dt = 1e-3;
        let t = grid(3.5, dt);
        let w = 2.0 * std::f64::consts::PI * 40.0;
        let r = vec![600.0; t.len()];
        let rules = Rules::default();
        let onsets = [0.6, 1.6, 2.6];
        let since = |x: f64| onsets.iter().filter(|&&o| x >= o).map(|&o| x - o).fold(f64::INFINITY, f64::min);
        let touching: Vec<bool> = t.iter().map(|&x| since(x) < 0.6).collect();
        // 10 N of sensor-like noise at 130 Hz under everything.
        let floor = |x: f64| 10.0 * (2.0 * std::f64::consts::PI * 130.0 * x).sin();
        let ring = |decay: f64| t.iter().map(|&x| { let s = since(x); floor(x) + if s < 0.6 { 400.0 * (-decay * s).exp() * (w * s).sin() } else { 0.0 } }).collect::<Vec<_>>();
        let quick = ring(60.0);
        assert_eq!(classify(&t, &quick, &r, None, None, false, 0.5, &rules).stability, Stability::Oscillating);
        let v = classify(&t, &quick, &r, None, Some(&touching), false, 0.5, &rules);
        assert_eq!(v.stability, Stability::Stable, "{v:?}");
        assert_eq!(v.impacts, 3);
        assert!(v.impact_peak_error_n > 250.0 && v.osc_amplitude_n < 0.5 * v.osc_threshold_n, "{v:?}");
        // impact_s = 0 turns the excuse off.
        assert_eq!(classify(&t, &quick, &r, None, Some(&touching), false, 0.5, &Rules { impact_s: 0.0, ..rules }).stability, Stability::Oscillating);
        let chatter: Vec<f64> = t.iter().zip(&touching).map(|(&x, &c)| floor(x) + if c { 200.0 * (w * x).sin() } else { 0.0 }).collect();
        assert_ne!(classify(&t, &chatter, &r, None, Some(&touching), false, 0.5, &rules).stability, Stability::Stable);
        assert_ne!(classify(&t, &ring(8.0), &r, None, Some(&touching), false, 0.5, &rules).stability, Stability::Stable);
        let bouncing: Vec<bool> = t.iter().map(|&x| { let s = since(x); s < 0.6 && (s * 1e3) as usize % 50 < 25 }).collect();
        let rebounds: Vec<f64> = t.iter().map(|&x| { let s = since(x); floor(x) + if s < 0.6 { 400.0 * (-60.0 * (s % 0.05)).exp() * (w * s).sin() } else { 0.0 } }).collect();
        let v = classify(&t, &rebounds, &r, None, Some(&bouncing), false, 0.5, &rules);
        assert_ne!(v.stability, Stability::Stable, "{v:?}");
        assert_eq!(v.impacts, 3);
    }

    /// Rows under a fault bit and the `impact_s` after them are left out;
    /// the same error judged without the bits (or with only a ramp bit,
    /// not a fault) is not stable; a fault through the whole tail leaves
    /// nothing to judge.
    #[test]
    fn fault_rows_and_their_recovery_are_excused_and_nothing_else() {
        let dt = 1e-3;
        let t = grid(2.0, dt);
        let r = vec![300.0; t.len()];
        let rules = Rules::default();
        // 1.0-1.3 s: the valve held shut, F_a far from rho F_h with an 80 Hz
        // ring; then a 60 ms recovery transient; quiet otherwise.
        let w = 2.0 * std::f64::consts::PI * 80.0;
        let e: Vec<f64> = t.iter().map(|&x| {
            let quiet = 5.0 * (2.0 * std::f64::consts::PI * 130.0 * x).sin();
            quiet + if (1.0..1.3).contains(&x) { 900.0 + 400.0 * (w * x).sin() } else if (1.3..1.36).contains(&x) { 300.0 * (w * x).sin() } else { 0.0 }
        }).collect();
        let held: Vec<u32> = t.iter().map(|&x| if (1.0..1.3).contains(&x) { status::FAULT | status::STUCK } else { 0 }).collect();
        let ramp: Vec<u32> = t.iter().map(|&x| if (1.0..1.3).contains(&x) { status::RAMPING } else { 0 }).collect();
        let v = classify(&t, &e, &r, Some(&held), None, false, 0.5, &rules);
        assert_eq!(v.stability, Stability::Stable, "{v:?}");
        // 0.3 s held, 0.1 s of recovery, the 25 ms before the onset.
        assert!((v.fault_excused_s - 0.425).abs() < 2.5e-3, "{v:?}");
        assert!(v.peak_error_n < 20.0, "{v:?}");
        assert_eq!(classify(&t, &e, &r, None, None, false, 0.5, &rules).stability, Stability::Unstable);
        let v = classify(&t, &e, &r, Some(&ramp), None, false, 0.5, &rules);
        assert_eq!((v.stability, v.fault_excused_s), (Stability::Unstable, 0.0), "{v:?}");
        // The recovery is excused for impact_s only: a ring lasting past it is judged.
        let long: Vec<f64> = t.iter().zip(&e).map(|(&x, &y)| if (1.3..1.8).contains(&x) { 300.0 * (w * x).sin() } else { y }).collect();
        assert_ne!(classify(&t, &long, &r, Some(&held), None, false, 0.5, &rules).stability, Stability::Stable);
        let all: Vec<u32> = t.iter().map(|&x| if x >= 0.4 { status::FAULT } else { 0 }).collect();
        let v = classify(&t, &e, &r, Some(&all), None, false, 0.5, &rules);
        assert!(v.stability == Stability::Unstable && v.osc_amplitude_n.is_nan(), "{v:?}");
    }
}

//! Fault supervision around any controller: every sample is checked before
//! the control law's result is used (the law runs on a copy of its state,
//! kept only if the sample passes), and a single sensor, timing or supply
//! fault brings the valve to a safe state within the same update.
//!
//! Checks, each on every sample (all configurable, most off by default):
//! - non-finite measurements (always on for x_p, F_a, F_h; for p1, p2 and
//!   p_s where the configuration says the rig has those sensors);
//! - configured ranges of x_p, F_a, F_h and the chamber pressures (and,
//!   always, sanity limits no rig comes near: 1 km, 10⁸ N, 10¹⁰ Pa);
//! - implausible rate of change |Δy|/dt of each channel;
//! - a stale sensor: a noisy channel (load cell, pressure) that repeats
//!   its reading bit for bit for `stale_samples` samples (a frozen ADC or a
//!   dead bus delivers the same word again and again);
//! - a stuck encoder: while the encoder reading stands still, the ideal
//!   actuator has moved by ∫ẋ_I,cmd dt (what the valve was commanded), so
//!   the fluid spring must have compressed by as much: Δx_I = Δx_p + ΔF_a/K
//!   (eq. 5, 8) with Δx_p = 0. A residual |∫ẋ_I,cmd dt − ΔF_a/K| beyond
//!   `stuck_displacement` means the tool moved and the encoder did not.
//!   A tool at rest or pressed against a wall passes: there ∫ẋ_I,cmd dt is
//!   explained by the force change;
//! - a missed deadline: |dt − T_s| > `deadline_tolerance`·T_s;
//! - loss of supply pressure, where a supply sensor is configured;
//! - disagreement between the load cell and the chamber-pressure force
//!   (p1 − p_ref)A1 − (p2 − p_ref)A2, where both exist;
//! - a command from the wrapped controller that is not finite or not in
//!   [−1, 1] (a numerical failure inside the law).
//!
//! A fault latches. From that update on the command is `u_safe` (for a
//! critically lapped hydraulic valve, 0 locks the cylinder: no flow, the
//! load is held by the oil and no supply energy enters), the wrapped
//! controller is not called (its virtual state is frozen, so no stored
//! virtual energy is released), and `Output::status` carries
//! `status::FAULT` plus the cause bits. Leaving the safe state is explicit
//! ([`Supervised::reenable`]): refused while the latest sample still fails a
//! check; otherwise the wrapped state restarts from the measured position
//! and velocity ([`Reenable::reset_to`]) and ρ ramps from `rho_start`·ρ to ρ
//! over `ramp_time`. A time-varying ρ(t) ≥ 0 keeps eq. 4's passivity with
//! the supply rate of the ρ(t) in effect (the storage W of eq. 34 does not
//! depend on ρ), so the ramp adds no energy; it only spares the operator a
//! step in the amplified force. [`Controller::rho_applied`] reports that
//! ρ(t): 0 while latched, the ramp's scale times ρ during it.
//!
//! [`SupervisedN`] is the same for an n-DOF law: each axis' readings
//! checked by that axis' parameters, one latch for every valve.

use super::{status, Controller, ControllerN, Output, OutputN, SensedN};
use crate::actuator::Sensed;
use crate::error::{in_range, non_negative, positive, ParamError};

/// What a controller must offer to be supervised: a restart from measured
/// values, and an update with ρ scaled down (the re-enable ramp).
pub trait Reenable: Controller {
    /// Restarts the state from a sample `s` and a measured plant velocity
    /// `v_p` [m/s]: the virtual mass is put where the tool is and moving
    /// with it (v_E = 0), so it carries no energy of its own into the loop.
    fn reset_to(&self, st: &mut Self::State, s: &Sensed, v_p: f64);
    /// One update with the amplification scaled: F_d = `rho_scale`·ρ·F_h,
    /// `rho_scale` ∈ [0, 1].
    fn update_scaled(&self, st: &mut Self::State, s: &Sensed, dt: f64, rho_scale: f64) -> Output;
}

/// A closed interval a measurement must stay in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
}

impl Range {
    /// No limit.
    pub const ANY: Range = Range { lo: f64::NEG_INFINITY, hi: f64::INFINITY };

    pub const fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }

    #[inline]
    fn contains(&self, x: f64) -> bool {
        x >= self.lo && x <= self.hi
    }

    fn validate(&self, field: &'static str) -> Result<(), ParamError> {
        if self.lo.is_nan() || self.hi.is_nan() || self.lo > self.hi {
            return Err(ParamError { field, requirement: "an interval with lo <= hi", value: self.hi });
        }
        Ok(())
    }
}

/// Redundant force measurement: actuator load cell against the chamber
/// pressures, F_p = (p1 − p_ref) A1 − (p2 − p_ref) A2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceCheck {
    /// Cap-side area A1 [m²].
    pub a1: f64,
    /// Rod-side area A2 [m²].
    pub a2: f64,
    /// Pressure reference [Pa]: 0 for gauge transducers (hydraulics),
    /// atmospheric for absolute ones (pneumatics, eq. 11).
    pub p_ref: f64,
    /// Largest accepted |F_a − F_p| [N]: seal friction between piston and
    /// load cell, transducer error and noise belong in it.
    pub tolerance: f64,
    /// Consecutive samples beyond the tolerance before the fault latches
    /// (noise must not trip it) [-], ≥ 1.
    pub samples: u32,
}

/// Supervisor configuration. Every check can be switched off: ranges by
/// [`Range::ANY`], rates and the stuck-encoder displacement by +∞, stale
/// detection by 0 samples, supply and force checks by `None`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorParams {
    /// Nominal controller period T_s [s].
    pub ts: f64,
    /// Valve command sent while a fault is latched [-], in [−1, 1].
    pub u_safe: f64,
    /// Largest accepted |dt − T_s| as a fraction of T_s [-], in (0, 1].
    pub deadline_tolerance: f64,
    /// Ranges of encoder [m], load cells [N] and chamber pressures [Pa].
    pub x_p: Range,
    pub f_a: Range,
    pub f_h: Range,
    pub pressure: Range,
    /// Largest plausible |dy/dt| of each channel [m/s, N/s, N/s, Pa/s].
    pub max_rate_x_p: f64,
    pub max_rate_f_a: f64,
    pub max_rate_f_h: f64,
    pub max_rate_pressure: f64,
    /// Bit-identical consecutive readings of a noisy channel (load cells,
    /// pressures) that make it stale [-]; 0 = off. Only meaningful where the
    /// channel's noise exceeds its resolution.
    pub stale_samples: u32,
    /// Stuck-encoder residual limit [m] (see the module notes); +∞ = off.
    /// Must exceed what spool lag and valve-model error can explain, a few
    /// tenths of a millimetre on the reference rig.
    pub stuck_displacement: f64,
    /// The rig has chamber-pressure transducers: check p1, p2 for finiteness,
    /// range and rate.
    pub pressures: bool,
    /// Minimum supply pressure [Pa] where a supply sensor exists.
    pub p_s_min: Option<f64>,
    /// Load cell against chamber pressures, where both exist.
    pub force_check: Option<ForceCheck>,
    /// Time constant of the differenced-encoder velocity that a re-enable
    /// restarts the virtual mass with [s] (0: raw difference).
    pub velocity_tau: f64,
    /// Duration of the ρ ramp after a re-enable [s] (0: none).
    pub ramp_time: f64,
    /// ρ scale at the start of the ramp [-], in [0, 1].
    pub rho_start: f64,
}

impl SupervisorParams {
    /// Only the checks that need no rig data: non-finite measurements,
    /// a deadline tolerance of 50 % of T_s, and an invalid inner command.
    /// Safe command 0, ρ ramp from 0 over 0.5 s.
    pub fn new(ts: f64) -> Self {
        Self {
            ts,
            u_safe: 0.0,
            deadline_tolerance: 0.5,
            x_p: Range::ANY,
            f_a: Range::ANY,
            f_h: Range::ANY,
            pressure: Range::ANY,
            max_rate_x_p: f64::INFINITY,
            max_rate_f_a: f64::INFINITY,
            max_rate_f_h: f64::INFINITY,
            max_rate_pressure: f64::INFINITY,
            stale_samples: 0,
            stuck_displacement: f64::INFINITY,
            pressures: false,
            p_s_min: None,
            force_check: None,
            velocity_tau: 5e-3,
            ramp_time: 0.5,
            rho_start: 0.0,
        }
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("ts", self.ts)?;
        in_range("u_safe", self.u_safe, -1.0, 1.0, "in [-1, 1]")?;
        if !(self.deadline_tolerance > 0.0 && self.deadline_tolerance <= 1.0) {
            return Err(ParamError { field: "deadline_tolerance", requirement: "in (0, 1]", value: self.deadline_tolerance });
        }
        self.x_p.validate("x_p")?;
        self.f_a.validate("f_a")?;
        self.f_h.validate("f_h")?;
        self.pressure.validate("pressure")?;
        for (field, v) in [
            ("max_rate_x_p", self.max_rate_x_p),
            ("max_rate_f_a", self.max_rate_f_a),
            ("max_rate_f_h", self.max_rate_f_h),
            ("max_rate_pressure", self.max_rate_pressure),
            ("stuck_displacement", self.stuck_displacement),
        ] {
            // +∞ is allowed: it switches the check off.
            if !(v > 0.0) {
                return Err(ParamError { field, requirement: "> 0 (+inf = off)", value: v });
            }
        }
        if let Some(p) = self.p_s_min {
            positive("p_s_min", p)?;
        }
        if let Some(fc) = self.force_check {
            positive("force_check.a1", fc.a1)?;
            positive("force_check.a2", fc.a2)?;
            in_range("force_check.p_ref", fc.p_ref, -1e9, 1e9, "finite")?;
            positive("force_check.tolerance", fc.tolerance)?;
            if fc.samples == 0 {
                return Err(ParamError { field: "force_check.samples", requirement: ">= 1", value: 0.0 });
            }
        }
        non_negative("velocity_tau", self.velocity_tau)?;
        non_negative("ramp_time", self.ramp_time)?;
        in_range("rho_start", self.rho_start, 0.0, 1.0, "in [0, 1]")?;
        Ok(())
    }
}

/// Bits of [`SupervisedState::channels`]: which measurement tripped.
pub mod channel {
    pub const X_P: u8 = 1 << 0;
    pub const F_A: u8 = 1 << 1;
    pub const F_H: u8 = 1 << 2;
    pub const P1: u8 = 1 << 3;
    pub const P2: u8 = 1 << 4;
    pub const P_S: u8 = 1 << 5;
}

/// Number of channels tracked for staleness: F_a, F_h, p1, p2, p_s.
const N_STALE: usize = 5;

/// Limits no human power amplifier comes near, applied whatever the
/// configured ranges: a reading beyond them is a broken sensor, and keeping
/// the wrapped law's arithmetic far from overflow (K·T_s² terms, squares of
/// forces) is what lets it stay total. Position [m], force [N], pressure [Pa].
const SANE_X: f64 = 1e3;
const SANE_F: f64 = 1e8;
const SANE_P: f64 = 1e10;

/// What one axis' checks remember between samples: the previous sample,
/// the stale counters, the stuck-encoder window, the force-agreement count
/// and the differenced-encoder velocity. [`Supervised`] keeps one,
/// [`SupervisedN`] one per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisMonitor {
    /// Differenced-encoder velocity [m/s, or rad/s on a revolute joint].
    pub v_meas: f64,
    prev: Sensed,
    prev_ok: bool,
    stale: [u32; N_STALE],
    // Stuck-encoder window: reading, F_a and ∫ẋ_I,cmd dt since the encoder last moved.
    enc_x: f64,
    enc_f_a: f64,
    enc_disp: f64,
    mismatch: u32,
}

impl AxisMonitor {
    fn new(s: &Sensed, ok: bool) -> Self {
        Self { v_meas: 0.0, prev: *s, prev_ok: ok, stale: [0; N_STALE], enc_x: s.x_p, enc_f_a: s.f_a, enc_disp: 0.0, mismatch: 0 }
    }

    /// After a re-enable: the stuck-encoder window and the force-agreement
    /// count start again at `s`.
    fn restart(&mut self, s: &Sensed) {
        self.mismatch = 0;
        self.enc_x = s.x_p;
        self.enc_f_a = s.f_a;
        self.enc_disp = 0.0;
    }
}

/// One axis' checks: its parameters and what follows from them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct AxisChecks {
    p: SupervisorParams,
    // At the nominal period: 1/T_s and the velocity filter's gain
    // T_s/(τ + T_s), so that an on-time sample costs no division.
    inv_ts: f64,
    alpha_ts: f64,
    // Each channel's configured range intersected with its sanity limit
    // (x_p, F_a, F_h, pressure, p_s), for the screen in `check`.
    lim: [Range; 5],
}

/// `r` ∩ [−sane, sane]: y is in it exactly when `r.contains(y) && |y| <= sane`
/// (empty, lo > hi, if they do not meet; then nothing is in it).
fn within(r: Range, sane: f64) -> Range {
    Range { lo: r.lo.max(-sane), hi: r.hi.min(sane) }
}

#[inline]
fn finite3(s: &Sensed) -> bool {
    s.x_p.is_finite() && s.f_a.is_finite() && s.f_h.is_finite()
}

impl AxisChecks {
    fn new(p: SupervisorParams) -> Result<Self, ParamError> {
        p.validate()?;
        let lim = [within(p.x_p, SANE_X), within(p.f_a, SANE_F), within(p.f_h, SANE_F), within(p.pressure, SANE_P), within(Range::ANY, SANE_P)];
        Ok(Self { p, inv_ts: 1.0 / p.ts, alpha_ts: p.ts / (p.velocity_tau + p.ts), lim })
    }

    /// The re-enable ramp after `dt` more seconds of it: (time into the
    /// ramp, ρ scale), the scale 1 once it is over.
    #[inline]
    fn ramp(&self, ramp: f64, dt: f64) -> (f64, f64) {
        if ramp < self.p.ramp_time {
            let ramp = ramp + dt;
            (ramp, self.scale_at(ramp))
        } else {
            (ramp, 1.0)
        }
    }

    /// The ramp's ρ scale `ramp` seconds into it: from `rho_start` to 1
    /// over `ramp_time`, then 1.
    #[inline]
    fn scale_at(&self, ramp: f64) -> f64 {
        self.p.rho_start + (1.0 - self.p.rho_start) * (ramp / self.p.ramp_time).min(1.0)
    }

    /// The ρ scale the last update applied, from the latched cause and the
    /// time into the ramp after it: 0 while latched (the law is not run),
    /// the ramp's scale during it, 1 after.
    #[inline]
    fn rho_scale(&self, cause: u32, ramp: f64) -> f64 {
        if cause != 0 {
            0.0
        } else if ramp < self.p.ramp_time {
            self.scale_at(ramp)
        } else {
            1.0
        }
    }

    /// Every check on one sample; updates the history it needs. `xd` gives
    /// the ideal-actuator speed the command now applied implies (0 when no
    /// law command is applied), `k` the fluid-spring stiffness the law
    /// used [N/m]: the stuck-encoder check's inputs. Returns the violated
    /// cause bits and the channels involved.
    #[inline]
    fn check(&self, m: &mut AxisMonitor, s: &Sensed, dt: f64, xd: impl Fn() -> f64, k: f64) -> (u32, u8) {
        if self.screen(m, s, dt, &xd, k) {
            (0, 0)
        } else {
            self.check_each(m, s, dt, &xd, k)
        }
    }

    /// The common case of [`Self::check_each`] at a fraction of its cost: every
    /// check is evaluated, branch-free, for a sample that violates none of
    /// them. If the sample passes every one, the history is updated exactly
    /// as `check_each` would update it and the answer is true ("no
    /// violation"); otherwise nothing is changed and the answer is false, and
    /// `check_each` then classifies the sample from the untouched history.
    /// Conservative by construction: any doubt (a non-finite value, the first
    /// sample after one, a bad period) goes to `check_each`.
    #[inline]
    fn screen(&self, m: &mut AxisMonitor, s: &Sensed, dt: f64, xd: &impl Fn() -> f64, k: f64) -> bool {
        let p = &self.p;
        // Period: finite, positive, on time (NaN and ±∞ fail the comparison).
        let mut ok = m.prev_ok & (dt > 0.0) & ((dt - p.ts).abs() <= p.deadline_tolerance * p.ts);
        let h = dt;
        let q = &m.prev;
        let n = p.stale_samples;
        // In range and sane (which also means finite), at a plausible rate.
        #[inline(always)]
        fn fine(y: f64, y0: f64, lim: Range, rate_h: f64) -> bool {
            (y >= lim.lo) & (y <= lim.hi) & ((y - y0).abs() <= rate_h)
        }
        // The stale counter after this sample, and whether it is still below the limit.
        #[inline(always)]
        fn count(y: f64, y0: f64, c: u32, n: u32) -> (u32, bool) {
            let c = if y.to_bits() == y0.to_bits() { c.saturating_add(1) } else { 0 };
            (c, (n == 0) | (c < n))
        }
        ok &= fine(s.x_p, q.x_p, self.lim[0], p.max_rate_x_p * h);
        ok &= fine(s.f_a, q.f_a, self.lim[1], p.max_rate_f_a * h);
        ok &= fine(s.f_h, q.f_h, self.lim[2], p.max_rate_f_h * h);
        let [n_fa, n_fh, n_p1, n_p2, n_ps] = m.stale;
        let (c_fa, ok_fa) = count(s.f_a, q.f_a, n_fa, n);
        let (c_fh, ok_fh) = count(s.f_h, q.f_h, n_fh, n);
        ok &= ok_fa & ok_fh;
        let mut stale = [c_fa, c_fh, n_p1, n_p2, n_ps];
        if p.pressures || p.force_check.is_some() {
            let rate_h = p.max_rate_pressure * h;
            ok &= fine(s.p1, q.p1, self.lim[3], rate_h) & fine(s.p2, q.p2, self.lim[3], rate_h);
            let (c_p1, ok_p1) = count(s.p1, q.p1, n_p1, n);
            let (c_p2, ok_p2) = count(s.p2, q.p2, n_p2, n);
            ok &= ok_p1 & ok_p2;
            (stale[2], stale[3]) = (c_p1, c_p2);
        }
        if let Some(p_min) = p.p_s_min {
            // No rate limit on the supply; below p_min is a loss of supply.
            ok &= (s.p_s >= self.lim[4].lo) & (s.p_s <= self.lim[4].hi) & (s.p_s >= p_min);
            let (c_ps, ok_ps) = count(s.p_s, q.p_s, n_ps, n);
            ok &= ok_ps;
            stale[4] = c_ps;
        }
        let mut mismatch = m.mismatch;
        if let Some(fc) = p.force_check {
            let f_p = (s.p1 - fc.p_ref) * fc.a1 - (s.p2 - fc.p_ref) * fc.a2;
            mismatch = if (s.f_a - f_p).abs() > fc.tolerance { mismatch.saturating_add(1) } else { 0 };
            ok &= mismatch < fc.samples;
        }
        // Stuck encoder (see `check_each`).
        let still = s.x_p.to_bits() == m.enc_x.to_bits();
        let mut enc_disp = 0.0;
        if still {
            let xd = xd();
            enc_disp = m.enc_disp + if xd.is_finite() { xd * h } else { 0.0 };
            if k.is_finite() && k > 0.0 {
                let r = enc_disp * k - (s.f_a - m.enc_f_a);
                ok &= !(r.abs() > p.stuck_displacement * k);
            }
        }
        if !ok {
            return false;
        }
        // Passed: the history as `check_each` leaves it for such a sample.
        m.stale = stale;
        m.mismatch = mismatch;
        if still {
            m.enc_disp = enc_disp;
        } else {
            m.enc_x = s.x_p;
            m.enc_f_a = s.f_a;
            m.enc_disp = 0.0;
        }
        let (inv_h, a) = if h == p.ts { (self.inv_ts, self.alpha_ts) } else { (1.0 / h, h / (p.velocity_tau + h)) };
        let raw = (s.x_p - m.prev.x_p) * inv_h;
        m.v_meas += a * (raw - m.v_meas);
        m.prev = *s;
        true
    }

    /// Every check on one sample, one by one, with its cause bits and
    /// channels; updates the history it needs.
    fn check_each(&self, m: &mut AxisMonitor, s: &Sensed, dt: f64, xd: &impl Fn() -> f64, k: f64) -> (u32, u8) {
        use channel::*;
        let p = &self.p;
        let mut v = 0u32;
        let mut ch = 0u8;

        // Timing first: the rate checks need a usable dt.
        let dt_ok = dt.is_finite() && dt > 0.0;
        if !dt_ok {
            v |= status::DEADLINE | status::BAD_PERIOD;
        } else if (dt - p.ts).abs() > p.deadline_tolerance * p.ts {
            v |= status::DEADLINE;
        }
        let h = if dt_ok { dt } else { p.ts };

        let pressures = p.pressures || p.force_check.is_some();
        let supply = p.p_s_min.is_some();
        // One channel: finite, in range, plausible rate, not stale.
        // Written out per channel (no table to walk) to keep the update short.
        let stale_n = p.stale_samples;
        let prev_ok = m.prev_ok;
        let mut all_finite = true;
        #[allow(clippy::too_many_arguments)]
        #[inline(always)]
        fn one(y: f64, y0: f64, range: Range, sane: f64, rate_h: f64, prev_ok: bool, stale: Option<(&mut u32, u32)>, bit: u8, v: &mut u32, ch: &mut u8) -> bool {
            if !y.is_finite() {
                *v |= status::NONFINITE_INPUT;
                *ch |= bit;
                return false;
            }
            if !range.contains(y) || y.abs() > sane {
                *v |= status::OUT_OF_RANGE;
                *ch |= bit;
            }
            if prev_ok && y0.is_finite() && (y - y0).abs() > rate_h {
                *v |= status::RATE;
                *ch |= bit;
            }
            if let Some((count, n)) = stale {
                // Bit-identical repeats: a live noisy channel never does this for long.
                *count = if y.to_bits() == y0.to_bits() { count.saturating_add(1) } else { 0 };
                if n > 0 && *count >= n {
                    *v |= status::STUCK;
                    *ch |= bit;
                }
            }
            true
        }
        let q = m.prev;
        let [s_fa, s_fh, s_p1, s_p2, s_ps] = &mut m.stale;
        all_finite &= one(s.x_p, q.x_p, p.x_p, SANE_X, p.max_rate_x_p * h, prev_ok, None, X_P, &mut v, &mut ch);
        all_finite &= one(s.f_a, q.f_a, p.f_a, SANE_F, p.max_rate_f_a * h, prev_ok, Some((s_fa, stale_n)), F_A, &mut v, &mut ch);
        all_finite &= one(s.f_h, q.f_h, p.f_h, SANE_F, p.max_rate_f_h * h, prev_ok, Some((s_fh, stale_n)), F_H, &mut v, &mut ch);
        if pressures {
            all_finite &= one(s.p1, q.p1, p.pressure, SANE_P, p.max_rate_pressure * h, prev_ok, Some((s_p1, stale_n)), P1, &mut v, &mut ch);
            all_finite &= one(s.p2, q.p2, p.pressure, SANE_P, p.max_rate_pressure * h, prev_ok, Some((s_p2, stale_n)), P2, &mut v, &mut ch);
        }
        if supply {
            all_finite &= one(s.p_s, q.p_s, Range::ANY, SANE_P, f64::INFINITY, prev_ok, Some((s_ps, stale_n)), P_S, &mut v, &mut ch);
        }

        if let Some(p_min) = p.p_s_min {
            if s.p_s.is_finite() && s.p_s < p_min {
                v |= status::SUPPLY_LOST;
                ch |= P_S;
            }
        }

        if let Some(fc) = p.force_check {
            if s.p1.is_finite() && s.p2.is_finite() && s.f_a.is_finite() {
                let f_p = (s.p1 - fc.p_ref) * fc.a1 - (s.p2 - fc.p_ref) * fc.a2;
                m.mismatch = if (s.f_a - f_p).abs() > fc.tolerance { m.mismatch.saturating_add(1) } else { 0 };
                if m.mismatch >= fc.samples {
                    v |= status::FORCE_MISMATCH;
                    ch |= F_A | P1 | P2;
                }
            }
        }

        // Stuck encoder: the valve moved the ideal actuator by enc_disp since
        // the encoder last changed; the fluid spring must account for it.
        if s.x_p.is_finite() && s.f_a.is_finite() {
            if s.x_p.to_bits() == m.enc_x.to_bits() {
                let xd = xd();
                m.enc_disp += if xd.is_finite() { xd * h } else { 0.0 };
                if k.is_finite() && k > 0.0 {
                    // |∫ẋ_I dt − ΔF_a/K| > limit, times K (> 0): no division.
                    let r = m.enc_disp * k - (s.f_a - m.enc_f_a);
                    if r.abs() > p.stuck_displacement * k {
                        v |= status::STUCK;
                        ch |= X_P;
                    }
                }
            } else {
                m.enc_x = s.x_p;
                m.enc_f_a = s.f_a;
                m.enc_disp = 0.0;
            }
        }

        // Differenced-encoder velocity for a re-enable.
        if m.prev_ok && s.x_p.is_finite() {
            let (inv_h, a) = if h == p.ts { (self.inv_ts, self.alpha_ts) } else { (1.0 / h, h / (p.velocity_tau + h)) };
            let raw = (s.x_p - m.prev.x_p) * inv_h;
            // A degenerate period (dt ≈ 5e-324: 1/dt = ∞) must not leave the
            // filter NaN for good; that sample simply does not update it.
            let next = m.v_meas + a * (raw - m.v_meas);
            if next.is_finite() {
                m.v_meas = next;
            }
        }
        if all_finite {
            m.prev = *s;
            m.prev_ok = true;
        } else {
            m.prev_ok = false;
        }
        (v, ch)
    }
}

/// Supervisor state around the wrapped controller's state: one axis'
/// (`Output`, one channel set, one monitor) by default; [`SupervisedNState`]
/// is the same for N axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisedState<S, O = Output, Ch = u8, M = AxisMonitor> {
    /// The wrapped controller's state (frozen while a fault is latched).
    pub inner: S,
    /// Latched cause bits (0: running). Kept until a re-enable.
    pub cause: u32,
    /// Channels that caused the latched fault ([`channel`] bits; per axis on N axes).
    pub channels: Ch,
    /// Violations found in the latest sample (what a re-enable is judged on).
    pub last_violations: u32,
    /// Time since the last re-enable while ρ ramps [s]; ≥ ramp_time when done.
    pub ramp: f64,
    /// Last output of the wrapped controller (x_v, v_v are the frozen values).
    pub last: O,
    /// The checks' history (the differenced-encoder velocity among it), per axis.
    pub mon: M,
    /// `last` is the law's output for the command now applied (not a
    /// latched fault's): the commanded ideal-actuator speed follows from it.
    cmd_valid: bool,
}

/// [`SupervisedN`]'s state.
pub type SupervisedNState<S, const N: usize> = SupervisedState<S, OutputN<N>, [u8; N], [AxisMonitor; N]>;

impl<S, O: Copy, Ch: Copy, M> SupervisedState<S, O, Ch, M> {
    /// One update of the latch around the law, both supervisors' flow:
    /// latched, only the checks run (a re-enable is judged on them);
    /// otherwise the checks, then the law (`law` gets the ramp's ρ scale
    /// while it lasts), whose command must pass `valid` and carry no
    /// INVALID_OUTPUT of its own. None: send the
    /// safe command. `none` is "no channel"; `bits` reaches an output's status.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn step(
        &mut self,
        c: &AxisChecks,
        dt: f64,
        none: Ch,
        check: impl Fn(&mut Self) -> (u32, Ch),
        law: impl FnOnce(&mut S, Option<f64>) -> O,
        valid: impl FnOnce(&O) -> bool,
        bits: impl Fn(&mut O) -> &mut u32,
    ) -> Option<O> {
        // Checks first (one call: it inlines), then the law on its own
        // state in place: a copy of the law's state (the valve model's
        // command history is most of it) would double the update's stack
        // on a small target.
        let (viol, ch) = check(self);
        self.last_violations = viol;
        if self.cause != 0 {
            // Latched: the valve stays safe and the law is not run.
            self.cmd_valid = false;
            return None;
        }
        // ρ scale of the re-enable ramp (1 once it is over).
        let (ramp, k) = c.ramp(self.ramp, dt);
        let ramping = k < 1.0;
        if viol != 0 {
            self.cause = viol;
            self.channels = ch;
            self.cmd_valid = false;
            return None;
        }
        let mut out = law(&mut self.inner, ramping.then_some(k));
        self.ramp = ramp;
        // The law's own guard (a non-finite intermediate: it sent its safe
        // command) latches like a command that fails `valid`.
        let guarded = *bits(&mut out) & status::INVALID_OUTPUT != 0;
        if guarded || !valid(&out) {
            self.cause = status::INVALID_OUTPUT;
            self.channels = none;
            self.cmd_valid = false;
            return None;
        }
        self.last = out;
        self.cmd_valid = true;
        if ramping {
            *bits(&mut out) |= status::RAMPING;
        }
        Some(out)
    }

    /// A re-enable: refused while the latest sample is not `finite` or
    /// failed a check; otherwise `restart` puts the law and the checks'
    /// history at the sample, and the ramp begins.
    fn release(&mut self, finite: bool, none: Ch, restart: impl FnOnce(&mut Self)) -> Result<(), u32> {
        if self.cause == 0 {
            return Ok(());
        }
        if !finite {
            return Err(self.last_violations | status::NONFINITE_INPUT);
        }
        if self.last_violations != 0 {
            return Err(self.last_violations);
        }
        restart(self);
        self.cause = 0;
        self.channels = none;
        self.ramp = 0.0;
        self.cmd_valid = false;
        Ok(())
    }
}

/// A controller with fault supervision. Implements [`Controller`] itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Supervised<C> {
    inner: C,
    c: AxisChecks,
}

impl<C: Reenable> Supervised<C> {
    /// Validates the supervisor parameters.
    pub fn new(inner: C, p: SupervisorParams) -> Result<Self, ParamError> {
        Ok(Self { inner, c: AxisChecks::new(p)? })
    }

    pub fn inner(&self) -> &C {
        &self.inner
    }

    pub fn params(&self) -> &SupervisorParams {
        &self.c.p
    }

    /// Is a fault latched?
    pub fn faulted(&self, st: &SupervisedState<C::State>) -> bool {
        st.cause != 0
    }

    /// Leaves the safe state, if the latest sample `s` (the one the last
    /// update saw) passes every check: the wrapped controller restarts from
    /// `s` and the measured velocity, and ρ ramps up. Returns the violations
    /// that refuse it otherwise. Nothing happens when no fault is latched.
    pub fn reenable(&self, st: &mut SupervisedState<C::State>, s: &Sensed) -> Result<(), u32> {
        st.release(finite3(s), 0, |st| {
            let v = if st.mon.v_meas.is_finite() { st.mon.v_meas } else { 0.0 };
            self.inner.reset_to(&mut st.inner, s, v);
            st.mon.restart(s);
            st.last = Output { x_v: s.x_p, v_v: v, ..st.last };
        })
    }

    /// Every check on one sample (see [`AxisChecks::check`]).
    #[inline]
    fn check(&self, st: &mut SupervisedState<C::State>, s: &Sensed, dt: f64) -> (u32, u8) {
        let (last, valid) = (&st.last, st.cmd_valid);
        // ẋ_I the last command implied: γ_q u = u1 + (γ_q/γ1) v_v (eq. 32).
        let xd = || if valid { last.u1 + last.v_v / last.gamma_ratio } else { 0.0 };
        self.c.check(&mut st.mon, s, dt, xd, last.stiffness)
    }

    #[inline]
    fn safe(&self, st: &SupervisedState<C::State>) -> Output {
        Output {
            u: self.c.p.u_safe,
            status: status::FAULT | st.cause,
            f_d: 0.0,
            x_v: st.last.x_v,
            v_v: st.last.v_v,
            v_p_hat: st.mon.v_meas,
            u1: 0.0,
            gamma_ratio: st.last.gamma_ratio,
            stiffness: st.last.stiffness,
            c_v: st.last.c_v,
            e_port: st.last.e_port,
        }
    }
}

impl<C: Reenable> Controller for Supervised<C> {
    type State = SupervisedState<C::State>;

    /// Starts running if the first sample is finite; otherwise starts with
    /// the fault latched (a re-enable is then needed).
    fn init(&self, s: &Sensed) -> Self::State {
        let ok = finite3(s);
        let inner = self.inner.init(&if ok { *s } else { Sensed::new(0.0, 0.0, 0.0) });
        SupervisedState {
            inner,
            cause: if ok { 0 } else { status::NONFINITE_INPUT },
            channels: 0,
            last_violations: if ok { 0 } else { status::NONFINITE_INPUT },
            ramp: self.c.p.ramp_time,
            last: Output { x_v: if ok { s.x_p } else { 0.0 }, gamma_ratio: 1.0, ..Output::default() },
            mon: AxisMonitor::new(s, ok),
            cmd_valid: false,
        }
    }

    fn update(&self, st: &mut Self::State, s: &Sensed, dt: f64) -> Output {
        let law = |inner: &mut C::State, k: Option<f64>| match k {
            Some(k) => self.inner.update_scaled(inner, s, dt, k),
            None => self.inner.update(inner, s, dt),
        };
        let out = st.step(&self.c, dt, 0, |st| self.check(st, s, dt), law, |o| o.u.is_finite() && (-1.0..=1.0).contains(&o.u), |o| &mut o.status);
        out.unwrap_or_else(|| self.safe(st))
    }

    fn rho(&self) -> f64 {
        self.inner.rho()
    }
    fn m_v(&self) -> f64 {
        self.inner.m_v()
    }
    fn rho_applied(&self, st: &Self::State) -> f64 {
        self.c.rho_scale(st.cause, st.ramp) * self.inner.rho()
    }
    fn fluid_storage(&self, s: &Sensed) -> f64 {
        self.inner.fluid_storage(s)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        self.inner.gamma_1(u_nonneg, s)
    }
}

/// What the supervisor needs of an n-DOF controller, as [`Reenable`] of a
/// one-axis one.
pub trait ReenableN<const N: usize>: ControllerN<N> {
    /// Restarts the state from the samples `s` and the measured joint
    /// velocities `v`: the virtual system is put where the mechanism is and
    /// moving with it, so it carries no energy of its own into the loop.
    fn reset_to(&self, st: &mut Self::State, s: &SensedN<N>, v: &[f64; N]);
    /// One update with the amplification scaled by `rho_scale` ∈ [0, 1].
    fn update_scaled(&self, st: &mut Self::State, s: &SensedN<N>, dt: f64, rho_scale: f64) -> OutputN<N>;
}

/// An n-DOF controller with fault supervision: each axis' readings (joint
/// encoder, the actuator's load cell, the handle load cell along the axis,
/// the actuator's pressures and supply) are checked as [`Supervised`]
/// checks its one axis, with that axis' [`SupervisorParams`]. A fault on
/// any axis latches every valve at its own `u_safe`: the virtual system is
/// one for all joints, so one bad channel leaves no axis' command to trust.
/// Re-enable, ρ ramp and period are the rig's, and must agree across axes.
///
/// The stuck-encoder check of axis i compares joint i's encoder with
/// actuator i's commanded motion and load cell: it assumes actuator i's
/// coordinate depends on joint i alone (a diagonal J_a, as on the polar
/// arm, arm.rs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisedN<C, const N: usize> {
    inner: C,
    axes: [AxisChecks; N],
}

impl<C: ReenableN<N>, const N: usize> SupervisedN<C, N> {
    /// Validates each axis' parameters; the error carries the axis index.
    /// `ts`, `ramp_time` and `rho_start` must be those of axis 0.
    pub fn new(inner: C, p: [SupervisorParams; N]) -> Result<Self, (usize, ParamError)> {
        let mut axes = [AxisChecks::new(SupervisorParams::new(1.0)).expect("the default checks are valid"); N];
        for (i, pi) in p.iter().enumerate() {
            axes[i] = AxisChecks::new(*pi).map_err(|e| (i, e))?;
            for (field, a, b) in [("ts", pi.ts, p[0].ts), ("ramp_time", pi.ramp_time, p[0].ramp_time), ("rho_start", pi.rho_start, p[0].rho_start)] {
                if a != b {
                    return Err((i, ParamError { field, requirement: "equal to axis 0's (it is the rig's)", value: a }));
                }
            }
        }
        Ok(Self { inner, axes })
    }

    pub fn inner(&self) -> &C {
        &self.inner
    }

    /// Axis `i`'s parameters.
    pub fn params(&self, i: usize) -> &SupervisorParams {
        &self.axes[i].p
    }

    /// The amplification the last update applied (see [`Controller::rho_applied`]).
    pub fn rho_applied(&self, st: &SupervisedNState<C::State, N>) -> f64 {
        self.axes[0].rho_scale(st.cause, st.ramp) * self.inner.rho()
    }

    /// Is a fault latched?
    pub fn faulted(&self, st: &SupervisedNState<C::State, N>) -> bool {
        st.cause != 0
    }

    /// Starts running if every first sample is finite; otherwise latched.
    pub fn init(&self, s: &[Sensed; N]) -> SupervisedNState<C::State, N> {
        let ok = s.iter().all(finite3);
        let sn = SensedN::of_axes(s);
        let inner = self.inner.init(&if ok { sn } else { SensedN { q: [0.0; N], f_a: [0.0; N], f_h: [0.0; N] } });
        let bad = if ok { 0 } else { status::NONFINITE_INPUT };
        SupervisedNState {
            inner,
            cause: bad,
            channels: [0; N],
            last_violations: bad,
            ramp: self.axes[0].p.ramp_time,
            last: OutputN { q_v: if ok { sn.q } else { [0.0; N] }, gamma_ratio: [1.0; N], ..OutputN::default() },
            mon: core::array::from_fn(|i| AxisMonitor::new(&s[i], ok)),
            cmd_valid: false,
        }
    }

    /// Every axis' checks on its sample.
    #[inline]
    fn check(&self, st: &mut SupervisedNState<C::State, N>, s: &[Sensed; N], dt: f64) -> (u32, [u8; N]) {
        let mut v = 0;
        let mut ch = [0; N];
        for i in 0..N {
            let (xd, valid) = (st.last.xd_i[i], st.cmd_valid);
            let (vi, ci) = self.axes[i].check(&mut st.mon[i], &s[i], dt, || if valid { xd } else { 0.0 }, st.last.stiffness[i]);
            v |= vi;
            ch[i] = ci;
        }
        (v, ch)
    }

    fn safe(&self, st: &SupervisedNState<C::State, N>) -> OutputN<N> {
        OutputN {
            u: core::array::from_fn(|i| self.axes[i].p.u_safe),
            status: status::FAULT | st.cause,
            q_v: st.last.q_v,
            v_v: st.last.v_v,
            v_hat: st.mon.map(|m| m.v_meas),
            gamma_ratio: st.last.gamma_ratio,
            stiffness: st.last.stiffness,
            ..OutputN::default()
        }
    }

    /// One control period: the checks of every axis, then the law (see
    /// [`Supervised`]'s update).
    pub fn update(&self, st: &mut SupervisedNState<C::State, N>, s: &[Sensed; N], dt: f64) -> OutputN<N> {
        let sn = SensedN::of_axes(s);
        let law = |inner: &mut C::State, k: Option<f64>| match k {
            Some(k) => self.inner.update_scaled(inner, &sn, dt, k),
            None => self.inner.update(inner, &sn, dt),
        };
        let valid = |o: &OutputN<N>| o.u.iter().all(|u| u.is_finite() && (-1.0..=1.0).contains(u));
        let out = st.step(&self.axes[0], dt, [0; N], |st| self.check(st, s, dt), law, valid, |o| &mut o.status);
        out.unwrap_or_else(|| self.safe(st))
    }

    /// Leaves the safe state if the latest samples pass every check (see
    /// [`Supervised::reenable`]); the law restarts from `s` and the
    /// differenced-encoder joint velocities.
    pub fn reenable(&self, st: &mut SupervisedNState<C::State, N>, s: &[Sensed; N]) -> Result<(), u32> {
        st.release(s.iter().all(finite3), [0; N], |st| {
            let v = st.mon.map(|m| if m.v_meas.is_finite() { m.v_meas } else { 0.0 });
            let sn = SensedN::of_axes(s);
            self.inner.reset_to(&mut st.inner, &sn, &v);
            for (m, si) in st.mon.iter_mut().zip(s) {
                m.restart(si);
            }
            st.last = OutputN { q_v: sn.q, v_v: v, ..st.last };
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Coordination, CoordinationParams, Discretisation};
    use crate::estimator::ObserverParams;
    use crate::hydraulic::HydraulicModel;

    const TS: f64 = 1e-3;
    const A1: f64 = 4.91e-4;
    const A2: f64 = 3.78e-4;

    fn law() -> Coordination<HydraulicModel> {
        let m = HydraulicModel::new(A1, A2, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap();
        let obs = ObserverParams::new(20.0, 300.0).unwrap();
        Coordination::new(CoordinationParams::new(m, 3.0, 2.0, 400.0, 100.0, 0.9, obs, TS, Discretisation::Implicit).unwrap())
    }

    fn rig_params() -> SupervisorParams {
        let mut p = SupervisorParams::new(TS);
        p.deadline_tolerance = 0.25;
        p.x_p = Range::new(-0.11, 0.11);
        p.f_a = Range::new(-4000.0, 4000.0);
        p.f_h = Range::new(-500.0, 500.0);
        p.pressure = Range::new(-1e5, 8e6);
        p.max_rate_x_p = 2.0;
        p.max_rate_f_a = 5e6;
        p.max_rate_f_h = 2e5;
        p.max_rate_pressure = 1e10;
        p.stale_samples = 20;
        p.stuck_displacement = 2e-3;
        p.pressures = true;
        p.p_s_min = Some(5e6);
        p.force_check = Some(ForceCheck { a1: A1, a2: A2, p_ref: 0.0, tolerance: 100.0, samples: 3 });
        p
    }

    /// A healthy sample at step k: slow motion, noisy forces, consistent pressures.
    fn healthy(k: u32) -> Sensed {
        let t = k as f64 * TS;
        let noise = |seed: u32| (((seed.wrapping_mul(2654435761)) >> 8) as f64 / (1u32 << 24) as f64 - 0.5) * 0.2;
        let x_p = (libm::sin(t) * 1e-2 * 1e6).round() / 1e6;
        let f_a = 150.0 + noise(k);
        let p2 = 3.5e6 + noise(k + 7) * 10.0;
        let p1 = (f_a + p2 * A2) / A1;
        Sensed { x_p, f_a, f_h: 50.0 + noise(k + 3), p1, p2, p_s: 6.895e6 + noise(k + 11) * 1e3 }
    }

    fn run_to(sup: &Supervised<Coordination<HydraulicModel>>, n: u32, st: &mut SupervisedState<crate::control::CoordinationState>) {
        for k in 1..=n {
            let o = sup.update(st, &healthy(k), TS);
            assert_eq!(o.status & status::FAULTS, 0, "healthy sample {k} tripped: {:#x}", o.status);
        }
    }

    fn trips(mutate: impl Fn(&mut Sensed, &mut f64), want: u32) {
        let sup = Supervised::new(law(), rig_params()).unwrap();
        let mut st = sup.init(&healthy(0));
        run_to(&sup, 100, &mut st);
        let before = st.inner;
        let mut s = healthy(101);
        let mut dt = TS;
        mutate(&mut s, &mut dt);
        let o = sup.update(&mut st, &s, dt);
        assert_eq!(o.u, 0.0, "safe command in the same update");
        assert!(o.status & status::FAULT != 0 && o.status & want != 0, "status {:#x}, wanted {want:#x}", o.status);
        assert_eq!(st.inner, before, "virtual state must be frozen");
        // Latched: healthy samples keep the safe command until re-enable.
        for k in 102..110 {
            let o = sup.update(&mut st, &healthy(k), TS);
            assert!(o.status & status::FAULT != 0 && o.status & want != 0 && o.u == 0.0);
        }
        assert_eq!(st.inner, before);
    }

    #[test]
    fn every_fault_class_latches_the_safe_command() {
        trips(|s, _| s.f_a = f64::NAN, status::NONFINITE_INPUT);
        trips(|s, _| s.x_p = f64::INFINITY, status::NONFINITE_INPUT);
        trips(|s, _| s.p_s = f64::NAN, status::NONFINITE_INPUT);
        trips(|s, _| s.f_h = 900.0, status::OUT_OF_RANGE);
        trips(|s, _| s.x_p = 0.2, status::OUT_OF_RANGE);
        trips(|s, _| s.x_p += 5e-3, status::RATE); // 5 m/s for one sample
        trips(|_, dt| *dt = 2.0 * TS, status::DEADLINE);
        trips(|_, dt| *dt = f64::NAN, status::DEADLINE);
        trips(|s, _| s.p_s = 2.0e6, status::SUPPLY_LOST);
    }

    #[test]
    fn a_degenerate_period_does_not_poison_the_reenable_velocity() {
        // dt = 5e-324 makes 1/dt infinite: the sample is a deadline fault, and
        // the differenced-encoder velocity a re-enable starts from stays finite.
        let sup = Supervised::new(law(), rig_params()).unwrap();
        let mut st = sup.init(&healthy(0));
        run_to(&sup, 50, &mut st);
        let o = sup.update(&mut st, &healthy(51), 5e-324);
        assert!(o.status & status::DEADLINE != 0);
        for k in 52..60 {
            sup.update(&mut st, &healthy(k), TS);
        }
        assert!(st.mon.v_meas.is_finite(), "v_meas = {}", st.mon.v_meas);
    }

    #[test]
    fn force_mismatch_needs_consecutive_samples() {
        let sup = Supervised::new(law(), rig_params()).unwrap();
        let mut st = sup.init(&healthy(0));
        run_to(&sup, 50, &mut st);
        // Two samples off, then back: noise, not a fault.
        for k in 51..53 {
            let mut s = healthy(k);
            s.f_a += 500.0;
            s.p1 = healthy(k).p1; // pressures disagree with the load cell
            assert_eq!(sup.update(&mut st, &s, TS).status & status::FAULT, 0);
        }
        run_to(&sup, 60, &mut st);
        for k in 61..64 {
            let mut s = healthy(k);
            s.p1 -= 1000.0 / A1; // pressure transducer drifts by 1 kN equivalent
            let o = sup.update(&mut st, &s, TS);
            assert_eq!(o.status & status::FORCE_MISMATCH != 0, k == 63, "k={k} {:#x}", o.status);
        }
    }

    #[test]
    fn stale_load_cell_is_detected() {
        let sup = Supervised::new(law(), rig_params()).unwrap();
        let mut st = sup.init(&healthy(0));
        run_to(&sup, 30, &mut st);
        let frozen = healthy(30).f_h;
        let mut tripped_at = None;
        for k in 31..80 {
            let mut s = healthy(k);
            s.f_h = frozen;
            let o = sup.update(&mut st, &s, TS);
            if o.status & status::STUCK != 0 {
                tripped_at = Some(k);
                break;
            }
        }
        assert_eq!(tripped_at, Some(30 + 20), "stale after stale_samples repeats");
        assert!(st.channels & channel::F_H != 0);
    }

    #[test]
    fn stuck_encoder_is_detected_while_the_valve_drives_and_not_at_rest() {
        let sup = Supervised::new(law(), rig_params()).unwrap();
        // At rest with constant forces: the encoder stands still legitimately.
        let rest = |k: u32| Sensed { x_p: 0.01, ..healthy(k) };
        let mut st = sup.init(&rest(0));
        for k in 1..2000 {
            let o = sup.update(&mut st, &rest(k), TS);
            assert_eq!(o.status & status::FAULTS, 0, "k={k} {:#x}", o.status);
        }
        // The operator pushes (F_h up): the law opens the valve, the tool
        // would move, the encoder does not; the force stays (no wall).
        let mut tripped = false;
        for k in 2000..2400 {
            let s = Sensed { f_h: 100.0 + healthy(k).f_h, ..rest(k) };
            let o = sup.update(&mut st, &s, TS);
            if o.status & status::STUCK != 0 {
                tripped = true;
                assert!(st.channels & channel::X_P != 0);
                break;
            }
        }
        assert!(tripped, "stuck encoder not detected");
    }

    #[test]
    fn reenable_is_refused_while_faulty_then_resets_and_ramps_rho() {
        let sup = Supervised::new(law(), rig_params()).unwrap();
        let mut st = sup.init(&healthy(0));
        run_to(&sup, 100, &mut st);
        let mut bad = healthy(101);
        bad.f_a = f64::NAN;
        sup.update(&mut st, &bad, TS);
        assert!(sup.faulted(&st));
        assert!(sup.reenable(&mut st, &bad).is_err(), "refused on a bad sample");
        let good = healthy(102);
        sup.update(&mut st, &good, TS);
        assert!(sup.reenable(&mut st, &good).is_ok());
        assert!(!sup.faulted(&st));
        // Reset: the virtual mass sits on the tool, moving with the measured velocity.
        assert_eq!(st.inner.x_v, good.x_p);
        assert!((st.inner.v_v - st.mon.v_meas).abs() < 1e-15);
        // F_d ramps from 0 to ρ F_h over ramp_time.
        let n_ramp = (sup.params().ramp_time / TS).round() as u32;
        let mut last_ratio = -1.0;
        for k in 103..103 + n_ramp + 5 {
            let s = healthy(k);
            let o = sup.update(&mut st, &s, TS);
            assert_eq!(o.status & status::FAULTS, 0);
            let ratio = o.f_d / (3.0 * s.f_h);
            assert!(ratio >= last_ratio - 1e-12 && ratio <= 1.0 + 1e-12, "k={k} ratio {ratio}");
            assert_eq!(o.status & status::RAMPING != 0, ratio < 1.0 - 1e-12, "k={k}");
            last_ratio = ratio;
        }
        assert!((last_ratio - 1.0).abs() < 1e-12);
    }

    /// A law that fails from its fourth update (a numerical failure): with
    /// `false` it returns a NaN command; with `true` its own guard catches
    /// it and it returns its safe command 0 with INVALID_OUTPUT, as the
    /// coordination laws do.
    #[derive(Clone, Copy)]
    struct Broken(bool);
    impl Controller for Broken {
        type State = u32;
        fn init(&self, _: &Sensed) -> u32 {
            0
        }
        fn update(&self, k: &mut u32, _: &Sensed, _: f64) -> Output {
            *k += 1;
            let out = Output { u: 0.1, gamma_ratio: 1.0, stiffness: 1e7, ..Output::default() };
            match (*k > 3, self.0) {
                (false, _) => out,
                (true, false) => Output { u: f64::NAN, ..out },
                (true, true) => Output { u: 0.0, status: status::INVALID_OUTPUT, ..out },
            }
        }
        fn rho(&self) -> f64 {
            1.0
        }
        fn m_v(&self) -> f64 {
            1.0
        }
        fn fluid_storage(&self, _: &Sensed) -> f64 {
            0.0
        }
        fn gamma_1(&self, _: bool, _: &Sensed) -> f64 {
            1.0
        }
    }
    impl Reenable for Broken {
        fn reset_to(&self, st: &mut u32, _: &Sensed, _: f64) {
            *st = 0;
        }
        fn update_scaled(&self, st: &mut u32, s: &Sensed, dt: f64, _: f64) -> Output {
            self.update(st, s, dt)
        }
    }

    #[test]
    fn an_invalid_command_from_the_law_latches_the_safe_one() {
        // Both a NaN command and the law's own guard (a finite safe command
        // flagged INVALID_OUTPUT) latch: the law's state is not trusted
        // again before a re-enable (the n-axis supervisor shares the step).
        let mut p = SupervisorParams::new(TS);
        p.u_safe = -0.05;
        for guard in [false, true] {
            let sup = Supervised::new(Broken(guard), p).unwrap();
            let mut st = sup.init(&healthy(0));
            for k in 1..=3 {
                assert_eq!(sup.update(&mut st, &healthy(k), TS).u, 0.1);
            }
            for k in 4..=6 {
                let o = sup.update(&mut st, &healthy(k), TS);
                assert_eq!((o.u, o.status), (-0.05, status::FAULT | status::INVALID_OUTPUT), "guard {guard}, k = {k}");
            }
            assert_eq!(st.cause, status::INVALID_OUTPUT);
        }
    }

    #[test]
    fn bad_first_sample_starts_latched() {
        let sup = Supervised::new(law(), rig_params()).unwrap();
        let mut st = sup.init(&Sensed::new(f64::NAN, 0.0, 0.0));
        let o = sup.update(&mut st, &healthy(1), TS);
        assert!(o.status & status::FAULT != 0 && o.u == 0.0);
        assert!(sup.reenable(&mut st, &healthy(1)).is_ok());
        let o = sup.update(&mut st, &healthy(2), TS);
        assert!(o.u.is_finite() && o.status & status::FAULTS == 0);
    }

    #[test]
    fn parameters_are_validated() {
        let bad = |f: fn(&mut SupervisorParams), field: &str| {
            let mut p = rig_params();
            f(&mut p);
            let e = Supervised::new(law(), p).unwrap_err();
            assert_eq!(e.field, field);
        };
        bad(|p| p.ts = 0.0, "ts");
        bad(|p| p.u_safe = 1.5, "u_safe");
        bad(|p| p.deadline_tolerance = 0.0, "deadline_tolerance");
        bad(|p| p.f_a = Range::new(1.0, -1.0), "f_a");
        bad(|p| p.max_rate_x_p = f64::NAN, "max_rate_x_p");
        bad(|p| p.p_s_min = Some(-1.0), "p_s_min");
        bad(|p| p.force_check = Some(ForceCheck { a1: 0.0, a2: A2, p_ref: 0.0, tolerance: 1.0, samples: 1 }), "force_check.a1");
        bad(|p| p.rho_start = 2.0, "rho_start");
        assert!(Supervised::new(law(), SupervisorParams::new(TS)).is_ok());
    }

    /// The amplification the ledger must use: ρ while running, 0 while a
    /// fault holds the safe command, the ramp's share of ρ after a re-enable.
    #[test]
    fn the_applied_rho_follows_the_latch_and_the_ramp() {
        let mut p = rig_params();
        p.rho_start = 0.2;
        p.ramp_time = 0.1;
        let sup = Supervised::new(law(), p).unwrap();
        let mut st = sup.init(&healthy(0));
        run_to(&sup, 20, &mut st);
        assert_eq!(sup.rho_applied(&st), 3.0);
        let mut bad = healthy(21);
        bad.f_a = f64::NAN;
        sup.update(&mut st, &bad, TS);
        assert_eq!(sup.rho_applied(&st), 0.0);
        sup.update(&mut st, &healthy(22), TS);
        sup.reenable(&mut st, &healthy(22)).unwrap();
        for k in 23..=72 {
            sup.update(&mut st, &healthy(k), TS);
        }
        // 50 periods into a 100-period ramp from 0.2: 0.6 of ρ.
        assert!((sup.rho_applied(&st) - 0.6 * 3.0).abs() < 1e-9, "{}", sup.rho_applied(&st));
        for k in 73..=130 {
            sup.update(&mut st, &healthy(k), TS);
        }
        assert_eq!(sup.rho_applied(&st), 3.0);
    }

    /// The branch-free screen of `check` against the one-by-one checks:
    /// the same verdict and the same history, bit for bit, on sequences
    /// that hit every check (and sometimes several at once), with the law
    /// running and re-enables in between.
    #[test]
    fn screen_agrees_with_the_checks_one_by_one() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let minimal = SupervisorParams::new(TS);
        let mut tight = rig_params();
        tight.stale_samples = 3;
        tight.stuck_displacement = 1e-5;
        tight.deadline_tolerance = 1.0;
        let mut screened = 0u32;
        for (params, wild_pressures) in [(rig_params(), true), (tight, true), (minimal, false)] {
            let sup = Supervised::new(law(), params).unwrap();
            let mut st = sup.init(&healthy(0));
            let mut prev = healthy(0);
            let mut frozen = 0;
            for k in 1..20_000u32 {
                let r = next();
                let mut s = if r % 7 == 0 { prev } else { healthy(k) };
                // Now and then one channel repeats itself for a while (stale, or an encoder at rest).
                if k % 40 == 0 {
                    frozen = (r >> 40) % 8;
                } else if k % 40 == 12 {
                    frozen = 0;
                }
                match frozen {
                    1 => s.x_p = prev.x_p,
                    2 => s.f_a = prev.f_a,
                    3 => s.f_h = prev.f_h,
                    4 => s.p1 = prev.p1,
                    5 => s.p2 = prev.p2,
                    6 => s.p_s = prev.p_s,
                    _ => {}
                }
                let mut dt = TS;
                // Around each limit: within ±10 % of it, either side.
                let near = |limit: f64| limit * (0.9 + 0.2 * ((r >> 32) % 1024) as f64 / 1024.0);
                match (r >> 8) % 40 {
                    0 => s.f_a = f64::NAN,
                    1 => s.x_p = f64::INFINITY,
                    2 if wild_pressures => s.p1 = f64::NAN,
                    3 if wild_pressures => s.p_s = f64::NEG_INFINITY,
                    4 => s.f_h = near(500.0),
                    5 => s.x_p = prev.x_p + near(2.0 * TS),
                    6 => dt = TS + near(0.25 * TS) * if r & 1 == 0 { 1.0 } else { -1.0 },
                    7 => dt = [f64::NAN, 0.0, -TS, f64::INFINITY, 2.0 * TS, 1e-9][(r >> 16) as usize % 6],
                    8 => s.p_s = near(5e6),
                    9 => s.p1 -= near(200.0) / A1,
                    10 => s.x_p = prev.x_p,
                    11 => s.f_a = near(4000.0) * if r & 1 == 0 { 1.0 } else { -1.0 },
                    12 => s.p2 = near(8e6),
                    13 => s.x_p = near(0.11),
                    14 => s.f_a = 1e9,
                    15 => s.f_h = prev.f_h + near(2e5 * TS),
                    16 => s.f_a = prev.f_a + near(5e6 * TS),
                    17 => s.f_h = 2e8,
                    18 => s.p2 = prev.p2 + near(1e10 * TS),
                    19 if wild_pressures => s.p_s = 2e10,
                    _ => {}
                }
                prev = s;
                let (mut a, mut b) = (st, st);
                let got = sup.check(&mut a, &s, dt);
                let want = {
                    let (last, valid) = (b.last, b.cmd_valid);
                    sup.c.check_each(&mut b.mon, &s, dt, &|| if valid { last.u1 + last.v_v / last.gamma_ratio } else { 0.0 }, last.stiffness)
                };
                assert_eq!(got, want, "k={k} {s:?} dt={dt}");
                // v_meas never goes NaN now, but keep the comparison NaN-safe.
                let nan_free = |mut x: SupervisedState<crate::control::CoordinationState>| {
                    x.mon.v_meas = if x.mon.v_meas.is_nan() { 0.0 } else { x.mon.v_meas };
                    x
                };
                assert!(a.mon.v_meas.is_nan() == b.mon.v_meas.is_nan() && nan_free(a) == nan_free(b), "k={k}: history differs\n{a:?}\n{b:?}");
                screened += (got == (0, 0)) as u32;
                sup.update(&mut st, &s, dt);
                if (r >> 24) % 5 == 0 {
                    let _ = sup.reenable(&mut st, &s);
                }
            }
        }
        assert!(screened > 10_000, "too few clean samples to compare: {screened}");
    }
}

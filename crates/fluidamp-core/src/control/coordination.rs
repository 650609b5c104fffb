//! The paper's passive virtual-coordination controller (eq. 32-49) with an
//! energy-consistent backstepping shape law (docs/theory.md §3).
//!
//! A virtual mass M_v is pushed by F_d = ρ F_h and pulled back by the
//! measured actuator force (eq. 32). The valve is commanded so the ideal
//! actuator moves with the virtual mass plus a shape correction:
//!   u = v_v/γ1 + u1/γ_q                                   (eq. 32)
//!   u1 = λ v_E − (k_f/K)(F_a − F_a*),  F_a* = F_d − b v_E
//! with v_E = v̂_p − v_v (eq. 37). In continuous time, with
//! z = F_a − F_a*, the storage W = ½M_p ẋ_p² + ½M_v ẋ_v² + z²/(2K(1−λ))
//! obeys dW/dt ≤ P_total − b v_E² − k_f z²/(K(1−λ)) (theory.md): passive.
//! λ ∈ [0, 1) lowers the shape stiffness the valve must control from K to
//! (1 − λ)K; λ = 1 would be plain force tracking with velocity positive
//! feedback, which the paper replaces.
//!
//! The sampled law with a lagging valve is passive only approximately; an
//! optional passivity observer/controller (theory.md §4.1) measures the
//! energy the amplifier port has absorbed and adds virtual damping only
//! while that credit runs low.

use super::{status, Output};
use crate::actuator::{ActuatorModel, Sensed};
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::estimator::{ObserverGains, ObserverParams, ObserverState};

/// How the virtual mass is advanced between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Discretisation {
    /// Forward Euler with the measured force: the textbook version; it
    /// loses stability once √(K/M_v)·T_s approaches 2.
    Explicit,
    /// Backward Euler on the virtual mass *and* the fluid spring it drives:
    /// the force it will feel at the next sample is predicted from this
    /// sample's command, F_a⁺ = F_a + K T_s (ẋ_I,cmd − v̂_p), and the update
    /// is solved in closed form. Unconditionally stable for the ideal valve
    /// and dissipative (backward Euler removes energy, never adds it).
    Implicit,
}

/// Parameters of the coordination controller for one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationParams<A> {
    /// Actuator model (fluid spring and valve gains).
    pub actuator: A,
    /// Amplification ρ: desired actuator force F_d = ρ F_h [-].
    pub rho: f64,
    /// Virtual inertia M_v [kg].
    pub m_v: f64,
    /// Coordination damper b of F_a* = F_d − b v_E [N·s/m].
    pub b: f64,
    /// Force-loop rate k_f of the backstepping step [1/s].
    pub k_f: f64,
    /// Share λ of the measured plant velocity in the feedforward [-], 0 ≤ λ < 1.
    pub lambda: f64,
    /// Velocity observer.
    pub observer: ObserverParams,
    /// Nominal controller period T_s [s], used when a measured dt is bad.
    pub ts: f64,
    /// Virtual-mass discretisation.
    pub discretisation: Discretisation,
    /// Command sent when a measurement is not finite [-].
    pub u_safe: f64,
    /// Lead time τ_c [s] that compensates the spool lag and the loop delay:
    /// the valve is commanded ẋ_I,des + τ_c d/dt ẋ_I,des. For a spool of
    /// natural frequency ω_s and damping ζ_s, τ_c ≈ 2ζ_s/ω_s + delay + T_s/2.
    /// The derivative needs no differentiation of a measurement: the virtual
    /// mass knows its own acceleration (F_d − F_a)/M_v, and the observer
    /// knows the plant's.
    pub lead: f64,
    /// Bandwidth of the first-order low-pass on the lead's acceleration
    /// [rad/s]; 0 = unfiltered. Filtering keeps the lead out of the ≈ 96 Hz
    /// hydraulic mode, where the uncompensated lag of the velocity
    /// feed-forward is what damps it (docs/theory.md §4).
    pub lead_bandwidth: f64,
    /// Gain h [1/s] of band-limited positive force feedback,
    /// ẋ_I += (h/K)·BP(F_a), that damps the hydraulic mode through the
    /// lagging valve; band edges `bp_lo_hz`, `bp_hi_hz` [Hz]. 0 = off.
    pub resonance_gain: f64,
    pub bp_lo_hz: f64,
    pub bp_hi_hz: f64,
    /// Virtual damper from the virtual mass to ground c_v [N·s/m]: passive
    /// by construction (it only removes virtual kinetic energy); it damps the
    /// virtual mass ringing on a contact stiffness, at the price of a felt
    /// viscous drag c_v ẋ_p in free motion.
    pub c_v: f64,
    /// Prediction horizon T_p [s] of the implicit update: the virtual mass
    /// is pushed by the force predicted T_p ahead, F_a + K T_p (ẋ_I,cmd − v̂),
    /// i.e. F_a + T_p Ḟ_a computed from the command rather than by
    /// differentiating the load cell. T_p = T_s is backward Euler; a longer
    /// horizon adds phase lead that compensates the spool lag. 0 = T_s.
    pub horizon: f64,
    /// Bandwidth f_c [Hz] of the prediction's bias correction; 0 = none.
    /// The implicit update predicts the force change K T_p (ẋ_I − v̂) from
    /// the commanded ideal-actuator speed ẋ_I. Any low-frequency mismatch δ
    /// between that and the speed the valve delivers (spool lag the lead
    /// does not cancel, valve-gain error) becomes a felt force K T_p δ
    /// (K T_p ≈ 14 500 N·s/m on the reference rig: 0.1 ms of lag at the
    /// operator's accelerations is 1.4 kg of extra inertia). The correction
    /// measures δ each period from the load cell and the encoder,
    /// δ = ΔF_a/(K T_s) + Δx_p/T_s − ẋ_I,prev, low-passes it at f_c and
    /// adds it to the predicted speed (docs/theory.md §4.2). Implicit update
    /// only (the explicit one has no prediction to correct). While the valve
    /// saturates, δ also measures the shortfall of the clipped command.
    pub horizon_correction_hz: f64,
    /// Passivity controller: virtual damping [N·s/m] added to `c_v`, in
    /// full while the passivity observer's port energy E_port is at or
    /// below 0 and fading linearly to none at E_port = `po_energy`
    /// (docs/theory.md §4.1). 0 = off.
    pub po_damping: f64,
    /// Energy credit E_on [J] above which the passivity controller is off (> 0).
    pub po_energy: f64,
}

impl<A: ActuatorModel> CoordinationParams<A> {
    /// Validates ρ ≥ 0, M_v > 0, b ≥ 0, k_f ≥ 0, 0 ≤ λ < 1, T_s > 0, |u_safe| ≤ 1.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        actuator: A,
        rho: f64,
        m_v: f64,
        b: f64,
        k_f: f64,
        lambda: f64,
        observer: ObserverParams,
        ts: f64,
        discretisation: Discretisation,
    ) -> Result<Self, ParamError> {
        non_negative("rho", rho)?;
        positive("m_v", m_v)?;
        non_negative("b", b)?;
        non_negative("k_f", k_f)?;
        in_range("lambda", lambda, 0.0, 0.999, "in [0, 0.999]")?;
        positive("ts", ts)?;
        Ok(Self {
            actuator, rho, m_v, b, k_f, lambda, observer, ts, discretisation,
            u_safe: 0.0, lead: 0.0, lead_bandwidth: 0.0, resonance_gain: 0.0, bp_lo_hz: 5.0, bp_hi_hz: 40.0, c_v: 0.0, horizon: 0.0, horizon_correction_hz: 0.0, po_damping: 0.0, po_energy: 1.0,
        })
    }

    /// Sets the spool/delay lead time τ_c [s] (≥ 0) and its filter bandwidth [rad/s] (≥ 0, 0 = none).
    pub fn with_lead(mut self, lead: f64, lead_bandwidth: f64) -> Result<Self, ParamError> {
        self.lead = non_negative("lead", lead)?;
        self.lead_bandwidth = non_negative("lead_bandwidth", lead_bandwidth)?;
        Ok(self)
    }

    /// Sets the prediction horizon T_p [s] (≥ 0; 0 means T_s).
    pub fn with_horizon(mut self, horizon: f64) -> Result<Self, ParamError> {
        self.horizon = non_negative("horizon", horizon)?;
        Ok(self)
    }

    /// Sets the bandwidth f_c [Hz] (≥ 0; 0 = none) of the prediction's bias correction.
    pub fn with_horizon_correction(mut self, horizon_correction_hz: f64) -> Result<Self, ParamError> {
        self.horizon_correction_hz = non_negative("horizon_correction_hz", horizon_correction_hz)?;
        Ok(self)
    }

    /// Sets the virtual damper to ground c_v [N·s/m] (≥ 0).
    pub fn with_virtual_damping(mut self, c_v: f64) -> Result<Self, ParamError> {
        self.c_v = non_negative("c_v", c_v)?;
        Ok(self)
    }

    /// Sets the passivity observer/controller: added damping [N·s/m] (≥ 0,
    /// 0 = off) and the energy credit at which it is off [J] (> 0).
    pub fn with_passivity_controller(mut self, po_damping: f64, po_energy: f64) -> Result<Self, ParamError> {
        self.po_damping = non_negative("po_damping", po_damping)?;
        self.po_energy = positive("po_energy", po_energy)?;
        Ok(self)
    }

    /// Sets band-limited positive force feedback: gain h [1/s], band [Hz].
    pub fn with_resonance_damping(mut self, h: f64, lo_hz: f64, hi_hz: f64) -> Result<Self, ParamError> {
        self.resonance_gain = crate::error::in_range("resonance_gain", h, -1e4, 1e4, "in [-1e4, 1e4]")?;
        self.bp_lo_hz = positive("bp_lo_hz", lo_hz)?;
        self.bp_hi_hz = positive("bp_hi_hz", hi_hz)?;
        if hi_hz <= lo_hz {
            return Err(ParamError { field: "bp_hi_hz", requirement: "above bp_lo_hz", value: hi_hz });
        }
        Ok(self)
    }
}

/// Controller state: virtual mass and velocity observer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CoordinationState {
    /// Virtual-mass position x_v [m] and velocity v_v [m/s].
    pub x_v: f64,
    pub v_v: f64,
    /// Velocity observer.
    pub obs: ObserverState,
    /// Filtered lead acceleration [m/s²].
    pub lead_acc: f64,
    /// Band-pass filter states of the resonance damping [N].
    pub bp_low: f64,
    pub bp_out: f64,
    /// Passivity observer: port energy ∫(ρF_h − F_a) dx_p so far [J], and the
    /// previous sample's x_p [m] and ρF_h − F_a [N].
    pub e_port: f64,
    pub po_x: f64,
    pub po_f: f64,
    /// Prediction bias correction (`horizon_correction_hz`): the filtered
    /// speed mismatch δ [m/s], the previous sample's ideal-actuator speed
    /// ẋ_I [m/s] and measured F_a [N].
    pub delta: f64,
    pub xdot_i: f64,
    pub f_a_prev: f64,
}

/// The controller: parameters plus the update law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coordination<A> {
    pub p: CoordinationParams<A>,
    nominal: Nominal,
}

/// The exponentials of the observer and the filters at the nominal period,
/// so that an on-time sample costs none. Each is used only while dt and the
/// bandwidth it was computed from are the current ones; otherwise (a late
/// sample, or `p` changed after construction) `update` computes it afresh,
/// with the same expression, so the result is the same bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Nominal {
    obs: ObserverGains,
    ts: f64,
    lead_bandwidth: f64,
    lead_a: f64,
    bp_lo_hz: f64,
    bp_hi_hz: f64,
    a_lo: f64,
    a_hi: f64,
    horizon_correction_hz: f64,
    delta_a: f64,
}

impl Nominal {
    fn new<A>(p: &CoordinationParams<A>) -> Self {
        let ts = p.ts;
        let (a_lo, a_hi) = band_pass_gains(p.bp_lo_hz, p.bp_hi_hz, ts);
        Self {
            obs: p.observer.gains(ts),
            ts,
            lead_bandwidth: p.lead_bandwidth,
            lead_a: lead_gain(p.lead_bandwidth, ts),
            bp_lo_hz: p.bp_lo_hz,
            bp_hi_hz: p.bp_hi_hz,
            a_lo,
            a_hi,
            horizon_correction_hz: p.horizon_correction_hz,
            delta_a: low_pass_gain_hz(p.horizon_correction_hz, ts),
        }
    }
}

/// Gain of the lead's first-order low-pass over `ts`.
#[inline]
fn lead_gain(bandwidth: f64, ts: f64) -> f64 {
    1.0 - libm::exp(-bandwidth * ts)
}

/// Gain 1 − exp(−2π f T_s) of a first-order low-pass at f [Hz] over `ts`.
#[inline]
fn low_pass_gain_hz(f_hz: f64, ts: f64) -> f64 {
    1.0 - libm::exp(-2.0 * core::f64::consts::PI * f_hz * ts)
}

/// Gains of the resonance damping's two first-order sections over `ts`.
#[inline]
fn band_pass_gains(lo_hz: f64, hi_hz: f64, ts: f64) -> (f64, f64) {
    (low_pass_gain_hz(lo_hz, ts), low_pass_gain_hz(hi_hz, ts))
}

impl<A: ActuatorModel> Coordination<A> {
    pub fn new(p: CoordinationParams<A>) -> Self {
        Self { nominal: Nominal::new(&p), p }
    }
}

impl<A: ActuatorModel> super::Controller for Coordination<A> {
    type State = CoordinationState;

    fn rho(&self) -> f64 {
        self.p.rho
    }
    fn m_v(&self) -> f64 {
        self.p.m_v
    }
    fn fluid_storage(&self, s: &Sensed) -> f64 {
        self.p.actuator.storage(s)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        self.p.actuator.gamma_1(u_nonneg, s)
    }

    /// State for a tool at rest at the first sample: x_v(0) = x_p(0), v_v = 0.
    /// A non-finite reading is taken as 0 so that a bad first sample cannot
    /// poison the state (the first finite sample then corrects the observer).
    fn init(&self, s: &Sensed) -> CoordinationState {
        let fin = |v: f64| if v.is_finite() { v } else { 0.0 };
        let (x_p, f_a, f_h) = (fin(s.x_p), fin(s.f_a), fin(s.f_h));
        CoordinationState {
            x_v: x_p,
            v_v: 0.0,
            obs: ObserverState::at_rest(&self.p.observer, x_p, f_h + f_a),
            lead_acc: 0.0,
            bp_low: f_a,
            bp_out: 0.0,
            e_port: 0.0,
            po_x: x_p,
            // (finite but huge readings can overflow ρF_h − F_a)
            po_f: fin(self.p.rho * f_h - f_a),
            delta: 0.0,
            xdot_i: 0.0,
            f_a_prev: f_a,
        }
    }

    /// One control period: new measurements in, valve command out.
    /// `dt` is the time since the previous update [s].
    fn update(&self, st: &mut CoordinationState, s: &Sensed, dt: f64) -> Output {
        let p = &self.p;
        let mut flags = status::OK;
        if !(s.x_p.is_finite() && s.f_a.is_finite() && s.f_h.is_finite() && p.actuator.measurements_usable(s)) {
            // Safe state: valve to u_safe, virtual state frozen.
            return Output { u: p.u_safe, status: status::NONFINITE_INPUT, x_v: st.x_v, v_v: st.v_v, ..Output::default() };
        }
        let ts = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            flags |= status::BAD_PERIOD;
            p.ts
        };

        // The gains first: x_I heads the update's longest chain of operations.
        let g = p.actuator.gains(s);
        // The observer and the filters advance on copies, stored at the end
        // only if the update is valid (otherwise the state stays as it was).
        let mut obs = st.obs;
        let v_hat = p.observer.update_with(&mut obs, s.x_p, s.f_h + s.f_a, ts, &self.nominal.obs);
        let f_d = p.rho * s.f_h;
        let k = g.k.max(1.0);
        let (gq_pos, gq_neg) = (g.gamma_q_pos, g.gamma_q_neg);
        // Reciprocals the tail of the update multiplies by, computed while
        // the virtual mass is being solved rather than after it.
        let (inv_ts, inv_gq_pos, inv_gq_neg) = (1.0 / ts, 1.0 / gq_pos, 1.0 / gq_neg);

        // Ideal-actuator speed as an affine function of the new v_v:
        //   ẋ_I = c_g v_v + λ(v̂ − v_v) − (k_f/K)(F_a − F_d + b(v̂ − v_v)) = c0 + c1 v_v
        let kk = p.k_f / k;
        let e_f = s.f_a - f_d + p.b * v_hat;
        let c0 = p.lambda * v_hat - kk * e_f;
        // K(c0 − v̂), with K·(k_f/K) = k_f: the implicit solve below needs
        // K c0 and K c1, not the division k_f/K.
        let mut k_c0 = k * (p.lambda - 1.0) * v_hat - p.k_f * e_f;
        // Prediction bias correction (theory.md §4.2): what the valve delivered
        // over the last period, from the load cell and the encoder, against
        // what the prediction assumed.
        let n = &self.nominal;
        let mut delta = st.delta;
        if p.horizon_correction_hz > 0.0 {
            let a = if ts == n.ts && p.horizon_correction_hz == n.horizon_correction_hz {
                n.delta_a
            } else {
                low_pass_gain_hz(p.horizon_correction_hz, ts)
            };
            // K δ_raw = ΔF_a/T_s + K(Δx_p/T_s − ẋ_I,prev): K δ enters the solve
            // without a division; δ itself is only stored.
            let k_delta_raw = (s.f_a - st.f_a_prev) * inv_ts + k * ((s.x_p - st.po_x) * inv_ts - st.xdot_i);
            let k_delta = k * delta + a * (k_delta_raw - k * delta);
            k_c0 += k_delta;
            delta = k_delta / k;
        }
        let (v_v_old, lead_old) = (st.v_v, st.lead_acc);
        let a_p = obs.a_known + obs.bias;

        let mut resonance = 0.0;
        let (mut bp_low, mut bp_out) = (st.bp_low, st.bp_out);
        // Passivity observer (theory.md §4.1): the energy the amplifier port
        // has absorbed, E_port = ∫(ρF_h − F_a) dx_p, by the trapezoid over the
        // encoder increment (no velocity estimate). The supply of eq. 3 is
        // ΔKE_p + E_port, so E_port ≥ 0 keeps the loop passive whatever the
        // valve lag or delay did; while the credit is below E_on the
        // passivity controller adds virtual damping, which only dissipates.
        let po_f = f_d - s.f_a;
        let e_port = st.e_port + 0.5 * (po_f + st.po_f) * (s.x_p - st.po_x);
        let c_v = if p.po_damping > 0.0 {
            p.c_v + p.po_damping * ((p.po_energy - e_port) / p.po_energy).clamp(0.0, 1.0)
        } else {
            p.c_v
        };
        if p.resonance_gain != 0.0 {
            let (a_lo, a_hi) = if ts == n.ts && p.bp_lo_hz == n.bp_lo_hz && p.bp_hi_hz == n.bp_hi_hz {
                (n.a_lo, n.a_hi)
            } else {
                band_pass_gains(p.bp_lo_hz, p.bp_hi_hz, ts)
            };
            bp_low += a_lo * (s.f_a - bp_low);
            bp_out += a_hi * ((s.f_a - bp_low) - bp_out);
            resonance = p.resonance_gain / k * bp_out;
        }

        // c_g = γ_q/γ1: ẋ_I = c_g v_v + u1 (eq. 33).
        let mut ratio = g.gamma_1_pos / gq_pos;
        let mut c_g = g.gamma_q_over_1_pos;
        // The hydraulic γ1/γ_q does not depend on sgn u (eq. 27): the u ≥ 0
        // value serves both. The air spring's does (eq. 31); there the body
        // below runs a second time with the u < 0 ratio when the command is
        // negative, so that u = v_v/γ1 + u1/γ_q (eq. 32) holds with the γ's
        // of the direction actually commanded.
        let mut redo = p.actuator.gamma_ratio_depends_on_sign();
        // Everything that depends on γ1/γ_q: the virtual-mass update, the
        // anti-windup, the ideal-actuator speed and its lead; the result is
        // (v_v, lead acceleration, command, ideal-actuator speed ẋ_I).
        let (v_v, lead_acc, cmd, xdot_i) = loop {
            let c1 = c_g - p.lambda + kk * p.b;
            let mut v_v = match p.discretisation {
                // The damper c_v is always taken implicitly (v⁺), so it only dissipates.
                Discretisation::Explicit => (p.m_v * v_v_old + ts * (f_d - s.f_a)) / (p.m_v + ts * c_v),
                Discretisation::Implicit => {
                    // M_v(v⁺ − v) = T_s (F_d − F_a − c_v v⁺ − K T_p (c0 + δ + c1 v⁺ − v̂))
                    let tp = if p.horizon > 0.0 { p.horizon } else { ts };
                    let k_c1 = k * (c_g - p.lambda) + p.k_f * p.b; // K c1
                    (p.m_v * v_v_old + ts * (f_d - s.f_a) - ts * tp * k_c0) / (p.m_v + ts * c_v + ts * tp * k_c1)
                }
            };
            // Anti-windup that cannot add energy: the virtual mass may not outrun
            // the speed the valve can give at full opening; clipping |v_v| only
            // ever removes virtual kinetic energy (an inelastic stop).
            // (max/min rather than clamp: outside the model's range γ1/γ_q can
            // turn negative and the bounds cross; this must not panic.)
            v_v = v_v.max(-gq_neg / c_g).min(gq_pos / c_g);

            // Lead: d/dt ẋ_I,des from the virtual mass's own acceleration and
            // the observer's plant acceleration (the force-loop term's rate is left out):
            //   ẍ_I = (c_g − λ)(v_v − v_v,old)/T_s + λ a_p, low-passed (gain a) or not.
            // It and the command ẋ_I + τ_c ẍ_I,filtered are affine in v_v; their
            // coefficients are ready before v_v is, which leaves one multiply-add
            // after it: lead_acc = l0 + l1 v_v, cmd = m0 + m1 v_v.
            let w = (c_g - p.lambda) * inv_ts;
            let xddot_0 = p.lambda * a_p - w * v_v_old;
            let (l0, l1) = if p.lead_bandwidth > 0.0 {
                let a = if ts == n.ts && p.lead_bandwidth == n.lead_bandwidth { n.lead_a } else { lead_gain(p.lead_bandwidth, ts) };
                (lead_old + a * (xddot_0 - lead_old), a * w)
            } else {
                (xddot_0, w)
            };
            let (m0, m1) = (c0 + p.lead * l0, c1 + p.lead * l1);
            let lead_acc = l0 + l1 * v_v;
            let mut cmd = m0 + m1 * v_v;
            if p.resonance_gain != 0.0 {
                cmd += resonance;
            }
            if redo && cmd < 0.0 {
                redo = false;
                ratio = p.actuator.gamma_1(false, s) / gq_neg;
                c_g = 1.0 / ratio;
                continue;
            }
            break (v_v, lead_acc, cmd, c0 + c1 * v_v);
        };
        let (gq, inv_gq) = if cmd >= 0.0 { (gq_pos, inv_gq_pos) } else { (gq_neg, inv_gq_neg) };
        let mut u = cmd * inv_gq;
        // Every state that carries over must be finite too: the anti-windup's
        // max/min would turn a NaN v_v into a finite bound and hide it.
        if !(u.is_finite() && v_v.is_finite() && lead_acc.is_finite() && obs.v.is_finite() && e_port.is_finite() && delta.is_finite() && xdot_i.is_finite()) {
            // Arithmetic left the model's range (a wild but finite sample):
            // safe command, state as it was before this update.
            return Output { u: p.u_safe, status: status::INVALID_OUTPUT, x_v: st.x_v, v_v: st.v_v, ..Output::default() };
        }
        st.obs = obs;
        (st.bp_low, st.bp_out) = (bp_low, bp_out);
        st.lead_acc = lead_acc;
        (st.e_port, st.po_x, st.po_f) = (e_port, s.x_p, po_f);
        (st.delta, st.xdot_i, st.f_a_prev) = (delta, xdot_i, s.f_a);
        if !(-1.0..=1.0).contains(&u) {
            flags |= status::SATURATED;
            u = u.clamp(-1.0, 1.0);
        }
        st.v_v = v_v;
        st.x_v += ts * v_v;
        // The shape term of the command, for the ledger (eq. 35): u1 = γ_q u − (γ_q/γ1) v_v.
        let u1 = gq * u - c_g * v_v;
        Output { u, status: flags, f_d, x_v: st.x_v, v_v, v_p_hat: v_hat, u1, gamma_ratio: ratio, stiffness: k, c_v, e_port }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Controller;
    use crate::hydraulic::HydraulicModel;

    fn params(ts: f64) -> CoordinationParams<HydraulicModel> {
        let m = HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap();
        let obs = ObserverParams::new(20.0, 300.0).unwrap();
        CoordinationParams::new(m, 3.0, 2.0, 400.0, 100.0, 0.9, obs, ts, Discretisation::Implicit)
            .unwrap()
            .with_lead(1e-3, 400.0)
            .unwrap()
            .with_resonance_damping(50.0, 5.0, 40.0)
            .unwrap()
            .with_horizon_correction(1.0)
            .unwrap()
    }

    /// Prediction bias correction. The estimator: samples made so that the
    /// fluid spring integrated exactly the previous ideal-actuator speed plus
    /// δ0 (ΔF_a = K (T_s (ẋ_I,prev + δ0) − Δx_p), K at the new sample), with
    /// ẋ_I,prev set in the state, must give δ = δ0 (1 − (1 − a)^n), a the
    /// low-pass gain. The prediction: with δ = δ0 against δ = 0 and all else
    /// equal, v_v must move by the closed form of the implicit update,
    /// −T_s T_p K δ0 / (M_v + T_s c_v + T_s T_p K c1). Off, δ stays 0.
    #[test]
    fn horizon_correction_measures_the_delivered_speed_bias() {
        let (ts, tp, delta0) = (1e-3, 2e-3, 2e-3);
        let base = params(ts).with_horizon(tp).unwrap().with_horizon_correction(0.0).unwrap();
        let on = Coordination::new(base.with_horizon_correction(5.0).unwrap());
        let off = Coordination::new(base);
        let f_h = 30.0;
        for (ctrl, corrected) in [(&on, true), (&off, false)] {
            let (mut x_p, mut f_a) = (0.01, 90.0);
            let mut st = ctrl.init(&Sensed::new(x_p, f_a, f_h));
            let n = 400;
            for k in 1..=n {
                let t = k as f64 * ts;
                let q = 0.01 * libm::sin(7.0 * t); // ẋ_I,prev [m/s]
                let x_new = 0.01 + 0.005 * libm::sin(2.0 * t);
                let mut f_new = f_a;
                for _ in 0..30 {
                    let kk = ctrl.p.actuator.gains(&Sensed::new(x_new, f_new, f_h)).k;
                    f_new = f_a + kk * (ts * (q + delta0) - (x_new - x_p));
                }
                (x_p, f_a) = (x_new, f_new);
                st.xdot_i = q;
                ctrl.update(&mut st, &Sensed::new(x_p, f_a, f_h), ts);
            }
            if corrected {
                let expect = delta0 * (1.0 - libm::pow(1.0 - low_pass_gain_hz(5.0, ts), n as f64));
                assert!((st.delta - expect).abs() < 1e-9 * delta0, "delta {} against {expect}", st.delta);
            } else {
                assert_eq!(st.delta, 0.0);
            }
        }
        // Same sample as the last one (ΔF_a = Δx_p = 0): ẋ_I,prev = 0 gives
        // δ_raw = 0, ẋ_I,prev = −δ0 gives δ_raw = δ0 = the held δ.
        let s = Sensed::new(0.01, 90.0, f_h);
        let mut b = on.init(&s);
        let mut a = b;
        (a.delta, a.xdot_i) = (delta0, -delta0);
        let (oa, ob) = (on.update(&mut a, &s, ts), on.update(&mut b, &s, ts));
        assert_eq!((a.delta, b.delta), (delta0, 0.0));
        let p = &on.p;
        let g = p.actuator.gains(&s);
        let k = g.k.max(1.0);
        let k_c1 = k * (g.gamma_q_over_1_pos - p.lambda) + p.k_f * p.b;
        let dv = -ts * tp * k * delta0 / (p.m_v + ts * p.c_v + ts * tp * k_c1);
        assert!(dv.abs() > 1e-4, "a visible effect: {dv}");
        assert!(((oa.v_v - ob.v_v) - dv).abs() < 1e-9 * dv.abs(), "{} against {dv}", oa.v_v - ob.v_v);
        assert!(base.with_horizon_correction(-1.0).is_err());
    }

    /// Passivity observer: E_port is the trapezoid sum of (ρF_h − F_a) over
    /// the encoder increments, computed here independently; with the
    /// controller off (po_damping = 0) the law is the plain one bit for bit,
    /// with a credit above E_on it is the plain one too, and with no credit
    /// it is the plain law with c_v + po_damping.
    #[test]
    fn passivity_observer_and_controller() {
        // (No prediction correction: the test steers po_x, which it reads too.)
        let base = params(1e-3).with_virtual_damping(30.0).unwrap().with_horizon_correction(0.0).unwrap();
        let with_pc = |e_on: f64| Coordination::new(base.with_passivity_controller(400.0, e_on).unwrap());
        let plain = Coordination::new(base);
        let pc = with_pc(0.5);
        let damped = Coordination::new(base.with_virtual_damping(430.0).unwrap());
        let sample = |k: u32| {
            let t = k as f64 * 1e-3;
            Sensed::new(0.01 + 0.02 * libm::sin(3.0 * t), 100.0 + 50.0 * libm::sin(7.0 * t), 30.0 + 20.0 * libm::cos(5.0 * t))
        };
        let s0 = sample(0);
        let (mut a, mut b) = (plain.init(&s0), pc.init(&s0));
        let mut e_ref = 0.0;
        let mut prev = s0;
        for k in 1..2000u32 {
            let s = sample(k);
            let oa = plain.update(&mut a, &s, 1e-3);
            // Credit forced: above E_on the PC does nothing.
            b.e_port = 1.0;
            let ob = pc.update(&mut b, &s, 1e-3);
            assert_eq!((oa.u, oa.v_v), (ob.u, ob.v_v), "k={k}");
            e_ref += 0.5 * ((3.0 * s.f_h - s.f_a) + (3.0 * prev.f_h - prev.f_a)) * (s.x_p - prev.x_p);
            assert!((b.e_port - (1.0 + 0.5 * ((3.0 * s.f_h - s.f_a) + (3.0 * prev.f_h - prev.f_a)) * (s.x_p - prev.x_p))).abs() < 1e-15);
            prev = s;
        }
        assert!(e_ref.abs() > 1e-3, "the observer integrated something: {e_ref}");
        // No credit: the PC is fully on, i.e. the law with c_v + po_damping.
        let (mut c, mut d) = (damped.init(&s0), pc.init(&s0));
        for k in 1..500u32 {
            let s = sample(k);
            d.e_port = -1.0;
            (d.po_x, d.po_f) = (s.x_p, 3.0 * s.f_h - s.f_a); // zero increment this step
            let oc = damped.update(&mut c, &s, 1e-3);
            let od = pc.update(&mut d, &s, 1e-3);
            assert_eq!((oc.u, oc.v_v), (od.u, od.v_v), "k={k}");
        }
        // Off: bit for bit the plain law, whatever the observer holds.
        let off = Coordination::new(base.with_passivity_controller(0.0, 0.5).unwrap());
        let (mut e, mut f) = (plain.init(&s0), off.init(&s0));
        for k in 1..500u32 {
            let s = sample(k);
            assert_eq!(plain.update(&mut e, &s, 1e-3).u, off.update(&mut f, &s, 1e-3).u);
        }
        assert!(base.with_passivity_controller(-1.0, 0.5).is_err());
        assert!(base.with_passivity_controller(400.0, 0.0).is_err());
    }

    /// The exponentials kept for the nominal period change nothing: a
    /// controller whose cache was made for other parameters (so that every
    /// update computes them afresh) gives the same outputs bit for bit, on
    /// time and off time; and one whose `p` is changed after construction
    /// follows the new `p`.
    #[test]
    fn nominal_period_cache_is_exact() {
        let cached = Coordination::new(params(1e-3));
        let mut fresh = Coordination::new(params(2e-3)); // cache for another T_s and bandwidths
        fresh.p = params(1e-3);
        assert_ne!(fresh.nominal.ts, fresh.p.ts);
        let s0 = Sensed::new(0.01, 100.0, 30.0);
        let (mut a, mut b) = (cached.init(&s0), fresh.init(&s0));
        for k in 1..3000u32 {
            let t = k as f64 * 1e-3;
            let s = Sensed::new(0.01 + 0.02 * libm::sin(3.0 * t), 100.0 + 50.0 * libm::sin(7.0 * t), 30.0 + 20.0 * libm::cos(5.0 * t));
            let dt = if k % 97 == 0 { 1.3e-3 } else { 1e-3 };
            let (oa, ob) = (cached.update(&mut a, &s, dt), fresh.update(&mut b, &s, dt));
            assert_eq!(oa, ob, "k={k}");
            assert_eq!(a, b, "k={k}");
        }
        // A bandwidth changed in `p` after construction is not answered from
        // the stale cache: each one alone, against a controller built with it.
        let changes: [fn(&mut CoordinationParams<HydraulicModel>); 5] = [
            |p| p.observer.bandwidth = 150.0,
            |p| p.horizon_correction_hz = 3.0,
            |p| p.lead_bandwidth = 250.0,
            |p| p.bp_lo_hz = 8.0,
            |p| p.bp_hi_hz = 30.0,
        ];
        for change in changes {
            let mut changed = Coordination::new(params(1e-3));
            change(&mut changed.p);
            let mut built = params(1e-3);
            change(&mut built);
            let built = Coordination::new(built);
            let (mut a, mut b) = (changed.init(&s0), built.init(&s0));
            for k in 1..300u32 {
                let t = k as f64 * 1e-3;
                let s = Sensed::new(0.01 + 0.02 * libm::sin(3.0 * t), 100.0 + 50.0 * libm::sin(7.0 * t), 30.0);
                assert_eq!(changed.update(&mut a, &s, 1e-3), built.update(&mut b, &s, 1e-3), "k={k}");
            }
        }
    }
}

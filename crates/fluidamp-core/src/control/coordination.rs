//! The paper's passive virtual-coordination controller (eq. 32-49) with an
//! energy-consistent backstepping shape law (docs/theory.md §3), one axis.
//!
//! A virtual mass M_v is pushed by F_d = ρ F_h and pulled back by the
//! actuator force (eq. 32). The valve is commanded so the ideal actuator
//! moves with the virtual mass plus a shape correction:
//!   u = v_v/γ1 + u1/γ_q                                   (eq. 32)
//!   u1 = λ v_E − (k_f/K)(F_a − F_a*),  F_a* = F_d − b v_E
//! with v_E = v̂_p − v_v (eq. 37). In continuous time, with
//! z = F_a − F_a*, the storage W = ½M_p ẋ_p² + ½M_v ẋ_v² + z²/(2K(1−λ))
//! obeys dW/dt ≤ P_total − b v_E² − k_f z²/(K(1−λ)) (theory.md §3): passive.
//!
//! Sampled, behind a valve that lags and a loop that delays, the command
//! path goes through the controller's model of the valve (valve.rs,
//! shape.rs, theory.md §4): the virtual mass is pushed by the force the
//! valve will deliver at the end of the model's horizon, taken implicitly
//! (backward Euler on the virtual mass and the spring it drives), and the
//! command is the one that starts the spool towards the opening the law
//! asks for. An optional passivity observer/controller (theory.md §4.5)
//! measures the energy the amplifier port has absorbed and adds virtual
//! damping only while that credit runs low.

use super::shape::{AxisLaw, ForceRate, ShapeGains, Terms};
use super::{status, Output};
use crate::actuator::{ActuatorModel, Sensed};
use crate::error::{non_negative, positive, ParamError};
use crate::estimator::{ObserverGains, ObserverParams, ObserverState};
use crate::valve::{SpoolModel, ValveModel, ValveState};

/// How the virtual mass is advanced between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Discretisation {
    /// Forward Euler with the measured force: the textbook version; it
    /// loses stability once √(K/M_v)·T_s approaches 2.
    Explicit,
    /// Backward Euler on the virtual mass *and* the fluid spring it drives:
    /// the force it will feel when its command has taken effect is
    /// predicted through the valve model (shape.rs), and the update is
    /// solved in closed form. Dissipative (backward Euler removes energy).
    Implicit,
}

/// Parameters of the coordination controller for one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationParams<A> {
    /// The axis: actuator model, shape-law gains (b, k_f, λ, w, u_safe) and
    /// the controller's model of the valve.
    pub axis: AxisLaw<A>,
    /// Amplification ρ: desired actuator force F_d = ρ F_h [-].
    pub rho: f64,
    /// Virtual inertia M_v [kg].
    pub m_v: f64,
    /// Velocity observer.
    pub observer: ObserverParams,
    /// Nominal controller period T_s [s], used when a measured dt is bad.
    pub ts: f64,
    /// Virtual-mass discretisation.
    pub discretisation: Discretisation,
    /// Virtual damper from the virtual mass to ground c_v [N·s/m]: passive
    /// by construction (it only removes virtual kinetic energy), felt as a
    /// viscous drag c_v ẋ_p.
    pub c_v: f64,
    /// Passivity controller: virtual damping [N·s/m] added to `c_v`, in
    /// full while the passivity observer's port energy E_port is at or
    /// below 0 and fading linearly to none at E_port = `po_energy`
    /// (docs/theory.md §4.5). 0 = off.
    pub po_damping: f64,
    /// Energy credit E_on [J] above which the passivity controller is off (> 0).
    pub po_energy: f64,
    /// Crossover [Hz] of the position the observer is fed: below it the
    /// encoder, above it the load cell read through the fluid spring and the
    /// valve model, x_p = x_I − F_a/K with x_I moved by what the valve model
    /// delivered (docs/theory.md §4.3: the spring is a finer position sensor
    /// than an encoder). 0 = the encoder alone.
    pub spring_fusion_hz: f64,
    /// Virtual end stops [m]: the virtual mass's position x_v is held within
    /// [lo, hi] by an inelastic stop (docs/theory.md §4.1), so the tool,
    /// coupled to it, comes to rest before the cylinder's own end stops.
    /// (−∞, +∞) = none.
    pub x_v_range: (f64, f64),
    /// Time constant τ_s [s] of the approach to a virtual end stop: towards
    /// a stop at distance d, |v_v| ≤ d/max(τ_s, T_s), so the virtual mass
    /// slows down over its last v_v τ_s instead of stopping in one period.
    pub stop_tau: f64,
}

impl<A: ActuatorModel> CoordinationParams<A> {
    /// Validates ρ ≥ 0, M_v > 0, b ≥ 0, k_f ≥ 0, 0 ≤ λ < 1, T_s > 0. The
    /// valve is modelled as ideal and immediate (the paper's assumption)
    /// until [`Self::with_valve`] gives the real one.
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
        positive("ts", ts)?;
        let gains = ShapeGains { b, k_e: 0.0, k_f, lambda, accel_weight: 0.0, u_safe: 0.0, force_rate_hz: 0.0 }.validated()?;
        let valve = ValveModel::new(SpoolModel::Ideal, 0.0, ts, 1, 0.0)?;
        Ok(Self { axis: AxisLaw::new(actuator, gains, valve), rho, m_v, observer, ts, discretisation, c_v: 0.0, po_damping: 0.0, po_energy: 1.0, spring_fusion_hz: 0.0, x_v_range: (f64::NEG_INFINITY, f64::INFINITY), stop_tau: 0.0 })
    }

    /// Sets the controller's model of the valve (built for this T_s).
    pub fn with_valve(mut self, valve: ValveModel) -> Result<Self, ParamError> {
        if libm::fabs(valve.ts - self.ts) > 1e-12 * self.ts {
            return Err(ParamError { field: "valve", requirement: "built for the controller period", value: valve.ts });
        }
        let g = self.axis.gains;
        self.axis.set(g, valve);
        Ok(self)
    }

    /// Sets the share w of the estimated acceleration in the horizon's prediction (0..1).
    pub fn with_accel_weight(mut self, w: f64) -> Result<Self, ParamError> {
        let g = ShapeGains { accel_weight: w, ..self.axis.gains }.validated()?;
        let v = self.axis.valve;
        self.axis.set(g, v);
        Ok(self)
    }

    /// Sets the bandwidth [Hz] of the desired force's rate in the horizon's
    /// prediction (≥ 0; 0 = F_d held).
    pub fn with_force_rate(mut self, force_rate_hz: f64) -> Result<Self, ParamError> {
        let g = ShapeGains { force_rate_hz, ..self.axis.gains }.validated()?;
        let v = self.axis.valve;
        self.axis.set(g, v);
        Ok(self)
    }

    /// Sets the coordination stiffness k_E [N/m] (≥ 0; 0 = none).
    pub fn with_coordination_stiffness(mut self, k_e: f64) -> Result<Self, ParamError> {
        let g = ShapeGains { k_e, ..self.axis.gains }.validated()?;
        let v = self.axis.valve;
        self.axis.set(g, v);
        Ok(self)
    }

    /// Sets the command sent on a bad sample (in [−1, 1]).
    pub fn with_u_safe(mut self, u_safe: f64) -> Result<Self, ParamError> {
        let g = ShapeGains { u_safe, ..self.axis.gains }.validated()?;
        let v = self.axis.valve;
        self.axis.set(g, v);
        Ok(self)
    }

    /// Sets the crossover [Hz] of the encoder / fluid-spring position fusion (≥ 0, 0 = off).
    pub fn with_spring_fusion(mut self, hz: f64) -> Result<Self, ParamError> {
        self.spring_fusion_hz = non_negative("observer_spring_fusion_hz", hz)?;
        Ok(self)
    }

    /// Sets the virtual end stops [m]: x_v is held within [lo, hi] (lo < hi,
    /// not NaN; ±∞ = no stop on that side), approached with the time
    /// constant `tau` [s] (≥ 0; below T_s, one period).
    pub fn with_virtual_stops(mut self, lo: f64, hi: f64, tau: f64) -> Result<Self, ParamError> {
        self.stop_tau = non_negative("x_v_stop_tau", tau)?;
        if lo.is_nan() || lo == f64::INFINITY {
            return Err(ParamError { field: "x_v_min", requirement: "a number below x_v_max", value: lo });
        }
        if hi.is_nan() || hi <= lo {
            return Err(ParamError { field: "x_v_max", requirement: "a number above x_v_min", value: hi });
        }
        self.x_v_range = (lo, hi);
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

    /// The actuator model.
    pub fn actuator(&self) -> &A {
        &self.axis.actuator
    }
}

/// Controller state: virtual mass, velocity observer, passivity observer
/// and the valve model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoordinationState {
    /// Virtual-mass position x_v [m] and velocity v_v [m/s].
    pub x_v: f64,
    pub v_v: f64,
    /// Velocity observer.
    pub obs: ObserverState,
    /// Passivity observer: port energy ∫(ρF_h − F_a) dx_p so far [J], and the
    /// previous sample's x_p [m] and ρF_h − F_a [N].
    pub e_port: f64,
    pub po_x: f64,
    pub po_f: f64,
    /// The valve model's spool state and the commands in flight.
    pub valve: ValveState,
    /// The desired force's rate estimate.
    pub f_d_rate: ForceRate,
    /// The fused position the observer measures [m] and the previous sample's F_a [N].
    pub x_f: f64,
    pub f_a_prev: f64,
}

/// The controller: parameters plus the update law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coordination<A> {
    pub p: CoordinationParams<A>,
    /// The observer's gains at the nominal period, so that an on-time
    /// sample costs no exponential; used only while dt and the bandwidth
    /// are the ones they were computed for (otherwise computed afresh with
    /// the same expression, so the result is the same bit for bit).
    nominal: ObserverGains,
    fusion_nominal: f64,
}

impl<A: ActuatorModel> Coordination<A> {
    pub fn new(p: CoordinationParams<A>) -> Self {
        let fusion_nominal = 1.0 - libm::exp(-2.0 * core::f64::consts::PI * p.spring_fusion_hz * p.ts);
        Self { nominal: p.observer.gains(p.ts), fusion_nominal, p }
    }

    /// The fusion's complementary gain over a period `ts`.
    #[inline]
    fn fusion_gain(&self, ts: f64) -> f64 {
        if ts == self.p.ts {
            self.fusion_nominal
        } else {
            1.0 - libm::exp(-2.0 * core::f64::consts::PI * self.p.spring_fusion_hz * ts)
        }
    }

    fn safe(&self, st: &mut CoordinationState, bits: u32) -> Output {
        // The valve model follows the command actually sent.
        let u = self.p.axis.safe(&mut st.valve);
        Output { u, status: bits, x_v: st.x_v, v_v: st.v_v, ..Output::default() }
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
        self.p.axis.actuator.storage(s)
    }
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64 {
        self.p.axis.actuator.gamma_1(u_nonneg, s)
    }

    /// State for a tool at rest at the first sample: x_v(0) = x_p(0), v_v = 0,
    /// the valve at rest at null. A non-finite reading is taken as 0 so that
    /// a bad first sample cannot poison the state.
    fn init(&self, s: &Sensed) -> CoordinationState {
        let fin = |v: f64| if v.is_finite() { v } else { 0.0 };
        let (x_p, f_a, f_h) = (fin(s.x_p), fin(s.f_a), fin(s.f_h));
        CoordinationState {
            x_v: x_p,
            v_v: 0.0,
            obs: ObserverState::at_rest(&self.p.observer, x_p, f_h + f_a),
            e_port: 0.0,
            po_x: x_p,
            // (finite but huge readings can overflow ρF_h − F_a)
            po_f: fin(self.p.rho * f_h - f_a),
            valve: self.p.axis.valve.at_rest(0.0),
            f_d_rate: ForceRate { prev: fin(self.p.rho * f_h), rate: 0.0 },
            x_f: x_p,
            f_a_prev: f_a,
        }
    }

    /// One control period: new measurements in, valve command out.
    /// `dt` is the time since the previous update [s].
    fn update(&self, st: &mut CoordinationState, s: &Sensed, dt: f64) -> Output {
        let p = &self.p;
        let axis = &p.axis;
        let mut flags = status::OK;
        if !(s.x_p.is_finite() && s.f_a.is_finite() && s.f_h.is_finite() && axis.actuator.measurements_usable(s)) {
            // Safe state: valve to u_safe, virtual state frozen.
            return self.safe(st, status::NONFINITE_INPUT);
        }
        let ts = if dt.is_finite() && dt > 0.0 {
            dt
        } else {
            flags |= status::BAD_PERIOD;
            p.ts
        };
        // The position the observer measures: the encoder, or the encoder
        // below the fusion crossover and the fluid spring above it.
        let x_f = if p.spring_fusion_hz > 0.0 { axis.fused_position(&st.valve, s, st.x_f, st.f_a_prev, self.fusion_gain(ts)) } else { s.x_p };
        // The observer advances on a copy, stored only if the update is valid.
        let mut obs = st.obs;
        let v_hat = p.observer.update_with(&mut obs, x_f, s.f_h + s.f_a, ts, &self.nominal);
        let a_hat = obs.a_known + obs.bias;
        let f_d = p.rho * s.f_h;
        let mut f_d_rate = st.f_d_rate;
        let f_d_ahead = axis.force_ahead(&mut f_d_rate, f_d, ts);

        // Passivity observer (theory.md §4.5): the energy the amplifier port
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

        let (v_v_old, x_v_old) = (st.v_v, st.x_v);
        let (stop_lo, stop_hi) = p.x_v_range;
        let stop_tau = p.stop_tau.max(ts);
        // The virtual mass, pushed by F_d and the force the valve will deliver
        // (shape.rs): M_v(v⁺ − v) = T_s(F_d − F_a − c_v v⁺ − pred0 − pred1 v⁺).
        let solve = |t: &Terms| -> (f64, bool) {
            let v = match p.discretisation {
                // The damper c_v is always taken implicitly (v⁺), so it only dissipates.
                Discretisation::Explicit => (p.m_v * v_v_old + ts * (f_d - s.f_a)) / (p.m_v + ts * c_v),
                Discretisation::Implicit => (p.m_v * v_v_old + ts * (f_d - s.f_a - t.pred0)) / (p.m_v + ts * c_v + ts * t.pred1),
            };
            // Anti-windup that cannot add energy: the virtual mass may not outrun
            // the speed the valve can give at full opening; clipping |v_v| only
            // ever removes virtual kinetic energy (an inelastic stop).
            // (max/min rather than clamp: outside the model's range γ1/γ_q can
            // turn negative and the bounds cross; this must not panic.)
            let (lo, hi) = AxisLaw::<A>::reach(t);
            // Virtual end stops, the same kind of stop on the position: towards
            // a stop at distance d the speed is at most d/τ_s (τ_s ≥ T_s, so a
            // step never passes it); towards zero only, so a start outside the
            // range is not pushed back (no energy added).
            let (c_lo, c_hi) = (((stop_lo - x_v_old) / stop_tau).min(0.0), ((stop_hi - x_v_old) / stop_tau).max(0.0));
            (v.max(-lo).min(hi).max(c_lo).min(c_hi), v < c_lo || v > c_hi)
        };
        // Coordination error E = x_p − x_v (eq. 37's position), measured by the
        // same position the observer is fed.
        let e = x_f - st.x_v;
        let mut terms = axis.terms(&st.valve, s, f_d, f_d_ahead, v_hat, a_hat, e, true);
        let (mut v_v, mut at_stop) = solve(&terms);
        // The hydraulic γ1/γ_q does not depend on sgn u (eq. 27): the u ≥ 0
        // value serves both. The air spring's does (eq. 31): when the command
        // comes out negative the update is redone with the u < 0 ratio, so
        // that u = v_v/γ1 + u1/γ_q (eq. 32) holds with the γ's of the
        // direction actually commanded.
        if axis.actuator.gamma_ratio_depends_on_sign() && AxisLaw::<A>::speed(&terms, v_v) < 0.0 {
            terms = axis.terms(&st.valve, s, f_d, f_d_ahead, v_hat, a_hat, e, false);
            (v_v, at_stop) = solve(&terms);
        }
        let mut saturated = false;
        let (u, u1) = axis.command(&terms, v_v, &mut saturated);
        // Every state that carries over must be finite too: the anti-windup's
        // max/min would turn a NaN v_v into a finite bound and hide it.
        if !(AxisLaw::<A>::finite(u, &st.valve) && u1.is_finite() && v_v.is_finite() && obs.v.is_finite() && e_port.is_finite() && f_d_rate.rate.is_finite() && x_f.is_finite()) {
            // Arithmetic left the model's range (a wild but finite sample):
            // safe command, state as it was before this update.
            return self.safe(st, status::INVALID_OUTPUT);
        }
        // A finite command in [−1, 1] moves a finite spool state to a finite one.
        axis.send(&mut st.valve, u);
        if saturated {
            flags |= status::SATURATED;
        }
        if at_stop {
            flags |= status::VIRTUAL_STOP;
        }
        st.obs = obs;
        st.f_d_rate = f_d_rate;
        (st.x_f, st.f_a_prev) = (x_f, s.f_a);
        (st.e_port, st.po_x, st.po_f) = (e_port, s.x_p, po_f);
        st.v_v = v_v;
        st.x_v += ts * v_v;
        Output { u, status: flags, f_d, x_v: st.x_v, v_v, v_p_hat: v_hat, u1, gamma_ratio: terms.ratio, stiffness: terms.k, c_v, e_port }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Controller;
    use crate::hydraulic::HydraulicModel;

    fn model() -> HydraulicModel {
        HydraulicModel::new(4.91e-4, 3.78e-4, 0.12, 0.12, 1e9, 6.895e6, 0.0, 8.9e-8).unwrap()
    }

    fn params(ts: f64) -> CoordinationParams<HydraulicModel> {
        let obs = ObserverParams::new(20.0, 300.0).unwrap();
        CoordinationParams::new(model(), 3.0, 2.0, 400.0, 100.0, 0.9, obs, ts, Discretisation::Implicit).unwrap()
    }

    fn sample(k: u32) -> Sensed {
        let t = k as f64 * 1e-3;
        Sensed::new(0.01 + 0.02 * libm::sin(3.0 * t), 100.0 + 50.0 * libm::sin(7.0 * t), 30.0 + 20.0 * libm::cos(5.0 * t))
    }

    /// The virtual end stops (docs/theory.md §4.1): from any state the law
    /// reaches, the update only ever reduces |v_v| towards a stop (same sign,
    /// smaller or zero: no energy added), never takes x_v past one, and
    /// towards a stop at distance d moves at most d/τ_s; a state outside the
    /// range is not pushed back. The samples swing x_p over [−0.01, 0.03] m
    /// against stops at [0, 0.02] m, so both stops act.
    #[test]
    fn virtual_end_stops_only_slow_the_virtual_mass_and_are_never_passed() {
        let ts = 1e-3;
        let (lo, hi) = (0.0, 0.02);
        for tau in [0.0, 0.05] {
            let free = Coordination::new(params(ts));
            let held = Coordination::new(params(ts).with_virtual_stops(lo, hi, tau).unwrap());
            let tau_s = f64::max(tau, ts);
            let mut st = held.init(&sample(0));
            let mut slowed = 0;
            for k in 1..3000u32 {
                let s = sample(k);
                let (x0, mut st_free) = (st.x_v, st);
                let o_free = free.update(&mut st_free, &s, ts);
                let o = held.update(&mut st, &s, ts);
                assert!(o.v_v * o_free.v_v >= 0.0 && o.v_v.abs() <= o_free.v_v.abs(), "k={k}: {} vs {}", o.v_v, o_free.v_v);
                assert!((lo..=hi).contains(&x0) && st.x_v >= lo - 1e-15 && st.x_v <= hi + 1e-15, "k={k}: x_v {x0} -> {}", st.x_v);
                assert!(o.v_v >= (lo - x0) / tau_s - 1e-15 && o.v_v <= (hi - x0) / tau_s + 1e-15, "k={k}");
                slowed += (o.v_v != o_free.v_v) as u32;
                // The status says so whenever the stops changed the speed, and never without them.
                assert!(o.v_v == o_free.v_v || o.status & status::VIRTUAL_STOP != 0, "k={k}");
                assert_eq!(o_free.status & status::VIRTUAL_STOP, 0, "k={k}");
            }
            assert!(slowed > 100, "tau={tau}: the stops acted in {slowed} updates only");
            // A state below the range may move up into it or stay, not further down.
            for k in 1..200u32 {
                let mut below = st;
                below.x_v = lo - 0.005;
                let mut below_free = below;
                let (o, o_free) = (held.update(&mut below, &sample(k), ts), free.update(&mut below_free, &sample(k), ts));
                assert!(o.v_v >= 0.0 && (o.v_v == o_free.v_v || o.v_v == 0.0), "k={k}: {} vs {}", o.v_v, o_free.v_v);
            }
        }
        assert!(params(ts).with_virtual_stops(0.02, 0.0, 0.0).is_err() && params(ts).with_virtual_stops(f64::NAN, 1.0, 0.0).is_err());
        assert!(params(ts).with_virtual_stops(0.0, 1.0, -1.0).is_err());
    }

    /// With the paper's ideal, immediate valve the update is backward Euler
    /// on the virtual mass and the spring over one period, computed here
    /// from the law's definition: ẋ_I = c_g v⁺ + λ(v̂ − v⁺) − (k_f/K)(F_a −
    /// F_d + b(v̂ − v⁺) + k_E E⁺)), E⁺ = x_p − x_v − T_s v⁺, M_v(v⁺ − v) =
    /// T_s(F_d − F_a − K T_s(ẋ_I − v̂)), and u = ẋ_I/γ_q; without and with
    /// the coordination stiffness.
    #[test]
    fn ideal_valve_update_is_backward_euler_over_one_period() {
        for k_e in [0.0, 3.0e4] {
            backward_euler_with(k_e);
        }
    }

    fn backward_euler_with(k_e: f64) {
        let ts = 1e-3;
        let c = Coordination::new(params(ts).with_coordination_stiffness(k_e).unwrap());
        let p = &c.p;
        let g = &p.axis.gains;
        let mut st = c.init(&sample(0));
        for k in 1..400u32 {
            let s = sample(k);
            let mut obs = st.obs;
            let v_hat = p.observer.update(&mut obs, s.x_p, s.f_h + s.f_a, ts);
            let gg = p.axis.actuator.gains(&s);
            let (kk, c_g) = (gg.k, gg.gamma_q_over_1_pos);
            let f_d = p.rho * s.f_h;
            // ẋ_I = a0 + a1 v⁺
            let e = s.x_p - st.x_v;
            let a0 = g.lambda * v_hat - g.k_f / kk * (s.f_a - f_d + g.b * v_hat + k_e * e);
            let a1 = c_g - g.lambda + g.k_f / kk * (g.b + k_e * ts);
            let v = (p.m_v * st.v_v + ts * (f_d - s.f_a) - ts * kk * ts * (a0 - v_hat)) / (p.m_v + ts * kk * ts * a1);
            let xdot = a0 + a1 * v;
            let gq = if xdot >= 0.0 { gg.gamma_q_pos } else { gg.gamma_q_neg };
            let o = c.update(&mut st, &s, ts);
            assert!((o.v_v - v).abs() < 1e-12 * (1.0 + v.abs()), "k_e={k_e} k={k}: {} vs {v}", o.v_v);
            assert!((o.u - (xdot / gq).clamp(-1.0, 1.0)).abs() < 1e-12, "k_e={k_e} k={k}");
        }
    }

    /// The valve model enters only through the prediction and the command:
    /// a spool model and a loop delay change the command (the plan) and the
    /// virtual mass (the horizon), and the same controller with the ideal
    /// immediate model is the paper's update above.
    #[test]
    fn valve_model_changes_the_command_path() {
        let ts = 1e-3;
        let ideal = Coordination::new(params(ts));
        let spool = ValveModel::new(SpoolModel::from_hz(100.0, 0.7).unwrap(), 1e-4, ts, 2, 0.0).unwrap();
        let planned = Coordination::new(params(ts).with_valve(spool).unwrap());
        let (mut a, mut b) = (ideal.init(&sample(0)), planned.init(&sample(0)));
        let mut differ = 0;
        for k in 1..200u32 {
            let (oa, ob) = (ideal.update(&mut a, &sample(k), ts), planned.update(&mut b, &sample(k), ts));
            differ += (oa.u != ob.u) as u32;
            assert!(ob.u.is_finite() && ob.u.abs() <= 1.0);
        }
        assert!(differ > 190, "{differ}");
        assert!(params(ts).with_valve(ValveModel::new(SpoolModel::Ideal, 0.0, 2e-3, 1, 0.0).unwrap()).is_err());
        assert!(params(ts).with_accel_weight(1.5).is_err());
    }

    /// Passivity observer: E_port is the trapezoid sum of (ρF_h − F_a) over
    /// the encoder increments, computed here independently; with the
    /// controller off (po_damping = 0) the law is the plain one bit for bit,
    /// with a credit above E_on it is the plain one too, and with no credit
    /// it is the plain law with c_v + po_damping.
    #[test]
    fn passivity_observer_and_controller() {
        let base = params(1e-3).with_virtual_damping(30.0).unwrap();
        let plain = Coordination::new(base);
        let pc = Coordination::new(base.with_passivity_controller(400.0, 0.5).unwrap());
        let damped = Coordination::new(base.with_virtual_damping(430.0).unwrap());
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

    /// The observer gains kept for the nominal period change nothing: a
    /// controller whose cache was made for another period gives the same
    /// outputs bit for bit, on time and off time.
    #[test]
    fn nominal_period_cache_is_exact() {
        let cached = Coordination::new(params(1e-3));
        let mut fresh = Coordination::new(params(2e-3));
        fresh.p = params(1e-3);
        assert_ne!(fresh.nominal.dt, fresh.p.ts);
        let s0 = sample(0);
        let (mut a, mut b) = (cached.init(&s0), fresh.init(&s0));
        for k in 1..3000u32 {
            let dt = if k % 97 == 0 { 1.3e-3 } else { 1e-3 };
            let (oa, ob) = (cached.update(&mut a, &sample(k), dt), fresh.update(&mut b, &sample(k), dt));
            assert_eq!(oa, ob, "k={k}");
            assert_eq!(a, b, "k={k}");
        }
    }
}

//! Energy ledger of a run (paper eq. 3-4, 24, 34-36; DESIGN §4).
//!
//! With W = ½M_p ẋ_p² + ½M_v ẋ_v² + W_fluid, the supply S = ∫P_total and
//! the controller term D = ∫[(γ1/γ_q) F_a u1 − F_d v_E] (u1 the shape term
//! the applied command implies, u1 = γ_q u − (γ_q/γ1) v_v), the identity
//!   S = W − W(0) − D − E_disc + E_model
//! holds, where
//! - E_disc = Σ ½M_v(v_v⁺² − v_v²) − ∫(F_d − F_a) v_v dτ is the energy the
//!   sampled virtual mass gains beyond what its forces did (0 for an exact
//!   continuous virtual mass; ≤ 0 for a dissipative discretisation),
//! - E_model is everything the controller's model (ideal actuator + linear
//!   spring, eq. 5-10) does not explain: valve losses, spool lag, friction
//!   smoothing, integration error. On a plant equal to that model it is 0
//!   to integration accuracy; the ledger reports it as the closure error.
//!
//! The passivity verdict is eq. 4 with c² = W(0): min_t S(t) ≥ −W(0) − tol.

use fluidamp_core::energy::PowerIntegral;

/// Physical signals at one instant (true values, held controller outputs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LedgerSample {
    pub t: f64,
    pub x_p: f64,
    pub v_p: f64,
    pub f_a: f64,
    pub f_h: f64,
    pub f_env: f64,
    pub f_friction: f64,
    pub f_wall: f64,
    pub m_payload: f64,
    pub p1: f64,
    pub p2: f64,
    pub q1: f64,
    pub spool: f64,
    /// Applied valve command.
    pub u: f64,
    pub v_v: f64,
    pub x_v: f64,
    pub rho: f64,
    pub m_v: f64,
    /// Fluid-spring storage by the controller's model [J].
    pub w_fluid: f64,
    /// γ1 at this state for the applied command's sign.
    pub gamma_1: f64,
}

impl LedgerSample {
    /// Supply rate, eq. 3 [W].
    pub fn p_total(&self) -> f64 {
        fluidamp_core::energy::supply_rate(self.rho, self.f_h, self.f_env, self.v_p)
    }
    /// Controller power of eq. 35: γ1 F_a u − F_a v_v − F_d v_E [W].
    pub fn controller_rate(&self) -> f64 {
        let f_d = self.rho * self.f_h;
        self.gamma_1 * self.f_a * self.u - self.f_a * self.v_v - f_d * (self.v_p - self.v_v)
    }
    /// Power the virtual mass's forces deliver to it: (F_d − F_a) v_v [W].
    pub fn virtual_rate(&self) -> f64 {
        (self.rho * self.f_h - self.f_a) * self.v_v
    }
}

/// Running energy accounts [J].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ledger {
    /// Plant inertia whose kinetic energy is stored [kg] (payloads are environment).
    pub m_p: f64,
    pub m_v: f64,
    /// ∫P_total and its running minimum.
    pub supply: PowerIntegral,
    /// ∫|P_total|: energy throughput, the scale of the tolerance.
    pub throughput: f64,
    /// D(t).
    pub controller: f64,
    /// E_disc(t).
    pub discretisation: f64,
    /// ∫ −F_friction ẋ_p ≥ 0: energy friction removed (it is part of F_env).
    pub friction: f64,
    /// W(0) and W(t).
    pub w0: f64,
    pub w: f64,
    /// Closure residual S − (W − W0 − D − E_disc) now and its largest magnitude.
    pub closure: f64,
    pub max_abs_closure: f64,
    /// Largest magnitudes of S, W − W0, D, E_disc (the scale of the closure).
    pub scale: f64,
    last_p_abs: f64,
}

impl Ledger {
    pub fn new(m_v: f64) -> Self {
        Self { m_v, ..Self::default() }
    }

    /// Total storage, eq. 34.
    pub fn storage(&self, s: &LedgerSample) -> f64 {
        fluidamp_core::energy::total_storage(self.m_p, s.v_p, s.m_v, s.v_v, s.w_fluid)
    }

    pub fn start(&mut self, s: &LedgerSample) {
        self.w0 = self.storage(s);
        self.w = self.w0;
        self.supply.push(s.p_total(), 0.0);
        self.last_p_abs = s.p_total().abs();
    }

    /// The controller changed v_v at a sample.
    pub fn virtual_jump(&mut self, v_before: f64, v_after: f64) {
        self.discretisation += 0.5 * self.m_v * (v_after * v_after - v_before * v_before);
    }

    /// Accounts the plant step from `a` to `b` (same held controller outputs).
    pub fn step(&mut self, a: &LedgerSample, b: &LedgerSample, h: f64) {
        let pb = b.p_total();
        self.supply.push(pb, h);
        self.throughput += 0.5 * (self.last_p_abs + pb.abs()) * h;
        self.last_p_abs = pb.abs();
        self.controller += 0.5 * (a.controller_rate() + b.controller_rate()) * h;
        self.discretisation -= 0.5 * (a.virtual_rate() + b.virtual_rate()) * h;
        self.friction -= 0.5 * (a.f_friction * a.v_p + b.f_friction * b.v_p) * h;
        self.w = self.storage(b);
        let dw = self.w - self.w0;
        self.closure = self.supply.energy - (dw - self.controller - self.discretisation);
        self.max_abs_closure = self.max_abs_closure.max(self.closure.abs());
        self.scale = self
            .scale
            .max(self.supply.energy.abs())
            .max(dw.abs())
            .max(self.controller.abs())
            .max(self.discretisation.abs());
    }

    /// Numerical allowance of the passivity verdict [J]: 1e-4 of the energy
    /// throughput. The trapezoidal supply integral is accurate to ~1e-8
    /// relative at the plant step used; the rest covers Coulomb-friction
    /// smoothing and contact events within one step.
    pub fn tolerance(&self) -> f64 {
        1e-4 * self.throughput + 1e-9
    }

    /// Eq. 4 with c² = W(0): min_t ∫P_total ≥ −W(0) − tol.
    pub fn passive(&self) -> bool {
        self.supply.min_energy >= -self.w0 - self.tolerance()
    }

    /// max|closure| / max(|S|, |W − W0|, |D|, |E_disc|).
    pub fn closure_rel_error(&self) -> f64 {
        self.max_abs_closure / self.scale.max(1e-12)
    }
}

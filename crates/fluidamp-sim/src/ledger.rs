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
}

/// Running energy accounts [J].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ledger {
    /// Plant inertia whose kinetic energy is stored [kg] (payloads are environment).
    pub m_p: f64,
    pub m_v: f64,
    /// ∫P_total and its running minimum (checked every plant step).
    pub supply: PowerIntegral,
    /// ∫|P_total|: energy throughput, the scale of the tolerance.
    pub throughput: f64,
    /// D(t).
    pub controller: f64,
    /// E_disc(t): virtual-mass jumps at samples plus the continuous part.
    pub discretisation: f64,
    jumps: f64,
    /// ∫ −F_friction ẋ_p ≥ 0: energy friction removed (it is part of F_env).
    pub friction: f64,
    /// W(0) and W(t) (W updated wherever the runner evaluates it).
    pub w0: f64,
    pub w: f64,
    /// Closure residual S − (W − W0 − D − E_disc) at the last check and its largest magnitude.
    pub closure: f64,
    pub max_abs_closure: f64,
    /// Largest magnitudes of S, W − W0, D, E_disc (the scale of the closure).
    pub scale: f64,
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
    }

    /// The controller changed v_v at a sample.
    pub fn virtual_jump(&mut self, v_before: f64, v_after: f64) {
        self.jumps += 0.5 * self.m_v * (v_after * v_after - v_before * v_before);
    }

    /// New integral values [∫P, D, E_disc continuous part, friction, ∫|P|]
    /// after a plant step; `s`, where given, updates W and the closure.
    pub fn update(&mut self, integrals: &[f64; 5], s: Option<&LedgerSample>) {
        let e = integrals[0];
        self.supply.energy = e;
        if e < self.supply.min_energy {
            self.supply.min_energy = e;
        }
        self.controller = integrals[1];
        self.discretisation = self.jumps + integrals[2];
        self.friction = integrals[3];
        self.throughput = integrals[4];
        if let Some(s) = s {
            self.w = self.storage(s);
            let dw = self.w - self.w0;
            self.closure = e - (dw - self.controller - self.discretisation);
            self.max_abs_closure = self.max_abs_closure.max(self.closure.abs());
            self.scale = self.scale.max(e.abs()).max(dw.abs()).max(self.controller.abs()).max(self.discretisation.abs());
        }
    }

    /// Numerical allowance of the passivity verdict [J]: 1e-6 of the energy
    /// throughput ∫|P_total| (the integrals are RK4-accurate to far better).
    pub fn tolerance(&self) -> f64 {
        1e-6 * self.throughput + 1e-9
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

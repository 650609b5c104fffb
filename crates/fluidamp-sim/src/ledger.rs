//! Energy ledger of a run on a rig of N axes (paper eq. 3-4, 24, 34-36;
//! docs/theory.md §8 for N > 1).
//!
//! Supply S = ∫ q̇ᵀ((1 + ρ) τ_h + τ_env) (eq. 3; one axis: ∫P_total =
//! ∫((1 + ρ)F_h + F_env) ẋ_p), ρ the amplification the controller applied
//! at its last update (`rho_applied`: a supervisor's re-enable ramp scales
//! it, a latched fault makes it 0, the law not running; the supply, D and
//! E_disc below all use it, so the balance holds through both), storage
//!   W = ½ q̇ᵀ M(q) q̇ + ½ q̇_vᵀ M_v q̇_v + Σ_i W_fluid,i
//! (eq. 34; M the rig's own inertia, payloads excluded: they are
//! environment; W_fluid,i the controller's model of actuator i at its true
//! (x_a,i, F_a,i)), controller term
//!   D = ∫ Σ_i [γ1_i F_a,i u_i − F_a,i v_v,a,i − F_d,a,i (ẋ_a,i − v_v,a,i)],
//! v_v,a = J_a(q) q̇_v (the held q̇_v), F_d,a = ρ J_a⁻ᵀ τ_h (true τ_h); for
//! one axis D = ∫[(γ1/γ_q) F_a u1 − F_d v_E], u1 the shape term the applied
//! command implies. Then
//!   S = W − W(0) − D − E_disc + E_model,
//! where
//! - E_disc = Σ_samples Δ(½ q̇_vᵀ M_v q̇_v) − ∫ (ρ τ_h − J_aᵀ F_a)ᵀ q̇_v is the
//!   energy the sampled virtual system gains beyond what its forces did (0
//!   for an exact continuous virtual mass; ≤ 0 for a dissipative
//!   discretisation),
//! - E_model is everything the controller's model (ideal actuator + linear
//!   spring, eq. 5-10) does not explain: valve losses, spool lag, friction
//!   smoothing, integration error. On a plant equal to that model it is 0
//!   to integration accuracy; the ledger reports it as the closure error.
//!
//! Derivation (N axes): along the model dW_fluid,i/dt = F_a,i(γ1_i u_i −
//! ẋ_a,i) (eq. 27) and d/dt ½q̇ᵀMq̇ = q̇ᵀ(τ_h + τ_env + J_aᵀF_a) (skew
//! symmetry of Ṁ − 2C), so between samples dW/dt − dS/dt = Σ γ1 F_a u −
//! ρ τ_hᵀ q̇, which is dD/dt + dE_disc/dt; the virtual jumps at samples are
//! in both W and E_disc.
//!
//! The passivity verdict is eq. 4 with c² = W(0): min_t S(t) ≥ −W(0) − tol.

use fluidamp_core::energy::PowerIntegral;

/// Running energy accounts [J].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ledger<const N: usize> {
    /// Virtual inertia matrix M_v (joint space).
    pub m_v: [[f64; N]; N],
    /// S = ∫P_total and its running minimum (checked every plant step).
    pub supply: PowerIntegral,
    /// ∫|P_total|: energy throughput, the scale of the tolerance.
    pub throughput: f64,
    /// D(t).
    pub controller: f64,
    /// E_disc(t): virtual-mass jumps at samples plus the continuous part.
    pub discretisation: f64,
    jumps: f64,
    /// ∫ −τ_friction · q̇ ≥ 0: energy friction removed (it is part of τ_env).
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

impl<const N: usize> Ledger<N> {
    pub fn new(m_v: [[f64; N]; N]) -> Self {
        Self {
            m_v,
            supply: PowerIntegral::default(),
            throughput: 0.0,
            controller: 0.0,
            discretisation: 0.0,
            jumps: 0.0,
            friction: 0.0,
            w0: 0.0,
            w: 0.0,
            closure: 0.0,
            max_abs_closure: 0.0,
            scale: 0.0,
        }
    }

    /// ½ vᵀ M_v v [J] (one axis: ½ M_v v², as eq. 34 writes it).
    #[inline]
    pub fn virtual_kinetic(&self, v: &[f64; N]) -> f64 {
        if N == 1 {
            0.5 * self.m_v[0][0] * v[0] * v[0]
        } else {
            0.5 * fluidamp_core::linalg::quad_form(&self.m_v, v)
        }
    }

    /// W(0).
    pub fn start(&mut self, w0: f64) {
        self.w0 = w0;
        self.w = w0;
    }

    /// The controller changed q̇_v at a sample.
    #[inline]
    pub fn virtual_jump(&mut self, before: &[f64; N], after: &[f64; N]) {
        if N == 1 {
            // ½ M_v (v⁺² − v²), one rounding fewer than the difference of the two.
            self.jumps += 0.5 * self.m_v[0][0] * (after[0] * after[0] - before[0] * before[0]);
        } else {
            self.jumps += self.virtual_kinetic(after) - self.virtual_kinetic(before);
        }
    }

    /// New integral values [S, D, E_disc continuous part, friction loss,
    /// ∫|P_total|] after a plant step; `w`, where given, is W(t) and updates
    /// the closure.
    #[inline]
    pub fn update(&mut self, integrals: &[f64; 5], w: Option<f64>) {
        let e = integrals[0];
        self.supply.energy = e;
        if e < self.supply.min_energy {
            self.supply.min_energy = e;
        }
        self.controller = integrals[1];
        self.discretisation = self.jumps + integrals[2];
        self.friction = integrals[3];
        self.throughput = integrals[4];
        if let Some(w) = w {
            self.w = w;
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

    /// Eq. 4 with c² = W(0): min_t S ≥ −W(0) − tol.
    pub fn passive(&self) -> bool {
        self.supply.min_energy >= -self.w0 - self.tolerance()
    }

    /// max|closure| / max(|S|, |W − W0|, |D|, |E_disc|).
    pub fn closure_rel_error(&self) -> f64 {
        self.max_abs_closure / self.scale.max(1e-12)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closure_is_s_minus_w_dw_d_edisc() {
        let mut l = Ledger::new([[2.0, 0.0], [0.0, 3.0]]);
        l.start(1.0);
        l.virtual_jump(&[0.0, 0.0], &[1.0, 1.0]); // +2.5 J
        // S = 4, D = −1, E_disc = 2.5 − 0.5 = 2: closes for W = W0 + S + D + E_disc = 6.
        l.update(&[4.0, -1.0, -0.5, 0.0, 4.0], Some(6.0));
        assert!(l.closure.abs() < 1e-15, "{}", l.closure);
        assert_eq!(l.discretisation, 2.0);
        assert!(l.passive());
    }

    #[test]
    fn one_axis_virtual_energy_is_half_m_v_squared() {
        let mut l = Ledger::new([[0.2]]);
        assert!((l.virtual_kinetic(&[3.0]) - 0.9).abs() < 1e-15);
        l.virtual_jump(&[1.0], &[3.0]);
        l.update(&[0.0; 5], None);
        assert!((l.discretisation - 0.8).abs() < 1e-15);
    }
}

//! Energy ledger of a 2-DOF run: ledger.rs with the n-DOF supply rate and
//! storage (docs/theory.md §8).
//!
//! Supply S = ∫ q̇ᵀ((1 + ρ) τ_h + τ_env) (eq. 3 in joint space), storage
//!   W = ½ q̇ᵀ M_arm(q) q̇ + ½ q̇_vᵀ M_v q̇_v + Σ_i W_fluid,i
//! (payload excluded: it is environment; W_fluid,i the controller's model of
//! actuator i at its true (x_a,i, F_a,i)), controller term
//!   D = ∫ Σ_i [γ1_i F_a,i u_i − F_a,i v_v,a,i − F_d,a,i (ẋ_a,i − v_v,a,i)],
//! v_v,a = J_a(q) q̇_v (the held q̇_v), F_d,a = ρ J_a⁻ᵀ τ_h (true τ_h), and
//!   E_disc = Σ_samples Δ(½ q̇_vᵀ M_v q̇_v) − ∫ (ρ τ_h − J_aᵀ F_a)ᵀ q̇_v.
//! Derivation: along the model (dW_fluid,i/dt = F_a,i(γ1_i u_i − ẋ_a,i),
//! eq. 27, and d/dt ½q̇ᵀMq̇ = q̇ᵀ(τ_h + τ_env + J_aᵀF_a) by the skew
//! symmetry of Ṁ − 2C), between samples
//!   dW/dt − dS/dt = Σ γ1 F_a u − ρ τ_hᵀ q̇,
//! and dD/dt + dE_disc/dt = Σ γ1 F_a u − (J_aᵀF_a)ᵀq̇_v − ρτ_hᵀq̇ + ρτ_hᵀq̇_v
//! − ρτ_hᵀq̇_v + (J_aᵀF_a)ᵀq̇_v is the same; the virtual jumps at samples are
//! in both W and E_disc. So S = W − W(0) − D − E_disc + E_model, E_model = 0
//! on the model-consistent plant to integration accuracy.
//!
//! The bookkeeping (running minimum of S, tolerance, verdict, closure) is
//! ledger.rs's own [`Ledger`]: the n-DOF storage enters it through its
//! `w_fluid` slot with its 1-DOF kinetic terms zero, and the virtual jumps
//! ride with the continuous part of E_disc.

use crate::ledger::{Ledger, LedgerSample};

/// Running energy accounts of a 2-DOF run [J].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmLedger {
    /// The 1-DOF ledger doing the bookkeeping (its `m_p`, `m_v` are 0).
    pub inner: Ledger,
    /// Virtual inertia matrix M_v (joint space).
    pub m_v: [[f64; 2]; 2],
    /// Σ of virtual kinetic-energy jumps at samples so far.
    jumps: f64,
}

/// A ledger sample whose storage (ledger.rs, eq. 34) is exactly `w`.
fn storage_sample(w: f64) -> LedgerSample {
    LedgerSample { w_fluid: w, ..LedgerSample::default() }
}

impl ArmLedger {
    pub fn new(m_v: [[f64; 2]; 2]) -> Self {
        Self { inner: Ledger::new(0.0), m_v, jumps: 0.0 }
    }

    /// ½ vᵀ M_v v [J].
    pub fn virtual_kinetic(&self, v: &[f64; 2]) -> f64 {
        0.5 * fluidamp_core::linalg::quad_form(&self.m_v, v)
    }

    /// W(0).
    pub fn start(&mut self, w0: f64) {
        self.inner.start(&storage_sample(w0));
    }

    /// The controller changed q̇_v at a sample.
    pub fn virtual_jump(&mut self, before: &[f64; 2], after: &[f64; 2]) {
        self.jumps += self.virtual_kinetic(after) - self.virtual_kinetic(before);
    }

    /// New integral values [S, D, E_disc continuous part, friction loss,
    /// ∫|P_total|] after a plant step; `w`, where given, is W(t) and updates
    /// the closure.
    pub fn update(&mut self, integrals: &[f64; 5], w: Option<f64>) {
        let ints = [integrals[0], integrals[1], integrals[2] + self.jumps, integrals[3], integrals[4]];
        match w {
            Some(w) => self.inner.update(&ints, Some(&storage_sample(w))),
            None => self.inner.update(&ints, None),
        }
    }

    /// Eq. 4 with c² = W(0): min_t S ≥ −W(0) − tol (ledger.rs).
    pub fn passive(&self) -> bool {
        self.inner.passive()
    }
    pub fn tolerance(&self) -> f64 {
        self.inner.tolerance()
    }
    /// max|S − (W − W0 − D − E_disc)| / max(|S|, |W − W0|, |D|, |E_disc|).
    pub fn closure_rel_error(&self) -> f64 {
        self.inner.closure_rel_error()
    }
    pub fn supply(&self) -> f64 {
        self.inner.supply.energy
    }
    pub fn min_supply(&self) -> f64 {
        self.inner.supply.min_energy
    }
    pub fn w0(&self) -> f64 {
        self.inner.w0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closure_is_s_minus_w_dw_d_edisc() {
        let mut l = ArmLedger::new([[2.0, 0.0], [0.0, 3.0]]);
        l.start(1.0);
        l.virtual_jump(&[0.0, 0.0], &[1.0, 1.0]); // +2.5 J
        // S = 4, D = −1, E_disc = 2.5 − 0.5 = 2: closes for W = W0 + S + D + E_disc = 6.
        l.update(&[4.0, -1.0, -0.5, 0.0, 4.0], Some(6.0));
        assert!(l.inner.closure.abs() < 1e-15, "{}", l.inner.closure);
        assert_eq!(l.inner.discretisation, 2.0);
        assert!(l.passive());
    }
}

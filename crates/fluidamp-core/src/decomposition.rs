//! Passive decomposition of the plant and the virtual mass into a locked
//! system and a shape system (paper eq. 37-45), on one axis and on n DOF.

// Index loops over the N×N arrays read like the equations they implement.
#![allow(clippy::needless_range_loop)]

use crate::linalg::{mat_vec, quad_form, solve};

/// Inertias of the coupled system: plant `m_p` and virtual mass `m_v` [kg].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decomposition {
    /// Plant inertia M_p [kg].
    pub m_p: f64,
    /// Virtual inertia M_v [kg].
    pub m_v: f64,
}

impl Decomposition {
    /// Locked-system inertia M_L = M_p + M_v, eq. 38 [kg].
    pub fn m_l(&self) -> f64 {
        self.m_p + self.m_v
    }

    /// Shape-system inertia M_E = M_p M_v/(M_p + M_v), eq. 39 [kg].
    pub fn m_e(&self) -> f64 {
        self.m_p * self.m_v / (self.m_p + self.m_v)
    }

    /// (v_L, v_E) from (ẋ_p, ẋ_v), eq. 37. v_E = ẋ_p − ẋ_v follows eq. 37
    /// (eq. 36 writes the opposite sign).
    pub fn to_locked_shape(&self, v_p: f64, v_v: f64) -> (f64, f64) {
        let m_l = self.m_l();
        ((self.m_p * v_p + self.m_v * v_v) / m_l, v_p - v_v)
    }

    /// (ẋ_p, ẋ_v) from (v_L, v_E), the inverse of eq. 37.
    pub fn from_locked_shape(&self, v_l: f64, v_e: f64) -> (f64, f64) {
        let m_l = self.m_l();
        (v_l + self.m_v / m_l * v_e, v_l - self.m_p / m_l * v_e)
    }

    /// Shape-system forcing F_E = (M_v/M_L)(F_h + F_env) − (M_p/M_L) F_d, eq. 41 [N].
    pub fn f_e(&self, f_h: f64, f_env: f64, f_d: f64) -> f64 {
        let m_l = self.m_l();
        self.m_v / m_l * (f_h + f_env) - self.m_p / m_l * f_d
    }

    /// Kinetic energy both ways, eq. 44: (½M_p ẋ_p² + ½M_v ẋ_v², ½M_L v_L² + ½M_E v_E²) [J].
    pub fn kinetic_energies(&self, v_p: f64, v_v: f64) -> (f64, f64) {
        let (v_l, v_e) = self.to_locked_shape(v_p, v_v);
        (
            0.5 * self.m_p * v_p * v_p + 0.5 * self.m_v * v_v * v_v,
            0.5 * self.m_l() * v_l * v_l + 0.5 * self.m_e() * v_e * v_e,
        )
    }
}

/// The passive decomposition of the plant M(q) and a virtual system M_v on
/// n degrees of freedom (the paper's refs. [3]-[5]; eq. 37-45 in the
/// M(q) ⊕ M_v metric), at one configuration:
///   v_L = M_L⁻¹ (M_p q̇_p + M_v q̇_v),  v_E = q̇_p − q̇_v,
///   M_L = M_p + M_v,  M_E = (M_p⁻¹ + M_v⁻¹)⁻¹ = M_p M_L⁻¹ M_v,
/// and the forcings τ_L = τ_p + τ_v, τ_E = M_E (M_p⁻¹ τ_p − M_v⁻¹ τ_v).
/// With τ_p = τ_h + τ_env + τ_a and τ_v = ρ τ_h − τ_a, τ_a cancels from τ_L
/// (the locked system is the amplified tool driven by (1 + ρ) τ_h + τ_env)
/// and enters τ_E once, unscaled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecompositionN<const N: usize> {
    /// Plant inertia M_p = M(q).
    pub m_p: [[f64; N]; N],
    /// Virtual inertia M_v.
    pub m_v: [[f64; N]; N],
}

impl<const N: usize> DecompositionN<N> {
    /// Locked inertia M_L = M_p + M_v (eq. 38 in n DOF).
    pub fn m_l(&self) -> [[f64; N]; N] {
        let mut m = self.m_p;
        for i in 0..N {
            for j in 0..N {
                m[i][j] += self.m_v[i][j];
            }
        }
        m
    }

    /// Shape inertia M_E = M_p M_L⁻¹ M_v (eq. 39 in n DOF); `None` if M_L is singular.
    pub fn m_e(&self) -> Option<[[f64; N]; N]> {
        let m_l = self.m_l();
        // Column j of M_L⁻¹ M_v, then M_p times it.
        let mut out = [[0.0; N]; N];
        for j in 0..N {
            let mut col = [0.0; N];
            for i in 0..N {
                col[i] = self.m_v[i][j];
            }
            let y = mat_vec(&self.m_p, &solve(&m_l, &col)?);
            for i in 0..N {
                out[i][j] = y[i];
            }
        }
        Some(out)
    }

    /// (v_L, v_E) from (q̇_p, q̇_v) (eq. 37 in n DOF).
    pub fn to_locked_shape(&self, v_p: &[f64; N], v_v: &[f64; N]) -> Option<([f64; N], [f64; N])> {
        let (a, b) = (mat_vec(&self.m_p, v_p), mat_vec(&self.m_v, v_v));
        let mut mom = [0.0; N];
        let mut v_e = [0.0; N];
        for i in 0..N {
            mom[i] = a[i] + b[i];
            v_e[i] = v_p[i] - v_v[i];
        }
        Some((solve(&self.m_l(), &mom)?, v_e))
    }

    /// (τ_L, τ_E) from the forces on the plant τ_p and on the virtual system τ_v (eq. 40-41 in n DOF).
    pub fn forcings(&self, tau_p: &[f64; N], tau_v: &[f64; N]) -> Option<([f64; N], [f64; N])> {
        let (ap, av) = (solve(&self.m_p, tau_p)?, solve(&self.m_v, tau_v)?);
        let mut t_l = [0.0; N];
        let mut acc = [0.0; N];
        for i in 0..N {
            t_l[i] = tau_p[i] + tau_v[i];
            acc[i] = ap[i] - av[i];
        }
        Some((t_l, mat_vec(&self.m_e()?, &acc)))
    }

    /// Kinetic energy both ways (eq. 44 in n DOF):
    /// (½q̇_pᵀM_p q̇_p + ½q̇_vᵀM_v q̇_v, ½v_LᵀM_L v_L + ½v_EᵀM_E v_E) [J].
    pub fn kinetic_energies(&self, v_p: &[f64; N], v_v: &[f64; N]) -> Option<(f64, f64)> {
        let (v_l, v_e) = self.to_locked_shape(v_p, v_v)?;
        Some((
            0.5 * quad_form(&self.m_p, v_p) + 0.5 * quad_form(&self.m_v, v_v),
            0.5 * quad_form(&self.m_l(), &v_l) + 0.5 * quad_form(&self.m_e()?, &v_e),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn kinetic_energy_preserved_eq44() {
        let d = Decomposition { m_p: 20.0, m_v: 2.0 };
        for &(vp, vv) in &[(0.3, -0.1), (0.0, 1.0), (-2.0, -2.0), (1e-3, 5.0)] {
            let (a, b) = d.kinetic_energies(vp, vv);
            assert_relative_eq!(a, b, max_relative = 1e-12);
        }
    }

    #[test]
    fn round_trip_and_locked_speed() {
        let d = Decomposition { m_p: 20.0, m_v: 2.0 };
        let (vl, ve) = d.to_locked_shape(0.25, -0.4);
        let (vp, vv) = d.from_locked_shape(vl, ve);
        assert_relative_eq!(vp, 0.25, max_relative = 1e-12);
        assert_relative_eq!(vv, -0.4, max_relative = 1e-12);
        // With v_E = 0 both move at v_L.
        let (vl, ve) = d.to_locked_shape(0.7, 0.7);
        assert_relative_eq!(vl, 0.7, max_relative = 1e-12);
        assert_eq!(ve, 0.0);
    }

    #[test]
    fn locked_and_shape_dynamics_recombine_eq40_41() {
        // M_L v̇_L = F_h + F_env + F_d and M_E v̇_E = F_E + F_a must equal the
        // coupled dynamics M_p ẍ_p = F_h + F_env + F_a, M_v ẍ_v = F_d − F_a.
        let d = Decomposition { m_p: 20.0, m_v: 3.0 };
        let (f_h, f_env, f_d, f_a) = (40.0, -196.0, 120.0, 101.0);
        let ap = (f_h + f_env + f_a) / d.m_p;
        let av = (f_d - f_a) / d.m_v;
        let (al, ae) = d.to_locked_shape(ap, av);
        assert_relative_eq!(d.m_l() * al, f_h + f_env + f_d, max_relative = 1e-12);
        assert_relative_eq!(d.m_e() * ae, d.f_e(f_h, f_env, f_d) + f_a, max_relative = 1e-12);
    }

    fn arm_decomposition(q: [f64; 2]) -> DecompositionN<2> {
        use crate::arm::{Mechanism, PolarArm};
        let arm = PolarArm::new(1.2, 10.0, 0.35, 12.0, 0.05, 0.05, 0.3, 0.25, -0.2, 0.476, 0.6).unwrap();
        DecompositionN { m_p: arm.with_payload(9.7).inertia(&q), m_v: [[0.6, -0.05], [-0.05, 3.0]] }
    }

    #[test]
    fn n_dof_kinetic_energy_preserved_eq44_over_the_workspace() {
        for i in 0..=10 {
            for j in 0..=8 {
                let q = [(40.0 + 5.0 * i as f64).to_radians(), 0.4 + 0.05 * j as f64];
                let d = arm_decomposition(q);
                for (vp, vv) in [([0.3, -0.2], [0.1, 0.4]), ([-1.0, 0.05], [0.7, -0.6]), ([0.0, 0.0], [0.2, 0.2])] {
                    let (a, b) = d.kinetic_energies(&vp, &vv).unwrap();
                    assert_relative_eq!(a, b, max_relative = 1e-12, epsilon = 1e-15);
                }
                // M_E is symmetric and equals (M_p⁻¹ + M_v⁻¹)⁻¹.
                let m_e = d.m_e().unwrap();
                assert_relative_eq!(m_e[0][1], m_e[1][0], max_relative = 1e-12);
                let x = [0.37, -1.3];
                let y = mat_vec(&m_e, &x);
                let back = {
                    let (a, b) = (solve(&d.m_p, &y).unwrap(), solve(&d.m_v, &y).unwrap());
                    [a[0] + b[0], a[1] + b[1]]
                };
                assert_relative_eq!(back[0], x[0], max_relative = 1e-10);
                assert_relative_eq!(back[1], x[1], max_relative = 1e-10);
            }
        }
    }

    #[test]
    fn n_dof_actuator_cancels_from_the_locked_system() {
        // τ_p = τ_h + τ_env + τ_a, τ_v = ρτ_h − τ_a: τ_L = (1+ρ)τ_h + τ_env and
        // τ_E depends on τ_a as τ_a itself.
        let d = arm_decomposition([1.0, 0.55]);
        let (tau_h, tau_env, rho) = ([12.0, -5.0], [-40.0, 20.0], 3.0);
        let f = |tau_a: [f64; 2]| {
            let tp = [tau_h[0] + tau_env[0] + tau_a[0], tau_h[1] + tau_env[1] + tau_a[1]];
            let tv = [rho * tau_h[0] - tau_a[0], rho * tau_h[1] - tau_a[1]];
            d.forcings(&tp, &tv).unwrap()
        };
        let (l0, e0) = f([0.0, 0.0]);
        let (l1, e1) = f([100.0, -30.0]);
        for i in 0..2 {
            assert_relative_eq!(l0[i], (1.0 + rho) * tau_h[i] + tau_env[i], max_relative = 1e-12);
            assert_relative_eq!(l1[i], l0[i], max_relative = 1e-12);
        }
        assert_relative_eq!(e1[0] - e0[0], 100.0, max_relative = 1e-10);
        assert_relative_eq!(e1[1] - e0[1], -30.0, max_relative = 1e-10);
    }
}

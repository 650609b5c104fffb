//! Passive decomposition of the plant and the virtual mass into a locked
//! system and a shape system (paper eq. 37-45).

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
}

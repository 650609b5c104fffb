//! Mechanisms for multi-DOF amplifiers: how joint coordinates q map to the
//! actuators' own coordinates and what inertia M(q) the joints carry.
//!
//! The paper treats one axis (eq. 1) and defers the coupled multi-DOF
//! dynamics M(q) q̈ + C(q, q̇) q̇ + g(q) = τ_h + τ_env + τ_a to its
//! refs. [3]-[5]. A controller needs from the mechanism only what it can
//! compute from measured joint positions: the actuator coordinates
//! x_a = h(q) (what each fluid spring sees), the actuator Jacobian
//! J_a = ∂h/∂q (so τ_a = J_aᵀ F_a and ẋ_a = J_a q̇), the human port map
//! τ_h = J_hᵀ f_h, and the nominal inertia M̂(q) (velocity observer).
//! The truth plant (fluidamp-sim) adds C(q, q̇), g(q), payloads and walls.

use crate::error::{non_negative, positive, ParamError};

/// What a multi-DOF controller needs to know about the mechanism.
pub trait Mechanism<const N: usize> {
    /// Joint-space inertia M(q), symmetric positive definite [kg, kg·m², kg·m].
    fn inertia(&self, q: &[f64; N]) -> [[f64; N]; N];
    /// Actuator coordinates x_a = h(q) [m], zero at mid stroke.
    fn actuator_positions(&self, q: &[f64; N]) -> [f64; N];
    /// Actuator Jacobian J_a = ∂h/∂q: ẋ_a = J_a q̇ and τ_a = J_aᵀ F_a.
    fn actuator_jacobian(&self, q: &[f64; N]) -> [[f64; N]; N];
    /// Generalised human force τ_h = J_hᵀ f_h from the handle load cells' reading f_h.
    fn human_generalized_force(&self, q: &[f64; N], f_h: &[f64; N]) -> [f64; N];
    /// (x_a, J_a, τ_h) at one configuration, the three reads of a
    /// controller update; a mechanism whose three share work (the polar
    /// arm's sine and cosine) computes them together, to the same bits.
    fn kinematics(&self, q: &[f64; N], f_h: &[f64; N]) -> ([f64; N], [[f64; N]; N], [f64; N]) {
        (self.actuator_positions(q), self.actuator_jacobian(q), self.human_generalized_force(q, f_h))
    }
}

/// One prismatic axis: the 1-DOF tool of paper eq. 1 seen as a mechanism
/// (M = M_p, x_a = x_p, J = 1). With it the n-DOF controller is the 1-DOF one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prismatic {
    /// Moving mass M_p [kg].
    pub m_p: f64,
}

impl Mechanism<1> for Prismatic {
    fn inertia(&self, _q: &[f64; 1]) -> [[f64; 1]; 1] {
        [[self.m_p]]
    }
    fn actuator_positions(&self, q: &[f64; 1]) -> [f64; 1] {
        *q
    }
    fn actuator_jacobian(&self, _q: &[f64; 1]) -> [[f64; 1]; 1] {
        [[1.0]]
    }
    fn human_generalized_force(&self, _q: &[f64; 1], f_h: &[f64; 1]) -> [f64; 1] {
        *f_h
    }
}

/// sin θ, cos θ, r and the cylinder length L(θ) of one configuration
/// ([`PolarArm::pose`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub s: f64,
    pub c: f64,
    /// Reach r [m].
    pub r: f64,
    /// Cylinder length L(θ) [m].
    pub length: f64,
}

/// The paper's 2-DOF hydraulic amplifier as a polar arm, q = (θ, r):
/// a boom pitched about a horizontal pivot O by θ (elevation from the
/// horizontal, the paper's range 40°-90°), and a carriage that slides along
/// the boom so the handle sits at reach r (range 0.4 m) — driven by a
/// hydraulic motor through a rack and pinion.
///
/// Geometry, in a vertical plane with O at the origin, e = (cos θ, sin θ)
/// along the boom and n = (−sin θ, cos θ) normal to it:
/// - handle (end effector) at p = r e + d n: the reach axis runs parallel
///   to the boom at offset d (d ≠ 0 couples the axes through M12 = −m_r d);
/// - boom: inertia `i_b` about O, mass `m_b` with its centre at `l_b` e;
/// - carriage + handle: mass `m_r` at p, own inertia `i_r` about p;
/// - pitch cylinder from a ground anchor G = (g_x, g_y) to the boom at
///   a e: length L(θ) = |a e − G|, moment arm dL/dθ = a (g_x sin θ − g_y cos θ)/L,
///   positive (extending lifts the boom) for g_x > 0, g_y < 0 over 0 < θ < π/2;
///   the cylinder's own coordinate is x_a1 = L(θ) − `l_mid`;
/// - reach actuator coordinate x_a2 = r − `r_mid` (the rack).
///
/// Kinetic energy ½ I_b θ̇² + ½ i_r θ̇² + ½ m_r |ṗ|², with
/// ṗ = ṙ e + θ̇ (r n − d e), gives
///   M(q) = [[i_b + i_r + m_r (r² + d²), −m_r d], [−m_r d, m_r]],
/// det M = m_r (i_b + i_r + m_r r²) > 0: positive definite everywhere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarArm {
    /// Boom inertia about the pitch pivot [kg·m²].
    pub i_b: f64,
    /// Boom mass [kg] and distance of its centre of mass from the pivot [m] (gravity only).
    pub m_b: f64,
    pub l_b: f64,
    /// Carriage + handle mass, lumped at the handle [kg].
    pub m_r: f64,
    /// Carriage inertia about the handle point [kg·m²].
    pub i_r: f64,
    /// Offset of the reach axis from the pivot, along n [m].
    pub d: f64,
    /// Cylinder rod-end distance along the boom [m].
    pub a: f64,
    /// Cylinder ground anchor G relative to the pivot [m].
    pub g_x: f64,
    pub g_y: f64,
    /// Cylinder length at mid stroke (x_a1 = 0) [m].
    pub l_mid: f64,
    /// Reach at mid stroke of the rack (x_a2 = 0) [m].
    pub r_mid: f64,
}

impl PolarArm {
    /// Validates inertias and masses (> 0), lengths and that the cylinder
    /// anchor gives a lifting moment arm (g_x > 0 or g_y < 0).
    #[allow(clippy::too_many_arguments)]
    pub fn new(i_b: f64, m_b: f64, l_b: f64, m_r: f64, i_r: f64, d: f64, a: f64, g_x: f64, g_y: f64, l_mid: f64, r_mid: f64) -> Result<Self, ParamError> {
        positive("i_b", i_b)?;
        non_negative("m_b", m_b)?;
        non_negative("l_b", l_b)?;
        positive("m_r", m_r)?;
        non_negative("i_r", i_r)?;
        if !d.is_finite() {
            return Err(ParamError { field: "d", requirement: "finite", value: d });
        }
        positive("a", a)?;
        non_negative("g_x", g_x)?;
        if !(g_y.is_finite() && g_y <= 0.0) || (g_x == 0.0 && g_y == 0.0) {
            return Err(ParamError { field: "g_y", requirement: "<= 0, with (g_x, g_y) not at the pivot", value: g_y });
        }
        positive("l_mid", l_mid)?;
        positive("r_mid", r_mid)?;
        Ok(Self { i_b, m_b, l_b, m_r, i_r, d, a, g_x, g_y, l_mid, r_mid })
    }

    /// The arm with a point payload `m` [kg] at the handle: same geometry,
    /// carriage mass m_r + m.
    pub fn with_payload(&self, m: f64) -> Self {
        Self { m_r: self.m_r + m, ..*self }
    }

    /// The configuration's trigonometry and cylinder length, computed once:
    /// every kinematic quantity below is a polynomial in them, and one plant
    /// evaluation needs five of those quantities.
    pub fn pose(&self, q: &[f64; 2]) -> Pose {
        let (s, c) = libm::sincos(q[0]);
        let (dx, dy) = (self.a * c - self.g_x, self.a * s - self.g_y);
        Pose { s, c, r: q[1], length: libm::sqrt(dx * dx + dy * dy) }
    }

    /// Cylinder length L(θ) [m].
    pub fn cylinder_length(&self, theta: f64) -> f64 {
        self.pose(&[theta, 0.0]).length
    }

    /// Moment arm dL/dθ = a (g_x sin θ − g_y cos θ)/L(θ) [m].
    pub fn moment_arm(&self, theta: f64) -> f64 {
        self.moment_arm_at(&self.pose(&[theta, 0.0]))
    }

    /// [`PolarArm::moment_arm`] at a computed pose.
    pub fn moment_arm_at(&self, p: &Pose) -> f64 {
        self.a * (self.g_x * p.s - self.g_y * p.c) / p.length
    }

    /// Handle position p(q) [m] in the vertical plane (x forward, y up).
    pub fn handle_position(&self, q: &[f64; 2]) -> [f64; 2] {
        self.handle_position_at(&self.pose(q))
    }

    /// [`PolarArm::handle_position`] at a computed pose.
    pub fn handle_position_at(&self, p: &Pose) -> [f64; 2] {
        [p.r * p.c - self.d * p.s, p.r * p.s + self.d * p.c]
    }

    /// Handle Jacobian J_h = ∂p/∂q (columns ∂p/∂θ = r n − d e, ∂p/∂r = e).
    pub fn handle_jacobian(&self, q: &[f64; 2]) -> [[f64; 2]; 2] {
        self.handle_jacobian_at(&self.pose(q))
    }

    /// [`PolarArm::handle_jacobian`] at a computed pose.
    pub fn handle_jacobian_at(&self, p: &Pose) -> [[f64; 2]; 2] {
        [[-p.r * p.s - self.d * p.c, p.c], [p.r * p.c - self.d * p.s, p.s]]
    }

    /// Actuator coordinates x_a (as [`Mechanism::actuator_positions`]) at a computed pose.
    pub fn actuator_positions_at(&self, p: &Pose) -> [f64; 2] {
        [p.length - self.l_mid, p.r - self.r_mid]
    }

    /// Actuator `i`'s coordinate alone (the reach's without trigonometry).
    pub fn actuator_position(&self, i: usize, q: &[f64; 2]) -> f64 {
        if i == 0 {
            self.cylinder_length(q[0]) - self.l_mid
        } else {
            q[1] - self.r_mid
        }
    }

    /// Actuator Jacobian J_a (as [`Mechanism::actuator_jacobian`]) at a computed pose.
    pub fn actuator_jacobian_at(&self, p: &Pose) -> [[f64; 2]; 2] {
        [[self.moment_arm_at(p), 0.0], [0.0, 1.0]]
    }

    /// Coriolis/centrifugal matrix C(q, q̇) from the Christoffel symbols of M(q):
    /// only M11 = i_b + i_r + m_r (r² + d²) varies (∂M11/∂r = 2 m_r r), so
    /// C = m_r r [[ṙ, θ̇], [−θ̇, 0]] and Ṁ − 2C is skew-symmetric.
    pub fn coriolis(&self, q: &[f64; 2], qd: &[f64; 2]) -> [[f64; 2]; 2] {
        let h = self.m_r * q[1];
        [[h * qd[1], h * qd[0]], [-h * qd[0], 0.0]]
    }

    /// Gravity torque g(q) = ∂V/∂q with V = g (m_b l_b sin θ + m_r p_y) [N·m, N]
    /// (the term on the left of M q̈ + C q̇ + g = τ); `grav` = 9.81 m/s² or 0.
    pub fn gravity(&self, q: &[f64; 2], grav: f64) -> [f64; 2] {
        self.gravity_at(&self.pose(q), grav)
    }

    /// [`PolarArm::gravity`] at a computed pose.
    pub fn gravity_at(&self, p: &Pose, grav: f64) -> [f64; 2] {
        [
            grav * (self.m_b * self.l_b * p.c + self.m_r * (p.r * p.c - self.d * p.s)),
            grav * self.m_r * p.s,
        ]
    }

    /// Potential energy V(q) [J] of the boom and carriage, zero at the pivot height.
    pub fn potential(&self, q: &[f64; 2], grav: f64) -> f64 {
        let (s, c) = libm::sincos(q[0]);
        grav * (self.m_b * self.l_b * s + self.m_r * (q[1] * s + self.d * c))
    }
}

impl Mechanism<2> for PolarArm {
    fn inertia(&self, q: &[f64; 2]) -> [[f64; 2]; 2] {
        let r = q[1];
        let m12 = -self.m_r * self.d;
        [[self.i_b + self.i_r + self.m_r * (r * r + self.d * self.d), m12], [m12, self.m_r]]
    }
    fn actuator_positions(&self, q: &[f64; 2]) -> [f64; 2] {
        self.actuator_positions_at(&self.pose(q))
    }
    fn actuator_jacobian(&self, q: &[f64; 2]) -> [[f64; 2]; 2] {
        self.actuator_jacobian_at(&self.pose(q))
    }
    /// f_h is the handle force in the plane (x forward, y up) [N].
    fn human_generalized_force(&self, q: &[f64; 2], f_h: &[f64; 2]) -> [f64; 2] {
        crate::linalg::mat_t_vec(&self.handle_jacobian(q), f_h)
    }
    fn kinematics(&self, q: &[f64; 2], f_h: &[f64; 2]) -> ([f64; 2], [[f64; 2]; 2], [f64; 2]) {
        let p = self.pose(q);
        (self.actuator_positions_at(&p), self.actuator_jacobian_at(&p), crate::linalg::mat_t_vec(&self.handle_jacobian_at(&p), f_h))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{is_spd, mat_vec};

    /// The reference rig of docs/scenarios.md (hydraulic_2dof_*.toml).
    pub(crate) fn rig() -> PolarArm {
        PolarArm::new(1.2, 10.0, 0.35, 12.0, 0.05, 0.05, 0.3, 0.25, -0.2, 0.476, 0.6).unwrap()
    }

    fn workspace() -> impl Iterator<Item = [f64; 2]> {
        (0..=10).flat_map(|i| (0..=8).map(move |j| [(40.0 + 5.0 * i as f64).to_radians(), 0.4 + 0.05 * j as f64]))
    }

    #[test]
    fn inertia_is_spd_over_the_workspace_with_and_without_payload() {
        for arm in [rig(), rig().with_payload(9.7)] {
            for q in workspace() {
                assert!(is_spd(&arm.inertia(&q)), "{q:?}");
            }
        }
    }

    #[test]
    fn mdot_minus_2c_is_skew() {
        let arm = rig();
        let h = 1e-6;
        for q in workspace() {
            for qd in [[0.7, -0.3], [-1.1, 0.9], [0.0, 0.5]] {
                // Ṁ by a central difference along q̇.
                let mp = arm.inertia(&[q[0] + h * qd[0], q[1] + h * qd[1]]);
                let mm = arm.inertia(&[q[0] - h * qd[0], q[1] - h * qd[1]]);
                let c = arm.coriolis(&q, &qd);
                let mut n = [[0.0; 2]; 2];
                for i in 0..2 {
                    for j in 0..2 {
                        n[i][j] = (mp[i][j] - mm[i][j]) / (2.0 * h) - 2.0 * c[i][j];
                    }
                }
                for i in 0..2 {
                    for j in 0..2 {
                        assert!((n[i][j] + n[j][i]).abs() < 1e-7, "{q:?} {qd:?}: {n:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn kinetic_energy_matches_handle_velocity() {
        // ½ q̇ᵀ M q̇ = ½ i_b θ̇² + ½ i_r θ̇² + ½ m_r |J_h q̇|²: the inertia is the geometry's.
        let arm = rig();
        for q in workspace() {
            let qd = [0.4, -0.25];
            let t_m = 0.5 * crate::linalg::quad_form(&arm.inertia(&q), &qd);
            let pd = mat_vec(&arm.handle_jacobian(&q), &qd);
            let t_g = 0.5 * (arm.i_b + arm.i_r) * qd[0] * qd[0] + 0.5 * arm.m_r * (pd[0] * pd[0] + pd[1] * pd[1]);
            assert!((t_m - t_g).abs() < 1e-12 * t_g.max(1.0));
        }
    }

    #[test]
    fn gravity_and_moment_arm_are_derivatives() {
        let arm = rig();
        let h = 1e-6;
        for q in workspace() {
            let g = arm.gravity(&q, 9.81);
            let d0 = (arm.potential(&[q[0] + h, q[1]], 9.81) - arm.potential(&[q[0] - h, q[1]], 9.81)) / (2.0 * h);
            let d1 = (arm.potential(&[q[0], q[1] + h], 9.81) - arm.potential(&[q[0], q[1] - h], 9.81)) / (2.0 * h);
            assert!((g[0] - d0).abs() < 1e-6 && (g[1] - d1).abs() < 1e-6);
            let dl = (arm.cylinder_length(q[0] + h) - arm.cylinder_length(q[0] - h)) / (2.0 * h);
            assert!((arm.moment_arm(q[0]) - dl).abs() < 1e-8);
            // Extending the cylinder lifts the boom over the paper's range.
            assert!(arm.moment_arm(q[0]) > 0.1);
            // The update's three reads together are the separate ones, bit for bit.
            let f_h = [31.0, -12.5];
            let (x_a, j_a, tau_h) = arm.kinematics(&q, &f_h);
            assert_eq!((x_a, j_a, tau_h), (arm.actuator_positions(&q), arm.actuator_jacobian(&q), arm.human_generalized_force(&q, &f_h)));
            // One actuator's coordinate alone is the same number, bit for bit.
            for i in 0..2 {
                assert_eq!(arm.actuator_position(i, &q).to_bits(), arm.actuator_positions(&q)[i].to_bits());
            }
        }
        // The reference geometry centres the stroke on the 40°-90° range.
        let (l40, l90) = (arm.cylinder_length(40f64.to_radians()), arm.cylinder_length(90f64.to_radians()));
        assert!(((l40 + l90) / 2.0 - arm.l_mid).abs() < 1e-3);
        assert!(l90 - l40 < 0.2, "stroke {} m", l90 - l40);
    }

    #[test]
    fn bad_geometry_names_the_field() {
        assert_eq!(PolarArm::new(1.2, 10.0, 0.35, 0.0, 0.05, 0.05, 0.3, 0.25, -0.2, 0.476, 0.6).unwrap_err().field, "m_r");
        assert_eq!(PolarArm::new(1.2, 10.0, 0.35, 12.0, 0.05, 0.05, 0.3, 0.25, 0.2, 0.476, 0.6).unwrap_err().field, "g_y");
    }
}

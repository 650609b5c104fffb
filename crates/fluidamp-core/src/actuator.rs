//! What every fluid actuator model offers a controller: the fluid spring's
//! stiffness, the valve's velocity gains and the spring's storage, all as
//! functions of one axis' sampled measurements. Hydraulic (eq. 5-10) and
//! pneumatic (eq. 11-23) models implement it; controllers are generic over it.

/// One axis' sampled measurements, SI. Fields a rig does not have are NaN
/// and a model that needs them must not be used with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Plant position x_p [m] (encoder).
    pub x_p: f64,
    /// Actuator force F_a [N] (load cell, or from chamber pressures).
    pub f_a: f64,
    /// Human force F_h [N] (handle load cell).
    pub f_h: f64,
    /// Cap-chamber pressure p1 [Pa], absolute for pneumatics, gauge for hydraulics.
    pub p1: f64,
    /// Rod-chamber pressure p2 [Pa].
    pub p2: f64,
    /// Supply pressure p_s [Pa], where a supply sensor exists.
    pub p_s: f64,
}

impl Sensed {
    /// Measurements of a rig that has only an encoder and two load cells.
    pub const fn new(x_p: f64, f_a: f64, f_h: f64) -> Self {
        Self { x_p, f_a, f_h, p1: f64::NAN, p2: f64::NAN, p_s: f64::NAN }
    }
}

/// The gains one controller update needs at a sample, computed together:
/// what [`ActuatorModel::gains`] returns. Equal, up to rounding, to what the
/// one-by-one methods give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Fluid-spring stiffness K [N/m], as [`ActuatorModel::stiffness`].
    pub k: f64,
    /// γ_q for u ≥ 0 and u < 0 [m/s per unit command], as [`ActuatorModel::gamma_q`].
    pub gamma_q_pos: f64,
    pub gamma_q_neg: f64,
    /// γ1 for u ≥ 0 [m/s per unit command], as [`ActuatorModel::gamma_1`].
    pub gamma_1_pos: f64,
    /// γ_q/γ1 for u ≥ 0 [-]: the virtual-mass coefficient of eq. 33,
    /// ẋ_I = (γ_q/γ1) v_v + u1 (a model may get it without dividing by γ1).
    pub gamma_q_over_1_pos: f64,
}

/// The fluid spring and valve of one actuator, as the controller models it.
pub trait ActuatorModel {
    /// Fluid-spring stiffness K [N/m] at the measured state (eq. 7 or 19).
    fn stiffness(&self, s: &Sensed) -> f64;
    /// Loaded velocity gain γ_q [m/s per unit command]: ẋ_I = γ_q u (eq. 9, 22).
    fn gamma_q(&self, u_nonneg: bool, s: &Sensed) -> f64;
    /// Valve-port gain γ1 of the spring's power balance
    /// dW/dt = F_a(γ1 u − v_p) (eq. 27, 31).
    fn gamma_1(&self, u_nonneg: bool, s: &Sensed) -> f64;
    /// Stored energy of the fluid spring W = ½ K Δ² [J] (eq. 24, 28).
    fn storage(&self, s: &Sensed) -> f64;
    /// K, γ_q(u ≥ 0), γ_q(u < 0), γ1(u ≥ 0) and γ_q/γ1 (u ≥ 0) at one
    /// sample. The default calls the four methods; a model whose gains share
    /// work (the hydraulic one solves x_I from (F_a, x_p) once for K and γ1)
    /// overrides it with the same values up to rounding, so that a
    /// controller update pays for that work once.
    #[inline]
    fn gains(&self, s: &Sensed) -> Gains {
        let (gamma_q_pos, gamma_1_pos) = (self.gamma_q(true, s), self.gamma_1(true, s));
        Gains {
            k: self.stiffness(s),
            gamma_q_pos,
            gamma_q_neg: self.gamma_q(false, s),
            gamma_1_pos,
            gamma_q_over_1_pos: 1.0 / (gamma_1_pos / gamma_q_pos),
        }
    }
    /// Whether γ1/γ_q differs between u ≥ 0 and u < 0. Not for the
    /// hydraulic spring (eq. 27: the ratio is 1 + ΔK'/(2K) either way); true
    /// for the air spring, whose two directions move the two air masses in
    /// different proportions (eq. 31). A controller then picks the ratio of
    /// the direction it actually commands.
    fn gamma_ratio_depends_on_sign(&self) -> bool {
        false
    }
    /// Whether the measurements this model needs are usable (finite). The
    /// hydraulic model needs only x_p and F_a; the pneumatic one the chamber
    /// pressures too.
    fn measurements_usable(&self, _s: &Sensed) -> bool {
        true
    }
}

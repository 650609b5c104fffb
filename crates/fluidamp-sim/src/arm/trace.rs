//! Recorded time series of a 2-DOF run: named columns with units, SI.
//! `into_columns` gives (name, unit, values) triples, what the Python layer
//! turns into a DataFrame. Per-axis columns end in `_pitch` (joint θ, or the
//! pitch cylinder in its own coordinate) and `_reach` (joint r, or the rack).

/// Number of columns.
pub const NCOL: usize = 56;

/// (name, unit) of every column, in order.
pub const COLUMNS: [(&str, &str); NCOL] = [
    ("t", "s"),
    ("theta", "rad"),
    ("r", "m"),
    ("theta_dot", "rad/s"),
    ("r_dot", "m/s"),
    ("handle_x", "m"),
    ("handle_y", "m"),
    ("handle_vx", "m/s"),
    ("handle_vy", "m/s"),
    ("f_h_x", "N"),
    ("f_h_y", "N"),
    ("tau_h_pitch", "N*m"),
    ("tau_h_reach", "N"),
    ("rho_tau_h_pitch", "N*m"),
    ("rho_tau_h_reach", "N"),
    ("tau_a_pitch", "N*m"),
    ("tau_a_reach", "N"),
    ("tau_env_pitch", "N*m"),
    ("tau_env_reach", "N"),
    ("x_a_pitch", "m"),
    ("x_a_reach", "m"),
    ("f_a_pitch", "N"),
    ("f_a_reach", "N"),
    ("f_d_pitch", "N"),
    ("f_d_reach", "N"),
    ("u_pitch", "-"),
    ("u_reach", "-"),
    ("spool_pitch", "-"),
    ("spool_reach", "-"),
    ("p1_pitch", "Pa"),
    ("p2_pitch", "Pa"),
    ("p1_reach", "Pa"),
    ("p2_reach", "Pa"),
    ("q1_pitch", "m^3/s"),
    ("q1_reach", "m^3/s"),
    ("q_v_pitch", "rad"),
    ("q_v_reach", "m"),
    ("v_v_pitch", "rad/s"),
    ("v_v_reach", "m/s"),
    ("v_e_pitch", "rad/s"),
    ("v_e_reach", "m/s"),
    ("v_hat_pitch", "rad/s"),
    ("v_hat_reach", "m/s"),
    ("wall_fx", "N"),
    ("wall_fy", "N"),
    ("payload_mass", "kg"),
    ("supply_j", "J"),
    ("storage_j", "J"),
    ("controller_j", "J"),
    ("discretisation_j", "J"),
    ("friction_j", "J"),
    ("closure_j", "J"),
    ("kinetic_j", "J"),
    ("virtual_kinetic_j", "J"),
    ("fluid_j", "J"),
    ("status", "-"),
];

/// Column descriptions (same order as [`COLUMNS`]), for documentation.
pub const DESCRIPTIONS: [&str; NCOL] = [
    "time",
    "pitch elevation from the horizontal",
    "reach",
    "pitch rate",
    "reach rate",
    "handle position, world x (forward)",
    "handle position, world y (up)",
    "handle velocity x",
    "handle velocity y",
    "operator force on the handle, x (true)",
    "operator force on the handle, y (true)",
    "operator torque J_h^T f_h, pitch",
    "operator force J_h^T f_h, reach",
    "desired joint torque rho*tau_h, pitch",
    "desired joint force rho*tau_h, reach",
    "actuator torque J_a^T F_a, pitch (true)",
    "actuator force J_a^T F_a, reach (true)",
    "environment torque (all but operator and actuators), pitch",
    "environment force, reach",
    "cylinder coordinate L(theta) - l_mid",
    "rack coordinate r - r_mid",
    "cylinder force (true)",
    "rack force (true)",
    "desired cylinder force the controller computed from measurements",
    "desired rack force the controller computed from measurements",
    "applied valve command, pitch",
    "applied valve command, reach",
    "spool position, pitch",
    "spool position, reach",
    "cap-chamber pressure, pitch cylinder",
    "rod-chamber pressure, pitch cylinder",
    "port-1 pressure, reach motor",
    "port-2 pressure, reach motor",
    "flow into the cap chamber, pitch",
    "flow into port 1, reach",
    "virtual system position, pitch",
    "virtual system position, reach",
    "virtual system velocity, pitch",
    "virtual system velocity, reach",
    "coordination error theta_dot - v_v, pitch",
    "coordination error r_dot - v_v, reach",
    "controller's joint velocity estimate, pitch",
    "controller's joint velocity estimate, reach",
    "wall contact force on the handle, x",
    "wall contact force on the handle, y",
    "attached payload mass",
    "S: integral of the amplified supply rate",
    "W - W(0)",
    "controller term D",
    "discretisation energy E_disc",
    "energy removed by joint friction",
    "ledger closure residual S - (W - W0 - D - E_disc)",
    "arm kinetic energy 1/2 qd^T M_arm qd",
    "virtual kinetic energy 1/2 qd_v^T M_v qd_v",
    "fluid-spring storage, controller's model, both actuators",
    "controller status bits",
];

/// A run's recorded signals, one column per entry of [`COLUMNS`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArmTrace {
    data: Vec<Vec<f64>>,
}

impl ArmTrace {
    /// Room for `n` rows in every column (pushing within it never allocates).
    pub fn with_capacity(n: usize) -> Self {
        Self { data: (0..NCOL).map(|_| Vec::with_capacity(n)).collect() }
    }

    #[inline]
    pub(crate) fn push(&mut self, row: &[f64; NCOL]) {
        for (c, v) in self.data.iter_mut().zip(row) {
            c.push(*v);
        }
    }

    pub fn len(&self) -> usize {
        self.data.first().map_or(0, |c| c.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values of column `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        COLUMNS.iter().position(|c| c.0 == name).map(|i| self.data[i].as_slice())
    }

    /// (name, unit, values) for every column.
    pub fn columns(&self) -> impl Iterator<Item = (&'static str, &'static str, &[f64])> {
        COLUMNS.iter().zip(&self.data).map(|(c, v)| (c.0, c.1, v.as_slice()))
    }

    /// The trace as owned (name, unit, values) triples.
    pub fn into_columns(self) -> Vec<(String, String, Vec<f64>)> {
        COLUMNS.iter().zip(self.data).map(|(c, v)| (c.0.to_string(), c.1.to_string(), v)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique() {
        for (i, a) in COLUMNS.iter().enumerate() {
            assert!(COLUMNS[i + 1..].iter().all(|b| b.0 != a.0), "{}", a.0);
        }
    }
}

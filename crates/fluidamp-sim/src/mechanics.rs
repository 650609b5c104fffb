//! The mechanical side of one axis: the tool's moving mass, friction,
//! gravity, end stops, walls and payloads. Everything here except F_h and
//! F_a is the paper's F_env (eq. 1), friction included.

/// tanh(z), skipping the call where the result is exactly ±1 in f64
/// (|z| > 19.06; the usual case while moving, v ≫ coulomb_v): same values.
#[inline(always)]
fn tanh_smooth(z: f64) -> f64 {
    if z.abs() > 20.0 {
        1.0f64.copysign(z)
    } else {
        libm::tanh(z)
    }
}

/// A wall (one-sided contact): penetration beyond `position` on `side`
/// pushes back with stiffness and damping; it never pulls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// Wall surface position [m].
    pub position: f64,
    /// +1: the wall blocks motion towards +x (it stands above x); −1: towards −x.
    pub side: f64,
    /// Contact stiffness [N/m].
    pub stiffness: f64,
    /// Contact damping [N·s/m].
    pub damping: f64,
}

impl Wall {
    /// Contact force on the tool [N] (sign: pushes the tool out of the wall).
    #[inline]
    pub fn force(&self, x: f64, v: f64) -> f64 {
        let pen = self.side * (x - self.position);
        if pen <= 0.0 {
            return 0.0;
        }
        // Spring-damper that only pushes (no sticking on release).
        let f = self.stiffness * pen + self.damping * self.side * v;
        -self.side * f.max(0.0)
    }
}

/// A payload rigidly attached over [attach, detach) [s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    /// Mass [kg].
    pub mass: f64,
    /// Attach and detach times [s].
    pub attach: f64,
    pub detach: f64,
}

/// Up to this many walls and payloads per axis (fixed, no heap in the loop).
pub const MAX_WALLS: usize = 4;
pub const MAX_PAYLOADS: usize = 4;

/// Mechanical parameters of an axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// Moving mass of the tool M_p (piston, rod, arm) [kg].
    pub m_p: f64,
    /// Gravity along −x [m/s²] (0 for a horizontal axis).
    pub gravity: f64,
    /// Viscous friction [N·s/m].
    pub viscous: f64,
    /// Coulomb friction level [N] and its tanh smoothing velocity [m/s].
    pub coulomb: f64,
    pub coulomb_v: f64,
    /// Stribeck term: breakaway force in excess of Coulomb at rest [N]
    /// (0: none) and the velocity over which it decays [m/s]. Seal friction
    /// of pneumatic cylinders has one; it only ever opposes motion.
    pub stribeck: f64,
    pub stribeck_v: f64,
    /// Stroke limits [m] and end-stop stiffness [N/m] / damping [N·s/m].
    pub x_min: f64,
    pub x_max: f64,
    pub stop_stiffness: f64,
    pub stop_damping: f64,
    pub walls: [Option<Wall>; MAX_WALLS],
    pub payloads: [Option<Payload>; MAX_PAYLOADS],
}

/// Environment forces at one instant [N].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnvForces {
    /// Everything but the payload's inertia: tool weight, friction, stops, walls, payload weight.
    pub f_static: f64,
    /// Friction part of `f_static`.
    pub f_friction: f64,
    /// Wall contact part of `f_static`.
    pub f_wall: f64,
    /// Attached payload mass [kg]; its inertial reaction −m ẍ_p completes F_env.
    pub m_payload: f64,
}

impl Axis {
    /// Environment forces at time t, position x, velocity v. Payloads are
    /// switched by `t_event`, the start of the current plant step, so that a
    /// mass never changes inside an integration step (events land on ticks).
    #[inline]
    pub fn env(&self, t_event: f64, x: f64, v: f64) -> EnvForces {
        let t = t_event;
        // Coulomb level, raised near rest by the Stribeck term
        // F_s exp(−(v/v_s)²); the tanh keeps the sign change smooth.
        let mut f_c = self.coulomb;
        if self.stribeck != 0.0 {
            let r = v / self.stribeck_v;
            f_c += self.stribeck * libm::exp(-r * r);
        }
        let f_friction = -(self.viscous * v + f_c * tanh_smooth(v / self.coulomb_v));
        let mut f_wall = 0.0;
        for w in self.walls.iter().flatten() {
            f_wall += w.force(x, v);
        }
        let mut f_stop = 0.0;
        if x > self.x_max {
            f_stop = -(self.stop_stiffness * (x - self.x_max) + self.stop_damping * v).max(0.0);
        } else if x < self.x_min {
            f_stop = (self.stop_stiffness * (self.x_min - x) - self.stop_damping * v).max(0.0);
        }
        let mut m_payload = 0.0;
        for p in self.payloads.iter().flatten() {
            if t >= p.attach && t < p.detach {
                m_payload += p.mass;
            }
        }
        let f_static = -(self.m_p + m_payload) * self.gravity + f_friction + f_wall + f_stop;
        EnvForces { f_static, f_friction, f_wall, m_payload }
    }

    /// Acceleration and the full F_env (payload inertia included) given the
    /// human and actuator forces: (M_p + m_pl) ẍ = F_h + F_a + f_static, and
    /// F_env = f_static − m_pl ẍ, so that M_p ẍ = F_h + F_env + F_a (eq. 1).
    #[inline]
    pub fn accel(&self, e: &EnvForces, f_h: f64, f_a: f64) -> (f64, f64) {
        let a = (f_h + f_a + e.f_static) / (self.m_p + e.m_payload);
        (a, e.f_static - e.m_payload * a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis() -> Axis {
        Axis {
            m_p: 20.0, gravity: 9.81, viscous: 50.0, coulomb: 0.0, coulomb_v: 1e-3, stribeck: 0.0, stribeck_v: 0.01,
            x_min: -0.1, x_max: 0.1, stop_stiffness: 1e8, stop_damping: 1e4,
            walls: [None; MAX_WALLS], payloads: [None; MAX_PAYLOADS],
        }
    }

    #[test]
    fn tanh_shortcut_is_exact() {
        for z in [20.0f64, 20.0001, 25.0, 1e3, -20.0001, -1e6] {
            assert_eq!(libm::tanh(z), tanh_smooth(z));
        }
    }

    #[test]
    fn wall_pushes_out_never_pulls() {
        let w = Wall { position: 0.03, side: 1.0, stiffness: 1e6, damping: 1e3 };
        assert_eq!(w.force(0.02, 1.0), 0.0);
        assert!((w.force(0.031, 0.0) + 1000.0).abs() < 1e-9);
        // Leaving fast: damping would pull, the contact releases instead.
        assert_eq!(w.force(0.0301, -1.0), 0.0);
    }

    #[test]
    fn stribeck_raises_breakaway_and_always_opposes_motion() {
        let mut ax = axis();
        ax.viscous = 0.0;
        ax.coulomb = 10.0;
        let plain = ax.env(0.0, 0.0, 0.01).f_friction;
        ax.stribeck = 5.0;
        ax.stribeck_v = 0.02;
        // Near rest (well above the tanh velocity) the force is Coulomb + most of the Stribeck excess.
        let near_rest = ax.env(0.0, 0.0, 0.01).f_friction;
        assert!(near_rest < plain - 3.0, "{near_rest} vs {plain}");
        // Fast: back to Coulomb.
        assert!((ax.env(0.0, 0.0, 0.5).f_friction + 10.0).abs() < 1e-6);
        for i in -100..=100 {
            let v = i as f64 * 1e-3;
            assert!(ax.env(0.0, 0.0, v).f_friction * v <= 0.0);
        }
    }

    #[test]
    fn payload_adds_weight_and_inertia_eq1() {
        let mut ax = axis();
        ax.payloads[0] = Some(Payload { mass: 9.7, attach: 1.0, detach: 2.0 });
        let e = ax.env(1.5, 0.0, 0.0);
        let (a, f_env) = ax.accel(&e, 100.0, 200.0);
        assert!((20.0 * a - (100.0 + f_env + 200.0)).abs() < 1e-9);
        // Held still by F_h + F_a = total weight.
        let (a0, _) = ax.accel(&e, 0.0, 29.7 * 9.81);
        assert!(a0.abs() < 1e-12);
    }
}

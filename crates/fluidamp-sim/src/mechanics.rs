//! The mechanical side of one axis: the tool's moving mass, friction,
//! gravity, end stops, walls and payloads. Everything here except F_h and
//! F_a is the paper's F_env (eq. 1), friction included.

use crate::events::StepEvents;
use crate::integrate::NX;

/// tanh(z) of the friction's sign smoothing, to within 2.5e-16 absolute
/// and 4e-15 relative of `libm::tanh` (`tests`), at about a
/// third of `libm::tanh`'s cost: the smoothing runs at every derivative
/// evaluation while the tool moves slower than 20 coulomb_v, and its
/// latency lies on the velocity's dependency chain. Three ranges:
/// - |z| > 20: exactly ±1 in f64 (|z| > 19.06), no call;
/// - |z| < 1/16: the odd Taylor series to z¹³ (next term < 1e-17 relative);
/// - otherwise 1 − 2/(e^{2|z|} + 1), one `exp` and one division.
#[inline(always)]
pub fn tanh_smooth(z: f64) -> f64 {
    let a = z.abs();
    if a > 20.0 {
        1.0f64.copysign(z)
    } else if a < 0.0625 {
        if a == 0.0 {
            return z; // ±0, sign kept
        }
        let w = z * z;
        let p = w * (-1.0 / 3.0 + w * (2.0 / 15.0 + w * (-17.0 / 315.0 + w * (62.0 / 2835.0 + w * (-1382.0 / 155925.0 + w * (21844.0 / 6081075.0))))));
        z + z * p
    } else {
        let e = (2.0 * a).exp();
        (1.0 - 2.0 / (e + 1.0)).copysign(z)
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
    #[inline(always)]
    pub fn force(&self, x: f64, v: f64) -> f64 {
        let pen = self.side * (x - self.position);
        if pen <= 0.0 {
            return 0.0;
        }
        // Spring-damper that only pushes (no sticking on release).
        let f = self.stiffness * pen + self.damping * self.side * v;
        -self.side * f.max(0.0)
    }

    /// The contact's switching function: positive exactly where [`Wall::force`]
    /// pushes (penetration and a positive spring-damper force), its zero the
    /// contact's onset or release. min(k δ, k δ + c ẋ_in) [N]: continuous, so
    /// a root lies between a state in contact and one out of it.
    #[inline(always)]
    pub fn switching(&self, x: f64, v: f64) -> f64 {
        let pen = self.side * (x - self.position);
        let k_pen = self.stiffness.max(1.0) * pen;
        k_pen.min(self.stiffness * pen + self.damping * self.side * v)
    }

    /// [`Wall::force`] with the contact state held (`on`: the spring-damper
    /// branch, extended smoothly past its kink; otherwise none), as the
    /// integrator needs it inside a step that an event ends (events.rs).
    #[inline(always)]
    pub fn force_held(&self, on: bool, x: f64, v: f64) -> f64 {
        if on {
            let pen = self.side * (x - self.position);
            -self.side * (self.stiffness * pen + self.damping * self.side * v)
        } else {
            0.0
        }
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

/// What of an axis' environment stays fixed during one plant step
/// (a step ends at every payload attach and detach, events.rs): the
/// attached payload mass, the total weight term and the reciprocal of the
/// moving mass, so that a derivative evaluation multiplies instead of
/// dividing. [`Axis::step_mass`] makes one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMass {
    /// Attached payload mass [kg].
    pub m_payload: f64,
    /// −(M_p + m_pl) g [N].
    pub weight: f64,
    /// 1/(M_p + m_pl) [1/kg].
    pub inv_mass: f64,
    /// 1/coulomb_v [s/m].
    pub inv_coulomb_v: f64,
}

/// Contact bits of an axis' end stops (upper, then lower) after the walls'.
pub const STOP_BITS: u32 = MAX_WALLS as u32;
/// An [`AxisStep::contacts`] that judges every contact at the evaluated state.
pub const CONTACTS_FROM_STATE: u32 = u32::MAX;

/// What stays fixed during one integration step of an axis: the payload
/// set with its reciprocal mass, the walls that exist packed
/// ([`Axis::packed_walls`]), the end stops as walls, and which contacts
/// push. Inside a step the contact set is held, so that the right-hand
/// side is smooth and the integrator keeps its order; the step ends at a
/// located onset or release instead (events.rs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisStep {
    pub sm: StepMass,
    pub walls: [Wall; MAX_WALLS],
    pub n_walls: usize,
    pub stops: [Wall; 2],
    /// Bit j: wall j pushes; [`STOP_BITS`] + 0/1: the upper/lower stop.
    pub contacts: u32,
}

/// The first attach or detach time of `payloads` in (t0, t1) [s].
#[inline]
pub fn first_switch(payloads: &[Option<Payload>], t0: f64, t1: f64) -> Option<f64> {
    let mut first: Option<f64> = None;
    for p in payloads.iter().flatten() {
        for s in [p.attach, p.detach] {
            if s > t0 && s < t1 && first.is_none_or(|f| s < f) {
                first = Some(s);
            }
        }
    }
    first
}

impl Axis {
    /// The step-invariant part of [`Axis::env`] for the step whose payload
    /// switching time is `t_event`.
    #[inline(always)]
    pub fn step_mass(&self, t_event: f64) -> StepMass {
        let mut m_payload = 0.0;
        for p in self.payloads.iter().flatten() {
            if t_event >= p.attach && t_event < p.detach {
                m_payload += p.mass;
            }
        }
        let m = self.m_p + m_payload;
        StepMass { m_payload, weight: -m * self.gravity, inv_mass: 1.0 / m, inv_coulomb_v: 1.0 / self.coulomb_v }
    }

    /// Environment forces at time t, position x, velocity v. Payloads are
    /// switched by `t_event`, the middle of the current integration step:
    /// the steppers end a step at every attach and detach time
    /// (events.rs), so a mass never changes inside one.
    #[inline]
    pub fn env(&self, t_event: f64, x: f64, v: f64) -> EnvForces {
        self.env_in_step(&self.step_mass(t_event), x, v)
    }

    /// The walls that exist, in their order, packed to the front; the
    /// count. [`Axis::env_with_walls`] visits only those.
    pub fn packed_walls(&self) -> ([Wall; MAX_WALLS], usize) {
        let mut out = [Wall { position: 0.0, side: 1.0, stiffness: 0.0, damping: 0.0 }; MAX_WALLS];
        let mut n = 0;
        for w in self.walls.iter().flatten() {
            out[n] = *w;
            n += 1;
        }
        (out, n)
    }

    /// [`Axis::env`] with the step's [`StepMass`] given (the same values).
    #[inline(always)]
    pub fn env_in_step(&self, sm: &StepMass, x: f64, v: f64) -> EnvForces {
        let (walls, n_walls) = self.packed_walls();
        self.env_step(&AxisStep { sm: *sm, walls, n_walls, stops: self.stops(), contacts: CONTACTS_FROM_STATE }, x, v)
    }

    /// The end stops as one-sided walls: the upper at x_max, the lower at
    /// x_min (the same forces as walls there: eq. 1's F_env).
    #[inline(always)]
    pub fn stops(&self) -> [Wall; 2] {
        let (stiffness, damping) = (self.stop_stiffness, self.stop_damping);
        [Wall { position: self.x_max, side: 1.0, stiffness, damping }, Wall { position: self.x_min, side: -1.0, stiffness, damping }]
    }

    /// What stays fixed during the step whose payload switching time is
    /// `t_event`, contacts judged at each evaluated state until
    /// [`AxisStep::contacts`] holds them.
    #[inline(always)]
    pub fn step_at(&self, t_event: f64) -> AxisStep {
        let (walls, n_walls) = self.packed_walls();
        AxisStep { sm: self.step_mass(t_event), walls, n_walls, stops: self.stops(), contacts: CONTACTS_FROM_STATE }
    }

    /// Environment forces in step `st` at (x, v): contacts as `st` holds
    /// them, or judged at (x, v) ([`CONTACTS_FROM_STATE`]; then equal to
    /// [`Axis::env`]).
    #[inline(always)]
    pub fn env_step(&self, st: &AxisStep, x: f64, v: f64) -> EnvForces {
        let sm = &st.sm;
        // Coulomb level, raised near rest by the Stribeck term
        // F_s exp(−(v/v_s)²); the tanh keeps the sign change smooth.
        let mut f_c = self.coulomb;
        if self.stribeck != 0.0 {
            let r = v / self.stribeck_v;
            f_c += self.stribeck * libm::exp(-r * r);
        }
        let f_friction = -(self.viscous * v + f_c * tanh_smooth(v * sm.inv_coulomb_v));
        let mut f_wall = 0.0;
        let mut f_stop = 0.0;
        if st.contacts == CONTACTS_FROM_STATE {
            for w in &st.walls[..st.n_walls] {
                f_wall += w.force(x, v);
            }
            f_stop = st.stops[0].force(x, v) + st.stops[1].force(x, v);
        } else {
            for (j, w) in st.walls[..st.n_walls].iter().enumerate() {
                f_wall += w.force_held(st.contacts >> j & 1 == 1, x, v);
            }
            for (j, w) in st.stops.iter().enumerate() {
                f_stop += w.force_held(st.contacts >> (STOP_BITS + j as u32) & 1 == 1, x, v);
            }
        }
        let f_static = sm.weight + f_friction + f_wall + f_stop;
        EnvForces { f_static, f_friction, f_wall, m_payload: sm.m_payload }
    }

    /// Acceleration and the full F_env (payload inertia included) given the
    /// human and actuator forces: (M_p + m_pl) ẍ = F_h + F_a + f_static, and
    /// F_env = f_static − m_pl ẍ, so that M_p ẍ = F_h + F_env + F_a (eq. 1).
    #[inline]
    pub fn accel(&self, e: &EnvForces, f_h: f64, f_a: f64) -> (f64, f64) {
        let a = (f_h + f_a + e.f_static) / (self.m_p + e.m_payload);
        (a, e.f_static - e.m_payload * a)
    }

    /// [`Axis::accel`] with the step's [`StepMass`]: a multiplication by
    /// the reciprocal mass instead of the division (equal to rounding).
    #[inline(always)]
    pub fn accel_in_step(&self, sm: &StepMass, e: &EnvForces, f_h: f64, f_a: f64) -> (f64, f64) {
        let a = (f_h + f_a + e.f_static) * sm.inv_mass;
        (a, e.f_static - e.m_payload * a)
    }
}

/// The axis' events at its ODE state (x_p, ẋ_p, …): walls and end stops
/// as contacts, its payloads' attach and detach times.
impl StepEvents<NX> for Axis {
    type Step = AxisStep;

    #[inline(always)]
    fn step(&self, t_event: f64) -> AxisStep {
        self.step_at(t_event)
    }

    /// Which contacts push: bit j for wall j, [`STOP_BITS`] and the next
    /// bit for the upper and lower end stop.
    #[inline(always)]
    fn contacts(&self, st: &AxisStep, y: &[f64; NX]) -> u32 {
        let (x, v) = (y[0], y[1]);
        let mut m = 0;
        for (j, w) in st.walls[..st.n_walls].iter().enumerate() {
            m |= ((w.switching(x, v) > 0.0) as u32) << j;
        }
        for (j, w) in st.stops.iter().enumerate() {
            m |= ((w.switching(x, v) > 0.0) as u32) << (STOP_BITS + j as u32);
        }
        m
    }

    /// The least distance of any contact from switching away from
    /// `contacts`: ≥ 0 while none has, < 0 (or 0 for a release) once one has [N].
    #[inline]
    fn contact_margin(&self, st: &AxisStep, contacts: u32, y: &[f64; NX]) -> f64 {
        let (x, v) = (y[0], y[1]);
        let side = |bit: u32, g: f64| if contacts >> bit & 1 == 1 { g } else { -g };
        let mut m = f64::INFINITY;
        for (j, w) in st.walls[..st.n_walls].iter().enumerate() {
            m = m.min(side(j as u32, w.switching(x, v)));
        }
        for (j, w) in st.stops.iter().enumerate() {
            m = m.min(side(STOP_BITS + j as u32, w.switching(x, v)));
        }
        m
    }

    #[inline(always)]
    fn hold_contacts(&self, st: &mut AxisStep, contacts: u32) {
        st.contacts = contacts;
    }

    #[inline]
    fn payload_switch(&self, t0: f64, t1: f64) -> Option<f64> {
        first_switch(&self.payloads, t0, t1)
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
    fn tanh_smooth_is_tanh_to_rounding() {
        // Both sides of both range boundaries, a dense sweep, tiny values,
        // zero and odd symmetry, against libm's (within an ulp of tanh).
        let mut zs = vec![0.0, 1e-300, 1e-12, 1e-6, 0.0625, 0.0625 - 1e-17, 0.0625 + 1e-17, 0.5, 1.0, 19.06, 19.999, 20.0];
        zs.extend((1..200_000).map(|i| i as f64 * 1e-4));
        for z in zs {
            for z in [z, -z] {
                let (a, b) = (tanh_smooth(z), libm::tanh(z));
                assert!((a - b).abs() <= 2.5e-16 && (a - b).abs() <= 4e-15 * b.abs(), "z = {z}: {a} vs {b}");
                assert_eq!(a.is_sign_negative(), b.is_sign_negative(), "z = {z}");
            }
        }
    }

    #[test]
    fn env_in_step_is_env() {
        let mut ax = axis();
        ax.coulomb = 20.0;
        ax.payloads[0] = Some(Payload { mass: 9.7, attach: 1.0, detach: 2.0 });
        ax.walls[0] = Some(Wall { position: 0.03, side: 1.0, stiffness: 1e6, damping: 1e3 });
        for &(t, x, v) in &[(0.5, 0.0, 0.0), (1.5, 0.031, -0.01), (1.5, 0.12, 0.3), (3.0, -0.2, 1e-4)] {
            let sm = ax.step_mass(t);
            let e = ax.env(t, x, v);
            assert_eq!(e, ax.env_in_step(&sm, x, v));
            let (a, f) = ax.accel(&e, 10.0, 400.0);
            let (a2, f2) = ax.accel_in_step(&sm, &e, 10.0, 400.0);
            assert!((a2 - a).abs() <= 4e-16 * a.abs() && (f2 - f).abs() <= 1e-12 * f.abs().max(1.0), "{a} {a2} {f} {f2}");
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

//! Human operators: an open-loop force profile, or an arm impedance that
//! tracks an intended motion (a real operator reacts to the load).

/// Intended hand motion x_h(t) = offset + ramp(t) + A sin(2π f (t − t0)) for t ≥ t0 [m].
/// It is also the `[human.motion]` table of a scenario (omitted keys are 0).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Motion {
    /// Constant part [m].
    pub offset: f64,
    /// Linear ramp by `ramp_delta` [m] between `ramp_start` and `ramp_end` [s].
    pub ramp_delta: f64,
    pub ramp_start: f64,
    pub ramp_end: f64,
    /// Sine amplitude [m], frequency [Hz] and start time [s].
    pub amplitude: f64,
    pub frequency_hz: f64,
    pub sine_start: f64,
}

impl Motion {
    /// (x_h, ẋ_h) at time t.
    #[inline]
    pub fn at(&self, t: f64) -> (f64, f64) {
        let mut x = self.offset;
        let mut v = 0.0;
        if self.ramp_delta != 0.0 && t > self.ramp_start {
            let span = (self.ramp_end - self.ramp_start).max(1e-12);
            if t >= self.ramp_end {
                x += self.ramp_delta;
            } else {
                x += self.ramp_delta * (t - self.ramp_start) / span;
                v += self.ramp_delta / span;
            }
        }
        if self.amplitude != 0.0 && t >= self.sine_start {
            let w = 2.0 * core::f64::consts::PI * self.frequency_hz;
            let ph = w * (t - self.sine_start);
            x += self.amplitude * libm::sin(ph);
            v += self.amplitude * w * libm::cos(ph);
        }
        (x, v)
    }
}

/// sin and cos of ω h/2 and ω h for a motion's sine and a step h: what
/// [`Motion::at_stages`] rotates by. Constant for a run; the runner makes it
/// once ([`Human::stage_rotation`]) instead of once per step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageRotation {
    /// Step it was made for [s].
    pub h: f64,
    sh: f64,
    ch: f64,
    s1: f64,
    c1: f64,
}

impl Motion {
    /// The rotation of [`Motion::at_stages`] for step `h`.
    #[inline]
    pub fn stage_rotation(&self, h: f64) -> StageRotation {
        let w = 2.0 * core::f64::consts::PI * self.frequency_hz;
        let (sh, ch) = libm::sincos(0.5 * w * h);
        // sin/cos of ω h from those of ω h/2 (double angle): one sincos less.
        let (s1, c1) = (2.0 * sh * ch, 1.0 - 2.0 * sh * sh);
        StageRotation { h, sh, ch, s1, c1 }
    }

    /// (x_h, ẋ_h) at t, t + h/2 and t + h, the three stage times of an RK4
    /// step. Past the sine's start the sine is evaluated once and rotated
    /// by ω h/2 and ω h (sin(a + b) = sin a cos b + cos a sin b): equal to
    /// [`Motion::at`] to rounding, at a third of the cost; any step that
    /// straddles a corner of the ramp or the sine's start takes `at` three
    /// times.
    #[inline]
    pub fn at_stages(&self, t: f64, h: f64) -> [(f64, f64); 3] {
        self.at_stages_with(t, &self.stage_rotation(h))
    }

    /// [`Motion::at_stages`] for the step `rot` was made for (the same values).
    #[inline]
    pub fn at_stages_with(&self, t: f64, rot: &StageRotation) -> [(f64, f64); 3] {
        self.at_stages_carry(t, rot, &mut None)
    }

    /// [`Motion::at_stages_with`] that can take the sine's phase from the
    /// previous step: `phase` is (sin, cos) of ω(t − sine_start) where known
    /// (`None`: evaluated here), and is left at its value for t + h, rotated
    /// by ω h as the third stage's is, or `None` where the step did not
    /// rotate (before the sine, at a corner). A caller that carries it over
    /// k steps replaces k − 1 sincos by rotations, each adding about an ulp
    /// to the phase: it should start afresh (`None`) every few steps.
    #[inline]
    pub fn at_stages_carry(&self, t: f64, rot: &StageRotation, phase: &mut Option<(f64, f64)>) -> [(f64, f64); 3] {
        let h = rot.h;
        let (tm, t1) = (t + 0.5 * h, t + h);
        let corner = |c: f64| t < c && c <= t1;
        let ramp_corner = self.ramp_delta != 0.0 && (corner(self.ramp_start) || corner(self.ramp_end));
        if self.amplitude == 0.0 || t < self.sine_start || ramp_corner {
            *phase = None;
            return [self.at(t), self.at(tm), self.at(t1)];
        }
        let w = 2.0 * core::f64::consts::PI * self.frequency_hz;
        let (s0, c0) = match *phase {
            Some(p) => p,
            None => libm::sincos(w * (t - self.sine_start)),
        };
        let StageRotation { sh, ch, s1, c1, .. } = *rot;
        let mut out = if self.ramp_delta == 0.0 {
            [(self.offset, 0.0); 3]
        } else {
            let ramp_only = Motion { amplitude: 0.0, ..*self };
            [ramp_only.at(t), ramp_only.at(tm), ramp_only.at(t1)]
        };
        let (a, aw) = (self.amplitude, self.amplitude * w);
        let end = (s0 * c1 + c0 * s1, c0 * c1 - s0 * s1);
        for (o, (s, c)) in out.iter_mut().zip([(s0, c0), (s0 * ch + c0 * sh, c0 * ch - s0 * sh), end]) {
            o.0 += a * s;
            o.1 += aw * c;
        }
        *phase = Some(end);
        out
    }
}

/// What drives the human force at one instant, apart from the tool's own
/// motion: the intended hand motion (impedance) or the profile's value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Drive {
    /// Intended hand position [m] and velocity [m/s] (impedance operator).
    pub x_h: f64,
    pub v_h: f64,
    /// Profile force [N] (force operator).
    pub f: f64,
}

/// Largest force-profile table.
pub const MAX_PROFILE: usize = 32;

/// A human operator model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Human {
    /// Open loop: F_h(t) piecewise linear through (times [s], forces [N]),
    /// held constant outside the table.
    Force { times: [f64; MAX_PROFILE], forces: [f64; MAX_PROFILE], n: usize },
    /// Arm impedance: F_h = preload + k (x_h − x_p) + b (ẋ_h − ẋ_p).
    Impedance {
        /// Arm stiffness [N/m] and damping [N·s/m].
        stiffness: f64,
        damping: f64,
        /// Muscle-tone bias force [N], set so the tool starts at rest in equilibrium.
        preload: f64,
        motion: Motion,
    },
}

impl Human {
    /// Human force on the tool [N] at time t, tool position x [m], velocity v [m/s].
    #[inline]
    pub fn force(&self, t: f64, x: f64, v: f64) -> f64 {
        match self {
            Human::Force { times, forces, n } => {
                let (ts, fs) = (&times[..*n], &forces[..*n]);
                if t <= ts[0] {
                    return fs[0];
                }
                for i in 1..*n {
                    if t < ts[i] {
                        let s = (t - ts[i - 1]) / (ts[i] - ts[i - 1]);
                        return fs[i - 1] + s * (fs[i] - fs[i - 1]);
                    }
                }
                fs[*n - 1]
            }
            Human::Impedance { stiffness, damping, preload, motion } => {
                let (xh, vh) = motion.at(t);
                preload + stiffness * (xh - x) + damping * (vh - v)
            }
        }
    }

    /// The drive at time t, evaluated directly: `force_with` of it is [`Human::force`].
    #[inline]
    pub fn drive_at(&self, t: f64) -> Drive {
        match self {
            Human::Force { .. } => Drive { f: self.force(t, 0.0, 0.0), ..Drive::default() },
            Human::Impedance { motion, .. } => {
                let (x_h, v_h) = motion.at(t);
                Drive { x_h, v_h, f: 0.0 }
            }
        }
    }

    /// The drive at t, t + h/2 and t + h (one RK4 step's stage times).
    #[inline]
    pub fn drive_stages(&self, t: f64, h: f64) -> [Drive; 3] {
        self.drive_stages_with(t, &self.stage_rotation(h))
    }

    /// What [`Human::drive_stages_with`] needs for step `h`, made once per run.
    #[inline]
    pub fn stage_rotation(&self, h: f64) -> StageRotation {
        match self {
            Human::Force { .. } => StageRotation { h, ..StageRotation::default() },
            Human::Impedance { motion, .. } => motion.stage_rotation(h),
        }
    }

    /// [`Human::drive_stages`] for the step `rot` was made for (the same values).
    #[inline]
    pub fn drive_stages_with(&self, t: f64, rot: &StageRotation) -> [Drive; 3] {
        self.drive_stages_carry(t, rot, &mut None)
    }

    /// [`Human::drive_stages_with`] with the motion's phase carried from
    /// step to step ([`Motion::at_stages_carry`]; unused by a force profile).
    #[inline]
    pub fn drive_stages_carry(&self, t: f64, rot: &StageRotation, phase: &mut Option<(f64, f64)>) -> [Drive; 3] {
        let h = rot.h;
        match self {
            Human::Force { .. } => {
                let f = |tt: f64| Drive { f: self.force(tt, 0.0, 0.0), ..Drive::default() };
                [f(t), f(t + 0.5 * h), f(t + h)]
            }
            Human::Impedance { motion, .. } => motion.at_stages_carry(t, rot, phase).map(|(x_h, v_h)| Drive { x_h, v_h, f: 0.0 }),
        }
    }

    /// [`Human::force`] from a precomputed drive: the same value.
    #[inline(always)]
    pub fn force_with(&self, d: &Drive, x: f64, v: f64) -> f64 {
        match self {
            Human::Force { .. } => d.f,
            Human::Impedance { stiffness, damping, preload, .. } => preload + stiffness * (d.x_h - x) + damping * (d.v_h - v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_interpolates_and_holds() {
        let mut times = [0.0; MAX_PROFILE];
        let mut forces = [0.0; MAX_PROFILE];
        times[..3].copy_from_slice(&[0.0, 1.0, 2.0]);
        forces[..3].copy_from_slice(&[0.0, 10.0, -10.0]);
        let h = Human::Force { times, forces, n: 3 };
        assert_eq!(h.force(0.5, 0.0, 0.0), 5.0);
        assert_eq!(h.force(1.5, 0.0, 0.0), 0.0);
        assert_eq!(h.force(9.0, 0.0, 0.0), -10.0);
    }

    #[test]
    fn impedance_pulls_towards_intended_motion() {
        let m = Motion { offset: 0.01, ramp_delta: 0.0, ramp_start: 0.0, ramp_end: 0.0, amplitude: 0.0, frequency_hz: 0.0, sine_start: 0.0 };
        let h = Human::Impedance { stiffness: 2000.0, damping: 100.0, preload: 0.0, motion: m };
        assert!((h.force(0.0, 0.0, 0.0) - 20.0).abs() < 1e-12);
        assert!((h.force(0.0, 0.01, 0.1) + 10.0).abs() < 1e-12);
    }

    #[test]
    fn ramp_then_sine() {
        let m = Motion { offset: 0.0, ramp_delta: 0.04, ramp_start: 0.0, ramp_end: 2.0, amplitude: 0.02, frequency_hz: 0.5, sine_start: 2.0 };
        assert!((m.at(1.0).0 - 0.02).abs() < 1e-12);
        assert!((m.at(2.5).0 - 0.06).abs() < 1e-12); // sin(π/2)
        assert!((m.at(1.0).1 - 0.02).abs() < 1e-12);
    }

    #[test]
    fn stage_drives_equal_direct_evaluation() {
        let m = Motion { offset: 0.01, ramp_delta: 0.04, ramp_start: 0.0, ramp_end: 2.0, amplitude: 0.02, frequency_hz: 0.5, sine_start: 2.0 };
        let h = 1e-4;
        // plain steps, a step across the sine's start, one across the ramp's end, late times
        for &t in &[0.3, 2.0 - 0.5e-4, 2.0, 2.00005, 5.0, 9.9999] {
            let st = m.at_stages(t, h);
            for (i, tt) in [t, t + 0.5 * h, t + h].into_iter().enumerate() {
                let (x, v) = m.at(tt);
                assert!((st[i].0 - x).abs() < 1e-15 && (st[i].1 - v).abs() < 1e-15, "t={tt}: {:?} vs {:?}", st[i], (x, v));
            }
        }
        let hu = Human::Impedance { stiffness: 2000.0, damping: 100.0, preload: 3.0, motion: m };
        let d = hu.drive_stages(3.0, h);
        assert!((hu.force_with(&d[2], 0.01, 0.1) - hu.force(3.0 + h, 0.01, 0.1)).abs() < 1e-9);
    }

    #[test]
    fn carried_phase_stays_at_rounding() {
        // Across the sine's start and the ramp's end: started afresh every
        // 8 steps (as the runner does) as close to direct evaluation as the
        // uncarried rotation (`stage_drives_equal_direct_evaluation`);
        // carried over 1000 steps the velocity drifts by a few 1e-15.
        for m in [
            Motion { offset: 0.01, ramp_delta: 0.04, ramp_start: 0.0, ramp_end: 2.0, amplitude: 0.02, frequency_hz: 0.5, sine_start: 2.0 },
            Motion { offset: 0.0, amplitude: 0.05, frequency_hz: 0.5, ..Motion::default() },
        ] {
            let h = 1e-4;
            let rot = m.stage_rotation(h);
            for (every, tol_x, tol_v) in [(8, 1e-15, 1e-15), (usize::MAX, 1e-15, 1e-14)] {
                let mut phase = None;
                for n in 19_990..21_000 {
                    if (n - 19_990) % every == 0 {
                        phase = None;
                    }
                    let t = n as f64 * h;
                    let st = m.at_stages_carry(t, &rot, &mut phase);
                    for (i, tt) in [t, t + 0.5 * h, t + h].into_iter().enumerate() {
                        let (x, v) = m.at(tt);
                        assert!((st[i].0 - x).abs() < tol_x && (st[i].1 - v).abs() < tol_v, "t={tt}, every {every}: {:?} vs {:?}", st[i], (x, v));
                    }
                }
                assert!(phase.is_some());
            }
        }
    }
}

//! The open-loop reference cases of the hydraulic rig (docs/reference_rig.md), as
//! simulated by Hopsan 2.24 and by a converged Modelica solution (rumoca,
//! BDF 1e-9) in `tests/data/hydraulic-open-loop/` (its README has the
//! provenance). Shared by the fidelity tests and the benchmark so that both
//! drive the plant with exactly the same inputs.

use crate::openloop::{Inputs, Mass, OpenLoopInput, OpenLoopRig};
use crate::plant::valve::{FourWay, Spool};
use crate::plant::HydraulicPlant;

/// Moving mass [kg] and viscous friction [N·s/m] of the reference cases.
pub const MASS: f64 = 20.0;
pub const VISCOUS: f64 = 50.0;
/// Simulated time [s] and the data's sample interval [s].
pub const DURATION: f64 = 2.0;
pub const SAMPLE: f64 = 1e-4;
/// Initial cap pressure [Pa]; p2 = p1 A1/A2 so that F_a(0) = 0.
pub const P1_INIT: f64 = 2.9e6;

/// Case A: ideal spool; case B: 100 Hz, ζ = 0.7 second-order spool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Case {
    A,
    B,
}

impl Case {
    pub fn name(self) -> &'static str {
        match self {
            Case::A => "A",
            Case::B => "B",
        }
    }

    /// The reference rig (docs/reference_rig.md) with this case's spool, from the README's
    /// initial state (spool closed, f_a = 0, p1 = 2.9 MPa).
    pub fn rig(self) -> OpenLoopRig<HydraulicPlant<FourWay>, Mass> {
        let (a1, a2) = (4.91e-4, 3.78e-4);
        let omega = match self {
            Case::A => None,
            Case::B => Some(2.0 * core::f64::consts::PI * 100.0),
        };
        let actuator = HydraulicPlant {
            a1,
            a2,
            l10: 0.12,
            l20: 0.12,
            beta: 1.0e9,
            air_fraction: 0.0,
            p_s: 6.895e6,
            p_t: 0.0,
            // No cavitation occurs in the data (11.5–49.1 bar); keep the
            // floor where it would not act.
            p_cav: -0.95e5,
            valve: FourWay { k_v: 8.9e-8, dp_reg: 1.0e3, spool: Spool { omega, zeta: 0.7 } },
            p2_init: P1_INIT * a1 / a2,
        };
        // No gravity, no Coulomb friction, no stops (the data never reach them).
        OpenLoopRig::new(actuator, Mass { m: MASS, viscous: VISCOUS }, None, 0.0)
    }
}

/// u(t) = 0 (t < 0.1), 0.2 (0.1 ≤ t < 0.6), 0.3 sin(2π·2·(t − 0.6)) (t ≥ 0.6);
/// f_ext(t) = 0 (t < 1), −300 N (t ≥ 1). Both cases use the same input.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReferenceInput;

impl ReferenceInput {
    /// The command alone (the external force is cheaper to keep apart).
    #[inline(always)]
    pub fn u(t: f64, t_event: f64) -> f64 {
        if t_event < 0.1 {
            0.0
        } else if t_event < 0.6 {
            0.2
        } else {
            0.3 * libm::sin(2.0 * core::f64::consts::PI * 2.0 * (t - 0.6))
        }
    }
}

impl OpenLoopInput for ReferenceInput {
    #[inline(always)]
    fn at(&self, t: f64, t_event: f64) -> Inputs {
        let f_ext = if t_event < 1.0 { 0.0 } else { -300.0 };
        Inputs { u: Self::u(t, t_event), f_h: 0.0, f_ext }
    }

    /// In the sine piece: one sincos at t, rotated by ω h/2 and ω h
    /// (equal to `at` to rounding; `tests` below).
    #[inline(always)]
    fn at_stages(&self, t: f64, h: f64) -> [Inputs; 3] {
        let te = t + 0.5 * h;
        if te < 0.6 {
            let s = self.at(t, te);
            return [s, s, s];
        }
        let f_ext = if te < 1.0 { 0.0 } else { -300.0 };
        let w = 2.0 * core::f64::consts::PI * 2.0;
        let (s0, c0) = libm::sincos(w * (t - 0.6));
        let (sh, ch) = libm::sincos(0.5 * w * h);
        let (s1, c1) = (2.0 * sh * ch, 1.0 - 2.0 * sh * sh);
        let i = |u: f64| Inputs { u, f_h: 0.0, f_ext };
        [i(0.3 * s0), i(0.3 * (s0 * ch + c0 * sh)), i(0.3 * (s0 * c1 + c0 * s1))]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_inputs_equal_direct_evaluation() {
        for &h in &[1e-5, 1e-4, 5e-4] {
            for &t in &[0.0, 0.0999, 0.1, 0.55, 0.6 - h, 0.6, 0.6 + h, 0.99, 1.0, 1.7, 2.0 - h] {
                let st = ReferenceInput.at_stages(t, h);
                let te = t + 0.5 * h;
                for (i, tt) in [t, t + 0.5 * h, t + h].into_iter().enumerate() {
                    let r = ReferenceInput.at(tt, te);
                    assert!((st[i].u - r.u).abs() < 1e-15 && st[i].f_ext == r.f_ext, "t = {tt}, h = {h}: {:?} vs {:?}", st[i], r);
                }
            }
        }
    }
}
